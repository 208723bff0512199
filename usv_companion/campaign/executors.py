"""`usv-companion campaign run`: every scene of a folder through `runner.run_scene`, on local
processes or a Dask cluster, resumable, with a progress line.

Resuming: a scene whose result file exists, parses, has status "ok" and the scene's current
digest is skipped; a corrupt result file is reported and the scene re-run; an error result is
re-run. Results are written atomically (temporary file + rename), one JSON file per scene, by
the process that collects them, so an interrupted run loses at most the scenes in flight.

Executors: `local` (a process pool, no extra dependency) and Dask distributed
(`pip install '.[cluster]'`): `--scheduler local` starts a `LocalCluster`, `--scheduler
tcp://host:8786` uses an existing one (its workers need usv-companion installed). Scenes travel
as their file text, so workers need no shared file system; the records are the same scene for
scene whatever the executor.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Optional

from .runner import run_scene, scene_digest

RESULT_SUFFIX = ".json"


class CampaignError(Exception):
    """A problem with the campaign's input (a missing folder, an unreachable scheduler)."""


@dataclass
class Pending:
    name: str
    text: str


@dataclass
class Plan:
    total: int
    pending: list = field(default_factory=list)
    skipped: int = 0
    corrupt: list = field(default_factory=list)      # result files that could not be read


def scene_files(scene_dir: Path) -> list[Path]:
    if not scene_dir.is_dir():
        raise CampaignError(f"{scene_dir}: is not a folder of scenes")
    files = sorted(p for p in scene_dir.glob("*.yaml") if not p.name.startswith("."))
    if not files:
        raise CampaignError(f"{scene_dir}: has no scene files (*.yaml); make some with `usv-companion campaign generate`")
    return files


def read_result(path: Path) -> Optional[dict]:
    """A result record, or None if the file is missing; raises ValueError if it is corrupt."""
    if not path.exists():
        return None
    try:
        rec = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"unreadable ({exc})") from None
    if not isinstance(rec, dict) or "scene" not in rec or "status" not in rec or "scene_sha256" not in rec:
        raise ValueError("not a result record")
    if rec["status"] == "ok" and not isinstance(rec.get("metrics"), dict):
        raise ValueError("a result without metrics")
    return rec


def plan(scene_dir: Path, result_dir: Path) -> Plan:
    files = scene_files(scene_dir)
    out = Plan(total=len(files))
    for f in files:
        text = f.read_text()
        name = f.stem
        try:
            rec = read_result(result_dir / f"{name}{RESULT_SUFFIX}")
        except ValueError as exc:
            out.corrupt.append(f"{result_dir / (name + RESULT_SUFFIX)}: {exc}")
            rec = None
        if rec is not None and rec["status"] == "ok" and rec["scene_sha256"] == scene_digest(text):
            out.skipped += 1
            continue
        out.pending.append(Pending(name, text))
    return out


def write_result(result_dir: Path, record: dict):
    path = result_dir / f"{record['scene']}{RESULT_SUFFIX}"
    tmp = path.with_name("." + path.name + ".tmp")
    tmp.write_text(json.dumps(record, separators=(",", ":"), sort_keys=True) + "\n")
    os.replace(tmp, path)


# --- executors ------------------------------------------------------------------------------
def run_local(pending: list[Pending], workers: int) -> Iterator[dict]:
    if workers <= 1:
        for p in pending:
            yield run_scene(p.text, p.name)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_scene, p.text, p.name) for p in pending]
        for fut in as_completed(futures):
            yield fut.result()


def dask_client(scheduler: str, workers: int, timeout_s: float):
    """A Dask client: a new LocalCluster for "local", else a connection to `scheduler`."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise CampaignError("the Dask executor needs the cluster extra: pip install 'usv-companion[cluster]'") from None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=max(workers, 1), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.WARNING)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout=f"{timeout_s}s"), None
    except (OSError, TimeoutError) as exc:
        raise CampaignError(f"cannot reach the Dask scheduler at {scheduler} within {timeout_s:g} s ({exc})") from None
    except ValueError as exc:
        raise CampaignError(f"{scheduler}: not a scheduler address ({exc}); give tcp://host:port or local") from None


def run_dask(pending: list[Pending], scheduler: str, workers: int, timeout_s: float) -> Iterator[dict]:
    from dask.distributed import as_completed as dask_completed

    client, cluster = dask_client(scheduler, workers, timeout_s)
    try:
        futures = [client.submit(run_scene, p.text, p.name, pure=False, key=f"scene-{p.name}")
                   for p in pending]
        for fut in dask_completed(futures):
            yield fut.result()
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# --- progress -------------------------------------------------------------------------------
class Progress:
    """done / total, collisions so far, errors, ETA: one updating line on a terminal, a line
    every few seconds otherwise."""

    def __init__(self, total: int, already: int, stream=sys.stderr, every_s: float = 5.0,
                 clock: Callable[[], float] = time.monotonic):
        self.total, self.done, self.started = total, already, already
        self.collided = self.errors = 0
        self.stream, self.every_s, self.clock = stream, every_s, clock
        self.t0 = clock()
        self._last = -1e9
        self.tty = hasattr(stream, "isatty") and stream.isatty()

    def add(self, record: dict):
        self.done += 1
        if record["status"] != "ok":
            self.errors += 1
        elif record["metrics"]["collided"]:
            self.collided += 1
        now = self.clock()
        if self.tty or now - self._last >= self.every_s or self.done == self.total:
            self._last = now
            self.stream.write(("\r" if self.tty else "") + self.line(now) + ("" if self.tty else "\n"))
            self.stream.flush()

    def line(self, now: float) -> str:
        ran = self.done - self.started
        rate = ran / (now - self.t0) if now > self.t0 else 0.0
        left = self.total - self.done
        eta = "--" if rate <= 0 else _duration(left / rate)
        pct = 100.0 * self.collided / ran if ran else 0.0
        return (f"[{self.done}/{self.total}] collided {self.collided} ({pct:.1f} % of those run)"
                f" | errors {self.errors} | {rate:.2f} scenes/s | ETA {eta}")

    def finish(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def run_campaign(scene_dir: Path, result_dir: Path, workers: int = 1, scheduler: Optional[str] = None,
                 timeout_s: float = 10.0, stream=sys.stderr) -> dict:
    """Run what is pending; returns counts {total, skipped, ran, corrupt, errors, collided}."""
    p = plan(scene_dir, result_dir)
    result_dir.mkdir(parents=True, exist_ok=True)
    for c in p.corrupt:
        stream.write(f"usv-companion: corrupt result file {c}; the scene is run again\n")
    prog = Progress(p.total, p.skipped, stream)
    if p.pending:
        records = (run_dask(p.pending, scheduler, workers, timeout_s) if scheduler
                   else run_local(p.pending, workers))
        for rec in records:
            write_result(result_dir, rec)
            prog.add(rec)
        prog.finish()
    return {"total": p.total, "skipped": p.skipped, "ran": len(p.pending), "corrupt": len(p.corrupt),
            "errors": prog.errors, "collided": prog.collided}
