"""ArduPilot Rover flight-mode numbers (HEARTBEAT.custom_mode with MAV_AUTOPILOT_ARDUPILOTMEGA)."""

from __future__ import annotations

from enum import IntEnum


class RoverMode(IntEnum):
    MANUAL = 0
    ACRO = 1
    STEERING = 3
    HOLD = 4
    LOITER = 5
    FOLLOW = 6
    SIMPLE = 7
    DOCK = 8
    CIRCLE = 9
    AUTO = 10
    RTL = 11
    SMART_RTL = 12
    GUIDED = 15
    INITIALISING = 16


def mode_name(number: int) -> str:
    """Rover's name for a custom mode number, or 'MODE(n)'."""
    try:
        return RoverMode(number).name
    except ValueError:
        return f"MODE({number})"


def mode_number(name: str) -> int:
    """Custom mode number for a Rover mode name (case-insensitive); KeyError if unknown."""
    return int(RoverMode[name.strip().upper()])
