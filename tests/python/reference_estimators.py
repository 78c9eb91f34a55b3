"""Independent NumPy re-implementations of the estimators, written from the
equations of docs/estimation.md (and the paper), not from the C++ code.

They are deliberately plain: dense NumPy linear algebra (np.linalg.inv for the
condition number instead of cofactors, eigvalsh and solve for the fulcrum),
Python loops, a deque for windows. Status codes are the integer values of
freewrist.EstimatorStatus. The tests compare the C++ estimators against these
step by step; bench/bench_estimation.py times them as the NumPy baseline.
"""

from __future__ import annotations

import collections

import numpy as np

UPDATED, SKIPPED, REJECTED, REVERTED, PRIMED = range(5)


class RefEstimator:
    """The common screening and revert guard (EstimatorLimits defaults)."""

    def __init__(self, J0, r_eps=1e-4, max_condition=1e3, max_norm=1e3, max_step=0.1):
        self.J0 = np.array(J0, dtype=float)
        self.J = self.J0.copy()
        self.r_eps = r_eps
        self.max_condition = max_condition
        self.max_norm = max_norm
        self.max_step = max_step
        self.last_innovation = float("nan")
        self.prev = None  # the stored absolute sample (W, T)

    # ---- shared pieces
    def acceptable(self, J):
        if not np.all(np.isfinite(J)):
            return False
        norm = np.linalg.norm(J, "fro")
        if norm > self.max_norm:
            return False
        try:
            inverse = np.linalg.inv(J)
        except np.linalg.LinAlgError:
            return False
        if not np.all(np.isfinite(inverse)):
            return False
        return norm * np.linalg.norm(inverse, "fro") <= self.max_condition

    def screen(self, dW, dT):
        """None when the sample is usable, else the status."""
        dW = np.asarray(dW, dtype=float)
        dT = np.asarray(dT, dtype=float)
        if not (np.all(np.isfinite(dW)) and np.all(np.isfinite(dT))):
            return REJECTED
        with np.errstate(over="ignore"):
            if not (dW @ dW <= self.max_step**2) or not (dT @ dT <= self.max_step**2):
                return REJECTED
        self.innovation = dT - self.J @ dW
        self.last_innovation = float(np.linalg.norm(self.innovation))
        if np.linalg.norm(dW) < self.r_eps:
            return SKIPPED
        return None

    def commit(self, candidate):
        if not self.acceptable(candidate):
            return REVERTED
        self.J = candidate
        return UPDATED

    def update_absolute(self, W, T):
        W = np.asarray(W, dtype=float)
        T = np.asarray(T, dtype=float)
        if not (np.all(np.isfinite(W)) and np.all(np.isfinite(T))):
            return REJECTED
        if self.prev is None:
            self.prev = (W.copy(), T.copy())
            return PRIMED
        dW, dT = W - self.prev[0], T - self.prev[1]
        self.prev = (W.copy(), T.copy())
        return self.update(dW, dT)


class RefFixed(RefEstimator):
    def update(self, dW, dT):
        status = self.screen(dW, dT)
        return UPDATED if status is None else status


class RefBroyden(RefEstimator):
    """Eq. 10: J_k = J_{k-1} + alpha (dT - J_{k-1} dW) dW^T / |dW|^2."""

    def __init__(self, J0, alpha=0.5, r_eps=1e-4, **limits):
        super().__init__(J0, r_eps, **limits)
        self.alpha = alpha

    def update(self, dW, dT):
        status = self.screen(dW, dT)
        if status is not None:
            return status
        dW = np.asarray(dW, float)
        dT = np.asarray(dT, float)
        candidate = self.J + self.alpha * np.outer(dT - self.J @ dW, dW) / (dW @ dW)
        return self.commit(candidate)


