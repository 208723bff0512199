"""The `sitl:` section of a scenario YAML as the simulator uses it.

The settings' types and their schema (key, type, default, unit, range, meaning) are declared in
`usv_companion.config.simulator`, beside the rest of the scenario's schema, so that
`usv-companion simulate` rejects a bad `sitl:` section exactly as `usv-sitl` does (nothing in
`usv_companion` may import `sitl`). To add a key: a field in the dataclass there and its entry
in the record below it. What needs the simulator itself is added here: the camera settings
(OpenCV), the Rover version it models (`sitl.version`) and, in `sitl.runner`, the check of
`params` against the parameter table.
Reference: docs/configuration.md ("The sitl: section").
"""

from __future__ import annotations

import dataclasses

from usv_companion.config import ConfigError, Section
from usv_companion.config.simulator import (CONTROL, Ais, Current, Faults, GpsJump, Home, Noise,  # noqa: F401
                                            PropellerFailure, RangeSensor, Sensor, SitlConfig, Streams,
                                            Waves, Wind, Window, sitl_settings)
from usv_companion.scenario import Scenario

from .version import DEFAULT as DEFAULT_ROVER, RoverVersion


def sitl_config(scenario: Scenario) -> SitlConfig:
    """Validate `scenario.sitl` (the raw mapping) into a SitlConfig."""
    raw = scenario.sitl or {}
    cfg = sitl_settings(raw, scenario.source, scenario.simulation, scenario.truth)
    try:
        rover = DEFAULT_ROVER if cfg.rover_version is None else RoverVersion.parse(cfg.rover_version)
    except ValueError as exc:
        raise ConfigError(scenario.source, "sitl.rover_version", str(exc)) from None
    cfg = dataclasses.replace(cfg, rover_version=rover)
    if raw.get("camera") is not None:
        from .camera import camera_settings_from      # OpenCV only when a camera is configured
        cfg = dataclasses.replace(cfg, camera=camera_settings_from(Section(raw["camera"], scenario.source,
                                                                           "sitl.camera")))
    return cfg
