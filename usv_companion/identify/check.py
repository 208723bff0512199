"""Closed-loop check of a fitted vessel file: a scenario flown offline twice, with the
scenario's own vessel in the Pilot and with the fitted one, the simulated boat being the
scenario's vessel both times. Same trajectory sequence and a close catch time say the fitted
model is good enough for the controller."""

from __future__ import annotations

import dataclasses

from ..core.vessel import Vessel
from ..scenario import Scenario
from ..simulation.offline import simulate

COEFFICIENTS = ("m11", "m22", "m33", "d1", "d2", "d3", "alpha1", "alpha2", "alpha3")


def with_pilot_vessel(scenario: Scenario, fitted: Vessel) -> Scenario:
    """The scenario with `fitted` in the Pilot and the plant unchanged (its model, lag,
    current, propellers): the plant's scale is rewritten relative to the fitted model."""
    true_v = scenario.pilot.vessel
    true_model = true_v.model.scaled(**scenario.truth.scale)
    scale = {n: getattr(true_model, n) / getattr(fitted.model, n) for n in COEFFICIENTS}
    tau = scenario.truth.thruster_time_constant_s or true_v.thruster_time_constant_s
    # the Pilot does not use the lag; the plant takes it from the truth, or else the vessel
    pilot_vessel = dataclasses.replace(fitted, thruster_time_constant_s=tau, separation_m=true_v.separation_m,
                                       thrusters=true_v.thrusters, length_m=true_v.length_m,
                                       beam_m=true_v.beam_m, max_surge_force_n=true_v.max_surge_force_n,
                                       max_yaw_moment_nm=true_v.max_yaw_moment_nm)
    truth = dataclasses.replace(scenario.truth, scale=scale, thruster_time_constant_s=tau)
    return dataclasses.replace(scenario, pilot=dataclasses.replace(scenario.pilot, vessel=pilot_vessel),
                               truth=truth)


def _summary(metrics: dict) -> dict:
    return {"caught": metrics["caught"], "catch_time_s": metrics["catch_time_s"],
            "sequence": [(t["obstacle_id"], t["direction"]) for t in metrics["trajectories"]],
            "collided": metrics["collided"]}


def compare(scenario: Scenario, fitted: Vessel) -> dict:
    """Both runs' outcome and whether they agree: same sequence, catch times within 5 %."""
    a = _summary(simulate(scenario, keep_log=False).metrics)
    b = _summary(simulate(with_pilot_vessel(scenario, fitted), keep_log=False).metrics)
    rel = None
    if a["caught"] and b["caught"]:
        rel = (b["catch_time_s"] - a["catch_time_s"]) / a["catch_time_s"]
    ok = a["sequence"] == b["sequence"] and rel is not None and abs(rel) <= 0.05 and not b["collided"]
    return {"scenario": scenario.name, "true": a, "fitted": b, "catch_time_change": rel, "agree": ok}
