"""Extended Kalman filter for the vessel state from noisy poses (the paper's suggestion, Sec. 3).

State: (north, east, yaw, vx, vy, omega, current_n, current_e). The prediction integrates the
nominal model (Eqs. 25-26) with the propeller forces actually commanded, so velocities come from
the model and the pose innovations, never from differencing measurements. Body velocities are
relative to the water; the optional current states carry a slowly varying water current.
"""

from __future__ import annotations

import math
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
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.t: float | None = None
        c = config
        self._R = np.diag([c.position_sigma_m ** 2, c.position_sigma_m ** 2, c.heading_sigma_rad ** 2])
        self._q = np.array([0.0, 0.0, 0.0, c.surge_accel_sigma ** 2, c.sway_accel_sigma ** 2,
                            c.yaw_accel_sigma ** 2,
                            c.current_sigma ** 2 if c.estimate_current else 0.0,
                            c.current_sigma ** 2 if c.estimate_current else 0.0])

    @property
    def initialised(self) -> bool:
        return self.x is not None

    def reset(self, t: float, pose: Pose):
        self.x = np.array([pose.north, pose.east, pose.yaw, 0.0, 0.0, 0.0, 0.0, 0.0])
        cur = 0.2 ** 2 if self.config.estimate_current else 0.0
        self.P = np.diag([self._R[0, 0], self._R[1, 1], self._R[2, 2], 0.05, 0.05, 0.05, cur, cur])
        self.t = t

    def update(self, t: float, pose: Pose, f: float, T: float) -> tuple:
        """Predict from the last update to t with wrench (f, T), then correct with the pose."""
        if self.x is None:
            self.reset(t, pose)
            return self.state()
        dt = t - self.t
        if dt > 0.0:
            self._predict(dt, f, T)
        self.t = t
        self._correct(pose)
        return self.state()

    def state(self) -> tuple:
        """(north, east, yaw, vx, vy, omega, current_n, current_e) as floats."""
        return tuple(float(v) for v in self.x)

    def _predict(self, dt: float, f: float, T: float):
        p = self.model
        n, e, yaw, vx, vy, w, cn, ce = (float(v) for v in self.x)
        # midpoint integration of the nominal model
        def deriv(yaw, vx, vy, w):
            c, s = math.cos(yaw), math.sin(yaw)
            ax, ay, aw = body_accelerations(p, vx, vy, w, f, T)
            return vx * c - vy * s + cn, vx * s + vy * c + ce, w, ax, ay, aw
        k1 = deriv(yaw, vx, vy, w)
        h = 0.5 * dt
        k2 = deriv(yaw + h * k1[2], vx + h * k1[3], vy + h * k1[4], w + h * k1[5])
        c, s = math.cos(yaw), math.sin(yaw)
        md = p.m22 - p.m11
        J = np.zeros((8, 8))
        J[0, 2], J[0, 3], J[0, 4], J[0, 6] = -vx * s - vy * c, c, -s, 1.0
        J[1, 2], J[1, 3], J[1, 4], J[1, 7] = vx * c - vy * s, s, c, 1.0
        J[2, 5] = 1.0
        J[3, 3], J[3, 4], J[3, 5] = -p.d1 * dspow(vx, p.alpha1) / p.m11, p.m22 * w / p.m11, p.m22 * vy / p.m11
        J[4, 3], J[4, 4], J[4, 5] = -p.m11 * w / p.m22, -p.d2 * dspow(vy, p.alpha2) / p.m22, -p.m11 * vx / p.m22
        J[5, 3], J[5, 4], J[5, 5] = -md * vy / p.m33, -md * vx / p.m33, -p.d3 * dspow(w, p.alpha3) / p.m33
        F = np.eye(8) + dt * J
        self.x = np.array([n + dt * k2[0], e + dt * k2[1], yaw + dt * k2[2], vx + dt * k2[3],
                           vy + dt * k2[4], w + dt * k2[5], cn, ce])
        self.P = F @ self.P @ F.T + np.diag(self._q * dt)

    def _correct(self, pose: Pose):
        x, P = self.x, self.P
        y = np.array([pose.north - x[0], pose.east - x[1], wrap_angle(pose.yaw - x[2])])
        S = P[:3, :3] + self._R
        K = np.linalg.solve(S, P[:3, :]).T        # P H^T S^-1, H selects the first three states
        self.x = x + K @ y
        self.x[2] = wrap_angle(float(self.x[2]))
        P = P - K @ S @ K.T
        self.P = 0.5 * (P + P.T)
