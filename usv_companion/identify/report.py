"""What `identify fit` writes: the fitted vessel file and a markdown report."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

from ..core.vessel import Vessel
from .fit import LINEAR, FitResult

COEFFICIENTS = LINEAR + ("alpha1", "alpha2", "alpha3")
UNITS = {"m11": "kg", "m22": "kg", "m33": "kg m²", "d1": "N/(m/s)^α1", "d2": "N/(m/s)^α2",
         "d3": "N m/(rad/s)^α3", "alpha1": "", "alpha2": "", "alpha3": ""}


def _g(x: float, digits: int = 4) -> str:
    if not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def vessel_yaml(result: FitResult, prior: Vessel, name: str, sources: str,
                hull_mass_kg: Optional[float] = None) -> str:
    """A vessel file (docs/configuration.md) with the fitted model and lag; geometry, thruster
    curve and limits from the prior. Each coefficient's interval and status as a comment."""
    lines = [f"# Identified by `usv-companion identify fit` from {sources}.",
             f"# Force scale: {_scale_line(result)}",
             "# Each coefficient: 95 % interval and status; 'not identified' keeps the prior's value.",
             f"name: {name}", "model:"]
    for n in COEFFICIENTS:
        e = result.estimates[n]
        ci = f"[{_g(e.low)}, {_g(e.high)}]" if math.isfinite(e.half_width) else "no interval"
        lines.append(f"  {n}: {float(f'{e.value:.5g}')!r}   # {ci}, {e.status}")
    lines.append(f"propeller_separation_m: {prior.separation_m!r}")
    lines += ["hull:", f"  length_m: {prior.length_m!r}", f"  beam_m: {prior.beam_m!r}"]
    if hull_mass_kg is not None:
        lines.append(f"  mass_kg: {hull_mass_kg!r}")
    tau = result.estimates["time_constant_s"]
    tau_note = (f"   # identified, [{_g(tau.low, 3)}, {_g(tau.high, 3)}]" if tau.status == "identified"
                else "   # not estimated")
    lines += ["thrusters:", f"  max_forward_n: {prior.max_forward_n!r}", f"  max_reverse_n: {prior.max_reverse_n!r}",
              f"  time_constant_s: {round(max(tau.value, 0.0), 4)!r}{tau_note}", "  curve:"]
    lines += [f"    - [{c!r}, {f!r}]" for c, f in prior.thrusters.points]
    if getattr(prior, "min_turn_speed_mps", 0.0):
        lines.append(f"min_turn_speed_mps: {prior.min_turn_speed_mps!r}")
    if math.isfinite(prior.max_surge_force_n) or math.isfinite(prior.max_yaw_moment_nm):
        lines.append("limits:")
        if math.isfinite(prior.max_surge_force_n):
            lines.append(f"  max_surge_force_n: {prior.max_surge_force_n!r}")
        if math.isfinite(prior.max_yaw_moment_nm):
            lines.append(f"  max_yaw_moment_nm: {prior.max_yaw_moment_nm!r}")
    return "\n".join(lines) + "\n"


def _scale_line(result: FitResult) -> str:
    if result.force_scale == "measured":
        return "the thruster curve was given as measured (bollard pull): masses and damping in newtons."
    return ("NOMINAL thruster curve: every m and d is off by one unknown common factor "
            "(true force / curve force); consistent for control with this same curve.")