class RefAlam(RefEstimator):
    """Eq. 5-7: J = diag(Jxx, 1, Jzz); per-axis least squares over a window; guard."""

    def __init__(self, J0, lam=0.6, r_eps=1e-4, window=1, axis_eps=1e-5, **limits):
        super().__init__(J0, r_eps, **limits)
        self.lam = lam
        self.window = window
        self.axis_eps = axis_eps
        self.samples = collections.deque(maxlen=window)  # (dW_x, dW_z, dT_x, dT_z)

    def update(self, dW, dT):
        status = self.screen(dW, dT)
        if status is not None:
            return status
        new = (dW[0], dW[2], dT[0], dT[2])
        if self.window == 1:
            rows = np.array([new])
            use_x = abs(new[0]) >= self.axis_eps
            use_z = abs(new[1]) >= self.axis_eps
            inst_x = new[2] / new[0] if use_x else None
            inst_z = new[3] / new[1] if use_z else None
        else:
            kept = list(self.samples)[-(self.window - 1):] if self.window > 1 else []
            rows = np.array(kept + [new])
            sww_x, sww_z = np.sum(rows[:, 0] ** 2), np.sum(rows[:, 1] ** 2)
            use_x = sww_x >= self.axis_eps**2
            use_z = sww_z >= self.axis_eps**2
            inst_x = np.sum(rows[:, 0] * rows[:, 2]) / sww_x if use_x else None
            inst_z = np.sum(rows[:, 1] * rows[:, 3]) / sww_z if use_z else None
        if not use_x and not use_z:
            self.samples.append(new)
            return SKIPPED
        candidate = self.J.copy()
        if use_x:
            candidate[0, 0] = (1 - self.lam) * self.J[0, 0] + self.lam * inst_x
        if use_z:
            candidate[2, 2] = (1 - self.lam) * self.J[2, 2] + self.lam * inst_z
        status = self.commit(candidate)
        if status == UPDATED:
            self.samples.append(new)
        return status


class RefRls(RefEstimator):
    """RLS with forgetting mu and a trace cap on P."""

    def __init__(self, J0, forgetting=0.99, p0=1e6, r_eps=1e-4, max_trace=None, **limits):
        super().__init__(J0, r_eps, **limits)
        self.mu = forgetting
        self.P = p0 * np.eye(3)
        self.max_trace = 3 * p0 if max_trace is None else max_trace

    def update(self, dW, dT):
        status = self.screen(dW, dT)
        if status is not None:
            return status
        dW = np.asarray(dW, float)
        dT = np.asarray(dT, float)
        Pw = self.P @ dW
        g = Pw / (self.mu + dW @ Pw)
        candidate = self.J + np.outer(dT - self.J @ dW, g)
        P = (self.P - np.outer(g, Pw)) / self.mu
        P = 0.5 * (P + P.T)
        if np.trace(P) > self.max_trace:
            P = P * (self.max_trace / np.trace(P))
        if not np.all(np.isfinite(P)) or not np.trace(P) > 0:
            return REVERTED
        status = self.commit(candidate)
        if status == UPDATED:
            self.P = P
        return status


class RefKalman(RefEstimator):
    """Kalman filter on x = vec(J) (row-major), random walk, Joseph update."""

    def __init__(self, J0, process_noise=1e-6, measurement_noise=1e-10, p0=0.1, r_eps=1e-4, **limits):
        super().__init__(J0, r_eps, **limits)
        self.q = process_noise
        self.r = measurement_noise
        self.P = p0 * np.eye(9)

    def update(self, dW, dT):
        P_pred = self.P + self.q * np.eye(9)
        status = self.screen(dW, dT)
        if status is not None:
            self.P = P_pred
            return status
        dW = np.asarray(dW, float)
        dT = np.asarray(dT, float)
        H = np.kron(np.eye(3), dW.reshape(1, 3))  # (3, 9): row i picks J[i, :] . dW
        x = self.J.reshape(9)
        S = H @ P_pred @ H.T + self.r * np.eye(3)
        K = P_pred @ H.T @ np.linalg.inv(S)
        x_new = x + K @ (dT - H @ x)
        IKH = np.eye(9) - K @ H
        P = IKH @ P_pred @ IKH.T + self.r * K @ K.T
        P = 0.5 * (P + P.T)
        status = self.commit(x_new.reshape(3, 3))
        if status == UPDATED:
            self.P = P
        return status


class RefLeakyBroyden(RefEstimator):
    """Leak toward J_prior every call, then Broyden on the leaked estimate."""

    def __init__(self, J0, alpha=0.5, leak=1e-3, r_eps=1e-4, J_prior=None, **limits):
        super().__init__(J0, r_eps, **limits)
        self.alpha = alpha
        self.leak = leak
        self.J_prior = self.J0.copy() if J_prior is None else np.array(J_prior, float)

    def update(self, dW, dT):
        leaked = self.J + self.leak * (self.J_prior - self.J)
        if not self.acceptable(leaked):
            leaked = self.J
        status = self.screen(dW, dT)
        if status is not None:
            self.J = leaked
            return status
        dW = np.asarray(dW, float)
        dT = np.asarray(dT, float)
        candidate = leaked + self.alpha * np.outer(dT - leaked @ dW, dW) / (dW @ dW)
        return self.commit(candidate)


