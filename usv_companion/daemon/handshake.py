"""The autopilot handshake: pose streams, the local origin, the mission's autopilot parameters
and the parameters an output profile reads, each retried until it takes.

Sans I/O: `tick(wall)` returns the requests due; `on_stream`, `on_param_value` take the
autopilot's answers (range-checked by the caller). Parameters the mission sets are confirmed by the autopilot's PARAM_VALUE,
or given up on after `PARAM_TIMEOUT_S`; those the profile reads are asked for once a second
until every one has arrived, then handed over together (`on_param_value` returns them). Never
forever: after `PARAM_TIMEOUT_S` without all of them the ones that came are handed over with
the profile's fallback values for the rest (`take_fallback`), with a warning in the log and a
STATUSTEXT naming what is missing.

A parameter Rover renamed is asked for (or set) under each of its names (`PARAM_ALIASES`; Rover
4.7 does not answer for the old ones) and handed over under the name the profile or mission
used: SYSID_MYGCS became MAV_GCS_SYSID, SYSID_THISMAV became MAV_SYSID, and ARMING_CHECK (checks
to run, bit 0 all) became ARMING_SKIPCHK (checks to skip, 0 none, -1 all), whose value is
translated (`alias_value`).
"""

from __future__ import annotations

import logging
from typing import Callable, Mapping, Optional

from ..mavlink import dialect as d
from ..mavlink.messages import command_long, statustext
from .outputs import Outgoing
from .records import DecisionLog, Periodic

log = logging.getLogger(__name__)

PARAM_TIMEOUT_S = 10.0         # give up on confirming autopilot_params (or on reading) after this
#: parameter name -> its other names on other Rover versions (before / since 4.7)
_RENAMED = (("SYSID_MYGCS", "MAV_GCS_SYSID"), ("SYSID_THISMAV", "MAV_SYSID"), ("ARMING_CHECK", "ARMING_SKIPCHK"))
PARAM_ALIASES = {**{old: (new,) for old, new in _RENAMED}, **{new: (old,) for old, new in _RENAMED}}
#: the arming checks Rover knows (bits 1..20; bit 0 of ARMING_CHECK meant "all")
ARMING_KNOWN_CHECKS = ((1 << 21) - 1) & ~1


def alias_value(name: str, alias: str, value: float) -> float:
    """`value` of parameter `name` as parameter `alias` says it (the same but for the arming
    checks, whose meaning 4.7 inverted)."""
    if (name, alias) == ("ARMING_CHECK", "ARMING_SKIPCHK"):
        run = int(value)
        if run == 0:
            return -1.0                              # nothing to run: skip everything
        return 0.0 if run & 1 else float(~run & ARMING_KNOWN_CHECKS)
    if (name, alias) == ("ARMING_SKIPCHK", "ARMING_CHECK"):
        skip = int(value)
        if skip == 0:
            return 1.0
        return 0.0 if skip == -1 else float(~skip & ARMING_KNOWN_CHECKS)
    return value
STREAM_RETRY_S = 2.0
PARAM_RETRY_S = 1.0


