"""Scenario campaigns (docs/campaign.md): generation, feasibility, running, resuming, Dask,
and the report's figures against the per-scene records."""

import dataclasses
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usv_companion.campaign.executors import Progress, plan, run_campaign
from usv_companion.campaign.families import FAMILIES
from usv_companion.campaign.feasibility import connected, problems
from usv_companion.campaign.generate import generate
from usv_companion.campaign.report import figures
from usv_companion.campaign.runner import comparable, plan_switches, run_scene
from usv_companion.campaign.vessels import PROFILES
from usv_companion.config import load_scenario
from usv_companion.core.types import EllipseObstacle
from usv_companion.simulation.truth import hull_clearance, hull_corners, hull_hits_ellipse
from usv_companion.core.geometry import signed_distance

ROOT = Path(__file__).resolve().parent.parent
CI_SCENES = 60


def cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "usv_companion.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


@pytest.fixture(scope="module")
def ci_campaign(tmp_path_factory):
    """The CI campaign: 60 scenes over every family, run on two local processes."""
    base = tmp_path_factory.mktemp("campaign")
    scenes, results = base / "scenes", base / "results"
    r = cli("campaign", "generate", "--seed", 11, "--count", CI_SCENES, "--out", scenes)
    assert r.returncode == 0, r.stderr
    r = cli("campaign", "run", scenes, "--out", results, "--workers", 2)
    assert r.returncode == 0, r.stderr
    r = cli("campaign", "report", results)
    assert r.returncode == 0, r.stderr
    return scenes, results


# --- generation -----------------------------------------------------------------------------
def test_generation_is_byte_identical_for_a_seed(tmp_path):
    a = generate(5, 12, tmp_path / "a")
    b = generate(5, 12, tmp_path / "b")
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "b").iterdir()) and len(files) == 13
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    assert a == b
    c = generate(6, 12, tmp_path / "c")
    assert (tmp_path / "c" / c["scenes"][0]["file"]).read_bytes() != (tmp_path / "a" / a["scenes"][0]["file"]).read_bytes()


def test_a_scene_does_not_depend_on_the_count(tmp_path):
    generate(5, 3, tmp_path / "few")
    generate(5, 8, tmp_path / "many")
    for f in sorted((tmp_path / "few").glob("*.yaml")):
        assert f.read_bytes() == (tmp_path / "many" / f.name).read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_scene_of_every_family_is_valid_and_feasible(tmp_path, family):
    m = generate(3, 6, tmp_path, families=[family])
    profiles = set()
    for e in m["scenes"]:
        assert e["family"] == family
        sc = load_scenario(tmp_path / e["file"])          # a valid scenario file
        prof = PROFILES[e["profile"]]
        profiles.add(prof.name)
        assert sc.simulation.collision_model == prof.collision_model
        assert sc.pilot.planner.inflation_m == pytest.approx(prof.inflation_m())
        margins = {"start_margin": 0.0} if e["kind"] == "start_near" else {}
        if e["kind"] == "target_at_boundary":
            margins["target_margin"] = 0.0
        assert problems(sc, prof.inflation_m(), prof.scale_m, **margins) == []
        assert sc.obstacles, "a scene without obstacles tests nothing"
        for ob in sc.obstacles:
            assert math.hypot(ob.vn, ob.ve) <= 0.5 * sc.pilot.planner.speed_cap_mps + 1e-9


@pytest.mark.slow
def test_families_cover_their_kinds(tmp_path):
    m = generate(2, 60, tmp_path, families=["degenerate", "crossing", "moving_target", "passage"])
    kinds = {(e["family"], e["kind"]) for e in m["scenes"]}
    for k in ("symmetric_tie", "target_at_boundary", "heading_away", "start_near", "on_line", "u_trap"):
        assert ("degenerate", k) in kinds
    assert {"velocity", "course", "waypoints"} <= {k for f, k in kinds if f == "moving_target"}
    motions = {mo for e in m["scenes"] if e["family"] == "crossing" for mo in e["params"]["motions"]}
    assert motions == {"straight", "turning", "spinning"}
    gaps = [g for e in m["scenes"] if e["family"] == "passage" for g in e["params"]["gaps_beams"]]
    closed = [c for e in m["scenes"] if e["family"] == "passage" for c in e["params"]["closed_by_inflation"]]
    assert min(gaps) < 1.0 and max(gaps) > 2.5            # narrower than a beam to several beams
    assert any(closed) and not all(closed)
    assert {e["profile"] for e in m["scenes"]} == set(PROFILES)


