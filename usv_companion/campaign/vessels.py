"""The vessel profiles a campaign draws scenes for.

A profile is a shipped vessel file plus what a user of that boat would set for it: the speed
cap, how collisions are judged (the paper's point vessel, or the hull rectangle), the hull
margin the planner inflates the ellipses by, the catch radius, the control rate, and the length
scale at which its scenes are laid out. Scenes carry the vessel inline, so a scene file is
self-contained (a Dask worker on another machine needs nothing else).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import yaml

from ..paths import data_dir


@dataclass(frozen=True)
class VesselProfile:
    name: str
    vessel_file: str                  # under config/vessels/
    scale_m: float                    # length unit of the scene layout (1 for the paper's pool)
    speed_cap_mps: float
    collision_model: str              # "point" | "hull"
    hull_margin_m: float | None       # None: no inflation (the paper's point vessel)
    catch_radius_m: float
    control_period_s: float = 0.02    # the daemon's 50 Hz
    dt_s: float = 0.01
    controller: dict = field(default_factory=dict)
    # realistic-profile ranges: pose noise (m, deg) and current (m/s) at this scale
    position_noise_m: float = 0.003
    heading_noise_deg: float = 0.15
    max_current_mps: float = 0.03

    def vessel(self) -> dict:
        """The vessel mapping, as in its shipped file."""
        return _vessel_mapping(self.vessel_file)

    def length_m(self) -> float:
        return float(self.vessel()["hull"]["length_m"])

    def beam_m(self) -> float:
        return float(self.vessel()["hull"]["beam_m"])

    def inflation_m(self) -> float:
        """What the planner adds to both semi-axes for this profile."""
        return 0.0 if self.hull_margin_m is None else self.length_m() / 2.0 + self.hull_margin_m


@lru_cache(maxsize=None)
def _vessel_mapping(name: str) -> dict:
    return yaml.safe_load((data_dir() / "vessels" / name).read_text())


PROFILES = {
    p.name: p for p in (
        # the paper's point vessel in its simulation setting (Section 4.1)
        VesselProfile("paper_point", "paper_usv.yaml", 1.0, 1.2, "point", None, 0.1),
        # the same boat judged by its hull, ellipses inflated by half its length plus 10 cm
        VesselProfile("paper_hull", "paper_usv.yaml", 1.0, 1.2, "hull", 0.10, 0.1),
        # a 2 m workboat at four times the scale
        VesselProfile("workboat", "workboat_2m.yaml", 4.0, 2.0, "hull", 0.30, 0.5,
                      controller={"lambda1": 1.0, "lambda2": 1.0, "eta1": 0.3, "eta2": 0.3,
                                  "boundary1": 0.2, "boundary2": 0.3, "b_min": 0.005},
                      position_noise_m=0.05, heading_noise_deg=0.5, max_current_mps=0.2),
    )
}