class RefFulcrum(RefEstimator):
    """Least-squares pivot of the last `window` probe axes; lever-arm J."""

    def __init__(self, J0, window=50, r_eps=1e-4, min_spread=np.deg2rad(0.5), probe_length=0.25, **limits):
        super().__init__(J0, r_eps, **limits)
        self.window = window
        self.min_spread = min_spread
        self.probe_length = probe_length
        self.lines = collections.deque(maxlen=window)
        self.pivot = np.full(3, np.nan)

    def _prime(self, W, T):
        self.prev = (W.copy(), T.copy())
        self.lines.append((W.copy(), (T - W) / np.linalg.norm(T - W)))

    def update_absolute(self, W, T):
        W = np.asarray(W, float)
        T = np.asarray(T, float)
        with np.errstate(over="ignore", invalid="ignore"):
            if not (np.all(np.isfinite(W)) and np.all(np.isfinite(T))) or not np.linalg.norm(T - W) >= 1e-3:
                return REJECTED
        if self.prev is None:
            self._prime(W, T)
            return PRIMED
        dW, dT = W - self.prev[0], T - self.prev[1]
        self.prev = (W.copy(), T.copy())
        return self._measure(W, T, dW, dT)

    def update(self, dW, dT):
        if self.prev is None:
            self._prime(np.zeros(3), np.array([0.0, self.probe_length, 0.0]))
        dW = np.asarray(dW, float)
        dT = np.asarray(dT, float)
        if not (np.all(np.isfinite(dW)) and np.all(np.isfinite(dT))):
            return REJECTED
        W, T = self.prev[0] + dW, self.prev[1] + dT
        if not (np.all(np.isfinite(W)) and np.all(np.isfinite(T))) or not np.linalg.norm(T - W) >= 1e-3:
            return REJECTED
        status = self._measure(W, T, dW, dT)
        if status != REJECTED:
            self.prev = (W, T)
        return status

    def _measure(self, W, T, dW, dT):
        status = self.screen(dW, dT)
        if status is not None:
            return status
        self.lines.append((W.copy(), (T - W) / np.linalg.norm(T - W)))
        A = np.zeros((3, 3))
        b = np.zeros(3)
        for point, u in self.lines:
            projector = np.eye(3) - np.outer(u, u)
            A += projector
            b += projector @ point
        if not np.linalg.eigvalsh(A)[0] / len(self.lines) >= np.sin(self.min_spread) ** 2:
            return SKIPPED
        pivot = np.linalg.solve(A, b)
        L = np.linalg.norm(T - W)
        u = (T - W) / L
        d = u @ (pivot - W)
        if not d > 0:
            return REVERTED
        candidate = np.outer(u, u) + (1 - L / d) * (np.eye(3) - np.outer(u, u))
        status = self.commit(candidate)
        if status == UPDATED:
            self.pivot = pivot
        return status


def reconstruct(estimator, W, T):
    """The paper's reconstruction loop, a posteriori and a priori (NumPy)."""
    n = len(W)
    T_rec = np.empty((n, 3))
    T_rec_apriori = np.empty((n, 3))
    J_history = np.empty((n, 3, 3))
    status = np.empty(n, dtype=np.uint8)
    status[0] = estimator.update_absolute(W[0], T[0])
    T_rec[0] = T_rec_apriori[0] = T[0]
    J_history[0] = estimator.J
    for k in range(1, n):
        J_prev = estimator.J.copy()
        status[k] = estimator.update_absolute(W[k], T[k])
        dW = W[k] - W[k - 1]
        T_rec[k] = T_rec[k - 1] + estimator.J @ dW
        T_rec_apriori[k] = T_rec_apriori[k - 1] + J_prev @ dW
        J_history[k] = estimator.J
    return T_rec, T_rec_apriori, J_history, status


def statistics(error):
    norms = np.linalg.norm(error, axis=1)
    return {
        "count": len(norms),
        "mean": float(norms.mean()),
        "std": float(norms.std()),
        "rms": float(np.sqrt(np.mean(norms**2))),
        "max": float(norms.max()),
    }