def test_feasibility_rejects_what_it_must(tmp_path):
    m = generate(4, 1, tmp_path, families=["clutter"])
    sc = load_scenario(tmp_path / m["scenes"][0]["file"])
    tgt = sc.target.state(0.0)
    ring = tuple(EllipseObstacle(100 + k, tgt.north + 1.5 * math.cos(k * math.pi / 4), tgt.east + 1.5 * math.sin(k * math.pi / 4),
                                 0.8, 0.8) for k in range(8))
    walled = dataclasses.replace(sc, obstacles=sc.obstacles + ring)
    assert any("no path" in p for p in problems(walled, 0.0, 1.0))
    on_start = dataclasses.replace(sc, obstacles=(EllipseObstacle(1, sc.start_north, sc.start_east + 0.5, 1.0, 1.0),))
    assert any("start inside" in p for p in problems(on_start, 0.0, 1.0))
    fast = dataclasses.replace(sc, obstacles=(EllipseObstacle(1, 50.0, 50.0, 1.0, 1.0, vn=0.7 * sc.pilot.planner.speed_cap_mps),))
    assert any("not slower" in p for p in problems(fast, 0.0, 1.0))


def test_connectivity_sees_a_ring_and_a_gap():
    ring = [EllipseObstacle(k, 5.0 * math.cos(k * math.pi / 12), 5.0 * math.sin(k * math.pi / 12), 0.8, 0.8)
            for k in range(24)]                  # centres 1.31 m apart: 0.3 m gaps
    assert not connected(ring, (10.0, 0.0), (0.0, 0.0), 0.05, 0.05)
    gap = [o for o in ring if o.id != 0]         # a 2.9 m gap facing the start
    assert connected(gap, (10.0, 0.0), (0.0, 0.0), 0.05, 0.05)
    assert not connected(gap, (10.0, 0.0), (0.0, 0.0), 1.6, 0.05)   # closed by 1.6 m inflation


# --- judging --------------------------------------------------------------------------------
def test_hull_clearance_matches_a_dense_sampling():
    rng = np.random.default_rng(1)
    for _ in range(40):
        ob = EllipseObstacle(1, 0.0, 0.0, rng.uniform(0.3, 2.0), rng.uniform(0.2, 0.3), rng.uniform(0, math.pi))
        n, e, yaw = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)
        pts = hull_corners(n, e, yaw, 0.45, 0.2)
        dense = min(signed_distance(ob, p0[0] + u * (p1[0] - p0[0]), p0[1] + u * (p1[1] - p0[1]))
                    for p0, p1 in zip(pts, pts[1:] + pts[:1]) for u in np.linspace(0.0, 1.0, 400))
        got = hull_clearance(ob, n, e, yaw, 0.45, 0.2)
        if dense > 0.0:
            assert got == pytest.approx(dense, abs=2e-4)
            assert not hull_hits_ellipse(ob, n, e, yaw, 0.45, 0.2)


def test_switch_counting_and_flicker():
    tr = [{"kind": "target", "obstacle_id": None}] + [{"kind": "limit_cycle", "obstacle_id": 3},
                                                     {"kind": "target", "obstacle_id": None}] * 2
    assert plan_switches(tr) == (4, 4)
    assert plan_switches(tr[:3]) == (2, 2)
    assert plan_switches([]) == (0, 0)


def test_progress_line_counts_and_eta():
    clock = iter([0.0, 10.0, 20.0]).__next__
    buf = io.StringIO()
    p = Progress(4, 1, buf, every_s=0.0, clock=clock)
    p.add({"status": "ok", "metrics": {"collided": True}})
    p.add({"status": "error"})
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("[2/4] collided 1") and "ETA 0m20s" in lines[0]
    assert lines[1].startswith("[3/4] collided 1") and "errors 1" in lines[1] and "ETA 0m10s" in lines[1]


