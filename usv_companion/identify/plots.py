"""Figures of an identification (matplotlib, imported only here and only when asked for)."""

from __future__ import annotations

import numpy as np

from .fit import FitResult, HeldOut
from .flightlog import FlightLog, manoeuvre_of


def _plt():
    from ..extras import require
    matplotlib = require("matplotlib", "identification figures")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_held_out(h: HeldOut, path, dpi: int = 80):
    """Measured and predicted body velocities over the held-out manoeuvre."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(7, 5.2), sharex=True, constrained_layout=True)
    t = h.t - h.t[0]
    for ax, k, name in zip(axes, range(3), ("surge u_x [m/s]", "sway u_y [m/s]", "yaw rate ω [rad/s]")):
        ax.plot(t, h.measured[:, k], color="0.25", lw=1.6, label="measured (smoothed poses)")
        ax.plot(t, h.predicted[:, k], color="tab:red", lw=1.2, ls="--", label="predicted (fitted model)")
        ax.set_ylabel(name, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.text(0.99, 0.04, f"error {100 * h.nrmse[k]:.1f} % of range", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=7)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"held-out manoeuvre {h.label}", fontsize=9)
    axes[-1].set_xlabel("t [s]", fontsize=8)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def plot_flight(log: FlightLog, path, result: FitResult = None, fence=None, dpi: int = 80):
    """The track (north up) coloured by manoeuvre, and the propeller forces over time."""
    plt = _plt()
    fig = plt.figure(figsize=(9, 4.2), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 1.4))
    ax = fig.add_subplot(grid[:, 0])
    labels = np.array([manoeuvre_of(lb) for lb in log.label])
    uniq = [u for u in dict.fromkeys(labels.tolist())]
    cmap = plt.get_cmap("tab20")
    held = result.held_out.label if result is not None and result.held_out is not None else None
    for i, u in enumerate(uniq):
        sel = labels == u
        style = dict(color="tab:red", lw=1.4) if u == held else dict(color=cmap(i % 20), lw=0.8)
        ax.plot(np.where(sel, log.east, np.nan), np.where(sel, log.north, np.nan), **style)
    if fence:
        f = list(fence) + [fence[0]]
        ax.plot([p[1] for p in f], [p[0] for p in f], "k--", lw=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]", fontsize=8)
    ax.set_ylabel("north [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title("track" + (" (held out in red)" if held else ""), fontsize=9)
    ax2 = fig.add_subplot(grid[0, 1])
    t = log.t - log.t[0]
    ax2.plot(t, log.port_n, lw=0.7, label="port")
    ax2.plot(t, log.starboard_n, lw=0.7, label="starboard")
    ax2.set_ylabel("force [N]", fontsize=8)
    ax2.legend(fontsize=7, loc="upper right")
    ax2.tick_params(labelsize=7)
    ax3 = fig.add_subplot(grid[1, 1], sharex=ax2)
    yaw = np.degrees(np.unwrap(log.yaw))
    ax3.plot(t, yaw, lw=0.7, color="0.3")
    ax3.set_ylabel("heading [deg, unwrapped]", fontsize=8)
    ax3.set_xlabel("t [s]", fontsize=8)
    ax3.tick_params(labelsize=7)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
