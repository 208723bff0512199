"""Flight logs as `FlightLog`s: the daemon's `.tlog` and `.jsonl`, and the SITL's truth file.

- `.tlog` (read with pymavlink): the poses the autopilot sent (ODOMETRY, else
  LOCAL_POSITION_NED or GLOBAL_POSITION_INT with ATTITUDE), each on its own vehicle time, and
  the thrust the daemon sent: USV_EXACT_THRUST carries newtons. RC overrides carry PWM, which
  only Rover's mixer turns into propeller commands: for those profiles the forces come from the
  decision log.
- `.jsonl` (the decision log, `logs.step_every: 1`): each control step's measured pose, the
  forces commanded (through the vessel file's thruster curve) and the excitation program's
  manoeuvre label; failsafe events mark zero thrust.
- truth `.json` (usv-sitl --truth): the true trajectory and the propeller forces actually
  produced (after the lag): exact poses, for tests.

A tlog and a jsonl with the same stem are one run: poses from the tlog, forces and labels from
wherever they are. Several runs are concatenated as separate segments. Anything unusable
raises `LogError` naming the file.
"""

from __future__ import annotations

import json
import math
from collections import Counter, defaultdict
from pathlib import Path
from typing import Optional

import numpy as np

from .flightlog import FlightLog, LogError, label_from_mode


# --- tlog -------------------------------------------------------------------------------
def _quaternion_yaw(q) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


#: the messages the fit reads; a tlog holds many more, which are skipped undecoded
WANTED = ("ODOMETRY", "LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT", "USV_EXACT_THRUST",
          "RC_CHANNELS_OVERRIDE", "GPS_GLOBAL_ORIGIN", "HOME_POSITION", "HEARTBEAT")
#: Rover modes in which the daemon's thrust commands move the propellers (MANUAL, GUIDED)
MANUAL, GUIDED = 0, 15


def tlog_frames(data: bytes, wanted_ids: set, counts: Counter):
    """(message id, timestamp in µs, frame bytes) of the wanted messages of a tlog (8-byte timestamp, then one
    MAVLink 1 or 2 frame, per record); other frames are stepped over by their length. After
    a garbled record the scan resynchronises on the next frame start. Decode with pymavlink."""
    n = len(data)
    i = 0
    while i + 8 + 8 <= n:
        j = i + 8
        magic = data[j]
        if magic == 0xFD:
            plen, incompat = data[j + 1], data[j + 2]
            msgid = data[j + 7] | (data[j + 8] << 8) | (data[j + 9] << 16)
            flen = 12 + plen + (13 if incompat & 1 else 0)
        elif magic == 0xFE:
            plen, msgid = data[j + 1], data[j + 5]
            flen = 8 + plen
        else:
            counts["bad"] += 1
            i = _resync(data, i + 1)
            continue
        end = j + flen
        if end > n:
            counts["truncated"] += 1
            break
        # the next record must start with a frame too, or this one was garbage
        if end + 8 < n and data[end + 8] not in (0xFD, 0xFE):
            if msgid not in wanted_ids:
                counts["bad"] += 1
                i = _resync(data, i + 1)
                continue
        counts["frames"] += 1
        if msgid in wanted_ids:
            yield msgid, int.from_bytes(data[i:j], "big"), data[j:end]
        i = end


def _resync(data: bytes, start: int) -> int:
    """The next offset whose byte 8 further on could start a frame."""
    a, b = data.find(b"\xfd", start + 8), data.find(b"\xfe", start + 8)
    cands = [x for x in (a, b) if x >= 0]
    return (min(cands) - 8) if cands else len(data)