def markdown(result: FitResult, prior: Vessel, sources: str, figures: dict,
             truth: Optional[Vessel] = None, prior_name: str = "the prior vessel file") -> str:
    """The report: coefficients with intervals, residuals, identifiability, held-out check."""
    out = [f"# Vessel identification: {prior.name}", "",
           f"Logs: {sources}  ",
           f"{result.samples} pose samples over {result.duration_s:.1f} s"
           + (f"; manoeuvres: {', '.join(result.manoeuvres)}" if result.manoeuvres else "")
           + (f"; held out for validation: **{result.held_out.label}**" if result.held_out else ""), "",
           f"Force scale: {_scale_line(result)}", ""]
    if result.warnings:
        out += ["## Warnings", ""] + [f"- {w}" for w in result.warnings] + [""]
    header = "| coefficient | value | 95 % interval | status | " + prior_name + " |"
    rule = "|---|---|---|---|---|"
    if truth is not None:
        header += " truth | error |"
        rule += "---|---|"
    out += ["## Coefficients (Eq. 26)", "", header, rule]
    for n in COEFFICIENTS:
        e = result.estimates[n]
        ci = f"{_g(e.low)} … {_g(e.high)}" if math.isfinite(e.half_width) else "-"
        row = f"| {n} [{UNITS[n]}] | {_g(e.value)} | {ci} | {e.status} | {_g(e.prior)} |"
        if truth is not None:
            tv = getattr(truth.model, n)
            err = (f"{e.value - tv:+.3f}" if n.startswith("alpha") else f"{100 * (e.value - tv) / tv:+.1f} %")
            row += f" {_g(tv)} | {err} |"
        out.append(row)
    out += ["", "| other | value | 95 % interval | status |", "|---|---|---|---|"]
    for n, unit in (("current_n", "m/s"), ("current_e", "m/s"), ("time_constant_s", "s")):
        e = result.estimates[n]
        ci = f"{_g(e.low, 3)} … {_g(e.high, 3)}" if math.isfinite(e.half_width) else "-"
        out.append(f"| {n} [{unit}] | {_g(e.value, 3)} | {ci} | {e.status}{' (' + e.note + ')' if e.note else ''} |")
    out += ["", "## Residuals per equation", "",
            "Filtered accelerations measured from the poses against those Eq. 26 predicts from the "
            "logged forces (R²: the share of their variance the model explains).", "",
            "| equation | RMS residual | R² | used |", "|---|---|---|---|"]
    for eq, r in result.residuals.items():
        r2 = f"{r['r2']:.3f}" if math.isfinite(r["r2"]) else "-"
        out.append(f"| {eq} | {r['rms']:.3g} {r['unit']} | {r2} | {'yes' if r['used'] else 'no: ' + result.excitation[eq][1]} |")
    if result.held_out is not None:
        h = result.held_out
        out += ["", f"## Held-out manoeuvre: {h.label}", "",
                "The fitted model, driven by the logged forces from the measured initial velocities, "
                "against the velocities measured (not used in the fit). Error RMS / range:", "",
                f"- surge u_x: {100 * h.nrmse[0]:.1f} %", f"- sway u_y: {100 * h.nrmse[1]:.1f} %",
                f"- yaw rate ω: {100 * h.nrmse[2]:.1f} %"]
    for title, path in figures.items():
        out += ["", f"![{title}]({path})"]
    out += ["", "## How it was fitted", "",
            f"Velocities from a Savitzky-Golay fit of the poses ({result.settings.smoothing_s:g} s), the "
            f"equations filtered with a {result.settings.kernel_s:g} s modulating kernel, "
            f"Levenberg-Marquardt ({result.iterations} iterations); intervals from the Jacobian "
            "with a Newey-West covariance (docs/identify.md)."]
    return "\n".join(out) + "\n"


def write_outputs(result: FitResult, prior: Vessel, out_vessel: Path, report: Optional[Path], sources: str,
                  name: str, hull_mass_kg: Optional[float], truth: Optional[Vessel], log=None,
                  plots: bool = True) -> dict:
    """The vessel file, and the report with its figures beside it; returns the paths."""
    written = {}
    out_vessel.write_text(vessel_yaml(result, prior, name, sources, hull_mass_kg))
    written["vessel"] = str(out_vessel)
    if report is not None:
        figures = {}
        if plots:
            from . import plots as pl
            stem = report.with_suffix("")
            if result.held_out is not None:
                p = stem.with_name(stem.name + "_heldout.png")
                pl.plot_held_out(result.held_out, p)
                figures["held-out manoeuvre: measured and predicted velocities"] = p.name
            if log is not None:
                p = stem.with_name(stem.name + "_flight.png")
                pl.plot_flight(log, p, result)
                figures["the flight"] = p.name
        report.write_text(markdown(result, prior, sources, figures, truth))
        written["report"] = str(report)
        written.update({k: str(report.with_name(v)) for k, v in figures.items()})
    return written
