"""freewrist.reconstruct: the batch C++ call against the NumPy reference loop,
a posteriori and a priori, J history, statuses, statistics, what it does to
the estimator, and its errors."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import freewrist as fw
import reference_estimators as ref

J_INIT = fw.PAPER_J_INIT
J_TRUE = np.array([[-0.2, 0.01, -0.03], [0.0, 1.0, 0.01], [-0.02, 0.0, -0.35]])

PAIRS = {
    "fixed": (lambda: fw.FixedEstimator(J_INIT), lambda: ref.RefFixed(J_INIT)),
    "alam": (lambda: fw.AdaptiveLeverArmEstimator(J_INIT), lambda: ref.RefAlam(J_INIT)),
    "broyden": (lambda: fw.BroydenEstimator(J_INIT), lambda: ref.RefBroyden(J_INIT)),
    "rls": (lambda: fw.RlsEstimator(J_INIT), lambda: ref.RefRls(J_INIT)),
    "kalman": (lambda: fw.KalmanEstimator(J_INIT), lambda: ref.RefKalman(J_INIT)),
    "leaky-broyden": (lambda: fw.LeakyBroydenEstimator(J_INIT), lambda: ref.RefLeakyBroyden(J_INIT)),
    "fulcrum": (lambda: fw.FulcrumEstimator(J_INIT), lambda: ref.RefFulcrum(J_INIT)),
}


def log(seed=0, n=1200):
    """A rigid probe through a pivot 0.2 m from W, plus an elastic drift of the
    tip (so no estimator is exact), with pauses: a hand-guided session."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    W = np.stack([0.02 * np.sin(1.7 * t), 0.01 * np.sin(0.5 * t), 0.02 * np.cos(1.1 * t)], axis=1)
    if n > 360:
        W[300:360] = W[300]  # a pause
    pivot = np.array([0.0, 0.2, 0.0]) + np.outer(t, [0.001, 0.0, 0.0005])
    u = (pivot - W) / np.linalg.norm(pivot - W, axis=1)[:, None]
    T = W + 0.25 * u + 1e-6 * rng.normal(size=W.shape)
    return W, T


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_matches_the_reference_loop(name):
    make, make_ref = PAIRS[name]
    W, T = log(1)
    estimator = make()
    result = fw.reconstruct(estimator, W, T)
    T_rec, T_rec_apriori, J_history, status = ref.reconstruct(make_ref(), W, T)
    np.testing.assert_array_equal(result.status, status)
    np.testing.assert_allclose(result.J_history, J_history, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.T_rec, T_rec, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.T_rec_apriori, T_rec_apriori, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.error, T - T_rec, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.error_apriori, T - T_rec_apriori, rtol=0, atol=1e-12)
    for got, expected in ((result.statistics, ref.statistics(T - T_rec)),
                          (result.statistics_apriori, ref.statistics(T - T_rec_apriori))):
        assert got.count == expected["count"] == len(W)
        for key in ("mean", "std", "rms", "max"):
            assert getattr(got, key) == pytest.approx(expected[key], rel=1e-9, abs=1e-15)
    assert result.estimator_name == estimator.name == name
    assert result.status[0] == int(fw.EstimatorStatus.PRIMED)
    assert np.sum(result.status == int(fw.EstimatorStatus.SKIPPED)) >= 59  # the pause


def test_definitions_and_shapes():
    W, T = log(2)
    result = fw.reconstruct(fw.BroydenEstimator(J_INIT), W, T)
    n = len(W)
    assert len(result) == n
    for name in ("T_rec", "error", "T_rec_apriori", "error_apriori"):
        array = getattr(result, name)
        assert array.shape == (n, 3) and array.dtype == np.float64
        assert not array.flags.writeable  # a view of the C++ result, read-only
    assert result.J_history.shape == (n, 3, 3)
    assert result.status.shape == (n,) and result.status.dtype == np.uint8
    np.testing.assert_array_equal(result.T_rec[0], T[0])
    np.testing.assert_array_equal(result.error[0], 0.0)
    dW = np.diff(W, axis=0)
    # a posteriori: T_rec[k] - T_rec[k-1] = J_k dW_k; a priori: J_{k-1} dW_k
    np.testing.assert_allclose(np.diff(result.T_rec, axis=0), np.einsum("kij,kj->ki", result.J_history[1:], dW),
                               atol=1e-15)
    np.testing.assert_allclose(np.diff(result.T_rec_apriori, axis=0),
                               np.einsum("kij,kj->ki", result.J_history[:-1], dW), atol=1e-15)
    # the a-posteriori figure (the paper's) is the flattering one
    assert result.statistics.mean < result.statistics_apriori.mean
    counts = result.status_counts()
    assert sum(counts.values()) == n and counts["PRIMED"] == 1
    # arrays stay valid after the result object is dropped (they keep it alive)
    T_rec = result.T_rec
    del result
    assert np.isfinite(T_rec).all()


