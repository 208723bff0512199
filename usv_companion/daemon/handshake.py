"""The autopilot handshake: pose streams, the local origin, the mission's autopilot parameters
and the parameters an output profile reads, each retried until it takes.

Sans I/O: `tick(wall)` returns the requests due; `on_stream`, `on_param_value` take the
autopilot's answers (range-checked by the caller). Parameters the mission sets are confirmed by the autopilot's PARAM_VALUE,
or given up on after `PARAM_TIMEOUT_S`; those the profile reads are asked for once a second
until every one has arrived, then handed over together (`on_param_value` returns them). A
parameter Rover renamed is asked for under each name (`PARAM_ALIASES`: SYSID_MYGCS became
MAV_GCS_SYSID in Rover 4.7, which does not answer for the old name) and handed over under the
name the profile asked for.
"""

from __future__ import annotations

import logging
from typing import Callable, Mapping, Optional

from ..mavlink import dialect as d
from ..mavlink.messages import command_long, statustext
from .outputs import Outgoing
from .records import DecisionLog, Periodic

log = logging.getLogger(__name__)

PARAM_TIMEOUT_S = 10.0         # give up on confirming autopilot_params after this
#: parameter name the profiles use -> its other names on some Rover versions
PARAM_ALIASES = {"SYSID_MYGCS": ("MAV_GCS_SYSID",)}
STREAM_RETRY_S = 2.0
PARAM_RETRY_S = 1.0


class Handshake:
    def __init__(self, target_system: int, target_component: int, streams: Mapping[int, float],
                 set_params: Mapping[str, float], read_params: tuple[str, ...],
                 records: DecisionLog, origin_known: Callable[[], bool]):
        self.ts, self.tc = target_system, target_component or 1
        self.streams = dict(streams)                # message id -> rate (Hz)
        self.set_params, self.read_params = dict(set_params), tuple(read_params)
        #: every name a read parameter may answer under -> the name the profile asked for
        self.read_names = {alias: name for name in self.read_params
                           for alias in (name, *PARAM_ALIASES.get(name, ()))}
        self.records, self.origin_known = records, origin_known
        self.timer = Periodic()
        self.streams_ok: set[int] = set()
        self.pending = dict(self.set_params)        # set, not yet confirmed
        self.read: dict[str, float] = {}            # read so far
        self.deadline: Optional[float] = None

    @property
    def params_pending(self) -> bool:
        return bool(self.pending)

    def restart(self) -> None:
        """The autopilot restarted: ask for everything again."""
        self.streams_ok.clear()
        self.pending = dict(self.set_params)
        self.deadline = None
        self.timer.reset()

    def on_stream(self, msg_id: int) -> None:
        """A message of a requested stream arrived: stop asking for it."""
        if msg_id in self.streams:
            self.streams_ok.add(msg_id)

    def on_param_value(self, name: str, value: float) -> Optional[dict[str, float]]:
        """A PARAM_VALUE; returns all `read_params` when this one completed them."""
        if name in self.pending and abs(self.pending[name] - value) <= 1e-6 * max(1.0, abs(value)):
            del self.pending[name]
            self.records.add("event", event="param_set", name=name, value=value)
        name = self.read_names.get(name, name)
        if name in self.read_params and name not in self.read:
            self.read[name] = value
            if len(self.read) == len(self.read_params):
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
            for name, value in self.pending.items():
                out.append(Outgoing(d.MAVLink_param_set_message(self.ts, self.tc, name.encode(), float(value),
                                                                d.MAV_PARAM_TYPE_REAL32)))
            for alias, name in self.read_names.items():
                if name not in self.read:
                    out.append(Outgoing(d.MAVLink_param_request_read_message(self.ts, self.tc, alias.encode(), -1)))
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

    def _command(self, command: int, *params: float) -> Outgoing:
        return Outgoing(command_long(self.ts, self.tc, command, *params))