def read_tlog(path) -> dict:
    """Poses and commands of a tlog: {"poses": (t, n, e, yaw) arrays, "pose_source",
    "exact": (t, port, stbd) or None, "rc_overrides": count, "bad": count}."""
    path = Path(path)
    _check_file(path)
    from ..mavlink import dialect as d
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogError(str(path), f"cannot be read ({exc.strerror})") from None
    ids = {getattr(d, f"MAVLINK_MSG_ID_{name}"): name for name in WANTED}
    frames: dict = defaultdict(list)
    counts: Counter = Counter()
    stamps: dict = defaultdict(list)
    for msgid, stamp, frame in tlog_frames(data, set(ids), counts):
        frames[ids[msgid]].append(frame)
        stamps[ids[msgid]].append(stamp)
    if counts["frames"] == 0:
        raise LogError(str(path), "holds no MAVLink messages (not a tlog, or corrupt)")
    mav = d.MAVLink(None)
    decoded: dict = {}

    def messages(kind):
        """The decoded messages of one kind (pymavlink checks each CRC; bad ones are counted)."""
        if kind not in decoded:
            out = []
            for f in frames.get(kind, ()):
                try:
                    out.append(mav.decode(bytearray(f)))
                except Exception:      # pymavlink's MAVError (CRC, length) and struct errors
                    counts["bad"] += 1
            decoded[kind] = out
        return decoded[kind]

    origin = next(((m.latitude / 1e7, m.longitude / 1e7) for m in messages("GPS_GLOBAL_ORIGIN")), None)
    home = None
    for m in messages("HOME_POSITION")[:1]:
        from ..mavlink.messages import local_to_global
        home = local_to_global(m.latitude / 1e7, m.longitude / 1e7, -m.x, -m.y)

    def from_main(kind):
        """The messages of the kind's most frequent sender (the autopilot, or the daemon)."""
        msgs = messages(kind)
        if not msgs:
            return []
        src = Counter((m.get_srcSystem(), m.get_srcComponent()) for m in msgs).most_common(1)[0][0]
        return [m for m in msgs if (m.get_srcSystem(), m.get_srcComponent()) == src]

    poses = None
    source = ""
    odo = [m for m in from_main("ODOMETRY") if m.frame_id in (1, 20)]     # LOCAL_NED, LOCAL_FRD
    if len(odo) >= 10:
        poses = [(m.time_usec / 1e6, m.x, m.y, _quaternion_yaw(m.q)) for m in odo]
        source = "ODOMETRY"
    else:
        att = from_main("ATTITUDE")
        att_t = np.array([m.time_boot_ms / 1000.0 for m in att])
        att_yaw = np.unwrap(np.array([m.yaw for m in att])) if att else np.array([])
        lpn = from_main("LOCAL_POSITION_NED")
        gpi = from_main("GLOBAL_POSITION_INT")
        if len(lpn) >= 10 and len(att) >= 2:
            pts = [(m.time_boot_ms / 1000.0, m.x, m.y) for m in lpn]
            source = "LOCAL_POSITION_NED + ATTITUDE"
        elif len(gpi) >= 10 and len(att) >= 2 and (origin or home):
            from ..mavlink.messages import global_to_local
            o = origin or home
            pts = [(m.time_boot_ms / 1000.0, *global_to_local(o[0], o[1], m.lat / 1e7, m.lon / 1e7)) for m in gpi]
            source = "GLOBAL_POSITION_INT + ATTITUDE"
        else:
            pts = []
        if pts:
            t = np.array([p[0] for p in pts])
            order = np.argsort(att_t, kind="stable")
            yaw = np.interp(t, att_t[order], att_yaw[order])
            poses = [(p[0], p[1], p[2], float(y)) for p, y in zip(pts, yaw)]
    if not poses:
        raise LogError(str(path), f"holds no pose messages the fit can use ({counts['frames']} frames; "
                       "need ODOMETRY, or LOCAL_POSITION_NED or GLOBAL_POSITION_INT with ATTITUDE)")
    exact = None
    ex = from_main("USV_EXACT_THRUST")
    if ex:
        exact = (np.array([m.time_usec / 1e6 for m in ex]),
                 np.array([0.0 if m.flags & 1 else m.port_n for m in ex]),
                 np.array([0.0 if m.flags & 1 else m.starboard_n for m in ex]))
    # the autopilot's state (HEARTBEAT carries no time: the tlog's stamp is the daemon's clock)
    from ..mavlink import dialect as dd
    autopilot = []
    for stamp, f in zip(stamps.get("HEARTBEAT", ()), frames.get("HEARTBEAT", ())):
        try:
            hb = mav.decode(bytearray(f))
        except Exception:
            counts["bad"] += 1
            continue
        if hb.autopilot == dd.MAV_AUTOPILOT_INVALID or hb.type in (dd.MAV_TYPE_GCS, dd.MAV_TYPE_ONBOARD_CONTROLLER):
            continue
        armed = bool(hb.base_mode & dd.MAV_MODE_FLAG_SAFETY_ARMED)
        mode = hb.custom_mode if hb.base_mode & dd.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
        autopilot.append((stamp / 1e6, armed, mode))
    t, n, e, y = (np.array(c, dtype=float) for c in zip(*poses))
    return {"poses": _monotone(t, n, e, y), "pose_source": source, "exact": exact, "autopilot": autopilot,
            "rc_overrides": len(frames.get("RC_CHANNELS_OVERRIDE", ())), "bad": counts["bad"]}


