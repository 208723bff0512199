"""The excitation program: standard manoeuvres flown open-loop inside a geofence.

    program = ExcitationProgram(config, vessel, fence)
    command, status = program.step(t, pose, target, obstacles)    # the Pilot's call shape

The daemon builds it instead of the Pilot when a mission has an `excitation:` section. Each
manoeuvre (acceleration/stopping run, turning circle, 10/10 zig-zag, pivot turn) is flown from
rest at a fixed propeller command, in this order of phases:

- `return`: a model-free heading controller drives back to the start point;
- `align`: turn on the spot to the manoeuvre's heading (the longest free run in the fence);
- `settle`: all stop until the boat is at rest;
- `execute`: the open-loop commands of the manoeuvre (a zig-zag switches on heading only);
- `coast`: all stop until at rest again (the stopping run).

All-stop rules: within `fence_margin_m` of the fence an executing manoeuvre is cut short (it
coasts); outside the fence, after the last manoeuvre, and after any failsafe (the daemon calls
`resume()` when poses come back) the command is zero for good (`on_failsafe: next` abandons
only the current manoeuvre). The target and obstacles are ignored. Pure: no I/O, no clock.

Commands are normalised propeller commands in [-1, 1] (the thruster curve gives the newtons);
`Status.mode` is `identify:<index>:<label>:<phase>`, so the decision log names each sample's
manoeuvre.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Optional, Sequence

from ..core.model import wrap_angle
from ..core.types import Pose, Status, ThrustCommand
from ..core.vessel import Vessel

KINDS = ("run", "turn", "zigzag", "pivot")
DIRECTIONS = ("port", "starboard")


@dataclass(frozen=True)
class Manoeuvre:
    """One manoeuvre from rest. `thrust` is the mean command of the two propellers, and
    `differential` half their difference (port - starboard when turning to starboard)."""

    kind: str
    thrust: float
    differential: float = 0.0
    direction: str = "starboard"          # turn, pivot: where the bow goes; zigzag: first way
    duration_s: float = 10.0              # run, turn, pivot; zig-zag: time limit
    lead_in_s: float = 0.0                # zig-zag: straight run before the first switch
    angle_rad: float = math.radians(10.0)  # zig-zag: heading excursion that flips the turn
    switches: int = 6                     # zig-zag: number of flips
    heading_rad: Optional[float] = None   # start heading (default: longest free run)

    @property
    def label(self) -> str:
        pct = f"{round(100 * self.thrust):+d}"
        if self.kind == "run":
            return f"run{pct}"
        if self.kind == "zigzag":
            return f"zigzag{round(math.degrees(self.angle_rad))}{pct}"
        return f"{self.kind}_{self.direction}{pct}"


@dataclass(frozen=True)
class ExcitationConfig:
    manoeuvres: tuple[Manoeuvre, ...]
    start: Optional[tuple[float, float]] = None   # (north, east); default: the fence's centroid
    fence_margin_m: float = 3.0            # cut a manoeuvre short this close to the fence
    arrive_radius_m: float = 1.0           # `return` ends this close to the start
    return_thrust: float = 0.3             # command while returning
    turn_thrust: float = 0.3               # differential command for aligning / steering
    align_tolerance_rad: float = math.radians(8.0)
    realign_rad: float = math.radians(30.0)  # settling drifted this far: align again
    rest_speed_mps: float = 0.03           # at rest: speed changing less than this per second
    rest_yaw_rate_rad_s: float = 0.03
    min_rest_s: float = 1.0
    max_settle_s: float = 4.0
    max_coast_s: float = 30.0
    max_return_s: float = 180.0
    on_failsafe: str = "stop"              # or "next": abandon the manoeuvre, go on
    velocity_window_s: float = 0.5         # pose history used for the speed estimate


def centroid(poly: Sequence[tuple[float, float]]) -> tuple[float, float]:
    """Area centroid of a simple polygon (vertex mean if degenerate)."""
    a = cn = ce = 0.0
    pts = list(poly)
    for (n1, e1), (n2, e2) in zip(pts, pts[1:] + pts[:1]):
        cross = n1 * e2 - n2 * e1
        a += cross
        cn += (n1 + n2) * cross
        ce += (e1 + e2) * cross
    if abs(a) < 1e-12:
        return sum(p[0] for p in pts) / len(pts), sum(p[1] for p in pts) / len(pts)
    return cn / (3.0 * a), ce / (3.0 * a)


def inside(poly: Sequence[tuple[float, float]], n: float, e: float) -> bool:
    """Point in polygon (even-odd rule)."""
    res = False
    pts = list(poly)
    for (n1, e1), (n2, e2) in zip(pts, pts[1:] + pts[:1]):
        if (e1 > e) != (e2 > e) and n < n1 + (e - e1) * (n2 - n1) / (e2 - e1):
            res = not res
    return res


def distance_to_edges(poly: Sequence[tuple[float, float]], n: float, e: float) -> float:
    """Distance from a point to the polygon's boundary."""
    best = math.inf
    pts = list(poly)
    for (n1, e1), (n2, e2) in zip(pts, pts[1:] + pts[:1]):
        dn, de = n2 - n1, e2 - e1
        L = dn * dn + de * de
        s = 0.0 if L == 0.0 else min(max(((n - n1) * dn + (e - e1) * de) / L, 0.0), 1.0)
        best = min(best, math.hypot(n - n1 - s * dn, e - e1 - s * de))
    return best


