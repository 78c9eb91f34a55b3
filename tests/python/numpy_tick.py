"""An independent pure-NumPy implementation of one LOCKED control tick.

Written from docs/model.md and docs/control.md and the documented conventions, not from the C++:
modified-DH forward kinematics, the geometric wrist Jacobian, the gravity
torque of the links and the wrist payload, the encoder velocity filter, the
impedance law at W with its integral clamp, and the safety filter (rate limit
then saturation). Used to cross-check the C++ tick (tests) and as the
reference of the tick benchmark (bench/bench_tick.py).
"""

from __future__ import annotations

import numpy as np


def _dh_transform(alpha, a, d, theta):
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([
        [ct, -st, 0.0, a],
        [st * ca, ct * ca, -sa, -sa * d],
        [st * sa, ct * sa, ca, ca * d],
        [0.0, 0.0, 0.0, 1.0],
    ])


class NumpyLockedTick:
    """The LOCKED tick of freewrist.Supervisor, in NumPy (state kept between calls)."""

    def __init__(self, model, config, q_initial, W_setpoint, tau_initial):
        self.dh = np.array(model.dh)
        self.tip = np.array(model.probe_tip_in_frame6)
        self.masses = np.array(model.link_masses)
        self.coms = np.array(model.link_centers_of_mass)
        self.payload = model.passive_mass_kg
        self.gravity = np.array(model.gravity)
        self.tau_max = np.array(model.joint_torque_max[:3]) * config.torque_limit_scale
        self.rate_max = np.array(config.torque_rate_limit_nm_s)
        g = config.impedance
        self.kp, self.ki, self.kd, self.i_lim = g.stiffness_n_m, g.integral_gain_n_m_s, g.damping_n_s_m, g.integral_force_limit_n
        self.cutoff = 2.0 * np.pi * config.velocity_filter_cutoff_hz
        self.q_prev = np.array(q_initial, float)
        self.v_filtered = np.zeros(3)
        self.integral = np.zeros(3)
        self.W_set = np.array(W_setpoint, float)
        self.tau_prev = np.clip(np.array(tau_initial, float), -self.tau_max, self.tau_max)
        self.limited = False

    def kinematics(self, q_active, q_passive):
        q = np.concatenate([q_active, q_passive])
        frames, T = [], np.eye(4)
        for i in range(6):
            alpha, a, d, offset = self.dh[i]
            T = T @ _dh_transform(alpha, a, d, q[i] + offset)
            frames.append(T)
        W = frames[3][:3, 3]
        tip = (frames[5] @ np.append(self.tip, 1.0))[:3]
        axes = [f[:3, 2] for f in frames[:3]]
        origins = [f[:3, 3] for f in frames[:3]]
        J_W = np.column_stack([np.cross(axes[i], W - origins[i]) for i in range(3)])
        # tau_grav = -sum_b m_b J_b^T g, with J_b the position Jacobian of body b's centre of mass
        tau_g = np.zeros(3)
        bodies = [(self.masses[b], (frames[b] @ np.append(self.coms[b], 1.0))[:3], b) for b in range(3)]
        bodies.append((self.payload, W, 2))
        for mass, p, last in bodies:
            J = np.zeros((3, 3))
            for i in range(last + 1):
                J[:, i] = np.cross(axes[i], p - origins[i])
            tau_g -= mass * J.T @ self.gravity
        return W, tip, J_W, tau_g

    def tick(self, q_active, q_passive, dt):
        W, tip, J_W, tau_g = self.kinematics(q_active, q_passive)
        raw = (q_active - self.q_prev) / dt
        self.q_prev = np.array(q_active, float)
        self.v_filtered = self.v_filtered + (1.0 - np.exp(-self.cutoff * dt)) * (raw - self.v_filtered)
        error = self.W_set - W
        if not self.limited and self.ki > 0:
            bound = self.i_lim / self.ki
            self.integral = np.clip(self.integral + error * dt, -bound, bound)
        force = self.kp * error + self.ki * self.integral - self.kd * (J_W @ self.v_filtered)
        requested = tau_g + J_W.T @ force
        step = self.rate_max * dt
        tau = np.clip(np.clip(requested, self.tau_prev - step, self.tau_prev + step), -self.tau_max, self.tau_max)
        self.limited = bool(np.any(tau != requested))
        self.tau_prev = tau
        return tau, W, tip
