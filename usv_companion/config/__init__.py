"""YAML to typed configuration, every key checked against one declarative schema.

Errors are `ConfigError`s naming the file, the key path and what was expected; unknown keys are
errors, so a typo never passes silently; values that are valid but unsafe are logged as
warnings naming the key. Angles are radians in the code; YAML may give any `*_rad` setting as
`*_deg` instead. The schema (`schema.py`, one `Record` per section) also generates the key
reference of docs/configuration.md (`usv-companion config-doc`).

    yamlio     reading a file with limits (size, depth, aliases, duplicate keys, encoding)
    section    a mapping being read (also used by the camera and calibration readers)
    schema     Num, Int, Angle, ... and Record: type, default, unit, range, meaning
    pilot      the vessel file and the planner / controller / estimator sections
    scenario   the scenario file
    simulator  its `sitl:` section
    profiles   the output profiles by name (the one table of their names)
    reference  the Markdown key reference
"""

from .errors import ConfigError, warn
from .pilot import load_vessel, pilot_from, vessel_from, vessel_ref
from .scenario import load_scenario
from .section import Section
from .yamlio import read_yaml

__all__ = ["ConfigError", "Section", "load_scenario", "load_vessel", "pilot_from", "read_yaml",
           "vessel_from", "vessel_ref", "warn"]