def free_run(poly: Sequence[tuple[float, float]], n: float, e: float, heading: float) -> float:
    """Distance from (n, e) along `heading` to the fence (0 if outside)."""
    if not inside(poly, n, e):
        return 0.0
    c, s = math.cos(heading), math.sin(heading)
    best = math.inf
    pts = list(poly)
    for (n1, e1), (n2, e2) in zip(pts, pts[1:] + pts[:1]):
        # n + r c = n1 + u (n2 - n1), e + r s = e1 + u (e2 - e1)
        dn, de = n2 - n1, e2 - e1
        det = -c * de + s * dn
        if abs(det) < 1e-12:
            continue
        qn, qe = n1 - n, e1 - e
        r = (-qn * de + qe * dn) / det
        u = (c * qe - s * qn) / det
        if r >= 0.0 and -1e-9 <= u <= 1.0 + 1e-9:
            best = min(best, r)
    return best


def best_heading(poly: Sequence[tuple[float, float]], n: float, e: float, steps: int = 72) -> float:
    """The heading with the longest free run from (n, e), on a 5 degree grid."""
    return max((2.0 * math.pi * k / steps for k in range(steps)),
               key=lambda h: (round(free_run(poly, n, e, h), 6), -h))


def propeller_commands(m: Manoeuvre, turn_sign: float) -> tuple[float, float]:
    """(port, starboard) commands of a manoeuvre; turn_sign +1 turns the bow to starboard."""
    if m.kind == "run":
        return m.thrust, m.thrust
    return m.thrust + turn_sign * m.differential, m.thrust - turn_sign * m.differential


class _Velocity:
    """Ground velocity and yaw rate by a least-squares line through the last poses."""

    def __init__(self, window_s: float):
        self.window_s = window_s
        self.hist: deque = deque()
        self._yaw_unwrapped: Optional[float] = None

    def reset(self):
        self.hist.clear()
        self._yaw_unwrapped = None

    def add(self, t: float, pose: Pose):
        if self._yaw_unwrapped is None:
            self._yaw_unwrapped = pose.yaw
        else:
            self._yaw_unwrapped += wrap_angle(pose.yaw - self._yaw_unwrapped)
        self.hist.append((t, pose.north, pose.east, self._yaw_unwrapped))
        while self.hist and self.hist[0][0] < t - self.window_s:
            self.hist.popleft()

    @property
    def yaw(self) -> float:
        """The last heading, unwrapped (continuous across +-pi)."""
        return self._yaw_unwrapped if self._yaw_unwrapped is not None else 0.0

    @property
    def span_s(self) -> float:
        return self.hist[-1][0] - self.hist[0][0] if len(self.hist) > 1 else 0.0

    def rates(self) -> tuple[float, float, float]:
        """(vn, ve, yaw rate); zeros until two poses are known."""
        h = self.hist
        if len(h) < 2 or self.span_s <= 0.0:
            return 0.0, 0.0, 0.0
        k = len(h)
        tm = sum(r[0] for r in h) / k
        stt = sum((r[0] - tm) ** 2 for r in h)
        out = []
        for j in (1, 2, 3):
            xm = sum(r[j] for r in h) / k
            out.append(sum((r[0] - tm) * (r[j] - xm) for r in h) / stt)
        return out[0], out[1], out[2]