# --- the CI campaign --------------------------------------------------------------------------
@pytest.mark.slow
def test_ci_campaign_runs_every_scene_and_the_report_matches_the_records(ci_campaign):
    scenes, results = ci_campaign
    recs = [json.loads(p.read_text()) for p in sorted(results.glob("s11_*.json"))]
    assert len(recs) == CI_SCENES and all(r["status"] == "ok" for r in recs)
    summary = json.loads((results / "summary.json").read_text())
    o = summary["overall"]
    ms = [r["metrics"] for r in recs]
    assert o["scenes"] == CI_SCENES
    assert o["collided"] == sum(m["collided"] for m in ms)
    assert o["caught_pct"] == pytest.approx(100.0 * sum(m["caught"] for m in ms) / CI_SCENES)
    assert o["clearance_min_m"] == pytest.approx(min(m["clearance_m"] for m in ms))
    caught_t = sorted(m["catch_time_s"] for m in ms if m["caught"])
    assert o["catch_time_median_s"] == pytest.approx(float(np.median(caught_t)))
    assert sum(f["scenes"] for f in summary["families"].values()) == CI_SCENES
    assert set(summary["families"]) == set(FAMILIES)
    failing = {f["scene"] for f in summary["failures"]}
    assert failing == {r["scene"] for r in recs if r["metrics"]["collided"] or not r["metrics"]["caught"]
                       or r["metrics"]["flicker"] or r["metrics"]["non_finite"]}
    report = (results / "report.md").read_text()
    for name in failing:
        assert f"usv-companion simulate {scenes}/{name}.yaml --plot {name}.png" in report
    for png in ("clearance.png", "efficiency.png"):
        assert (results / png).read_bytes()[:4] == b"\x89PNG"


def _ci_metrics(results):
    ms = {p.stem: json.loads(p.read_text())["metrics"] for p in sorted(results.glob("s11_*.json"))}
    assert len(ms) == CI_SCENES
    return ms


#: What the CI campaign still shows (issue 9's flicker figure not reached): two scenes that flicker.
#: s11_00019: two spinning crossers (1 and 2) block the way in turn for 35 s, several seconds apart,
#: so the dwell that doubles between two cycles (rule 5) does not hold them apart; s11_00049: a crosser
#: on a curved course is released when its straight-line prediction misses the way to the target,
#: the collision shield (rule 14) turns the boat away from it and the planner takes it up again
#: (without the shield the boat passes it at 2 mm, with it at 18 cm).
KNOWN_COLLISIONS: set[str] = set()
KNOWN_FLICKER = {"s11_00019_crossing", "s11_00049_crossing"}


@pytest.mark.slow
def test_ci_campaign_stays_within_what_the_planner_reaches(ci_campaign):
    """The regression guard: no collision or flicker beyond the known ones (above), at least
    98 % caught, nothing non-finite. The failing scenes are named."""
    ms = _ci_metrics(ci_campaign[1])
    assert {k for k, m in ms.items() if m["collided"]} <= KNOWN_COLLISIONS
    assert {k for k, m in ms.items() if m["flicker"]} <= KNOWN_FLICKER
    assert [k for k, m in ms.items() if m["non_finite"]] == []
    assert sum(m["caught"] for m in ms.values()) >= 0.98 * CI_SCENES, \
        [k for k, m in ms.items() if not m["caught"]]


@pytest.mark.slow
def test_ci_campaign_has_no_collision(ci_campaign):
    """Issue 9's first figure on the CI campaign: no collision by truth (hull or point)."""
    ms = _ci_metrics(ci_campaign[1])
    assert [k for k, m in ms.items() if m["collided"]] == []


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 9 not reached: s11_00019_crossing and s11_00049_crossing "
                                       "flicker (KNOWN_FLICKER)")
