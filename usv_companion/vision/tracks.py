"""Tracks across frames: ids by gated nearest neighbour, velocities and turn rates by small
constant-velocity Kalman filters, expiry when a track has not been seen for a while."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..core.association import ROUND_AXIS_RATIO, greedy_gated_match, too_round_to_orient
from ..core.enclosing import wrap_half_turn
from ..core.types import EllipseObstacle, TargetState


@dataclass(frozen=True)
class TrackConfig:
    gate_m: float = 0.3                   # a detection further than this from a track starts a new one
    max_age_s: float = 1.0                # a track unseen this long is dropped
    min_hits: int = 1                     # detections before a track is reported
    accel_noise: float = 0.3              # m/s^2, process noise of the position filters
    position_noise_m: float = 0.004       # measurement noise
    turn_accel_noise: float = 0.5         # rad/s^2, process noise of the orientation filter
    orientation_noise_rad: float = 0.02
    size_smoothing: float = 0.3           # weight of a new semi-axis measurement (1 = no smoothing)
    round_ratio: float = ROUND_AXIS_RATIO  # b/a at or above this: orientation unobservable, turn rate 0


class Kalman1D:
    """Position and rate on one axis, constant-velocity model with white-acceleration noise."""

    def __init__(self, x: float, r: float, v0_var: float):
        self.x = np.array([x, 0.0])
        self.P = np.diag([r * r, v0_var])

    def predict(self, dt: float, q: float):
        if dt <= 0.0:
            return
        F = np.array([[1.0, dt], [0.0, 1.0]])
        Q = q * q * np.array([[dt ** 4 / 4.0, dt ** 3 / 2.0], [dt ** 3 / 2.0, dt * dt]])
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def update(self, innovation: float, r: float):
        S = self.P[0, 0] + r * r
        K = self.P[:, 0] / S
        self.x = self.x + K * innovation
        self.P = self.P - np.outer(K, self.P[0, :])

    def predicted(self, dt: float) -> float:
        return float(self.x[0] + self.x[1] * dt)



@dataclass(frozen=True)
class Detection:
    """One measured object: centre (m) and, for ellipses, semi-axes and orientation."""

    north: float
    east: float
    a: float = 0.0
    b: float = 0.0
    orientation: Optional[float] = None


class Track:
    """One object followed over frames."""

    def __init__(self, track_id: int, d: Detection, t: float, cfg: TrackConfig):
        self.id, self.cfg = track_id, cfg
        r = cfg.position_noise_m
        self.kn, self.ke = Kalman1D(d.north, r, 1.0), Kalman1D(d.east, r, 1.0)
        self.ko = Kalman1D(d.orientation or 0.0, cfg.orientation_noise_rad, 1.0)
        self.a, self.b = d.a, d.b
        self.t = t                      # time of the filter state
        self.last_seen = t
        self.hits = 1

    def _round(self) -> bool:
        return too_round_to_orient(self.a, self.b, self.cfg.round_ratio)

    def predict_to(self, t: float):
        dt = t - self.t
        if dt > 0:
            self.kn.predict(dt, self.cfg.accel_noise)
            self.ke.predict(dt, self.cfg.accel_noise)
            self.ko.predict(dt, self.cfg.turn_accel_noise)
            self.t = t

    def update(self, d: Detection, t: float):
        self.predict_to(t)
        r = self.cfg.position_noise_m
        self.kn.update(d.north - self.kn.x[0], r)
        self.ke.update(d.east - self.ke.x[0], r)
        k = self.cfg.size_smoothing
        self.a += k * (d.a - self.a)
        self.b += k * (d.b - self.b)
        if d.orientation is not None:
            if self._round():
                self.ko.x[:] = (d.orientation, 0.0)
            else:
                self.ko.update(wrap_half_turn(d.orientation - self.ko.x[0]), self.cfg.orientation_noise_rad)
                self.ko.x[0] = wrap_half_turn(self.ko.x[0])
        self.last_seen = t
        self.hits += 1

    def position_at(self, t: float) -> tuple[float, float]:
        dt = t - self.t
        return self.kn.predicted(dt), self.ke.predicted(dt)

    @property
    def velocity(self) -> tuple[float, float]:
        return float(self.kn.x[1]), float(self.ke.x[1])

    @property
    def turn_rate(self) -> float:
        return 0.0 if self._round() else float(self.ko.x[1])

    def obstacle(self, t: float) -> EllipseObstacle:
        """This track as an EllipseObstacle at time t (extrapolated from its last update)."""
        n, e = self.position_at(t)
        vn, ve = self.velocity
        o = wrap_half_turn(self.ko.predicted(t - self.t))
        return EllipseObstacle(self.id, n, e, self.a, self.b, o, vn, ve, self.turn_rate)

    def target(self, t: float) -> TargetState:
        n, e = self.position_at(t)
        vn, ve = self.velocity
        return TargetState(n, e, vn, ve)


class TrackSet:
    """Tracks of one kind of object; `update` associates detections, spawns and expires tracks."""

    def __init__(self, cfg: TrackConfig = TrackConfig(), first_id: int = 1):
        self.cfg = cfg
        self.tracks: list[Track] = []
        self._ids = itertools.count(first_id)

    def update(self, t: float, detections: Sequence[Detection]) -> list[Track]:
        """Feed one frame's detections at time t; returns the tracks each detection went to."""
        for tr in self.tracks:
            tr.predict_to(t)
        matched = greedy_gated_match([tr.position_at(t) for tr in self.tracks],
                                     [(d.north, d.east) for d in detections], self.cfg.gate_m)
        used_d = {}
        for j, i in matched.items():
            used_d[j] = self.tracks[i]
            self.tracks[i].update(detections[j], t)
        for j, d in enumerate(detections):
            if j not in used_d:
                tr = Track(next(self._ids), d, t, self.cfg)
                self.tracks.append(tr)
                used_d[j] = tr
        self.expire(t)
        return [used_d[j] for j in range(len(detections))]

    def expire(self, t: float):
        self.tracks = [tr for tr in self.tracks if t - tr.last_seen <= self.cfg.max_age_s]

    def confirmed(self, t: float) -> list[Track]:
        """Tracks seen at least `min_hits` times and not expired at t."""
        return [tr for tr in self.tracks if tr.hits >= self.cfg.min_hits and t - tr.last_seen <= self.cfg.max_age_s]

    def reset(self):
        self.tracks = []
