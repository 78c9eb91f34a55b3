"""Synthetic data with a known J: Broyden, RLS and Kalman converge to a constant
J (diagonal and coupled) under persistent excitation and track a slowly
rotating one; ALAM recovers a diagonal J and cannot represent a coupled one;
the fulcrum estimator finds a trocar and its lever arm."""

from __future__ import annotations

import numpy as np
import pytest

import freewrist as fw

J_INIT = fw.PAPER_J_INIT
J_DIAG = np.diag([-0.25, 1.0, -0.4])
J_COUPLED = np.array([[-0.18, 0.0, -0.017], [0.0, 1.0, 0.0], [-0.03, 0.0, -0.141]])  # docs/tissue.md, two rings + cervix
J_GENERAL = np.array([[-0.22, 0.05, -0.03], [0.02, 0.95, 0.04], [-0.06, 0.01, -0.31]])

FULL_ESTIMATORS = {
    "broyden": lambda: fw.BroydenEstimator(J_INIT, alpha=0.5),
    "rls": lambda: fw.RlsEstimator(J_INIT, forgetting=0.99),
    "kalman": lambda: fw.KalmanEstimator(J_INIT, process_noise=1e-8, measurement_noise=1e-10),
}


def excitation(seed, n, scale=1e-3):
    """Persistently exciting steps: random directions, 10 ms apart."""
    return np.random.default_rng(seed).normal(scale=scale, size=(n, 3))


def drive(estimator, dW, dT):
    statuses = [estimator.update(dW[k], dT[k]) for k in range(len(dW))]
    return np.array([int(s) for s in statuses])


@pytest.mark.parametrize("name", sorted(FULL_ESTIMATORS))
@pytest.mark.parametrize("J_true", [J_DIAG, J_COUPLED, J_GENERAL], ids=["diagonal", "coupled", "general"])
def test_full_estimators_converge_to_a_constant_J(name, J_true):
    estimator = FULL_ESTIMATORS[name]()
    dW = excitation(1, 1500)
    drive(estimator, dW, dW @ J_true.T)  # noise-free
    assert np.abs(estimator.J - J_true).max() < 1e-8
    assert estimator.health.updates_applied > 1400


@pytest.mark.parametrize("name", sorted(FULL_ESTIMATORS))
def test_full_estimators_converge_under_measurement_noise(name):
    rng = np.random.default_rng(2)
    estimator = FULL_ESTIMATORS[name]()
    dW = excitation(3, 3000, scale=2e-3)
    dT = dW @ J_GENERAL.T + 1e-5 * rng.normal(size=dW.shape)  # 10 um noise per sample
    drive(estimator, dW, dT)
    error = np.abs(estimator.J - J_GENERAL).max()
    start = np.abs(J_INIT - J_GENERAL).max()
    assert error < 0.03 < start
    # the filters that average (RLS, Kalman) beat the memoryless secant step
    if name != "broyden":
        broyden = FULL_ESTIMATORS["broyden"]()
        drive(broyden, dW, dT)
        assert error < np.abs(broyden.J - J_GENERAL).max()


def rotating_truth(t, omega=0.2):
    """An anisotropic orifice whose stiff axis turns about the probe at omega rad/s."""
    c, s = np.cos(omega * t), np.sin(omega * t)
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return R @ np.diag([-0.2, 1.0, -0.45]) @ R.T


@pytest.mark.parametrize(
    "make",
    [
        lambda: fw.BroydenEstimator(J_INIT, alpha=0.5),
        lambda: fw.RlsEstimator(J_INIT, forgetting=0.9),
        lambda: fw.KalmanEstimator(J_INIT, process_noise=1e-5, measurement_noise=1e-12),
        lambda: fw.LeakyBroydenEstimator(J_INIT, alpha=0.5, leak=1e-4),
    ],
    ids=["broyden", "rls", "kalman", "leaky-broyden"],
)
def test_track_a_slowly_rotating_J(make):
    n = 3000
    estimator = make()
    fixed = fw.FixedEstimator(J_INIT)
    dW = excitation(4, n)
    errors, fixed_errors = [], []
    for k in range(n):
        J_t = rotating_truth(0.01 * k)
        estimator.update(dW[k], J_t @ dW[k])
        fixed.update(dW[k], J_t @ dW[k])
        errors.append(np.abs(estimator.J - J_t).max())
        fixed_errors.append(np.abs(fixed.J - J_t).max())
    errors = np.array(errors[500:])
    assert errors.max() < 0.01
    assert np.max(fixed_errors[500:]) > 0.2  # the truth does move: not trivially met
    # and it follows: the off-diagonal coupling J[0, 2] swings through + and -
    J02 = [rotating_truth(0.01 * k)[0, 2] for k in range(n)]
    assert min(J02) < -0.1 and max(J02) > 0.1


