"""A straightforward pure-NumPy implementation of the spec, written independently of quadsim.

It is what a user would write from SPEC.md: small arrays, a rotation matrix built every stage,
matrix products and ``np.cross``. The benchmarks time quadsim against it, and a validation test
checks that both give the same trajectories.
"""

from __future__ import annotations

import numpy as np


class NaiveQuadrotor:
    """The spec's model, matrix form, RK4 or Euler, history in Python lists."""

    def __init__(self, x0, dt=0.01, integrator="rk4", m=1.5, g=9.81,
                 J=(0.0211, 0.0211, 0.0366), kd=(0.1, 0.1, 0.2)):  # fmt: skip
        self.x = np.array(x0, dtype=float)
        self.dt = dt
        self.integrator = integrator
        self.m = m
        self.g = g
        self.J = np.diag(J)
        self.J_inv = np.linalg.inv(self.J)
        self.D = np.diag(kd)
        self.history = [self.x.copy()]

    def rhs(self, x, u):
        phi, theta, psi = x[6:9]
        v = x[3:6]
        w = x[9:12]
        cf, sf = np.cos(phi), np.sin(phi)
        ct, st = np.cos(theta), np.sin(theta)
        cp, sp = np.cos(psi), np.sin(psi)
        Rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
        Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
        Rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
        R_eb = Rz @ Ry @ Rx
        f_grav = np.array([0.0, 0.0, self.m * self.g])
        f_thrust = np.array([0.0, 0.0, -u[0]])
        v_dot = (R_eb.T @ f_grav + f_thrust - self.D @ v - np.cross(w, self.m * v)) / self.m
        W = np.array([
            [1, sf * np.tan(theta), cf * np.tan(theta)],
            [0, cf, -sf],
            [0, sf / ct, cf / ct],
        ])  # fmt: skip
        w_dot = self.J_inv @ (u[1:4] - np.cross(w, self.J @ w))
        return np.concatenate([R_eb @ v, v_dot, W @ w, w_dot])

    def run_step(self, u):
        u = np.asarray(u, dtype=float)
        x, dt = self.x, self.dt
        if self.integrator == "euler":
            x = x + dt * self.rhs(x, u)
        else:
            k1 = self.rhs(x, u)
            k2 = self.rhs(x + dt / 2 * k1, u)
            k3 = self.rhs(x + dt / 2 * k2, u)
            k4 = self.rhs(x + dt * k3, u)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.x = x
        self.history.append(x.copy())
        return x