def _monotone(t, *cols):
    """Drop non-finite, repeated and out-of-order samples (vehicle time must increase)."""
    ok = np.isfinite(t)
    for c in cols:
        ok &= np.isfinite(c)
    t = t[ok]
    cols = [c[ok] for c in cols]
    keep = np.zeros(len(t), dtype=bool)
    last = -math.inf
    for i, v in enumerate(t):
        if v > last:
            keep[i] = True
            last = v
    return (t[keep], *(c[keep] for c in cols))


# --- decision log -----------------------------------------------------------------------
def read_jsonl(path) -> dict:
    """Step records and events of a decision log: {"t", "north", "east", "yaw", "port",
    "stbd" arrays, "label" list, "stops": [t of failsafe events], "bad_lines"}."""
    path = Path(path)
    _check_file(path)
    steps, stops, bad = [], [], 0
    config = {}
    with open(path, "rb") as fh:
        for raw in fh:
            try:
                rec = json.loads(raw)
            except (ValueError, UnicodeDecodeError):
                bad += 1
                continue
            if not isinstance(rec, dict):
                bad += 1
                continue
            kind = rec.get("type")
            try:
                if kind == "step":
                    steps.append((float(rec["t"]), float(rec["north"]), float(rec["east"]), float(rec["yaw"]),
                                  float(rec["port_n"]), float(rec["starboard_n"]), label_from_mode(rec.get("mode"))))
                elif kind == "event" and rec.get("event") in ("failsafe", "stop", "autopilot_restart") \
                        and rec.get("t") is not None:
                    stops.append(float(rec["t"]))
                elif kind == "config":
                    config = rec
            except (KeyError, TypeError, ValueError):
                bad += 1
    if not steps:
        raise LogError(str(path), f"holds no control-step records ({bad} unreadable lines): "
                       "not a decision log, or logged without steps")
    steps.sort(key=lambda s: s[0])
    t, n, e, y, p, s, lab = zip(*steps)
    return {"t": np.array(t), "north": np.array(n), "east": np.array(e), "yaw": np.array(y),
            "port": np.array(p), "stbd": np.array(s), "label": list(lab), "stops": sorted(stops),
            "bad_lines": bad, "config": config}


# --- truth ------------------------------------------------------------------------------
def read_truth(path) -> FlightLog:
    path = Path(path)
    _check_file(path)
    try:
        doc = json.loads(path.read_text())
        cols = doc["columns"]
        rows = np.array(doc["trajectory"], dtype=float)
        idx = {c: cols.index(c) for c in ("t", "north", "east", "yaw", "port_n", "starboard_n")}
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
        raise LogError(str(path), f"is not a usv-sitl truth file ({type(exc).__name__}: {exc})") from None
    if rows.ndim != 2 or len(rows) < 10:
        raise LogError(str(path), f"has only {len(rows)} trajectory rows")
    t, n, e, y, p, s = _monotone(*(rows[:, idx[c]] for c in ("t", "north", "east", "yaw", "port_n", "starboard_n")))
    log = FlightLog(t, n, e, y, p, s, np.array([""] * len(t), dtype=object), str(path),
                    ["truth file: exact poses and the propeller forces actually produced (after the lag)"])
    return log


# --- merging ----------------------------------------------------------------------------
def _hold(t_src: np.ndarray, values: np.ndarray, t: np.ndarray, before=0.0):
    """values[last i with t_src[i] <= t] for each t (`before` where none)."""
    i = np.searchsorted(t_src, t + 1e-9, side="right") - 1
    out = np.where(i >= 0, values[np.clip(i, 0, len(values) - 1)], before)
    return out