def test_alam_recovers_a_diagonal_J():
    alam = fw.AdaptiveLeverArmEstimator(J_INIT, lam=0.6)
    dW = excitation(5, 500)
    drive(alam, dW, dW @ J_DIAG.T)
    np.testing.assert_allclose(alam.J, J_DIAG, atol=1e-12)


def test_alam_cannot_represent_a_coupled_J():
    alam = fw.AdaptiveLeverArmEstimator(J_INIT, lam=0.6, window=20)
    broyden = fw.BroydenEstimator(J_INIT)
    rng = np.random.default_rng(6)
    W = np.cumsum(excitation(6, 3000), axis=0)
    T = W @ J_COUPLED.T + 2e-6 * rng.normal(size=W.shape)
    r_alam = fw.reconstruct(alam, W, T)
    r_broyden = fw.reconstruct(broyden, W, T)
    # ALAM's estimate keeps its structure: exactly diagonal, J_yy = 1 ...
    J = alam.J
    assert np.all(J[~np.eye(3, dtype=bool)] == 0.0) and J[1, 1] == 1.0
    assert np.all(r_alam.J_history[:, 0, 2] == 0.0) and np.all(r_alam.J_history[:, 2, 0] == 0.0)
    # ... so it misses the coupling by at least its size, where Broyden finds it.
    assert np.abs(J - J_COUPLED).max() >= 0.017 - 1e-9
    assert np.abs(broyden.J - J_COUPLED).max() < 5e-3  # within the 2 um noise, well below 0.017
    # and the tip it predicts is worse (a priori: what a controller would get)
    assert r_broyden.statistics_apriori.mean * 2 < r_alam.statistics_apriori.mean


def trocar(seed, n=1500, L=0.25, d=0.18, noise=0.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    W = np.stack([0.015 * np.sin(1.9 * t), 0.01 * np.sin(0.6 * t), 0.015 * np.sin(1.3 * t + 1.0)], axis=1)
    pivot = np.array([0.0, d, 0.0])
    u = (pivot - W) / np.linalg.norm(pivot - W, axis=1)[:, None]
    T = W + L * u + noise * rng.normal(size=W.shape)
    return W, T, pivot


def test_fulcrum_finds_the_trocar_and_its_lever_arm():
    W, T, pivot = trocar(7)
    fulcrum = fw.FulcrumEstimator(J_INIT, window=50)
    result = fw.reconstruct(fulcrum, W, T)
    np.testing.assert_allclose(fulcrum.pivot, pivot, atol=1e-12)
    # J is the lever arm at the current sample; at the nominal pose it is diag(-(L-d)/d, 1, -(L-d)/d)
    lever = -(0.25 - 0.18) / 0.18
    J_nominal = fw.FulcrumEstimator.lever_arm_jacobian([0, 0, 0], [0, 0.25, 0], pivot)
    np.testing.assert_allclose(J_nominal, np.diag([lever, 1.0, lever]), atol=1e-15)
    np.testing.assert_allclose(
        fulcrum.J, fw.FulcrumEstimator.lever_arm_jacobian(W[-1], T[-1], pivot), atol=1e-10
    )
    # On a rigid trocar the exact lever arm beats the secant estimate once located:
    # the a-priori prediction error of each step, dT_k - J_{k-1} dW_k (the
    # increments of error_apriori; the cumulative error keeps the start-up
    # transient, while J = J0 until the axes spread enough).
    broyden = fw.reconstruct(fw.BroydenEstimator(J_INIT), W, T)
    step_error = lambda r: np.linalg.norm(np.diff(r.error_apriori, axis=0), axis=1)[500:]  # noqa: E731
    # (the lever arm is the local J: what remains is the curvature over a 0.3 mm step)
    assert step_error(result).mean() < 0.25 * step_error(broyden).mean()
    assert step_error(result).max() < 5e-6
    counts = result.status_counts()
    assert counts["REVERTED"] == 0 and counts["UPDATED"] > 0.9 * len(W)  # the rest: slow turns below r_eps


def test_fulcrum_with_noise_is_still_close():
    W, T, pivot = trocar(8, noise=2e-5)
    fulcrum = fw.FulcrumEstimator(J_INIT, window=100)
    fw.reconstruct(fulcrum, W, T)
    assert np.linalg.norm(fulcrum.pivot - pivot) < 5e-3  # 20 um tip noise -> a few mm on the pivot


def test_kalman_covariance_reflects_excitation():
    kalman = fw.KalmanEstimator(J_INIT, process_noise=0.0, p0=0.1)
    dW = excitation(9, 300)
    dW[:, 2] = 0.0  # never excite z
    drive(kalman, dW, dW @ J_DIAG.T)
    std = kalman.J_std
    assert np.all(std[:, :2] < 1e-3)
    np.testing.assert_allclose(std[:, 2], np.sqrt(0.1), rtol=1e-9)
    assert kalman.covariance.shape == (9, 9)
    np.testing.assert_allclose(kalman.covariance, kalman.covariance.T, atol=0)