class RefTissueMotion(RefEstimator):
    """J with the tissue's own motion (docs/estimation.md §3), dense NumPy.

    Per axis i the state is x_i = [J_i0, J_i1, J_i2, c_i, s_i, v_i]; the three
    share one 6x6 covariance. Written from the equations: the time update as
    F P F^T + Q with explicit 6x6 matrices, the Joseph form with np.eye(6);
    the frequency bank as one weighted least-squares fit per bin on the
    block sums (the full 6x6 normal equations of [cos, sin, dW / 1 mm, 1] and
    the difference of the residual sums of squares with and without the
    sinusoid, by np.linalg.solve), cos and sin from the block's time, the
    peak refined by np.polyfit through 1 / power.
    """

    FIELDS = dict(sample_period_s=0.01, measurement_noise_m=5e-6, J_prior_std_lateral=0.3, J_prior_std_axial=0.05,
                  J_change_per_m=10.0, J_memory_s=300.0, breathing_amplitude_prior_m=2e-3,
                  breathing_drift_m_per_sqrt_s=1e-4, drift_velocity_prior_m_s=1e-3,
                  drift_velocity_walk_m_s_per_sqrt_s=1e-5, initial_frequency_hz=0.25, min_frequency_hz=0.1,
                  max_frequency_hz=0.6, frequency_step_hz=0.01, frequency_memory_s=10.0, max_tissue_speed_m_s=0.02)

    def __init__(self, J0, r_eps=1e-4, **config_and_limits):
        limits = {k: config_and_limits.pop(k) for k in ("max_condition", "max_norm", "max_step")
                  if k in config_and_limits}
        super().__init__(J0, r_eps, **limits)
        unknown = set(config_and_limits) - set(self.FIELDS)
        assert not unknown, unknown
        self.cfg = dict(self.FIELDS, **config_and_limits)
        c = self.cfg
        self.dt = c["sample_period_s"]
        self.r = c["measurement_noise_m"] ** 2
        self.D = np.diag([c["J_prior_std_lateral"] ** 2, c["J_prior_std_axial"] ** 2, c["J_prior_std_lateral"] ** 2])
        self.eps = 0.0 if np.isinf(c["J_memory_s"]) else self.dt / c["J_memory_s"]
        self.Q_tissue = np.diag([c["breathing_drift_m_per_sqrt_s"] ** 2 * self.dt] * 2
                                + [c["drift_velocity_walk_m_s_per_sqrt_s"] ** 2 * self.dt])
        n = int(round((c["max_frequency_hz"] - c["min_frequency_hz"]) / c["frequency_step_hz"])) + 1
        self.freqs = c["min_frequency_hz"] + c["frequency_step_hz"] * np.arange(n)
        self.block = max(1, int(round(0.1 / self.dt)))
        self.decay = np.exp(-self.block * self.dt / c["frequency_memory_s"])
        self.reset()

    def reset(self):
        self.J = self.J0.copy()
        self.X = np.vstack([self.J0.T, np.zeros((3, 3))])  # column i: axis i
        a, v = self.cfg["breathing_amplitude_prior_m"], self.cfg["drift_velocity_prior_m_s"]
        self.P = np.zeros((6, 6))
        self.P[:3, :3] = self.D
        self.P[3:, 3:] = np.diag([a * a, a * a, v * v])
        self.f = self.cfg["initial_frequency_hz"]
        self.blocks = []  # (z = [dW sum / 1 mm, 1], r sum, block index) of every block so far
        self.power = np.zeros(len(self.freqs))
        self.block_r = np.zeros(3)
        self.block_dW = np.zeros(3)
        self.fill = 0
        self.c_ref = np.zeros(3)
        self.drift = np.zeros(3)
        self.prev = None
        self.last_innovation = float("nan")

    def begin_sequence(self):
        self.prev = None
        self.c_ref = self.X[3].copy()
        self.drift = np.zeros(3)

    def _close_block(self):
        self.blocks.append((np.concatenate([self.block_dW / 1e-3, [1.0]]), self.block_r.copy()))
        self.block_r, self.block_dW, self.fill = np.zeros(3), np.zeros(3), 0
        m = len(self.blocks)
        weights = self.decay ** np.arange(m - 1, -1, -1)
        Z = np.array([b[0] for b in self.blocks])  # (m, 4)
        R = np.array([b[1] for b in self.blocks])  # (m, 3)
        t = np.arange(m) * self.block * self.dt
        ridge_z = np.diag([2.5e-3] * 3 + [0.0])
        for j, f in enumerate(self.freqs):
            S = np.stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)], axis=1)
            Phi = np.hstack([S, Z])  # (m, 6)
            G = Phi.T @ (weights[:, None] * Phi)
            C = Phi.T @ (weights[:, None] * R)
            ridge = np.zeros((6, 6))
            ridge[:2, :2] = 1e-3 * 0.5 * np.trace(G[:2, :2]) * np.eye(2)
            ridge[2:, 2:] = ridge_z
            # Weighted ridge regressions with and without the sinusoid: the
            # power is the drop of the penalised residual sum of squares.
            full = C.T @ np.linalg.solve(G + ridge, C)
            reduced = C[2:].T @ np.linalg.solve(G[2:, 2:] + ridge_z, C[2:])
            self.power[j] = max(float(np.trace(full - reduced)), 0.0)
        power = self.power
        j = int(np.argmax(power))
        if m < 6 or not np.isfinite(power.sum()) or not power[j] > (1 + 1e-9) * power.mean():
            return  # fewer blocks than the fit's unknowns, or a flat spectrum
        if not power[j] > 30.0 * self.r:
            return  # no more than noise explains (a bin's 6 coefficients, 5 times over)
        offset = 0.0
        if 0 < j < len(power) - 1 and power[j - 1] > 0 and power[j + 1] > 0:
            a2, a1, _ = np.polyfit([-1.0, 0.0, 1.0], 1.0 / power[j - 1:j + 2], 2)
            if a2 > 0:
                offset = float(np.clip(-a1 / (2 * a2), -0.5, 0.5))
        self.f = self.freqs[j] + offset * self.cfg["frequency_step_hz"]

    def _feed(self, r, dW, usable):
        if usable:
            self.block_r = self.block_r + r
            self.block_dW = self.block_dW + dW
        self.fill += 1
        if self.fill >= self.block:
            self._close_block()

    def tissue_motion(self):
        c, s, v = self.X[3], self.X[4], self.X[5]
        return {"I_displacement_m": c - self.c_ref + self.drift, "I_velocity_m_s": v - 2 * np.pi * self.f * s,
                "I_breathing_m": c.copy(), "I_breathing_amplitude_m": np.hypot(c, s),
                "breathing_frequency_hz": self.f}

    def update(self, dW, dT):
        dW = np.asarray(dW, dtype=float)
        dT = np.asarray(dT, dtype=float)
        theta = 2 * np.pi * self.f * self.dt
        F = np.eye(6)
        F[3:5, 3:5] = [[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]]
        # Forgetting of J toward its bound: T P T^T + blockdiag(eps D, Q_tissue), T = diag(sqrt(1-eps) I3, I3).
        T = np.diag([np.sqrt(1 - self.eps)] * 3 + [1.0] * 3)
        Q = np.zeros((6, 6))
        Q[:3, :3] = self.eps * self.D
        Q[3:, 3:] = self.Q_tissue
        X = F @ self.X
        P = T @ F @ self.P @ F.T @ T + Q
        status = self.screen(dW, dT)

        def time_update_only(status):  # the sample takes no part; the breathing goes on
            self.X, self.P = X, P
            self._feed(None, None, False)
            self.drift = self.drift + self.dt * self.X[5]
            return status

        if status == REJECTED:
            return time_update_only(REJECTED)
        tissue_free = dT - self.J @ dW
        excited = status is None
        P_prior = P.copy()
        if excited:
            P_prior[:3, :3] += self.cfg["J_change_per_m"] ** 2 * np.outer(dW, dW)
        h_full = np.concatenate([dW, [1 - np.cos(theta), -np.sin(theta), self.dt]])
        innovation = dT - X.T @ h_full
        # The plausibility gate: tissue speed, J's prior (3 sigma) along dW, 6 noise sigmas.
        gate = self.cfg["max_tissue_speed_m_s"] * self.dt + 6 * np.sqrt(self.r)
        if excited:
            gate += 3 * np.sqrt(dW @ self.D @ dW)
        if not np.linalg.norm(innovation) <= gate:
            return time_update_only(REJECTED)
        h = h_full if excited else np.concatenate([np.zeros(3), h_full[3:]])
        S = h @ P_prior @ h + self.r
        K = P_prior @ h / S
        if not excited:
            K[:3] = 0.0
        A = np.eye(6) - np.outer(K, h)
        P_new = A @ P_prior @ A.T + self.r * np.outer(K, K)
        P_new = 0.5 * (P_new + P_new.T)
        X_new = X + np.outer(K, innovation)
        self.last_innovation = float(np.linalg.norm(innovation))
        if excited:
            status = self.commit(X_new[:3].T.copy())
            if status == REVERTED:
                return time_update_only(REVERTED)
        else:
            status = SKIPPED
        self.X, self.P = X_new, P_new
        self._feed(tissue_free, dW, True)
        self.drift = self.drift + self.dt * self.X[5]
        return status
