"""Test harness: run usv-sitl as a child process and talk to it over UDP with pymavlink.

    with SitlProcess(scenario_path, lockstep=True) as sim:
        sim.wait("HEARTBEAT")
        sim.command(400, 1)           # arm

Waits poll with a bounded deadline; nothing here sleeps to synchronise. The child is killed
when the context exits (SIGTERM first, so it writes its truth file).
"""

from __future__ import annotations

import json
import math
import struct
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Optional

from usv_companion.mavlink import connect
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm
from usv_companion.mavlink.transport import free_udp_port

ROOT = Path(__file__).resolve().parent.parent


class SitlProcess:
    def __init__(self, scenario: str | os.PathLike, lockstep: bool = True, speedup: Optional[float] = None,
                 truth: Optional[str | os.PathLike] = None, seed: Optional[int] = None,
                 extra: tuple[str, ...] = (), env: Optional[dict] = None, sysid: int = 255,
                 lockstep_timeout: float = 0.0):
        self.port = free_udp_port()
        self.truth = Path(truth) if truth else None
        cmd = [sys.executable, "-m", "sitl.cli", str(scenario), "--out", f"udpin:127.0.0.1:{self.port}", "-q"]
        if lockstep:
            cmd += ["--lockstep", "--lockstep-timeout", str(lockstep_timeout)]
        elif speedup is not None:
            cmd += ["--speedup", str(speedup)]
        if truth:
            cmd += ["--truth", str(truth)]
        if seed is not None:
            cmd += ["--seed", str(seed)]
        cmd += list(extra)
        full_env = dict(os.environ)
        full_env["PYTHONPATH"] = str(ROOT) + os.pathsep + full_env.get("PYTHONPATH", "")
        full_env.update(env or {})
        self.proc = subprocess.Popen(cmd, cwd=str(ROOT), env=full_env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
        self.sysid = sysid
        self.stderr = ""
        # the CLI prints one line once its links are open (or its error, and exits): only then
        # take a client port, so the client can never grab the port the SITL is about to bind
        self.ready_line = self.proc.stderr.readline()
        self._err: list[str] = [self.ready_line]
        self._drain = threading.Thread(target=self._drain_stderr, daemon=True)
        self._drain.start()
        self.conn = connect(f"udpout:127.0.0.1:{self.port}", source_system=sysid, source_component=190)

    def _drain_stderr(self):
        for line in self.proc.stderr:            # keep the pipe from filling up
            self._err.append(line)

    # --- lifecycle ----------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._drain.join(5)
        self.stderr = "".join(self._err)
        self.conn.close()
        return self.proc.returncode

    def read_truth(self) -> dict:
        return json.loads(self.truth.read_text())

    # --- messaging ----------------------------------------------------------------------
    def connect(self, timeout: float = 15.0):
        """Say hello until the vehicle's heartbeat comes back."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self._drain.join(5)
                raise RuntimeError(f"usv-sitl exited early: {''.join(self._err)}")
            self.conn.mav.heartbeat_send(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            m = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3)
            if m is not None and m.get_srcSystem() == 1:
                return m
        raise TimeoutError("no heartbeat from usv-sitl")

    def wait(self, mtype, pred: Optional[Callable] = None, timeout: float = 5.0):
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {mtype} within {timeout} s")
            m = self.conn.recv_match(type=mtype, blocking=True, timeout=min(left, 0.5))
            if m is not None and (pred is None or pred(m)):
                return m

    def latest(self, mtype: str):
        """The last message of a type seen so far (pymavlink keeps one per type)."""
        return self.conn.messages.get(mtype)

    def drain(self):
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def command(self, cmd: int, *params: float, timeout: float = 5.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == cmd, timeout)

    def send(self, msg):
        self.conn.mav.send(msg)

    def rc(self, channels: dict[int, int]):
        self.send(mm.rc_override(channels, 1, 1))

    def step(self, msg, pose_type: str = "LOCAL_POSITION_NED", timeout: float = 5.0):
        """Lockstep: send a thruster command and wait for the pose of the next period."""
        last = getattr(self, "_last_pose_ms", -1)
        stamp = (lambda m: m.time_boot_ms) if pose_type != "SERVO_OUTPUT_RAW" else (lambda m: m.time_usec // 1000)
        self.send(msg)
        m = self.wait(pose_type, lambda m: stamp(m) > last, timeout)
        self._last_pose_ms = stamp(m)
        return m


class UdpRelay:
    """A UDP relay between a vehicle (the SITL, sending to `port`) and a daemon listening on
    `daemon_port`: everything is forwarded both ways, so the daemon sees the relay's socket as
    the vehicle's address. Tests use it to act *from the vehicle's own address*:

    - `mutate(data) -> list[bytes]` replaces each vehicle-to-daemon datagram by the datagrams
      returned (none: lost; the original plus mutants: injected);
    - `inject(data)` sends an extra datagram to the daemon now.

    Runs in a thread until `stop()`; `counters` says what it did.
    """

    def __init__(self, daemon_port: int, mutate: Optional[Callable[[bytes], list]] = None):
        import select
        import socket as sk
        self._select = select.select
        self.daemon = ("127.0.0.1", daemon_port)
        self.from_vehicle = sk.socket(sk.AF_INET, sk.SOCK_DGRAM)
        self.from_vehicle.bind(("127.0.0.1", 0))
        self.port = self.from_vehicle.getsockname()[1]
        self.to_daemon = sk.socket(sk.AF_INET, sk.SOCK_DGRAM)
        self.to_daemon.bind(("127.0.0.1", 0))
        self.mutate = mutate
        self.vehicle_addr = None
        self.counters = {"to_daemon": 0, "to_vehicle": 0, "injected": 0}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="udp-relay", daemon=True)
        self._thread.start()

    def _send_daemon(self, data: bytes):
        try:
            self.to_daemon.sendto(data, self.daemon)
            self.counters["to_daemon"] += 1
        except OSError:
            pass                                     # the daemon is not listening (yet / any more)

    def _run(self):
        socks = [self.from_vehicle, self.to_daemon]
        while not self._stop.is_set():
            ready, _, _ = self._select(socks, [], [], 0.1)
            for s in ready:
                try:
                    data, addr = s.recvfrom(65535)
                except OSError:
                    continue
                with self._lock:
                    if s is self.from_vehicle:
                        self.vehicle_addr = addr
                        for out in (self.mutate(data) if self.mutate else [data]):
                            self._send_daemon(out)
                    elif self.vehicle_addr is not None:
                        try:
                            self.from_vehicle.sendto(data, self.vehicle_addr)
                            self.counters["to_vehicle"] += 1
                        except OSError:
                            pass

    def stop(self):
        self._stop.set()
        self._thread.join(5)
        self.from_vehicle.close()
        self.to_daemon.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def read_tlog(path) -> list:
    """(time_us, message) of every packet of a .tlog (8-byte big-endian stamp, then a frame)."""
    from usv_companion.mavlink.transport import FRAME_V1_OVERHEAD, FRAME_V2_OVERHEAD, MavlinkLink, Transport
    data = Path(path).read_bytes()
    link = MavlinkLink(Transport(), 0, 0)
    out, i = [], 0
    while i + 10 <= len(data):
        stamp = int.from_bytes(data[i:i + 8], "big")
        i += 8
        if data[i] == 0xFD:
            n = FRAME_V2_OVERHEAD + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        elif data[i] == 0xFE:
            n = FRAME_V1_OVERHEAD + data[i + 1]
        else:
            break
        out += [(stamp, m) for m in link.parse(data[i:i + n])]
        i += n
    return out


#: values a fuzzed numeric field takes: non-finite, huge, the edges of the integer types
FUZZ_FLOATS = (math.nan, math.inf, -math.inf, 1e38, -1e38, 3.4e38, 1e15, -1.0, 0.0, 1e-45)
FUZZ_INTS = {"uint8_t": (0, 255, 128), "int8_t": (-128, 127, 0), "uint16_t": (0, 0xFFFF, 0x8000),
             "int16_t": (-32768, 32767, 0), "uint32_t": (0, 0xFFFFFFFF, 1 << 31),
             "int32_t": (-(1 << 31), (1 << 31) - 1, 0), "uint64_t": (0, (1 << 64) - 1, 10 ** 15, 2 * 10 ** 15),
             "int64_t": (-(1 << 63), (1 << 63) - 1, 0)}


class WireFuzzer:
    """Seeded mutations of the frames a vehicle sends, for `UdpRelay(mutate=...)` or direct use.

    `__call__(datagram)` returns what to deliver instead: the datagram itself, then with
    probability `rate` one mutant of it or of an earlier one. Mutants: a field set to an
    extreme (NaN, +-inf, 1e38, the ends of its integer type) and re-packed with a valid CRC,
    bit flips in the valid frame, a truncated frame, a replay of an earlier frame, junk bytes.
    `counters` counts each kind; `mutants` all of them.

    A well-formed HEARTBEAT that says "disarmed" or another mode, or RC_CHANNELS that show
    other sticks, is an operator's action, not malformed input, and the daemon obeys it (it
    releases the vehicle). With `operator_actions=False` the fuzzer forges none: it leaves
    those fields alone and replays no heartbeat, so every run can still be flown.
    """

    #: fields whose well-formed values are an operator's decision (see above)
    OPERATOR_FIELDS = {"HEARTBEAT": ("base_mode", "custom_mode"),
                       "RC_CHANNELS": tuple(f"chan{i}_raw" for i in range(1, 19))}

    KINDS = ("field", "field", "field", "bitflip", "truncate", "replay", "junk")

    def __init__(self, seed: int, rate: float = 0.3, keep: int = 200, operator_actions: bool = True):
        import random
        self.rng = random.Random(seed)
        self.rate = rate
        self.operator_actions = operator_actions
        self.history: list[bytes] = []
        self.keep = keep
        self.counters: dict[str, int] = {k: 0 for k in set(self.KINDS)}
        self.mutants = 0
        self._parser = d.MAVLink(None)
        self._parser.robust_parsing = True

    def __call__(self, data: bytes) -> list:
        out = [data]
        if self.rng.random() < self.rate:
            m = self.mutate(data)
            if m is not None:
                out.append(m)
        if not self.operator_actions and self._msg_id(data) in (d.MAVLINK_MSG_ID_HEARTBEAT, d.MAVLINK_MSG_ID_RC_CHANNELS):
            return out                           # never replayed
        if len(self.history) < self.keep:
            self.history.append(data)
        elif self.rng.random() < 0.05:
            self.history[self.rng.randrange(self.keep)] = data
        return out

    @staticmethod
    def _msg_id(data: bytes) -> int:
        if len(data) >= 10 and data[0] == 0xFD:
            return data[7] | data[8] << 8 | data[9] << 16
        return data[5] if len(data) >= 6 and data[0] == 0xFE else -1

    def mutate(self, data: bytes) -> Optional[bytes]:
        kind = self.rng.choice(self.KINDS)
        rng = self.rng
        if kind == "field":
            m = self.field_mutant(data)
            if m is None:
                kind, m = "bitflip", None
            else:
                self._count(kind)
                return m
        if kind == "bitflip":
            b = bytearray(data)
            for _ in range(rng.randint(1, 3)):
                b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
            m = bytes(b)
        elif kind == "truncate":
            m = data[:rng.randrange(1, len(data))] if len(data) > 1 else b"\xfd"
        elif kind == "replay":
            m = rng.choice(self.history) if self.history else data
        else:
            m = bytes(rng.randrange(256) for _ in range(rng.randint(1, 280)))
            if rng.random() < 0.5:
                m = b"\xfd" + m
        self._count(kind)
        return m

    def _count(self, kind: str):
        self.counters[kind] += 1
        self.mutants += 1

    def field_mutant(self, data: bytes) -> Optional[bytes]:
        """The frame with one numeric field (or array element) at an extreme, re-packed."""
        msgs = self._parser.parse_buffer(data) or []
        if self._parser.buf_len():
            self._parser = d.MAVLink(None)
            self._parser.robust_parsing = True
        msgs = [m for m in msgs if m.get_type() not in ("BAD_DATA",) and not m.get_type().startswith("UNKNOWN")]
        if not msgs:
            return None
        msg = msgs[0]
        cls = type(msg)
        spared = () if self.operator_actions else self.OPERATOR_FIELDS.get(msg.get_type(), ())
        fields = [(n, t) for n, t in zip(cls.fieldnames, cls.fieldtypes) if t != "char" and n not in spared]
        if not fields:
            return None
        name, ftype = self.rng.choice(fields)
        value = getattr(msg, name)
        pick = self.rng.choice(FUZZ_FLOATS) if ftype in ("float", "double") else self.rng.choice(FUZZ_INTS[ftype])
        if isinstance(value, list):
            value = list(value)
            value[self.rng.randrange(len(value))] = pick
        else:
            value = pick
        setattr(msg, name, value)
        packer = d.MAVLink(None, srcSystem=msg.get_srcSystem(), srcComponent=msg.get_srcComponent())
        try:
            return msg.pack(packer)
        except (struct.error, OverflowError, ValueError, TypeError):
            return None                          # that value cannot be put on the wire at all
