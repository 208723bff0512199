"""Which ArduPilot Rover the SITL pretends to be (`sitl.rover_version`), and what depends on it.

Rover 4.7 moved the MAVLink identity parameters into the MAV_ namespace (Rover/Parameters.cpp,
the "Move parameters into new MAV_ parameter namespace" conversion): SYSID_THISMAV became
MAV_SYSID and SYSID_MYGCS became MAV_GCS_SYSID (with a new MAV_GCS_SYSID_HI for a range of
ground stations, GCS::sysid_is_gcs). It also replaced ARMING_CHECK, a bitmask of checks to *run*
(bit 0 = all), by ARMING_SKIPCHK, a bitmask of checks to *skip* (0 = run all; AP_Arming.cpp, the
"4.7 CHECK -> SKIPCHK" conversion). A request for the name the version does not have gets no
answer, as on Rover.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: MAVLink FIRMWARE_VERSION_TYPE of a version suffix (none: official)
RELEASE_TYPES = {"dev": 0, "alpha": 64, "beta": 128, "rc": 192, "": 255}
_PATTERN = re.compile(r"^(\d+)\.(\d+)(?:\.(\d+))?(?:-(dev|alpha|beta|rc))?$")


@dataclass(frozen=True)
class RoverVersion:
    major: int = 4
    minor: int = 8
    patch: int = 0
    release: str = ""                     # "", "dev", "alpha", "beta" or "rc"

    @classmethod
    def parse(cls, text: str) -> "RoverVersion":
        """"4.8", "4.6.2", "4.8.0-dev": ValueError for anything else or older than 4.0."""
        m = _PATTERN.match(str(text).strip())
        if m is None:
            raise ValueError(f"expected a Rover version such as \"4.8\" or \"4.6.2\", got {text!r}")
        v = cls(int(m.group(1)), int(m.group(2)), int(m.group(3) or 0), m.group(4) or "")
        if (v.major, v.minor) < (4, 0):
            raise ValueError(f"Rover versions before 4.0 are not modelled, got {text!r}")
        return v

    def __str__(self) -> str:
        return f"{self.major}.{self.minor}.{self.patch}" + (f"-{self.release}" if self.release else "")

    @property
    def mav_namespace(self) -> bool:
        """4.7 and later: MAV_SYSID, MAV_GCS_SYSID(_HI) and ARMING_SKIPCHK."""
        return (self.major, self.minor) >= (4, 7)

    @property
    def sysid_param(self) -> str:
        return "MAV_SYSID" if self.mav_namespace else "SYSID_THISMAV"

    @property
    def gcs_sysid_param(self) -> str:
        return "MAV_GCS_SYSID" if self.mav_namespace else "SYSID_MYGCS"

    @property
    def flight_sw_version(self) -> int:
        """AUTOPILOT_VERSION.flight_sw_version: major, minor, patch, release type, a byte each."""
        return (self.major << 24) | (self.minor << 16) | (self.patch << 8) | RELEASE_TYPES[self.release]


DEFAULT = RoverVersion()

#: the names Rover 4.7 changed: old -> new
RENAMED = {"SYSID_THISMAV": "MAV_SYSID", "SYSID_MYGCS": "MAV_GCS_SYSID", "ARMING_CHECK": "ARMING_SKIPCHK"}


def renamed_hint(name: str, version: RoverVersion) -> str:
    """A hint for a parameter name that the version does not have but the other naming does."""
    if name in RENAMED and version.mav_namespace:
        new = RENAMED[name]
        extra = " (checks to skip: the meaning is inverted)" if new == "ARMING_SKIPCHK" else ""
        return f"; Rover {version} calls it {new}{extra}, or set sitl.rover_version below 4.7"
    for old, new in RENAMED.items():
        if name == new and not version.mav_namespace:
            return f"; Rover {version} calls it {old} ({new} is Rover 4.7's name)"
    return ""
