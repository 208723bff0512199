"""The scene families of a campaign and their parameter ranges (docs/campaign.md).

Every family lays its scene out in a *course frame*: the start at the origin, the target on the
x axis at distance D, y to the right; the generator then turns the whole scene to a random
bearing. Lengths are in units of the vessel profile's scale L (1 m for the paper's USV, 4 m for
the workboat); speeds in units of the profile's speed cap V. Obstacles never move faster than
V/2 (the paper's Remark 7 assumes obstacles slower than the vessel).

| family | what | ranges |
|---|---|---|
| clutter | 3-10 static ellipses, one near the line | D 8-16 L; a 0.3-2 L; b/a 0.3-1; one centre within a/2 of the line |
| crossing | 1-4 obstacles crossing the path, straight or turning, some spinning, plus 0-3 static | speed 0.1-0.5 V; crossing angle 45-135 deg; course rate 0.02-0.1 rad/s (40 %); spin 0.05-0.3 rad/s (30 %) |
| passage | a wall of 2 or 3 elongated ellipses across the line | gaps 0.3-4 beams between the real ellipses; wall at 0.35-0.65 D |
| moving_target | a target at constant velocity, on a course or along waypoints, among 2-6 obstacles | target speed 0.05-0.3 V; hold 0-10 s; obstacles static or up to 0.2 V |
| realistic | hull-judged profile, hull inflation, pose noise, model error, propeller lag, current | noise 0.5-1.5 x the profile's; model 0.85-1.15; lag 0.02-0.15 s (x2 workboat); current up to the profile's |
| degenerate | symmetric tie, target at a boundary, heading away, start near an obstacle, obstacle on the line, U-shaped trap | see each builder |

A builder, called with the scene's generator and its number within the family, returns a `Layout` (course-frame obstacles, target motion, start heading) or raises
`Redraw` when its own draw is unusable; the generator checks feasibility and redraws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .vessels import PROFILES, VesselProfile


class Redraw(Exception):
    """This draw cannot make a valid scene; draw again."""


@dataclass
class Ob:
    """An ellipse in the course frame: centre (x, y), semi-axes, orientation from +x toward +y,
    velocity, spin (orientation rate) and course rate (rate the velocity turns)."""

    x: float
    y: float
    a: float
    b: float
    phi: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    spin: float = 0.0
    course_rate: float = 0.0

    @property
    def speed(self) -> float:
        return math.hypot(self.vx, self.vy)


@dataclass
class TargetPlan:
    """Target motion in the course frame."""

    x: float
    y: float
    hold_s: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    waypoints: list = field(default_factory=list)     # [(x, y), ...]
    speed: float = 0.0
    form: str = "static"                              # static | velocity | course | waypoints


@dataclass
class Layout:
    family: str
    kind: str
    profile: VesselProfile
    distance: float
    start_heading: float                 # course-frame yaw of the start (rad)
    target: TargetPlan
    obstacles: list
    realistic: dict = field(default_factory=dict)     # plant/noise settings (realistic family)
    params: dict = field(default_factory=dict)        # what was drawn, for the manifest
    target_margin: Optional[float] = None             # feasibility margin for the target (m)
    start_margin: Optional[float] = None


def _ellipse(rng, L: float, a_range=(0.3, 2.0), aspect=(0.3, 1.0)) -> tuple[float, float, float]:
    a = rng.uniform(*a_range) * L
    b = a * rng.uniform(*aspect)
    return a, b, rng.uniform(0.0, math.pi)


def _static(rng, L, D, spread=0.35, a_range=(0.3, 2.0)) -> Ob:
    a, b, phi = _ellipse(rng, L, a_range)
    return Ob(rng.uniform(0.0, 1.0) * D, rng.uniform(-spread, spread) * D, a, b, phi)


def _near_line(rng, L, D, a_range=(0.3, 2.0)) -> Ob:
    a, b, phi = _ellipse(rng, L, a_range)
    return Ob(rng.uniform(0.25, 0.75) * D, rng.uniform(-0.5, 0.5) * a, a, b, phi)


def _profile(rng, names=("paper_point", "paper_hull", "workboat"), weights=(0.35, 0.35, 0.3)) -> VesselProfile:
    return PROFILES[names[int(rng.choice(len(names), p=np.array(weights) / sum(weights)))]]


def _distance(rng, L) -> float:
    return rng.uniform(8.0, 16.0) * L


def _heading(rng, spread_deg: float) -> float:
    return math.radians(rng.uniform(-spread_deg, spread_deg))


# --- families -------------------------------------------------------------------------------
def clutter(rng, k: int = 0) -> Layout:
    p = _profile(rng)
    L, D = p.scale_m, _distance(rng, p.scale_m)
    n = int(rng.integers(3, 11))
    obs = [_near_line(rng, L, D)] + [_static(rng, L, D) for _ in range(n - 1)]
    return Layout("clutter", "static", p, D, _heading(rng, 90), TargetPlan(D, 0.0), obs,
                  params={"n_obstacles": n})


def _crosser(rng, p: VesselProfile, D: float, turning: bool, spinning: bool,
             speed_range=(0.1, 0.5)) -> Ob:
    L, V = p.scale_m, p.speed_cap_mps
    a, b, _ = _ellipse(rng, L, (0.4, 1.5), (0.3, 0.8))
    speed = rng.uniform(*speed_range) * V
    side = 1.0 if rng.random() < 0.5 else -1.0
    psi = side * math.radians(rng.uniform(45.0, 135.0))     # course at the crossing
    xc = rng.uniform(0.2, 0.8) * D
    tc = xc / (0.6 * V) * rng.uniform(0.6, 1.4)               # when it reaches the line
    vx, vy = speed * math.cos(psi), speed * math.sin(psi)
    rate = (1.0 if rng.random() < 0.5 else -1.0) * rng.uniform(0.02, 0.1) if turning else 0.0
    spin = (1.0 if rng.random() < 0.5 else -1.0) * rng.uniform(0.05, 0.3) if spinning else 0.0
    at_line = Ob(xc, 0.0, a, b, psi, vx, vy, spin if spinning else rate, rate)
    return _rewind(at_line, tc)


def _rewind(ob: Ob, t: float) -> Ob:
    """The obstacle `t` seconds earlier on its path (straight or on its arc)."""
    if ob.course_rate == 0.0:
        return Ob(ob.x - ob.vx * t, ob.y - ob.vy * t, ob.a, ob.b, ob.phi - ob.spin * t,
                  ob.vx, ob.vy, ob.spin, 0.0)
    w, tt = ob.course_rate, -t
    c, s = math.cos(w * tt), math.sin(w * tt)
    dx = (ob.vx * s + ob.vy * (c - 1.0)) / w
    dy = (ob.vx * (1.0 - c) + ob.vy * s) / w
    return Ob(ob.x + dx, ob.y + dy, ob.a, ob.b, ob.phi + ob.spin * tt,
              ob.vx * c - ob.vy * s, ob.vx * s + ob.vy * c, ob.spin, w)


def crossing(rng, k: int = 0) -> Layout:
    p = _profile(rng)
    L, D = p.scale_m, _distance(rng, p.scale_m)
    n = int(rng.integers(1, 5))
    kinds = []
    obs = []
    for _ in range(n):
        turning = rng.random() < 0.4
        spinning = not turning and rng.random() < 0.5
        kinds.append("turning" if turning else "spinning" if spinning else "straight")
        obs.append(_crosser(rng, p, D, turning, spinning))
    obs += [_static(rng, L, D, a_range=(0.3, 1.5)) for _ in range(int(rng.integers(0, 4)))]
    return Layout("crossing", "+".join(sorted(set(kinds))), p, D, _heading(rng, 60), TargetPlan(D, 0.0), obs,
                  params={"n_moving": n, "motions": kinds})


def passage(rng, k: int = 0) -> Layout:
    p = _profile(rng)
    L, D = p.scale_m, _distance(rng, p.scale_m)
    beam = p.beam_m()
    n = int(rng.integers(2, 4))
    xw = rng.uniform(0.35, 0.65) * D
    gaps = [rng.uniform(0.3, 4.0) * beam for _ in range(n - 1)]
    sizes = []
    for _ in range(n):
        a = rng.uniform(1.0, 2.5) * L
        b = rng.uniform(0.25, 0.6) * L
        phi = math.pi / 2 + math.radians(rng.uniform(-15.0, 15.0))
        sizes.append((a, b, phi))
    # extents along the wall (y) of each ellipse: sqrt(a^2 sin^2 phi + b^2 cos^2 phi)
    ext = [math.sqrt((a * math.sin(ph)) ** 2 + (b * math.cos(ph)) ** 2) for a, b, ph in sizes]
    obs = [Ob(xw + rng.uniform(-0.2, 0.2) * L, 0.0, *sizes[0])]
    for i in range(1, n):
        ob = Ob(xw + rng.uniform(-0.2, 0.2) * L, obs[-1].y + ext[i - 1] + gaps[i - 1] + ext[i], *sizes[i])
        for _ in range(4):                            # slide along the wall to the drawn gap
            ob.y += gaps[i - 1] - _boundary_gap(obs[-1], ob)
        obs.append(ob)
    true_gaps = [_boundary_gap(obs[i], obs[i + 1]) for i in range(n - 1)]
    k = int(rng.integers(0, n - 1))                   # which gap sits on the line
    gap_centre = obs[k].y + ext[k] + true_gaps[k] / 2.0
    shift = -gap_centre + rng.uniform(-0.5, 0.5) * L
    for ob in obs:
        ob.y += shift
    closed = [g < 2.0 * p.inflation_m() for g in true_gaps]
    return Layout("passage", f"{n}_ellipses", p, D, _heading(rng, 60), TargetPlan(D, 0.0), obs,
                  params={"gaps_m": [round(g, 4) for g in true_gaps], "gaps_beams": [round(g / beam, 3) for g in true_gaps],
                          "closed_by_inflation": closed})


def _boundary_gap(o1: Ob, o2: Ob, samples: int = 360) -> float:
    """Shortest distance between the boundaries of two ellipses (negative if they overlap:
    the deepest boundary point of the first inside the second)."""
    from ..core.geometry import signed_distance
    from ..core.types import EllipseObstacle

    e2 = EllipseObstacle(0, o2.x, o2.y, o2.a, o2.b, o2.phi)
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    c, s = math.cos(o1.phi), math.sin(o1.phi)
    px = o1.x + o1.a * np.cos(th) * c - o1.b * np.sin(th) * s
    py = o1.y + o1.a * np.cos(th) * s + o1.b * np.sin(th) * c
    return min(signed_distance(e2, float(x), float(y)) for x, y in zip(px, py))


def moving_target(rng, k: int = 0) -> Layout:
    p = _profile(rng)
    L, D, V = p.scale_m, _distance(rng, p.scale_m), p.speed_cap_mps
    form = str(rng.choice(["velocity", "course", "waypoints"]))
    speed = rng.uniform(0.05, 0.3) * V
    hold = float(rng.uniform(0.0, 10.0))
    tgt = TargetPlan(D, 0.0, hold_s=hold, form=form, speed=speed)
    if form in ("velocity", "course"):
        course = rng.uniform(-math.pi, math.pi)
        tgt.vx, tgt.vy = speed * math.cos(course), speed * math.sin(course)
    else:
        pts, (x, y) = [], (D, 0.0)
        for _ in range(int(rng.integers(2, 5))):
            ang = rng.uniform(-math.pi, math.pi)
            leg = rng.uniform(2.0, 6.0) * L
            x, y = x + leg * math.cos(ang), y + leg * math.sin(ang)
            pts.append((x, y))
        tgt.waypoints = pts
    obs = [_near_line(rng, L, D, (0.3, 1.5))]
    for _ in range(int(rng.integers(1, 6))):
        ob = _static(rng, L, D, a_range=(0.3, 1.5))
        if rng.random() < 0.3:
            v, ang = rng.uniform(0.0, 0.2) * V, rng.uniform(-math.pi, math.pi)
            ob.vx, ob.vy = v * math.cos(ang), v * math.sin(ang)
        obs.append(ob)
    return Layout("moving_target", form, p, D, _heading(rng, 90), tgt, obs,
                  params={"target_speed_mps": round(speed, 4), "hold_s": round(hold, 3)})


def realistic(rng, k: int = 0) -> Layout:
    p = _profile(rng, ("paper_hull", "workboat"), (0.6, 0.4))
    L, D = p.scale_m, _distance(rng, p.scale_m)
    obs = [_near_line(rng, L, D, (0.3, 1.5))] + [_static(rng, L, D, a_range=(0.3, 1.5))
                                                   for _ in range(int(rng.integers(1, 6)))]
    obs += [_crosser(rng, p, D, turning=False, spinning=False, speed_range=(0.05, 0.3))
            for _ in range(int(rng.integers(0, 3)))]
    noise = rng.uniform(0.5, 1.5)
    current = rng.uniform(0.0, p.max_current_mps)
    cdir = rng.uniform(-math.pi, math.pi)
    lag = rng.uniform(0.02, 0.15) * (2.0 if p.name == "workboat" else 1.0)
    scale = {k: round(float(rng.uniform(0.85, 1.15)), 3) for k in ("m11", "m22", "m33", "d1", "d2", "d3")}
    real = {"position_noise_m": p.position_noise_m * noise, "heading_noise_deg": p.heading_noise_deg * noise,
            "current_x": current * math.cos(cdir), "current_y": current * math.sin(cdir),
            "lag_s": lag, "scale": scale}
    return Layout("realistic", p.name, p, D, _heading(rng, 90), TargetPlan(D, 0.0), obs, realistic=real,
                  params={"noise_factor": round(noise, 3), "current_mps": round(current, 4),
                          "lag_s": round(lag, 4), "model_scale": scale})


# --- degenerate arrangements ----------------------------------------------------------------
def _tie(rng, p, L, D):
    r = rng.uniform(0.8, 2.0) * L
    b = r * (1.0 if rng.random() < 0.5 else rng.uniform(0.4, 0.9))
    phi = 0.0 if rng.random() < 0.5 else math.pi / 2
    return 0.0, TargetPlan(D, 0.0), [Ob(0.5 * D, 0.0, r, b, phi)], {"semi_axes": [round(r, 3), round(b, 3)]}


def _target_at_boundary(rng, p, L, D):
    a, b, phi = _ellipse(rng, L, (0.8, 2.0), (0.4, 1.0))
    ob = Ob(0.7 * D, rng.uniform(-0.3, 0.3) * a, a, b, phi)
    # the target on the far side, just outside the inflated boundary, along a random ray
    ang = rng.uniform(-0.6 * math.pi, 0.6 * math.pi)
    gap = rng.uniform(0.01, 0.05) * L
    infl = p.inflation_m()
    t = _ray_exit(ob, ang, infl) + gap
    tx, ty = ob.x + t * math.cos(ang), ob.y + t * math.sin(ang)
    return _heading(rng, 45), TargetPlan(tx, ty), [ob], {"target_gap_m": round(gap, 4)}


def _ray_exit(ob: Ob, ang: float, infl: float) -> float:
    """Distance from the centre along direction `ang` to the boundary inflated by `infl`."""
    c, s = math.cos(ang - ob.phi), math.sin(ang - ob.phi)
    a, b = ob.a + infl, ob.b + infl
    return 1.0 / math.sqrt((c / a) ** 2 + (s / b) ** 2)


def _heading_away(rng, p, L, D):
    obs = [_near_line(rng, L, D)] + [_static(rng, L, D) for _ in range(int(rng.integers(1, 5)))]
    return math.pi + _heading(rng, 10), TargetPlan(D, 0.0), obs, {}


def _start_near(rng, p, L, D):
    a, b, phi = _ellipse(rng, L, (0.6, 2.0), (0.4, 1.0))
    ang = rng.uniform(-math.pi, math.pi)                # from the obstacle to the start
    gap = rng.uniform(0.02, 0.1) * L
    t = _ray_exit(Ob(0, 0, a, b, phi), ang, p.inflation_m()) + gap
    ob = Ob(-t * math.cos(ang), -t * math.sin(ang), a, b, phi)
    heading = ang + math.pi + _heading(rng, 60)        # roughly toward the obstacle
    extra = [_static(rng, L, D, a_range=(0.3, 1.2)) for _ in range(int(rng.integers(0, 3)))]
    return heading, TargetPlan(D, 0.0), [ob] + extra, {"start_gap_m": round(gap, 4)}


def _on_line(rng, p, L, D):
    a, b, phi = _ellipse(rng, L, (0.5, 2.0))
    obs = [Ob(rng.uniform(0.3, 0.7) * D, 0.0, a, b, phi)]
    obs += [_static(rng, L, D, a_range=(0.3, 1.2)) for _ in range(int(rng.integers(1, 4)))]
    return _heading(rng, 30), TargetPlan(D, 0.0), obs, {}


def _u_trap(rng, p, L, D):
    """Three ellipses forming a U that opens toward the start, the target behind its base."""
    width = rng.uniform(2.0, 4.0) * L                   # inside width of the pocket
    depth = rng.uniform(1.5, 3.5) * L                   # arm length
    t_w = rng.uniform(0.25, 0.5) * L                     # wall half-thickness
    xb = rng.uniform(0.55, 0.75) * D                    # the base
    base = Ob(xb, 0.0, width / 2 + 2 * t_w, t_w, math.pi / 2)
    arms = [Ob(xb - depth / 2, side * (width / 2 + t_w), depth / 2 + t_w, t_w, 0.0) for side in (-1.0, 1.0)]
    if xb - depth - 3.0 * L < 0.0:
        raise Redraw("the U reaches the start")
    return _heading(rng, 20), TargetPlan(D, rng.uniform(-0.3, 0.3) * width), [base] + arms, \
        {"pocket_width_m": round(width, 3), "pocket_depth_m": round(depth, 3)}


DEGENERATE = {"symmetric_tie": _tie, "target_at_boundary": _target_at_boundary,
              "heading_away": _heading_away, "start_near": _start_near, "on_line": _on_line,
              "u_trap": _u_trap}


def degenerate(rng, k: int = 0) -> Layout:
    """The k-th degenerate scene: the arrangements in turn."""
    kind = list(DEGENERATE)[k % len(DEGENERATE)]
    p = _profile(rng)
    L, D = p.scale_m, _distance(rng, p.scale_m)
    heading, target, obs, params = DEGENERATE[kind](rng, p, L, D)
    lay = Layout("degenerate", kind, p, D, heading, target, obs, params=params)
    if kind == "target_at_boundary":
        lay.target_margin = 0.0
    if kind == "start_near":
        lay.start_margin = 0.0
    return lay


#: family -> builder(rng, k), k the scene's number within its family
FAMILIES: dict[str, Callable[[np.random.Generator, int], Layout]] = {
    "clutter": clutter, "crossing": crossing, "passage": passage,
    "moving_target": moving_target, "realistic": realistic, "degenerate": degenerate,
}