class Handshake:
    def __init__(self, target_system: int, target_component: int, streams: Mapping[int, float],
                 set_params: Mapping[str, float], read_params: tuple[str, ...],
                 records: DecisionLog, origin_known: Callable[[], bool],
                 fallback: Optional[Mapping[str, float]] = None):
        self.ts, self.tc = target_system, target_component or 1
        self.streams = dict(streams)                # message id -> rate (Hz)
        self.set_params, self.read_params = dict(set_params), tuple(read_params)
        #: every name a read parameter may answer under -> the name the profile asked for
        self.read_names = {alias: name for name in self.read_params
                           for alias in (name, *PARAM_ALIASES.get(name, ()))}
        #: every name a set parameter may be confirmed under -> (the mission's name, its value there)
        self.set_names = {alias: (name, alias_value(name, alias, value)) for name, value in self.set_params.items()
                          for alias in (name, *PARAM_ALIASES.get(name, ()))}
        self.records, self.origin_known = records, origin_known
        self.fallback = dict(fallback or {})
        self.timer = Periodic()
        self.streams_ok: set[int] = set()
        self._rate_said: set[int] = set()          # streams whose other rate was said
        self.pending = dict(self.set_params)        # set, not yet confirmed
        self.read: dict[str, float] = {}            # read so far
        self.read_done = not self.read_params       # handed over (complete or with fallbacks)
        self._fallback_ready: Optional[dict[str, float]] = None
        self.deadline: Optional[float] = None
        self.read_deadline: Optional[float] = None

    @property
    def params_pending(self) -> bool:
        """Parameters still to be confirmed or read (the daemon's own arming waits for them)."""
        return bool(self.pending) or not self.read_done

    @property
    def missing(self) -> list[str]:
        """Read parameters not (yet) answered under any name."""
        return [n for n in self.read_params if n not in self.read]

    def restart(self) -> None:
        """The autopilot restarted: ask for everything again."""
        self.streams_ok.clear()
        self.pending = dict(self.set_params)
        self.read.clear()
        self.read_done = not self.read_params
        self._fallback_ready = None
        self.deadline = self.read_deadline = None
        self.timer.reset()

    def take_fallback(self) -> Optional[dict[str, float]]:
        """Once, after the reading timed out: what arrived plus the fallbacks for the rest."""
        values, self._fallback_ready = self._fallback_ready, None
        return values

    def on_interval_ack(self, result: int, counters) -> list[Outgoing]:
        """COMMAND_ACK of a SET_MESSAGE_INTERVAL: a refusal (Rover's SITL denies its own loop
        rate, 50 Hz) is counted and said, and the rate every stream really has is asked for
        (MAV_CMD_GET_MESSAGE_INTERVAL; the ack does not say which stream it was)."""
        if result == d.MAV_RESULT_ACCEPTED:
            return []
        counters["stream_rate_denied"] += 1
        log.warning("autopilot refused a stream rate (result %d); asking for the rates it gives", result)
        self.records.add("event", event="stream_rate_denied", result=result)
        return [self._command(d.MAV_CMD_GET_MESSAGE_INTERVAL, mid) for mid in self.streams]

    def on_message_interval(self, msg_id: int, interval_us: int) -> list[Outgoing]:
        """MESSAGE_INTERVAL: a requested stream at a rate other than asked for is said once
        (log, STATUSTEXT, decision log)."""
        hz = self.streams.get(msg_id)
        if hz is None or msg_id in self._rate_said:
            return []
        gets = 0.0 if interval_us <= 0 else 1e6 / interval_us
        if interval_us == 0 or abs(gets - hz) <= 0.05 * hz:
            return []
        self._rate_said.add(msg_id)
        name = d.mavlink_map[msg_id].msgname if msg_id in d.mavlink_map else str(msg_id)
        got = "none" if interval_us < 0 else f"{gets:.3g} Hz"
        log.warning("%s: asked for %g Hz, the autopilot sends %s", name, hz, got)
        self.records.add("event", event="stream_rate", message=name, asked_hz=hz, got_hz=gets)
        return [Outgoing(statustext(d.MAV_SEVERITY_WARNING, f"USV: {name} {hz:g} Hz denied; gets {got}"))]

    def on_stream(self, msg_id: int) -> None:
        """A message of a requested stream arrived: stop asking for it."""
        if msg_id in self.streams:
            self.streams_ok.add(msg_id)

    def on_param_value(self, name: str, value: float) -> Optional[dict[str, float]]:
        """A PARAM_VALUE; returns all `read_params` when this one completed them."""
        own, want = self.set_names.get(name, (None, None))
        if own in self.pending and abs(want - value) <= 1e-6 * max(1.0, abs(value)):
            del self.pending[own]
            self.records.add("event", event="param_set", name=name, value=value)
        name = self.read_names.get(name, name)
        if name in self.read_params and name not in self.read:
            self.read[name] = value
            if len(self.read) == len(self.read_params) and not self.read_done:
                self.read_done = True
                return dict(self.read)
        return None

    def tick(self, wall: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        if self.timer.due("streams", wall, STREAM_RETRY_S):
            for mid, hz in self.streams.items():
                if mid not in self.streams_ok:
                    out.append(self._command(d.MAV_CMD_SET_MESSAGE_INTERVAL, mid, int(1e6 / hz)))
            if not self.origin_known():
                out.append(self._command(d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_HOME_POSITION))
                out.append(self._command(d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN))
        if self.timer.due("params", wall, PARAM_RETRY_S):
            for alias, (name, value) in self.set_names.items():
                if name in self.pending:
                    out.append(Outgoing(d.MAVLink_param_set_message(self.ts, self.tc, alias.encode(), float(value),
                                                                    d.MAV_PARAM_TYPE_REAL32)))
            for alias, name in self.read_names.items():
                if name not in self.read and not self.read_done:
                    out.append(Outgoing(d.MAVLink_param_request_read_message(self.ts, self.tc, alias.encode(), -1)))
        if not self.read_done:
            if self.read_deadline is None:
                self.read_deadline = wall + PARAM_TIMEOUT_S
            elif wall > self.read_deadline:
                out += self._read_timed_out()
        if self.pending:
            if self.deadline is None:
                self.deadline = wall + PARAM_TIMEOUT_S
            elif wall > self.deadline:
                names = ", ".join(sorted(self.pending))
                log.warning("autopilot did not confirm %s; going on without", names)
                self.records.add("event", event="param_timeout", names=sorted(self.pending))
                out.append(Outgoing(statustext(d.MAV_SEVERITY_WARNING, f"USV: params not confirmed: {names}")))
                self.pending.clear()
        return out

    def _read_timed_out(self) -> list[Outgoing]:
        """Stop asking; hand over what came and the fallback (the mission's value) for the rest."""
        missing = self.missing
        self.read_done = True
        values = dict(self.read)
        values.update({n: float(self.fallback[n]) for n in missing if n in self.fallback})
        self._fallback_ready = values if len(values) == len(self.read_params) else None
        log.warning("autopilot did not answer for %s (asked for %.0f s, under every name): using the mission's "
                    "values; check the autopilot's version and parameters", ", ".join(missing), PARAM_TIMEOUT_S)
        self.records.add("event", event="param_read_timeout", names=missing,
                         used={n: self.fallback.get(n) for n in missing})
        return [Outgoing(statustext(d.MAV_SEVERITY_WARNING, f"USV: no {n}; using "
                                    + (f"{self.fallback[n]:g}" if n in self.fallback else "none"))) for n in missing]

    def _command(self, command: int, *params: float) -> Outgoing:
        return Outgoing(command_long(self.ts, self.tc, command, *params))

