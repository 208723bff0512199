"""Signals for the fit: uniform resampling, Savitzky-Golay smoothing, the modulating kernel
and the propeller lag. Plain numpy.

Velocities come from a Savitzky-Golay fit of the poses (a local polynomial, not raw
differences). Accelerations are never differentiated twice: the equations of motion are
filtered with a smooth kernel k that vanishes with its derivative at both ends, so that
k * dv/dt = k' * v exactly (integration by parts, the "modulating function" method); the
forces and the nonlinear terms are filtered with the same k, which keeps the filtered
equations consistent.
"""

from __future__ import annotations

import math

import numpy as np


def segments(t: np.ndarray, max_gap_factor: float = 3.0) -> list[tuple[int, int]]:
    """[start, stop) index ranges without gaps longer than `max_gap_factor` x the median step."""
    if len(t) < 2:
        return [(0, len(t))] if len(t) else []
    dt = np.diff(t)
    step = float(np.median(dt))
    cuts = np.nonzero(dt > max_gap_factor * step)[0] + 1
    bounds = [0, *cuts.tolist(), len(t)]
    return [(a, b) for a, b in zip(bounds, bounds[1:]) if b > a]


def resample(t: np.ndarray, dt: float, *signals: np.ndarray, hold: tuple[np.ndarray, ...] = ()):
    """Values on the uniform grid t0, t0 + dt, ... <= t[-1]: `signals` linearly interpolated,
    `hold` signals held from the last sample at or before each grid time (commands)."""
    grid = t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    lin = [np.interp(grid, t, s) for s in signals]
    idx = np.clip(np.searchsorted(t, grid + 1e-9 * dt, side="right") - 1, 0, len(t) - 1)
    held = [h[idx] for h in hold]
    return grid, lin, held


def savgol_weights(half: int, order: int, deriv: int, dt: float) -> np.ndarray:
    """Convolution weights (length 2 half + 1) of the `deriv`-th derivative at the centre of a
    least-squares polynomial of degree `order` (Savitzky-Golay)."""
    if order >= 2 * half + 1:
        raise ValueError("Savitzky-Golay window too short for its order")
    x = np.arange(-half, half + 1, dtype=float)
    V = np.vander(x, order + 1, increasing=True)          # columns x^0 .. x^order
    coef = np.linalg.pinv(V)[deriv] * math.factorial(deriv) / dt ** deriv
    return coef[::-1]                                      # for np.convolve


def savgol(x: np.ndarray, half: int, order: int, deriv: int, dt: float) -> np.ndarray:
    """Savitzky-Golay filter; the first and last `half` samples are NaN."""
    out = np.full(len(x), np.nan)
    if len(x) >= 2 * half + 1:
        out[half:len(x) - half] = np.convolve(x, savgol_weights(half, order, deriv, dt), mode="valid")
    return out


def modulating_kernel(half: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(k, k') sampled at offsets -half..half: k = cos^4 on its support, integrating to 1,
    and its time derivative. Both vanish at the ends."""
    width = 2.0 * (half + 1) * dt
    tau = np.arange(-half, half + 1) * dt
    c, s = np.cos(np.pi * tau / width), np.sin(np.pi * tau / width)
    k = c ** 4
    dk = -4.0 * (np.pi / width) * c ** 3 * s
    area = k.sum() * dt
    return k / area, dk / area


def filtered(x: np.ndarray, kernel: np.ndarray, dt: float, step: int = 1) -> np.ndarray:
    """∫ kernel(τ) x(t - τ) dτ at every `step`-th sample where the kernel fits (the same as
    np.convolve(x, kernel dt, "valid")[::step], computed only where it is kept)."""
    if step == 1 or len(x) < len(kernel):
        return np.convolve(x, kernel * dt, mode="valid")[::step]
    windows = np.lib.stride_tricks.sliding_window_view(np.asarray(x, dtype=float), len(kernel))[::step]
    return windows @ (kernel[::-1] * dt)


def interval_means(u: np.ndarray, tau: float, dt: float) -> np.ndarray:
    """Mean force over each sampling interval [t_k, t_k+1] of a first-order propeller lag
    (time constant tau, from rest) driven by commands held from each sample to the next."""
    if tau <= 1e-6:
        return np.asarray(u, dtype=float).copy()
    a = math.exp(-dt / tau)
    b = 1.0 - a
    state = np.empty(len(u))
    s = 0.0
    for k, v in enumerate(np.asarray(u, dtype=float).tolist()):
        state[k] = s
        s = a * s + b * v
    return u + (state - u) * (tau / dt) * b


def lagged(u: np.ndarray, tau: float, dt: float) -> np.ndarray:
    """The lagged force at the sample instants (the mean of the intervals either side; with
    tau = 0, a step in the command counts half on each side)."""
    mean = interval_means(u, tau, dt)
    return 0.5 * (np.concatenate(([0.0], mean[:-1])) + mean)


def velocity_kernel(half: int, order: int, dt: float) -> np.ndarray:
    """The kernel h with which the Savitzky-Golay derivative of the positions equals h applied
    to the interval-mean velocities (summation by parts): applied to interval-mean forces, it
    smooths them exactly as the velocities were smoothed. Length 2 half, unit integral."""
    return np.cumsum(savgol_weights(half, order, 1, dt))[:-1] * dt


def signed_power(v: np.ndarray, alpha: float) -> np.ndarray:
    return np.sign(v) * np.abs(v) ** alpha
