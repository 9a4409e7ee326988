"""The peer a user would otherwise write: the same equations in NumPy, vectorised over N.

Eqs (1)–(4) with the contact of eq (7), integrated by classical RK4 at the same
fixed step as the Rust core. (The Rust core adds a stability guard that splits a
step during hard impacts; on the benchmark's standing motion it never triggers, so
both do exactly four derivative evaluations per step.)
"""

from __future__ import annotations

import numpy as np

from hopper_env import Params


class NumpyHopper:
    """N hoppers, state array of shape (9, N) (component-major, so each op is contiguous)."""

    def __init__(self, n: int, params: Params | None = None) -> None:
        p = params or Params()
        self.p = p
        self.c = p.m1 + p.m2
        self.c1 = p.m1 * p.lc1**2 + p.m2 * p.l1**2 + p.i1
        self.c2 = p.m2 * p.lc2**2 + p.i2
        self.c3 = p.m2 * p.l1 * p.lc2
        self.c4 = p.m1 * p.lc1 + p.m2 * p.l1
        self.c5 = p.m2 * p.lc2
        self.state = np.zeros((9, n))

    def derivative(self, s: np.ndarray, tau: np.ndarray) -> np.ndarray:
        p = self.p
        c, c1, c2, c3, c4, c5, g = self.c, self.c1, self.c2, self.c3, self.c4, self.c5, p.g
        _, y, q1, q2, vx, vy, w1, w2, u = s
        # eq (7)
        z = np.maximum(-y, 0.0)
        sz = np.sqrt(z)
        fn = p.kn * z * sz - p.dn * sz * vy
        contact = fn > 0.0
        fy = np.where(contact, fn, 0.0)
        fx_stick = p.kt * sz * u - p.dt * sz * vx
        limit = p.mu * fy
        stick = np.abs(fx_stick) <= limit
        fx_slip = np.copysign(limit, fx_stick)
        fx = np.where(contact, np.where(stick, fx_stick, fx_slip), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            u_slip = (fx_slip - p.kt * sz * u) / (p.dt * sz)
        u_dot = np.where(contact, np.where(stick, -vx, u_slip), -(p.kt / p.dt) * u)
        # eqs (1)-(4): M qdd = B tau + F - h, solved as a batch of 4x4 systems
        s1, k1, s2, k2 = np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2)
        s12, k12 = np.sin(q1 + q2), np.cos(q1 + q2)
        w12 = w1 + w2
        n = y.shape[0]
        m = np.zeros((n, 4, 4))
        m[:, 0, 0] = c
        m[:, 1, 1] = c
        m[:, 0, 2] = m[:, 2, 0] = -(c4 * s1 + c5 * s12)
        m[:, 0, 3] = m[:, 3, 0] = -c5 * s12
        m[:, 1, 2] = m[:, 2, 1] = c4 * k1 + c5 * k12
        m[:, 1, 3] = m[:, 3, 1] = c5 * k12
        m[:, 2, 2] = c1 + c2 + 2 * c3 * k2
        m[:, 2, 3] = m[:, 3, 2] = c2 + c3 * k2
        m[:, 3, 3] = c2
        h = np.stack(
            [
                -c4 * k1 * w1**2 - c5 * k12 * w12**2,
                -c4 * s1 * w1**2 - c5 * s12 * w12**2 + c * g,
                -2 * c3 * s2 * w1 * w2 - c3 * s2 * w2**2 + c4 * g * k1 + c5 * g * k12,
                c3 * s2 * w1**2 + c5 * g * k12,
            ],
            axis=1,
        )
        rhs = -h
        rhs[:, 0] += fx
        rhs[:, 1] += fy
        rhs[:, 3] += tau
        acc = np.linalg.solve(m, rhs[:, :, None])[:, :, 0]
        return np.concatenate([s[4:8], acc.T, u_dot[None, :]], axis=0)

    def step(self, tau: np.ndarray, substeps: int, dt: float) -> None:
        s = self.state
        for _ in range(substeps):
            k1 = self.derivative(s, tau)
            k2 = self.derivative(s + 0.5 * dt * k1, tau)
            k3 = self.derivative(s + 0.5 * dt * k2, tau)
            k4 = self.derivative(s + dt * k3, tau)
            s = s + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        self.state = s
