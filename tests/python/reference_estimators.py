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
