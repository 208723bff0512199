"""What the fit needs from a flight: measured poses and the propeller forces commanded.

`FlightLog` holds, per pose sample k (vehicle time, strictly increasing): the measured pose,
the propeller forces commanded right after it (held until the next sample, as the daemon does)
and the manoeuvre label of the excitation program ("" when unknown). Readers for the daemon's
tlog and decision log and for the SITL's truth file are in `readers`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


class LogError(ValueError):
    """A log that cannot be used: names the file and what is wrong with it."""

    def __init__(self, file: str, problem: str):
        self.file, self.problem = file, problem
        super().__init__(f"{file}: {problem}")


@dataclass
class FlightLog:
    t: np.ndarray
    north: np.ndarray
    east: np.ndarray
    yaw: np.ndarray
    port_n: np.ndarray
    starboard_n: np.ndarray
    label: np.ndarray                       # str per sample: "<index>:<manoeuvre>:<phase>" or ""
    source: str = ""
    notes: list = field(default_factory=list)   # what the reader had to assume or skip

    def __post_init__(self):
        n = len(self.t)
        for name in ("north", "east", "yaw", "port_n", "starboard_n", "label"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"FlightLog.{name} has {len(getattr(self, name))} samples, t has {n}")

    def __len__(self) -> int:
        return len(self.t)

    def select(self, mask) -> "FlightLog":
        return FlightLog(self.t[mask], self.north[mask], self.east[mask], self.yaw[mask],
                         self.port_n[mask], self.starboard_n[mask], self.label[mask], self.source,
                         list(self.notes))

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    @staticmethod
    def concatenate(logs: list["FlightLog"]) -> "FlightLog":
        """Several flights as one, each shifted to start after the previous one with a gap, so
        that the fit treats them as separate segments."""
        parts, offset = [], 0.0
        for lg in logs:
            shift = offset - lg.t[0] if parts else 0.0
            parts.append((lg, shift))
            offset = lg.t[-1] + shift + 10.0
        cat = lambda name: np.concatenate([getattr(lg, name) for lg, _ in parts])  # noqa: E731
        return FlightLog(np.concatenate([lg.t + s for lg, s in parts]), cat("north"), cat("east"),
                         cat("yaw"), cat("port_n"), cat("starboard_n"), cat("label"),
                         " + ".join(lg.source for lg, _ in parts),
                         [n for lg, _ in parts for n in lg.notes])


def manoeuvre_of(label: str) -> str:
    """'3:turn_port+60:execute' -> '3:turn_port+60' (the manoeuvre, all phases)."""
    parts = label.split(":")
    return ":".join(parts[:2]) if len(parts) >= 2 else ""


def phase_of(label: str) -> str:
    parts = label.split(":")
    return parts[2] if len(parts) >= 3 else ""


MODE_PREFIX = "identify:"


def label_from_mode(mode) -> str:
    """A Status.mode of the excitation program as a label: 'identify:3:turn_port+30:execute'
    -> '3:turn_port+30:execute'; any other mode -> ''."""
    if isinstance(mode, str) and mode.startswith(MODE_PREFIX):
        return mode[len(MODE_PREFIX):]
    return ""
