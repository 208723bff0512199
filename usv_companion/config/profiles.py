"""The output profiles by name and the Rover modes in which each one moves the boat.

The one table of profile names: the mission schema, the command line, the profile classes
(`daemon/outputs.py`, each with its `name`) and the engagement rules all read it.
"""

from __future__ import annotations

#: profile name -> the autopilot modes in which its commands move the boat
PROFILE_MODES: dict[str, tuple[str, ...]] = {
    "ardupilot_skid": ("MANUAL",),
    "ardupilot_passthrough": ("MANUAL",),
    "sitl_exact": ("MANUAL", "GUIDED"),
    "guided_velocity": ("GUIDED",),
}
PROFILES: tuple[str, ...] = tuple(PROFILE_MODES)
#: profiles that drive through RC_CHANNELS_OVERRIDE (Rover's RC_OVERRIDE_TIME bounds them)
RC_OVERRIDE_PROFILES: tuple[str, ...] = ("ardupilot_skid", "ardupilot_passthrough")
#: profiles that command each propeller (guided_velocity sends a velocity to the autopilot instead)
PROPELLER_PROFILES: tuple[str, ...] = RC_OVERRIDE_PROFILES + ("sitl_exact",)
