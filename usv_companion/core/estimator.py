"""Extended Kalman filter for the vessel state from noisy poses (the paper's suggestion, Sec. 3).

State: (north, east, yaw, vx, vy, omega, current_n, current_e). The prediction integrates the
nominal model (Eqs. 25-26) with the propeller forces actually commanded, so velocities come from
the model and the pose innovations, never from differencing measurements. Body velocities are
relative to the water; the optional current states carry a slowly varying water current.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np

from .model import ModelParams, body_accelerations, dspow, wrap_angle
from .types import Pose


@dataclass(frozen=True)
class EstimatorConfig:
    position_sigma_m: float = 0.003
    heading_sigma_rad: float = math.radians(0.15)
    surge_accel_sigma: float = 0.05     # model-error acceleration noise (m/s^2 / sqrt(Hz))
    sway_accel_sigma: float = 0.01
    yaw_accel_sigma: float = 0.2        # rad/s^2 / sqrt(Hz)
    estimate_current: bool = False
    current_sigma: float = 0.01          # random walk of the current (m/s / sqrt(s))


class StateEstimator:
    def __init__(self, model: ModelParams, config: EstimatorConfig):
        self.model = model
        self.config = config
        self.x: list[float] | None = None
        self.P: np.ndarray | None = None
        self.t: float | None = None
        c = config
        self._R = np.diag([c.position_sigma_m ** 2, c.position_sigma_m ** 2, c.heading_sigma_rad ** 2])
        self._R_rows = self._R.tolist()
        self._q = np.array([0.0, 0.0, 0.0, c.surge_accel_sigma ** 2, c.sway_accel_sigma ** 2,
                            c.yaw_accel_sigma ** 2,
                            c.current_sigma ** 2 if c.estimate_current else 0.0,
                            c.current_sigma ** 2 if c.estimate_current else 0.0])
        self._F = np.eye(8)
        self._FT = self._F.T                # a view: follows the entries written into _F
        self._updates = 0
        self._Sinv = np.zeros((3, 3))

    @property
    def initialised(self) -> bool:
        return self.x is not None

    def reset(self, t: float, pose: Pose):
        self.x = [pose.north, pose.east, pose.yaw, 0.0, 0.0, 0.0, 0.0, 0.0]
        cur = 0.2 ** 2 if self.config.estimate_current else 0.0
        self.P = np.diag([self._R[0, 0], self._R[1, 1], self._R[2, 2], 0.05, 0.05, 0.05, cur, cur])
        self.t = t

    def update(self, t: float, pose: Pose, f: float, T: float) -> tuple:
        """Predict from the last update to t with wrench (f, T), then correct with the pose."""
        if self.x is None:
            self.reset(t, pose)
            return self.state()
        assert self.t is not None
        dt = t - self.t
        if dt > 0.0:
            self._predict(dt, f, T)
        self.t = t
        self._correct(pose)
        return self.state()

    def state(self) -> tuple:
        """(north, east, yaw, vx, vy, omega, current_n, current_e) as floats."""
        assert self.x is not None, "no pose yet"
        return tuple(self.x)

    def _predict(self, dt: float, f: float, T: float):
        assert self.x is not None and self.P is not None
        p = self.model
        n, e, yaw, vx, vy, w, cn, ce = self.x
        c, s = math.cos(yaw), math.sin(yaw)
        # midpoint integration of the nominal model
        ax, ay, aw = body_accelerations(p, vx, vy, w, f, T)
        h = 0.5 * dt
        ym, vxm, vym, wm = yaw + h * w, vx + h * ax, vy + h * ay, w + h * aw
        axm, aym, awm = body_accelerations(p, vxm, vym, wm, f, T)
        cm, sm = math.cos(ym), math.sin(ym)
        self.x = [n + dt * (vxm * cm - vym * sm + cn), e + dt * (vxm * sm + vym * cm + ce),
                  yaw + dt * wm, vx + dt * axm, vy + dt * aym, w + dt * awm, cn, ce]
        md = p.m22 - p.m11
        F = self._F
        F[0, 2], F[0, 3], F[0, 4], F[0, 6] = dt * (-vx * s - vy * c), dt * c, -dt * s, dt
        F[1, 2], F[1, 3], F[1, 4], F[1, 7] = dt * (vx * c - vy * s), dt * s, dt * c, dt
        F[2, 5] = dt
        F[3, 3] = 1.0 - dt * p.d1 * dspow(vx, p.alpha1) / p.m11
        F[3, 4], F[3, 5] = dt * p.m22 * w / p.m11, dt * p.m22 * vy / p.m11
        F[4, 3], F[4, 5] = -dt * p.m11 * w / p.m22, -dt * p.m11 * vx / p.m22
        F[4, 4] = 1.0 - dt * p.d2 * dspow(vy, p.alpha2) / p.m22
        F[5, 3], F[5, 4] = -dt * md * vy / p.m33, -dt * md * vx / p.m33
        F[5, 5] = 1.0 - dt * p.d3 * dspow(w, p.alpha3) / p.m33
        P = np.dot(np.dot(F, self.P), self._FT)     # F P F^T (np.dot: the same BLAS products as @)
        diagonal = P.reshape(64)[::9]               # a view of the diagonal (np.dot gives C order)
        diagonal += self._q * dt
        self.P = P

    def _correct(self, pose: Pose):
        x, P = self.x, self.P
        assert x is not None and P is not None
        y0, y1, y2 = pose.north - x[0], pose.east - x[1], wrap_angle(pose.yaw - x[2])
        (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = _plus(P[:3, :3].tolist(), self._R_rows)
        # closed-form inverse of the 3x3 innovation covariance
        c00, c01, c02 = s11 * s22 - s12 * s21, s02 * s21 - s01 * s22, s01 * s12 - s02 * s11
        det = s00 * c00 + s10 * c01 + s20 * c02
        inv = self._Sinv
        inv[0, 0], inv[0, 1], inv[0, 2] = c00 / det, c01 / det, c02 / det
        inv[1, 0] = (s12 * s20 - s10 * s22) / det
        inv[1, 1] = (s00 * s22 - s02 * s20) / det
        inv[1, 2] = (s02 * s10 - s00 * s12) / det
        inv[2, 0] = (s10 * s21 - s11 * s20) / det
        inv[2, 1] = (s01 * s20 - s00 * s21) / det
        inv[2, 2] = (s00 * s11 - s01 * s10) / det
        PHt = P[:, :3]
        K = np.dot(PHt, inv)
        dx = np.dot(K, (y0, y1, y2)).tolist()
        self.x = list(map(operator.add, x, dx))
        self.x[2] = wrap_angle(self.x[2])
        P = P - np.dot(K, PHt.T)
        self._updates += 1
        if self._updates % 32 == 0:              # rounding makes P drift from symmetry, slowly
            P = 0.5 * (P + P.T)
        self.P = P


def _plus(a: list, b: list) -> tuple:
    """The elementwise sum of two 3 x 3 matrices given as nested lists of floats: the same
    sums as numpy's, every entry added (R's zeros too, which turn a -0.0 into 0.0)."""
    (a0, a1, a2), (b0, b1, b2) = a, b
    return ((a0[0] + b0[0], a0[1] + b0[1], a0[2] + b0[2]),
            (a1[0] + b1[0], a1[1] + b1[1], a1[2] + b1[2]),
            (a2[0] + b2[0], a2[1] + b2[1], a2[2] + b2[2]))
