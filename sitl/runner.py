"""The SITL's imperative shell: links, pacing, the advance-and-publish cycle, truth files.

One control period: the vehicle turns its inputs into propeller demands, the world integrates
at the plant rate, the pose sensor measures once, and every link gets the streams due at the
new simulated time (through its impairments). Received messages are handled as they arrive;
in lockstep a thruster command advances the world by one period right after it is handled.
"""

from __future__ import annotations

import logging
import math
import selectors
import time
from pathlib import Path
from typing import Optional

from usv_companion.config import ConfigError
from usv_companion.core.types import Pose
from usv_companion.scenario import Scenario

from . import telemetry
from .clock import FreeRunning, Lockstep
from .config import SitlConfig
from .faults import Impairment
from .link import Endpoint, open_transport
from .params import ParamError, ParamTable
from .sensors import PoseSensor, RangeSensor
from .streams import StreamSchedule
from .vehicle import THRUSTER_COMMANDS, Vehicle
from .version import renamed_hint
from .world import World

log = logging.getLogger(__name__)

SIM_PARAMS_FROM_CONFIG = {
    "SIM_CUR_N": lambda c: c.current.north_mps, "SIM_CUR_E": lambda c: c.current.east_mps,
    "SIM_CUR_VAR": lambda c: c.current.variation_mps, "SIM_WIND_F": lambda c: c.wind.force_n,
    "SIM_WIND_DIR": lambda c: math.degrees(c.wind.from_rad), "SIM_WIND_GUST": lambda c: c.wind.gust_n,
    "SIM_WAVE_F": lambda c: c.waves.drift_force_n, "SIM_WAVE_DIR": lambda c: math.degrees(c.waves.toward_rad),
    "SIM_WAVE_VAR": lambda c: c.waves.variation_n, "SIM_POS_NOISE": lambda c: c.noise.position_m,
    "SIM_HDG_NOISE": lambda c: math.degrees(c.noise.heading_rad), "SIM_VEL_NOISE": lambda c: c.noise.velocity_mps,
    "SIM_RATE_NOISE": lambda c: c.noise.yaw_rate_rad_s, "SIM_PKT_LOSS": lambda c: c.faults.packet_loss,
    "SIM_LATENCY": lambda c: c.faults.latency_s, "SIM_JITTER": lambda c: c.faults.jitter_s,
}


