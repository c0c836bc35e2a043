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


class NaiveEnvStep:
    """The spec env's step as a user would write it: unmix, clip, mu scaling, mix, naive RK4.

    Damage: a list of ``(time, rotor, mu)`` step events checked every step, and an optional
    decaying rotor ``(t0, rotor, tau, floor)`` whose mu is advanced once per step.
    """

    def __init__(self, x0, dt=0.01, events=(), decay=None, k_T=7.5e-6, k_M=1.2e-7, arm=0.225):
        self.model = NaiveQuadrotor(x0, dt=dt)
        a = arm / np.sqrt(2.0)
        self.M = np.array([
            [k_T, k_T, k_T, k_T],
            [-k_T * a, k_T * a, k_T * a, -k_T * a],
            [k_T * a, -k_T * a, k_T * a, -k_T * a],
            [k_M, k_M, -k_M, -k_M],
        ])  # fmt: skip
        self.mu = np.ones(4)
        self.events = list(events)
        self.decay = decay
        self.t = 0.0

    def step(self, action):
        omega2 = np.linalg.solve(self.M, np.asarray(action, dtype=float))
        omega2 = np.clip(omega2, 0.0, 1000.0**2)
        t_next = self.t + self.model.dt
        fired = [e for e in self.events if self.t < e[0] <= t_next]
        for _, rotor, mu in fired:
            self.mu[rotor] = mu
        if self.decay is not None and t_next > self.decay[0]:
            _, rotor, tau, floor = self.decay
            self.mu[rotor] += -(self.mu[rotor] - floor) / tau * self.model.dt
        u = self.M @ (self.mu * omega2)
        obs = self.model.run_step(u)
        self.t = t_next
        info = {"omega2_cmd": omega2, "omega2_eff": self.mu * omega2, "u_virtual_eff": u,
                "damage_state": self.mu.copy()}  # fmt: skip
        if fired:
            info["damage_events_triggered"] = [f"rotor{r}" for _, r, _ in fired]
        return obs, 0.0, False, False, info