def merge_run(tlog: Optional[dict], jsonl: Optional[dict], name: str) -> FlightLog:
    """One run from its tlog and/or decision log."""
    notes = []
    if tlog is not None:
        t, n, e, y = tlog["poses"]
        notes.append(f"poses: {tlog['pose_source']} from the tlog")
        if tlog["bad"]:
            notes.append(f"{tlog['bad']} unreadable tlog frames skipped")
    else:
        t, n, e, y = _monotone(jsonl["t"], jsonl["north"], jsonl["east"], jsonl["yaw"])
        notes.append("poses: the decision log's step records")
    if tlog is not None and tlog["exact"] is not None:
        ct, cp, cs = tlog["exact"]
        order = np.argsort(ct, kind="stable")
        port, stbd = _hold(ct[order], cp[order], t), _hold(ct[order], cs[order], t)
        notes.append("forces: USV_EXACT_THRUST in the tlog")
    elif jsonl is not None:
        jt = jsonl["t"]
        port, stbd = _hold(jt, jsonl["port"], t), _hold(jt, jsonl["stbd"], t)
        # after a failsafe or stop event the daemon sends zero until the next step record
        for ts in jsonl["stops"]:
            k = np.searchsorted(jt, ts, side="right")
            t_next = jt[k] if k < len(jt) else math.inf
            zero = (t >= ts) & (t < t_next)
            port[zero] = 0.0
            stbd[zero] = 0.0
        gaps = np.diff(jt)
        if len(gaps) and np.median(gaps) > 1.5 * np.median(np.diff(t)):
            notes.append("the decision log has fewer steps than poses (logs.step_every > 1?): forces held between them")
        notes.append("forces: the decision log's step records (the vessel file's thruster curve)")
    else:
        raise LogError(name, "the tlog's thrust commands are RC overrides, which only Rover's mixer turns into "
                             "forces: give the run's decision log (.jsonl) too"
                       if tlog and tlog["rc_overrides"] else "has no thrust commands")
    port, stbd = np.asarray(port, float), np.asarray(stbd, float)
    if tlog is not None and tlog["autopilot"]:
        profile = (jsonl or {}).get("config", {}).get("profile") or ("sitl_exact" if tlog["exact"] is not None else "")
        modes = (MANUAL, GUIDED) if profile == "sitl_exact" else (MANUAL,)
        ht = np.array([h[0] for h in tlog["autopilot"]])
        ok = np.array([h[1] and h[2] in modes for h in tlog["autopilot"]])
        i = np.searchsorted(ht, t, side="right") - 1
        active = np.where(i >= 0, ok[np.clip(i, 0, len(ok) - 1)], True)
        if not active.all():
            port, stbd = np.where(active, port, np.nan), np.where(active, stbd, np.nan)
            notes.append(f"{(~active).sum()} samples left out: the autopilot was disarmed or not in "
                         f"{'/'.join('MANUAL' if m == MANUAL else 'GUIDED' for m in modes)} (the commands did not drive the propellers)")
    if jsonl is not None:
        lab_idx = np.searchsorted(jsonl["t"], t + 1e-9, side="right") - 1
        labels = np.array([jsonl["label"][i] if i >= 0 else "" for i in lab_idx], dtype=object)
        if jsonl["bad_lines"]:
            notes.append(f"{jsonl['bad_lines']} unreadable decision-log lines skipped")
    else:
        labels = np.array([""] * len(t), dtype=object)
    return FlightLog(t, n, e, y, port, stbd, labels, name, notes)


def read_logs(paths) -> FlightLog:
    """All the given files as one FlightLog (tlog + jsonl of the same stem form one run)."""
    if not paths:
        raise LogError("", "no log files given")
    runs: dict = {}
    order = []
    for p in paths:
        p = Path(p)
        suffix = p.suffix.lower()
        key = (str(p.with_suffix("")), suffix == ".json")
        if key not in runs:
            runs[key] = {}
            order.append(key)
        if suffix == ".tlog":
            runs[key]["tlog"] = p
        elif suffix == ".jsonl":
            runs[key]["jsonl"] = p
        elif suffix == ".json":
            runs[key]["truth"] = p
        else:
            raise LogError(str(p), "unknown kind of log: expected .tlog, .jsonl (decision log) or .json (SITL truth)")
    logs = []
    for key in order:
        files = runs[key]
        if "truth" in files:
            logs.append(read_truth(files["truth"]))
            continue
        tl = read_tlog(files["tlog"]) if "tlog" in files else None
        jl = read_jsonl(files["jsonl"]) if "jsonl" in files else None
        name = " + ".join(str(files[k]) for k in ("tlog", "jsonl") if k in files)
        logs.append(merge_run(tl, jl, name))
    return logs[0] if len(logs) == 1 else FlightLog.concatenate(logs)


def _check_file(path: Path):
    if not path.exists():
        raise LogError(str(path), "does not exist")
    if path.is_dir():
        raise LogError(str(path), "is a directory")
    if path.stat().st_size == 0:
        raise LogError(str(path), "is empty")
