"""Paths the tests share (import them from here: `from helpers import SCENARIOS`; conftest.py is
pytest's, not a module to import from)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "config" / "scenarios"
VESSELS = ROOT / "config" / "vessels"
EXAMPLES = ROOT / "examples"


def write_skid_mission(path: Path, port: int, log_dir: Path, **extra) -> Path:
    """A `usv-companion run` mission for the bundled SITL over UDP loopback: RC overrides
    (`ardupilot_skid`), armed in MANUAL, no slew limit; `extra` adds or replaces sections."""
    import yaml
    doc = {"vessel": str(VESSELS / "paper_usv.yaml"),
           "link": {"connect": f"udpin:127.0.0.1:{port}", "stream_rate_hz": 100},
           "inputs": {"pose": "odometry", "target": "follow_target", "obstacles": ["ellipse"]},
           "output": {"profile": "ardupilot_skid"}, "safety": {"arm": True, "mode": "MANUAL"},
           "autopilot_params": {"MOT_SLEWRATE": 0}, "logs": {"directory": str(log_dir)}, **extra}
    path.write_text(yaml.safe_dump(doc))
    return path


def read_truth(path: Path) -> dict:
    """A SITL truth file as far as it is written ({} before the first write or mid-write)."""
    import json
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def wait_for(pred, seconds: float) -> bool:
    """Poll `pred` every 0.1 s for at most `seconds` (a bound on waiting for another process,
    not a synchronisation: the caller asserts what it waited for)."""
    import time
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not pred():
        time.sleep(0.1)
    return pred()
