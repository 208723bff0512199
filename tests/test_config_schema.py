"""The schema itself: it covers every dataclass field, its defaults lie in its ranges, the key
reference in docs/configuration.md is generated from it, and every numeric key it declares
rejects values outside its range with exit 2 naming the key (cases generated from the schema,
so they cannot drift from it)."""

import dataclasses
import math

import pytest
import yaml

from config_cases import NumericKey, document, numeric_keys, set_path, top_records
from helpers import ROOT
from usv_companion import cli
from usv_companion.config import pilot, simulator
from usv_companion.config.reference import current_block, render
from usv_companion.config.schema import REQUIRED, Angle, Int, Items, Num, Record, Sub
from usv_companion.core.vessel import Vessel


def all_records():
    seen, out = set(), []

    def visit(rec):
        if id(rec) in seen:
            return
        seen.add(id(rec))
        out.append(rec)
        for spec in rec.keys.values():
            if isinstance(spec, Sub):
                visit(spec.record)
            elif isinstance(spec, Items) and isinstance(spec.item, Record):
                visit(spec.item)
    for rec, _ in top_records().values():
        visit(rec)
    return out


@pytest.mark.parametrize("record", [r for r in all_records() if dataclasses.is_dataclass(r.cls)],
                         ids=lambda r: r.cls.__name__)
def test_every_dataclass_field_has_a_schema_entry(record):
    """A field added to PlannerConfig (etc.) without a schema entry fails here, naming it."""
    fields = {f.name for f in dataclasses.fields(record.cls)}
    assert fields - set(record.filled) - set(record.keys) == set(), \
        f"{record.cls.__name__}: add these fields to its Record"
    assert set(record.extras()) <= {"hull_margin_m"}


def test_the_records_that_reshape_their_dataclass_cover_it():
    """Vessel and SitlConfig are built by hand (their YAML is shaped differently): every field
    is accounted for."""
    vessel = {"name": "name", "model": "model", "separation_m": "propeller_separation_m",
              "length_m": "hull", "beam_m": "hull", "thrusters": "thrusters",
              "thruster_time_constant_s": "thrusters", "max_surge_force_n": "limits",
              "max_yaw_moment_nm": "limits", "min_turn_speed_mps": "min_turn_speed_mps"}
    assert {f.name for f in dataclasses.fields(Vessel)} == set(vessel)
    assert set(vessel.values()) == set(pilot.VESSEL.keys)
    sitl = {f.name for f in dataclasses.fields(simulator.SitlConfig)}
    covered = (set(simulator.SITL.keys) - {"sensors", "disturbances"} | set(simulator.SENSORS.keys)
               | set(simulator.DISTURBANCES.keys) | {"control_period_s"})
    assert sitl == covered


def test_defaults_lie_in_their_ranges():
    bad = []
    for rec in all_records():
        for name, spec in rec.keys.items():
            d = rec.default(name)
            if not isinstance(spec, (Num, Int)) or d is REQUIRED or d is None or spec.default_doc:
                continue
            value = math.degrees(d) if isinstance(spec, Angle) else d
            if round(value, 9) not in spec.range:
                bad.append(f"{name}={d}")
    assert bad == []


def test_docs_configuration_md_is_generated_from_the_schema():
    text = (ROOT / "docs" / "configuration.md").read_text()
    assert current_block(text) == render(cli.reference_tables()), \
        "run: usv-companion config-doc --write docs/configuration.md"


def test_config_doc_check_fails_on_a_stale_page(tmp_path, capsys):
    page = tmp_path / "c.md"
    good = (ROOT / "docs" / "configuration.md").read_text()
    stale = good.replace("| `transition_s` |", "| `transition` |")
    assert stale != good
    page.write_text(stale)
    assert cli.main(["config-doc", "--check", str(page)]) == 1
    assert cli.main(["config-doc", "--write", str(page)]) == 0
    assert cli.main(["config-doc", "--check", str(page)]) == 0
    assert page.read_text() == good


KEYS = list(numeric_keys())