def test_ci_campaign_has_no_flicker(ci_campaign):
    """Issue 9's second figure on the CI campaign: no plan flicker."""
    ms = _ci_metrics(ci_campaign[1])
    assert [k for k, m in ms.items() if m["flicker"]] == []


@pytest.mark.slow
def test_a_scene_run_twice_gives_identical_records(ci_campaign):
    scenes, results = ci_campaign
    f = sorted(scenes.glob("*_crossing.yaml"))[0]
    again = run_scene(f.read_text(), f.stem)
    assert comparable(again) == comparable(json.loads((results / f"{f.stem}.json").read_text()))


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_records(ci_campaign, tmp_path):
    pytest.importorskip("dask.distributed")
    scenes, results = ci_campaign
    sub = tmp_path / "scenes"
    sub.mkdir()
    for f in sorted(scenes.glob("*.yaml"))[:10]:
        (sub / f.name).write_text(f.read_text())
    out = tmp_path / "dask"
    counts = run_campaign(sub, out, workers=2, scheduler="local", stream=io.StringIO())
    assert counts["ran"] == 10
    for f in sorted(sub.glob("*.yaml")):
        a = json.loads((out / f"{f.stem}.json").read_text())
        b = json.loads((results / f"{f.stem}.json").read_text())
        assert comparable(a) == comparable(b), f.stem


@pytest.mark.slow
def test_resume_skips_done_and_reruns_corrupt_and_missing(ci_campaign, tmp_path):
    scenes, results = ci_campaign
    sub, out = tmp_path / "scenes", tmp_path / "results"
    sub.mkdir(), out.mkdir()
    names = [f.stem for f in sorted(scenes.glob("*.yaml"))[:4]]
    for n in names:
        (sub / f"{n}.yaml").write_text((scenes / f"{n}.yaml").read_text())
        (out / f"{n}.json").write_text((results / f"{n}.json").read_text())
    (out / f"{names[0]}.json").write_text('{"scene": "trunc')          # corrupt
    (out / f"{names[1]}.json").unlink()                                  # missing
    p = plan(sub, out)
    assert p.skipped == 2 and sorted(x.name for x in p.pending) == sorted(names[:2])
    assert len(p.corrupt) == 1 and names[0] in p.corrupt[0]
    r = cli("campaign", "run", sub, "--out", out, "--workers", 1)
    assert r.returncode == 0, r.stderr
    assert "corrupt result file" in r.stderr and "2 scenes run, 2 already done, 1 corrupt" in r.stdout
    assert comparable(json.loads((out / f"{names[0]}.json").read_text())) == \
        comparable(json.loads((results / f"{names[0]}.json").read_text()))


@pytest.mark.slow
def test_bad_input_gets_a_clear_error(tmp_path):
    r = cli("campaign", "run", tmp_path / "nowhere", "--out", tmp_path / "r")
    assert r.returncode == 2 and "is not a folder of scenes" in r.stderr
    (tmp_path / "empty").mkdir()
    r = cli("campaign", "run", tmp_path / "empty", "--out", tmp_path / "r")
    assert r.returncode == 2 and "has no scene files" in r.stderr
    r = cli("campaign", "report", tmp_path / "nowhere")
    assert r.returncode == 2 and "is not a folder of results" in r.stderr
    r = cli("campaign", "generate", "--seed", 1, "--count", 2, "--out", tmp_path / "g", "--families", "ocean")
    assert r.returncode == 2 and "unknown ocean" in r.stderr
    generate(1, 1, tmp_path / "one")
    pytest.importorskip("dask.distributed")
    r = cli("campaign", "run", tmp_path / "one", "--out", tmp_path / "r", "--scheduler", "tcp://127.0.0.1:9",
            "--timeout", 2, timeout=60)
    assert r.returncode == 2 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9 within 2 s" in r.stderr


def test_figures_of_an_empty_group_are_empty_not_wrong():
    f = figures([{"scene": "x", "status": "error", "scene_sha256": "0", "error": "boom"}])
    assert f["scenes"] == 1 and f["errors"] == 1 and f["caught_pct"] is None and f["collided"] == 0