@dataclass
class _Progress:
    index: int = 0
    phase: str = "return"
    phase_t0: float = 0.0
    heading: float = 0.0                 # of the current manoeuvre
    turn_sign: float = 1.0               # zig-zag: current turn (+1 to starboard)
    flips: int = 0
    vhist: deque = field(default_factory=deque)      # (t, vn, ve) of the last second
    aligns: int = 0
    log: list = field(default_factory=list)   # (t, event) for tests and the report


class ExcitationProgram:
    """Open-loop manoeuvres with the Pilot's `step` signature (see the module docstring)."""

    def __init__(self, config: ExcitationConfig, vessel: Vessel,
                 fence: Sequence[tuple[float, float]], max_command: float = 1.0):
        if len(fence) < 3:
            raise ValueError("an excitation program needs a geofence polygon")
        if not config.manoeuvres:
            raise ValueError("an excitation program needs at least one manoeuvre")
        self.config, self.vessel = config, vessel
        self.fence = tuple((float(n), float(e)) for n, e in fence)
        self.start = config.start if config.start is not None else centroid(self.fence)
        if not inside(self.fence, *self.start):
            raise ValueError(f"the start point {self.start} is outside the geofence")
        self.max_command = max_command
        self.has_reverse = vessel.max_reverse_n > 0.0
        self.vel = _Velocity(config.velocity_window_s)
        self.p = _Progress()
        self._t: Optional[float] = None
        self._last: Optional[tuple[ThrustCommand, Status]] = None
        self.stopped: Optional[str] = None       # why the program ended, once it has
        self._news: list[str] = []               # for the operator (the daemon's STATUSTEXT)
        self.started = False                     # has flown a step (resume() then ends it)

    # --- the Pilot's interface ------------------------------------------------------------
    def step(self, t: float, pose: Pose, target=None, obstacles=()) -> tuple[ThrustCommand, Status]:
        for v in (t, pose.north, pose.east, pose.yaw):
            if not math.isfinite(v):
                raise ValueError(f"non-finite input {t}, {pose}")
        if self._t is not None and t <= self._t:
            if self._last is not None and t == self._t:
                return self._last
            raise ValueError(f"time went backwards: {t} after {self._t}")
        if self._t is None:
            self.p.phase_t0 = t
        self._t = t
        self.started = True
        self.vel.add(t, pose)
        port, stbd = self._decide(t, pose)
        self._last = self._command(t, pose, port, stbd)
        return self._last

    def resume(self, why: str = "failsafe"):
        """After a failsafe gap or an operator's takeover (the daemon's call): all stop for
        good, or skip to the next manoeuvre with `on_failsafe: next`."""
        self.vel.reset()
        self._t = None
        self._last = None
        self.started = False
        if self.stopped is not None:
            return
        if self.config.on_failsafe == "next":
            if self.p.phase in ("settle", "execute", "align"):
                self._event(None, f"abandoned after a {why}")
                self._advance_manoeuvre(None)
        else:
            self._stop(None, why)

    def announcements(self) -> list[str]:
        """What happened since the last call, for the operator (each <= 50 characters)."""
        out, self._news = self._news, []
        return out

    @property
    def done(self) -> bool:
        return self.stopped is not None

    @property
    def events(self) -> list:
        return self.p.log

    @property
    def manoeuvre(self) -> Optional[Manoeuvre]:
        ms = self.config.manoeuvres
        return ms[self.p.index] if self.p.index < len(ms) else None

    # --- phases ---------------------------------------------------------------------------
    def _decide(self, t: float, pose: Pose) -> tuple[float, float]:
        """The command of the current phase; a phase entered at this step commands at once."""
        for _ in range(6):
            key = (self.p.index, self.p.phase)
            out = self._phase_command(t, pose)
            if (self.p.index, self.p.phase) == key or self.stopped is not None:
                return out
        return out

    def _phase_command(self, t: float, pose: Pose) -> tuple[float, float]:
        if self.stopped is not None:
            return 0.0, 0.0
        if not inside(self.fence, pose.north, pose.east):
            self._stop(t, "outside the geofence")
            return 0.0, 0.0
        p, c = self.p, self.config
        m = self.manoeuvre
        elapsed = t - p.phase_t0
        if p.phase == "return":
            dn, de = self.start[0] - pose.north, self.start[1] - pose.east
            if math.hypot(dn, de) <= c.arrive_radius_m:
                p.heading = m.heading_rad if m.heading_rad is not None else best_heading(self.fence, *self.start)
                p.aligns = 0
                return self._enter(t, "align")
            if elapsed > c.max_return_s:
                self._stop(t, "could not return to the start point")
                return 0.0, 0.0
            return self._steer(pose, math.atan2(de, dn), c.return_thrust)
        if p.phase == "align":
            err = wrap_angle(p.heading - pose.yaw)
            if abs(err) <= c.align_tolerance_rad and abs(self.vel.rates()[2]) < 2.0 * c.rest_yaw_rate_rad_s:
                p.aligns += 1
                return self._enter(t, "settle")
            if elapsed > 60.0:
                self._stop(t, "could not turn to the manoeuvre heading")
                return 0.0, 0.0
            return self._steer(pose, p.heading, 0.0)
        if p.phase == "settle":
            if abs(wrap_angle(p.heading - pose.yaw)) > c.realign_rad and p.aligns < 3:
                return self._enter(t, "align")
            if self._at_rest(t) or elapsed > c.max_settle_s:
                return self._execute(t, pose)
            return 0.0, 0.0
        if p.phase == "execute":
            if distance_to_edges(self.fence, pose.north, pose.east) < c.fence_margin_m:
                self._event(t, "cut short at the fence margin")
                return self._enter(t, "coast")
            if elapsed >= m.duration_s:
                return self._enter(t, "coast")
            if m.kind == "zigzag":
                if elapsed < m.lead_in_s:
                    return self._clip(m.thrust, m.thrust)
                dev = self.vel.yaw - p.heading       # unwrapped: a full turn is not 0
                if abs(dev) > 4.0 * m.angle_rad:
                    self._event(t, "zig-zag overshoot: the differential does not check the yaw")
                    return self._enter(t, "coast")
                if p.turn_sign * dev >= m.angle_rad:
                    p.turn_sign = -p.turn_sign
                    p.flips += 1
                    if p.flips >= m.switches + 1:
                        return self._enter(t, "coast")
            return self._clip(*propeller_commands(m, p.turn_sign))
        if p.phase == "coast":
            if (elapsed >= c.min_rest_s and self._at_rest(t)) or elapsed > c.max_coast_s:
                self._advance_manoeuvre(t)
            return 0.0, 0.0
        return 0.0, 0.0

    def _execute(self, t, pose):
        p, m = self.p, self.manoeuvre
        p.turn_sign = 1.0 if m.direction == "starboard" else -1.0
        p.flips = 0
        p.heading = self.vel.yaw                 # the zig-zag's base course (unwrapped)
        self._news.append(f"USV identify {p.index + 1}/{len(self.config.manoeuvres)}: {m.label}"[:50])
        return self._enter(t, "execute")

    def _advance_manoeuvre(self, t: Optional[float]):
        self.p.index += 1
        if self.p.index >= len(self.config.manoeuvres):
            self._stop(t, "complete")
            return
        self._enter(t, "return")

    def _enter(self, t: Optional[float], phase: str) -> tuple[float, float]:
        p = self.p
        p.phase = phase
        p.phase_t0 = t if t is not None else (self._t or 0.0)
        p.vhist.clear()
        self._event(t, phase)
        return 0.0, 0.0

    def _stop(self, t: Optional[float], why: str):
        if self.stopped is None:
            self.stopped = why
            self.p.phase = "done" if why == "complete" else "stopped"
            self._event(t, f"all stop: {why}")
            self._news.append(f"USV identify: all stop: {why}"[:50])

    def _event(self, t: Optional[float], what: str):
        m = self.manoeuvre
        self.p.log.append((t, self.p.index, m.label if m else "", what))
        if what.startswith(("cut short", "zig-zag overshoot", "abandoned")):
            self._news.append(f"USV identify: {what}"[:50])

    # --- helpers --------------------------------------------------------------------------
    def _at_rest(self, t: float) -> bool:
        """At rest: yaw rate below its threshold and the ground velocity (which a current
        keeps from reaching zero) changed by less than `rest_speed_mps` over the last second."""
        c, p = self.config, self.p
        if self.vel.span_s < 0.8 * c.velocity_window_s:
            return False
        vn, ve, w = self.vel.rates()
        h = p.vhist
        h.append((t, vn, ve))
        while len(h) > 1 and h[1][0] <= t - 1.0:
            h.popleft()
        if abs(w) >= c.rest_yaw_rate_rad_s or t - h[0][0] < 0.9:
            return False
        return math.hypot(vn - h[0][1], ve - h[0][2]) < c.rest_speed_mps

    def _steer(self, pose: Pose, heading: float, forward: float) -> tuple[float, float]:
        """Model-free steering to a heading: proportional on the heading error, damped by the
        yaw rate; forward thrust fades when the bow points away."""
        c = self.config
        err = wrap_angle(heading - pose.yaw)
        _, _, w = self.vel.rates()
        turn = c.turn_thrust * max(-1.0, min(1.0, err / math.radians(45.0) - 0.5 * w))
        fwd = forward * max(0.0, math.cos(err)) ** 2
        if not self.has_reverse:
            # forward-only: turn with the outer propeller alone
            return self._clip(fwd + max(turn, 0.0) * 2.0, fwd + max(-turn, 0.0) * 2.0)
        return self._clip(fwd + turn, fwd - turn)

    def _clip(self, port: float, stbd: float) -> tuple[float, float]:
        lo = -self.max_command if self.has_reverse else 0.0
        return (min(max(port, lo), self.max_command), min(max(stbd, lo), self.max_command))

    def _command(self, t: float, pose: Pose, port: float, stbd: float) -> tuple[ThrustCommand, Status]:
        v = self.vessel
        fp, fs = v.thrusters.force(port), v.thrusters.force(stbd)
        # the command that gives fp on this curve (equals `port` unless the curve is clipped)
        cmd = ThrustCommand(fp, fs, v.thrusters.command(fp), v.thrusters.command(fs))
        m = self.manoeuvre
        phase = self.p.phase
        mode = f"identify:{self.p.index}:{m.label}:{phase}" if (m is not None and self.stopped is None) \
            else f"identify:{phase}"
        vn, ve, w = self.vel.rates()
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        status = Status(t=t, mode=mode, obstacle_id=None,
                        direction=None, desired_vn=0.0, desired_ve=0.0, surge_force_n=fp + fs,
                        yaw_moment_nm=(fp - fs) * v.separation_m / 2.0, s1=0.0, s2=0.0,
                        saturated=False, distance_to_target_m=math.nan, switched=False,
                        estimate=(pose.north, pose.east, pose.yaw, vn * c + ve * s, -vn * s + ve * c, w))
        return cmd, status