def test_estimator_is_mutated_and_reset_by_default():
    W, T = log(3)
    broyden = fw.BroydenEstimator(J_INIT)
    first = fw.reconstruct(broyden, W, T)
    np.testing.assert_array_equal(broyden.J, first.J_history[-1])  # ends in its final state
    assert not np.allclose(broyden.J, J_INIT)
    second = fw.reconstruct(broyden, W, T)  # reset=True: same start, same result
    np.testing.assert_array_equal(second.T_rec, first.T_rec)
    warm = fw.reconstruct(broyden, W, T, reset=False)  # continues from the learnt J
    np.testing.assert_array_equal(warm.J_history[0], first.J_history[-1])
    assert warm.status[0] == int(fw.EstimatorStatus.PRIMED)  # the stored sample was forgotten
    assert not np.array_equal(warm.T_rec, first.T_rec)
    # on a constant J, the learnt J predicts the first steps of a second run far better than J0
    rng = np.random.default_rng(30)
    W_lin = np.cumsum(rng.normal(scale=1e-3, size=(400, 3)), axis=0)
    T_lin = W_lin @ J_TRUE.T
    cold = fw.reconstruct(broyden, W_lin, T_lin)
    warm = fw.reconstruct(broyden, W_lin, T_lin, reset=False)
    assert warm.statistics_apriori.max < 1e-9 < 1e-4 < cold.statistics_apriori.max
    # clone() keeps the original untouched
    pristine = fw.BroydenEstimator(J_INIT)
    clone = pristine.clone()
    fw.reconstruct(clone, W, T)
    np.testing.assert_array_equal(pristine.J, J_INIT)
    assert type(copy.deepcopy(pristine)) is fw.BroydenEstimator


def test_the_paper_ordering_on_a_deforming_orifice():
    """Movement-2-like data: Broyden and ALAM beat the fixed lever arm by far."""
    W, T = log(4)
    stats = {
        name: fw.reconstruct(make(), W, T).statistics.mean
        for name, make in {
            "fixed": lambda: fw.FixedEstimator(fw.PAPER_FIXED_RCM_J),
            "alam": lambda: fw.AdaptiveLeverArmEstimator(J_INIT),
            "broyden": lambda: fw.BroydenEstimator(J_INIT),
        }.items()
    }
    assert stats["broyden"] * 10 < stats["fixed"]
    assert stats["alam"] * 10 < stats["fixed"]


def test_errors():
    broyden = fw.BroydenEstimator(J_INIT)
    W, T = log(5, n=50)
    with pytest.raises(ValueError, match="W: expected shape"):
        fw.reconstruct(broyden, W[:, :2], T)
    with pytest.raises(ValueError, match="T: expected shape"):
        fw.reconstruct(broyden, W, T[:-1])
    bad = T.copy()
    bad[17, 1] = np.nan
    with pytest.raises(ValueError, match="T: row 17 is not finite"):
        fw.reconstruct(broyden, W, bad)
    with pytest.raises(ValueError, match="at least one sample"):
        fw.reconstruct(broyden, np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(TypeError):
        fw.reconstruct(np.eye(3), W, T)


def test_reconstruction_statistics_function():
    e = np.array([[0, 0, 0], [3, 4, 0], [0, 0, 1], [0, 0, -2.0]])
    s = fw.reconstruction_statistics(e)
    assert (s.count, s.mean, s.max) == (4, 2.0, 5.0)
    assert s.std == pytest.approx(np.std([0, 5, 1, 2]))
    assert s.rms == pytest.approx(np.sqrt(30 / 4))
    assert s.as_dict() == {"count": 4, "mean": 2.0, "std": s.std, "rms": s.rms, "max": 5.0}
    with pytest.raises(ValueError, match="error: expected shape"):
        fw.reconstruction_statistics(np.zeros(3))


def test_non_contiguous_and_integer_input_is_converted():
    W, T = log(6, n=300)
    wide = np.hstack([W, T])  # (N, 6): column slices are strided views
    expected = fw.reconstruct(fw.BroydenEstimator(J_INIT), W, T)
    strided = fw.reconstruct(fw.BroydenEstimator(J_INIT), wide[:, :3], wide[:, 3:])
    fortran = fw.reconstruct(fw.BroydenEstimator(J_INIT), np.asfortranarray(W), np.asfortranarray(T))
    np.testing.assert_array_equal(strided.T_rec, expected.T_rec)
    np.testing.assert_array_equal(fortran.J_history, expected.J_history)
    integer = fw.reconstruct(fw.FixedEstimator(J_INIT), np.zeros((4, 3), dtype=int), np.ones((4, 3), dtype=int))
    np.testing.assert_array_equal(integer.T_rec, np.ones((4, 3)))