class Runner:
    def __init__(self, scenario: Scenario, cfg: SitlConfig, seed: int, devices: list[str],
                 lockstep: bool = False, speedup: float = 1.0, lockstep_timeout_s: float = 0.5,
                 truth_path: Optional[str] = None, signing_key: Optional[bytes] = None,
                 truth_every_s: float = 1.0, duration_s: Optional[float] = None, camera=None,
                 idle_speedup: float = 0.0):
        self.scenario, self.cfg, self.seed = scenario, cfg, seed
        self.camera = camera                     # sitl.camera.SitlCamera, fed the true pose
        self.world = World(scenario, cfg, seed)
        self.params = ParamTable(rover=cfg.rover_version)
        self._init_params()
        self.vehicle = Vehicle(self.params, self.world.vessel, cfg.home.lat_deg, cfg.home.lon_deg,
                               cfg.home.alt_m)
        n = cfg.noise
        self.pose_sensor = PoseSensor(self.world.rng_sensor, n.position_m, n.heading_rad,
                                      n.velocity_mps, n.yaw_rate_rad_s)
        r = cfg.obstacle_distance
        self.range_sensor = RangeSensor(self.world.rng_range, 72, r.min_range_m, r.max_range_m, r.noise_m)
        self.params.listeners.append(self._param_changed)
        for name in SIM_PARAMS_FROM_CONFIG:
            self._param_changed(name, self.params[name], record=False)
        self.clock = Lockstep(lockstep_timeout_s, idle_speedup=idle_speedup, period_us=self.world.period_us) \
            if lockstep else FreeRunning(speedup, self.world.period_us)
        self.truth_path = Path(truth_path) if truth_path else None
        self.truth_every_s = truth_every_s
        self.duration_us = None if duration_s is None else int(round(duration_s * 1e6))
        self.stopping = False
        self.selector = selectors.DefaultSelector()
        self.endpoints: list[Endpoint] = []
        self._registered: dict[int, Endpoint] = {}
        rates = telemetry.default_rates(cfg)
        loss, lat, jit = cfg.faults.packet_loss, cfg.faults.latency_s, cfg.faults.jitter_s
        try:
            for i, dev in enumerate(devices):
                ep = Endpoint(dev, open_transport(dev), StreamSchedule(rates),
                              Impairment(self.world.rng_link, loss, lat, jit),
                              Impairment(self.world.rng_link, loss, lat, jit), signing_key, link_id=i)
                self.endpoints.append(ep)
        except Exception:
            self.close()
            raise
        self.snapshot = None
        self._memo: dict[int, list] = {}
        self._last_hb_wall = 0.0
        self._last_truth_wall = time.monotonic()
        self.advances = 0
        self._measure()
        self._feed_camera()

    # --- parameters ---------------------------------------------------------------------
    def _init_params(self):
        for name, fn in SIM_PARAMS_FROM_CONFIG.items():
            self.params.set(name, fn(self.cfg), force=True)
        for name, value in self.cfg.params.items():
            try:
                self.params.set(name, value, force=False)
            except ParamError as exc:
                hint = renamed_hint(name, self.cfg.rover_version)
                raise ConfigError(self.scenario.source, f"sitl.params.{name}", str(exc) + hint) from None

    def _param_changed(self, name: str, value: float, record: bool = True):
        w, dist = self.world, self.world.dist
        if name == "SIM_CUR_N":
            dist.current_n = value
        elif name == "SIM_CUR_E":
            dist.current_e = value
        elif name == "SIM_CUR_VAR":
            dist.set_current_variation(value)
        elif name == "SIM_WIND_F":
            dist.wind_force = value
        elif name == "SIM_WIND_DIR":
            dist.wind_from = math.radians(value)
        elif name == "SIM_WIND_GUST":
            dist.set_gust(value)
        elif name == "SIM_WAVE_F":
            dist.wave_force = value
        elif name == "SIM_WAVE_DIR":
            dist.wave_toward = math.radians(value)
        elif name == "SIM_WAVE_VAR":
            dist.wave_var = value
        elif name == "SIM_POS_NOISE" and hasattr(self, "pose_sensor"):
            self.pose_sensor.position_m = value
        elif name == "SIM_HDG_NOISE" and hasattr(self, "pose_sensor"):
            self.pose_sensor.heading_rad = math.radians(value)
        elif name == "SIM_VEL_NOISE" and hasattr(self, "pose_sensor"):
            self.pose_sensor.velocity_mps = value
        elif name == "SIM_RATE_NOISE" and hasattr(self, "pose_sensor"):
            self.pose_sensor.yaw_rate_rad_s = value
        elif name == "SIM_PROP_FAIL":
            w.failed_param = int(value)
        elif name in ("SIM_PKT_LOSS", "SIM_LATENCY", "SIM_JITTER"):
            attr = {"SIM_PKT_LOSS": "loss", "SIM_LATENCY": "latency_s", "SIM_JITTER": "jitter_s"}[name]
            for ep in getattr(self, "endpoints", []):
                setattr(ep.out_impair, attr, value)
                setattr(ep.in_impair, attr, value)
        if record and name.startswith("SIM_"):
            self.world.truth.event(self.world.t_us, "param", name=name, value=value)

    # --- the cycle ----------------------------------------------------------------------
    def _state(self) -> tuple:
        n, e, yaw = self.world.plant.pose
        vn, ve = self.world.ground_velocity()
        return n, e, yaw, vn, ve, self.world.plant.state[5]

    def _measure(self):
        w = self.world
        n, e, yaw, vn, ve, r = self._state()
        self.vehicle.observe((n, e, yaw, vn, ve, r))
        meas = self.pose_sensor.measure(w.t_us, n, e, yaw, vn, ve, r, w.schedule.gps_offset(w.t))
        self.snapshot = telemetry.Snapshot(w.t_us, w, self.vehicle, meas, not w.schedule.pose_dropped(w.t),
                                           self.cfg, self.range_sensor)
        self._memo = {}

    def advance(self):
        """One control period, then publish what is due."""
        w = self.world
        dt = w.period_us * 1e-6
        port, stbd = self.vehicle.actuate(w.t_us, dt, self._state())
        for channel, received_us in self.vehicle.expired_overrides:
            w.truth.event(w.t_us, "rc_override_timeout", channel=channel, received_s=received_us * 1e-6)
        self.vehicle.expired_overrides.clear()
        w.advance(port, stbd)
        self.advances += 1
        self._measure()
        self._feed_camera()
        if self.clock.lockstep:
            self.clock.advanced()
        self.publish()

    def _feed_camera(self):
        if self.camera is not None:
            n, e, yaw = self.world.plant.pose
            self.camera.update(self.world.t_us * 1e-6, Pose(n, e, yaw))

    def build(self, msg_id: int) -> list:
        msgs = self._memo.get(msg_id)
        if msgs is None:
            msgs = telemetry.STREAMS[msg_id][0](self.snapshot)
            self._memo[msg_id] = msgs
        return msgs

    def publish(self):
        t = self.world.t_us
        self._flush_broadcast()
        for ep in self.endpoints:
            for mid in ep.schedule.due(t):
                for m in self.build(mid):
                    ep.send(m, t)
        for ep in self.endpoints:
            ep.flush(t)

    def _flush_broadcast(self):
        """What the vehicle has for every link (STATUSTEXT, MISSION_ITEM_REACHED, ...), now."""
        for item in self.vehicle.take_broadcast():
            msgs = telemetry.STREAMS[item][0](self.snapshot) if isinstance(item, int) else [item]
            for m in msgs:
                for ep in self.endpoints:
                    ep.send(m, self.world.t_us)

    # --- input --------------------------------------------------------------------------
    def _register(self):
        want = {}
        for ep in self.endpoints:
            for fd in ep.transport.fds():
                if fd >= 0:
                    want[fd] = ep
        for fd in list(self._registered):
            if fd not in want:
                try:
                    self.selector.unregister(fd)
                except (KeyError, ValueError, OSError):
                    pass
                del self._registered[fd]
        for fd, ep in want.items():
            if fd not in self._registered:
                self.selector.register(fd, selectors.EVENT_READ, ep)
                self._registered[fd] = ep

    def poll(self, timeout: float):
        self._register()
        ready = self.selector.select(timeout) if self._registered else (time.sleep(timeout) or [])
        seen = set()
        for key, _ in ready:
            ep = key.data
            if id(ep) in seen:
                continue
            seen.add(id(ep))
            msgs = ep.receive()
            if ep.transport.new_client:
                ep.transport.new_client = False
                for m in telemetry.heartbeat(self.snapshot):
                    ep.send(m, self.world.t_us)
                ep.flush(self.world.t_us)
            for msg in msgs:
                if ep.in_impair.active and msg.get_type() != "BAD_DATA":
                    if not ep.in_impair.offer(msg, self.world.t_us):
                        continue                             # lost on the way in
                    for due in ep.in_impair.due(self.world.t_us):
                        self._dispatch(ep, due, lockstep_advance=False)
                    if self.clock.lockstep and msg.get_type() in THRUSTER_COMMANDS:
                        self.clock.commanded()
                        self.advance()                       # a delayed command still moves time
                    continue
                self._dispatch(ep, msg)
        for ep in self.endpoints:
            if ep.in_impair.active:
                for msg in ep.in_impair.due(self.world.t_us):
                    self._dispatch(ep, msg, lockstep_advance=False)

    def _dispatch(self, ep: Endpoint, msg, lockstep_advance: bool = True):
        try:
            replies = self.vehicle.handle(msg, self.world.t_us, ep)
        except Exception as exc:                         # noqa: BLE001 - never crash on input
            self.vehicle.bad("handler_error", f"{msg.get_type()}: {exc!r}")
            log.exception("handler error")
            replies = []
        # what the message changed (mode, arming, parameters) must show in what is built now:
        # the messages built earlier from this snapshot said the vehicle as it was
        self._memo = {}
        t = self.world.t_us
        for r in replies:
            if isinstance(r, int):
                for m in self.build(r):
                    ep.send(m, t)
            elif isinstance(r, tuple):
                for other in self.endpoints:
                    other.send(r[1], t)
            else:
                ep.send(r, t)
        self._flush_broadcast()
        ep.flush(t)
        for other in self.endpoints:
            if other is not ep:
                other.flush(t)
        if lockstep_advance and self.clock.lockstep and msg.get_type() in THRUSTER_COMMANDS \
                and getattr(msg, "target_system", 1) in (0, 1):
            self.clock.commanded()
            self.advance()

    # --- main loop ----------------------------------------------------------------------
    def _heartbeat_wall(self):
        """In lockstep, a heartbeat every wall-clock second keeps clients' link alive."""
        now = time.monotonic()
        if now - self._last_hb_wall >= 1.0:
            self._last_hb_wall = now
            for ep in self.endpoints:
                for m in telemetry.heartbeat(self.snapshot):
                    ep.send(m, self.world.t_us)
                ep.flush(self.world.t_us)

    def _periodic_truth(self):
        now = time.monotonic()
        if self.truth_path and now - self._last_truth_wall >= self.truth_every_s:
            self._last_truth_wall = now
            self.write_truth()

    def finished(self) -> bool:
        return self.stopping or (self.duration_us is not None and self.world.t_us >= self.duration_us)

    def run(self):
        """Run until `stop()` (or a signal handler sets `stopping`) or the duration is reached."""
        self.publish()
        while not self.finished():
            if self.clock.lockstep:
                self._heartbeat_wall()
                self.poll(min(self.clock.wait_s(), 0.2))
                due = self.clock.periods_due()
                t_end = time.monotonic() + 0.02
                while due > 0 and not self.finished():      # nobody steps it: the clock does
                    self.advance()
                    due -= 1
                    if time.monotonic() > t_end:
                        break
            else:
                due = self.clock.periods_due(self.world.t_us)
                t_end = time.monotonic() + 0.02
                while due > 0 and not self.finished():
                    self.advance()
                    due -= 1
                    if time.monotonic() > t_end:
                        break
                self.poll(min(self.clock.wait_s(self.world.t_us), 0.1) if due <= 0 else 0.0)
            self._periodic_truth()

    def stop(self):
        self.stopping = True

    def counters(self) -> dict:
        c = dict(self.vehicle.counters)
        c["packets_lost_out"] = sum(ep.out_impair.dropped for ep in self.endpoints)
        c["packets_lost_in"] = sum(ep.in_impair.dropped for ep in self.endpoints)
        c["bad_input_total"] = sum(self.vehicle.counters[k] for k in
                                   ("malformed", "bad_signature", "unknown_message", "invalid_field",
                                    "param_refused", "handler_error"))
        return c

    def write_truth(self):
        if self.truth_path is None:
            return
        self.world.truth.counters = self.counters()
        try:
            self.world.truth.write(self.truth_path)
        except OSError as exc:
            log.error("cannot write truth file %s: %s", self.truth_path, exc)

    def close(self):
        for ep in self.endpoints:
            try:
                ep.close()
            except OSError:
                pass
        self.selector.close()