def test_the_generator_reaches_every_section():
    paths = {(k.kind, k.path) for k in KEYS}
    for want in [("scenario", "planner.transition_s"), ("scenario", "controller.boundary1"),
                 ("scenario", "controller.guard_exit_rad"), ("scenario", "obstacles[0].id"),
                 ("scenario", "target.waypoints[0].north_m"), ("scenario", "sitl.home.alt_m"),
                 ("scenario", "sitl.faults.pose_dropouts[0].end_s"), ("scenario", "sitl.params.MOT_SLEWRATE"),
                 ("vessel", "thrusters.curve[0][1]"), ("vessel", "model.alpha3"),
                 ("mission", "output.skid.rc_min"), ("mission", "safety.geofence[0][0]"),
                 ("mission", "inputs.chart[0].semi_major_m"), ("mission", "autopilot_params.MOT_SLEWRATE")]:
        assert want in paths
    assert len(KEYS) > 240


def _expect_exit_2(tmp_path, capsys, key: NumericKey, value, base):
    p = tmp_path / f"{key.kind}.yaml"
    p.write_text(yaml.safe_dump(set_path(base, key, value), sort_keys=False))
    code = cli.main(["check", "--as", key.kind, str(p)])
    err = capsys.readouterr().err
    return code == 2 and f"{p}: {key.path}: " in err and "Traceback" not in err, (value, err.strip())


@pytest.mark.parametrize("key", KEYS, ids=lambda k: f"{k.kind}:{k.path}")
def test_every_numeric_key_rejects_values_outside_its_range(tmp_path, capsys, key):
    base = document(top_records()[key.kind][1])
    probes = key.outside() + [math.nan, math.inf, "x", True, 10 ** 400]
    failures = [r for ok, r in (_expect_exit_2(tmp_path, capsys, key, v, base) for v in probes) if not ok]
    assert failures == []


def test_the_sitl_schema_stays_inside_the_simulators_parameter_ranges():
    """The SITL starts its SIM_* parameters from the sitl: section; a value the schema accepts
    but the parameter table refuses would stop usv-sitl with a traceback."""
    import sitl.runner
    from sitl.params import ParamTable

    table = ParamTable()
    cfg_paths = {"SIM_CUR_N": "current.north_mps", "SIM_CUR_E": "current.east_mps",
                 "SIM_CUR_VAR": "current.variation_mps", "SIM_WIND_F": "wind.force_n",
                 "SIM_WIND_DIR": "wind.from_rad", "SIM_WIND_GUST": "wind.gust_n",
                 "SIM_WAVE_F": "waves.drift_force_n", "SIM_WAVE_DIR": "waves.toward_rad",
                 "SIM_WAVE_VAR": "waves.variation_n", "SIM_POS_NOISE": "noise.position_m",
                 "SIM_HDG_NOISE": "noise.heading_rad", "SIM_VEL_NOISE": "noise.velocity_mps",
                 "SIM_RATE_NOISE": "noise.yaw_rate_rad_s", "SIM_PKT_LOSS": "faults.packet_loss",
                 "SIM_LATENCY": "faults.latency_s", "SIM_JITTER": "faults.jitter_s"}
    assert set(cfg_paths) == set(sitl.runner.SIM_PARAMS_FROM_CONFIG)
    records = {"current": simulator.CURRENT, "wind": simulator.WIND, "waves": simulator.WAVES,
               "noise": simulator.NOISE, "faults": simulator.FAULTS}
    for name, path in cfg_paths.items():
        section, key = path.split(".")
        spec = records[section].keys[key]
        lo, hi = spec.range.lo, spec.range.hi
        if isinstance(spec, Angle) and name in ("SIM_RATE_NOISE",):
            lo, hi = math.radians(lo), math.radians(hi)             # the parameter is in rad/s
        param = table.get(name)
        assert param.minimum <= lo and hi <= param.maximum, (name, (lo, hi), (param.minimum, param.maximum))


def test_the_documented_rover_version_default_is_the_simulators():
    from sitl.version import DEFAULT
    assert str(DEFAULT).startswith(simulator.SITL.keys["rover_version"].default_doc)
