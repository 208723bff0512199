"""Camera tracker speed on one core: frames per second at 640x480 and 1280x720.

Renders a sequence of the paper_experiment pool scene (vessel moving, target moving, seeded
noise), then times `Tracker.process` over it with cv2.setNumThreads(1).

    PYTHONPATH=. python scripts/bench_tracker.py [--frames 300] [--aruco] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import math
import pstats
import sys
import time
from pathlib import Path

import cv2

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitl.camera import CameraSettings, OverheadRenderer  # noqa: E402
from usv_companion.config import load_scenario  # noqa: E402
from usv_companion.core.types import Pose  # noqa: E402
from usv_companion.vision import BodyConfig, Tracker, TrackerConfig  # noqa: E402


def frames(scenario, width: int, height: int, n: int, aruco: bool):
    r = OverheadRenderer(scenario, CameraSettings(width_px=width, height_px=height, noise_sigma=4.0, seed=3,
                                                  aruco_id=7 if aruco else None))
    out = []
    for k in range(n):
        t = k * 0.06
        a = 2 * math.pi * k / max(n, 1)
        pose = Pose(1.6 + 0.9 * math.sin(a), 3.4 + 1.0 * math.cos(a), a + math.pi)   # a loop east of obstacle 1
        out.append((t, r.render(t, pose, frame_index=k)))
    return r.camera.calibration(), out


def bench(cal, seq, config: TrackerConfig, repeat: int) -> tuple[float, int]:
    tracker = Tracker(config, cal)
    for t, img in seq[:10]:                     # warm up (OpenCV tables, first-call costs)
        tracker.process(img, t)
    tracker.reset()
    ok = 0
    start = time.perf_counter()
    for _ in range(repeat):
        tracker.reset()
        for t, img in seq:
            ok += tracker.process(img, t).pose is not None
    elapsed = time.perf_counter() - start
    return repeat * len(seq) / elapsed, ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--aruco", action="store_true", help="locate the vessel by its ArUco tag")
    ap.add_argument("--profile", action="store_true", help="print a cProfile of the 640x480 run")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    scenario = load_scenario(ROOT / "config" / "scenarios" / "paper_experiment.yaml")
    config = TrackerConfig()
    if args.aruco:
        config = dataclasses.replace(config, vessel=BodyConfig(markers="aruco", aruco_id=7))
    print(f"OpenCV {cv2.__version__}, threads {cv2.getNumThreads()}, vessel markers: {config.vessel.markers}")
    variants = [("default", config),
                ("obstacles every 3rd frame", dataclasses.replace(
                    config, obstacles=dataclasses.replace(config.obstacles, every_n_frames=3)))]
    figures = {}
    for w, h in ((640, 480), (1280, 720)):
        cal, seq = frames(scenario, w, h, args.frames, args.aruco)
        for name, cfg in variants:
            fps, ok = bench(cal, seq, cfg, args.repeat)
            print(f"{w}x{h} {name:26s}: {fps:7.1f} frames/s ({1000.0 / fps:5.2f} ms/frame), "
                  f"pose in {ok}/{args.repeat * len(seq)} frames")
            if name == "default":
                figures[f"tracker_{w}x{h}_fps"] = fps
        if args.profile and w == 640:
            prof = cProfile.Profile()
            prof.enable()
            bench(cal, seq, config, 1)
            prof.disable()
            pstats.Stats(prof).sort_stats("cumulative").print_stats(18)
    if args.json:
        import json
        Path(args.json).write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
