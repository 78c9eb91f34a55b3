"""Bad input: dW = 0, below r_eps, NaN, Inf, 1e300 (the estimate stays finite
and the status says what happened); singular or non-finite J0 and
out-of-range parameters are clear errors at construction; wrong shapes are
ValueErrors naming the argument; the safe inverse is bounded."""

from __future__ import annotations

import numpy as np
import pytest

import freewrist as fw

S = fw.EstimatorStatus
J_INIT = fw.PAPER_J_INIT

ESTIMATORS = {
    "fixed": lambda J0: fw.FixedEstimator(J0),
    "alam": lambda J0: fw.AdaptiveLeverArmEstimator(J0, lam=0.6, r_eps=1e-4),
    "broyden": lambda J0: fw.BroydenEstimator(J0, alpha=0.5, r_eps=1e-4),
    "rls": lambda J0: fw.RlsEstimator(J0),
    "kalman": lambda J0: fw.KalmanEstimator(J0),
    "leaky-broyden": lambda J0: fw.LeakyBroydenEstimator(J0, leak=0.0),
    "fulcrum": lambda J0: fw.FulcrumEstimator(J0),
    "tissue-motion": lambda J0: fw.TissueMotionEstimator(J0),
}

BAD_STEPS = [
    ("dW = 0", np.zeros(3), np.zeros(3), S.SKIPPED),
    ("below r_eps", np.array([5e-5, 2e-5, 0.0]), np.array([-1e-5, 2e-5, 0.0]), S.SKIPPED),
    ("NaN in dW", np.array([np.nan, 0.0, 1e-3]), np.array([0.0, 0.0, 1e-3]), S.REJECTED),
    ("NaN in dT", np.array([1e-3, 0.0, 0.0]), np.array([0.0, np.nan, 0.0]), S.REJECTED),
    ("Inf in dW", np.array([np.inf, 0.0, 0.0]), np.array([1e-3, 0.0, 0.0]), S.REJECTED),
    ("-Inf in dT", np.array([1e-3, 0.0, 0.0]), np.array([0.0, 0.0, -np.inf]), S.REJECTED),
    ("1e300 in dW", np.array([1e300, 0.0, 0.0]), np.array([1e-3, 0.0, 0.0]), S.REJECTED),
    ("1e300 in dT", np.array([1e-3, 0.0, 0.0]), np.array([0.0, 1e300, 0.0]), S.REJECTED),
    ("-1e300 both", np.full(3, -1e300), np.full(3, -1e300), S.REJECTED),
]


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
@pytest.mark.parametrize("what,dW,dT,expected", BAD_STEPS, ids=[b[0] for b in BAD_STEPS])
def test_bad_step_keeps_J_and_reports(name, what, dW, dT, expected):
    estimator = ESTIMATORS[name](J_INIT)
    good = np.array([1e-3, 4e-4, -7e-4])
    estimator.update(good, np.array([-2e-4, 4e-4, 1e-4]))
    before = estimator.J
    health_before = estimator.health
    status = estimator.update(dW, dT)
    assert status == expected, what
    assert np.all(np.isfinite(estimator.J))
    np.testing.assert_array_equal(estimator.J, before)
    health = estimator.health
    assert health.last_status == expected
    if expected == S.REJECTED:
        assert health.rejected == health_before.rejected + 1
        assert health.last_innovation == health_before.last_innovation or np.isnan(health_before.last_innovation)
    else:
        assert health.skipped == health_before.skipped + 1
    # a good step still works afterwards
    after = estimator.update(good, np.array([-2e-4, 4e-4, 1e-4]))
    assert after in (S.UPDATED, S.SKIPPED)
    assert np.all(np.isfinite(estimator.J))


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_bad_absolute_samples(name):
    estimator = ESTIMATORS[name](J_INIT)
    assert estimator.update_absolute([np.nan, 0, 0], [0, 0.25, 0]) == S.REJECTED
    assert not estimator.has_sample
    assert estimator.update_absolute([0, 0, 0], [0, 0.25, 0]) == S.PRIMED
    assert estimator.update_absolute([0, 0, 0], [0, np.inf, 0]) == S.REJECTED
    assert estimator.update_absolute([0, 0, 0], [0, 0.25, 0]) == S.SKIPPED  # dW = 0
    # a finite glitch is rejected but becomes the new reference, so the next step is normal
    assert estimator.update_absolute([5.0, 0, 0], [5.0, 0.25, 0]) == S.REJECTED
    status = estimator.update_absolute([5.001, 0, 0], [5.0 - 2e-4, 0.25, 0])
    assert status in (S.UPDATED, S.SKIPPED)
    assert np.all(np.isfinite(estimator.J))


def test_a_singular_update_is_reverted():
    broyden = fw.BroydenEstimator(J_INIT, alpha=1.0)
    # with alpha = 1, dT = 0 along dW = x would zero J's first column: singular
    assert broyden.update([1e-3, 0, 0], [0, 0, 0]) == S.REVERTED
    np.testing.assert_array_equal(broyden.J, J_INIT)
    assert broyden.health.reverted == 1
    # the bound: Frobenius condition number 1e3 by default
    assert fw.EstimatorLimits().max_condition == 1e3
    strict = fw.BroydenEstimator(J_INIT, alpha=1.0, limits=fw.EstimatorLimits(max_condition=50.0))
    assert strict.update([1e-3, 0, 0], [-2e-5, 0, 0]) == S.REVERTED  # J_xx = -0.02: kappa_F ~ 51
    assert fw.BroydenEstimator(J_INIT, alpha=1.0).update([1e-3, 0, 0], [-2e-5, 0, 0]) == S.UPDATED


def test_kalman_and_rls_revert_keeps_their_covariance():
    for estimator in (fw.KalmanEstimator(J_INIT, p0=100.0), fw.RlsEstimator(J_INIT, p0=1e9)):
        P = estimator.covariance
        J = estimator.J
        # a huge prior uncertainty makes the first step an exact secant: dT = 0 -> singular
        status = estimator.update([1e-3, 0, 0], [0, 0, 0])
        assert status == S.REVERTED
        np.testing.assert_array_equal(estimator.J, J)
        np.testing.assert_array_equal(estimator.covariance, P)  # a reverted call has no effect at all


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
@pytest.mark.parametrize(
    "J0",
    [
        np.zeros((3, 3)),
        np.diag([0.0, 1.0, -0.15]),
        np.ones((3, 3)),
        np.diag([-1e-5, 1.0, -0.15]),
        np.diag([np.nan, 1.0, -0.15]),
        np.diag([-0.15, np.inf, -0.15]),
    ],
    ids=["zero", "singular", "rank-one", "ill-conditioned", "nan", "inf"],
)
def test_bad_J0_is_a_clear_error_at_construction(name, J0):
    with pytest.raises(fw.ConfigError, match=r"\.J0: "):
        ESTIMATORS[name](J0)
    assert issubclass(fw.ConfigError, ValueError)
    estimator = ESTIMATORS[name](J_INIT)
    with pytest.raises(fw.ConfigError, match=r"\.J0: "):
        estimator.reset(J0)
    np.testing.assert_array_equal(estimator.J, J_INIT)


@pytest.mark.parametrize(
    "make,field",
    [
        (lambda: fw.BroydenEstimator(J_INIT, alpha=0.0), "BroydenEstimator.alpha"),
        (lambda: fw.BroydenEstimator(J_INIT, alpha=1.2), "BroydenEstimator.alpha"),
        (lambda: fw.BroydenEstimator(J_INIT, alpha=float("nan")), "BroydenEstimator.alpha"),
        (lambda: fw.BroydenEstimator(J_INIT, r_eps=0.0), "BroydenEstimator.r_eps"),
        (lambda: fw.BroydenEstimator(J_INIT, r_eps=-1e-4), "BroydenEstimator.r_eps"),
        (lambda: fw.FixedEstimator(J_INIT, r_eps=float("inf")), "FixedEstimator.r_eps"),
        (lambda: fw.AdaptiveLeverArmEstimator(J_INIT, lam=0.0), "AdaptiveLeverArmEstimator.lam"),
        (lambda: fw.AdaptiveLeverArmEstimator(J_INIT, lam=1.5), "AdaptiveLeverArmEstimator.lam"),
        (lambda: fw.AdaptiveLeverArmEstimator(J_INIT, window=0), "AdaptiveLeverArmEstimator.window"),
        (lambda: fw.AdaptiveLeverArmEstimator(J_INIT, axis_eps=-1.0), "AdaptiveLeverArmEstimator.axis_eps"),
        (lambda: fw.AdaptiveLeverArmEstimator(np.eye(3) * 0.5), "AdaptiveLeverArmEstimator.J0"),
        (lambda: fw.RlsEstimator(J_INIT, forgetting=0.0), "RlsEstimator.forgetting"),
        (lambda: fw.RlsEstimator(J_INIT, forgetting=1.01), "RlsEstimator.forgetting"),
        (lambda: fw.RlsEstimator(J_INIT, p0=0.0), "RlsEstimator.p0"),
        (lambda: fw.RlsEstimator(J_INIT, max_trace=10.0), "RlsEstimator.max_trace"),
        (lambda: fw.KalmanEstimator(J_INIT, process_noise=-1e-9), "KalmanEstimator.process_noise"),
        (lambda: fw.KalmanEstimator(J_INIT, measurement_noise=-1e-9), "KalmanEstimator.measurement_noise"),
        (lambda: fw.KalmanEstimator(J_INIT, measurement_noise=0.0), "KalmanEstimator.measurement_noise"),
        (lambda: fw.KalmanEstimator(J_INIT, p0=-1.0), "KalmanEstimator.p0"),
        (lambda: fw.LeakyBroydenEstimator(J_INIT, leak=1.0), "LeakyBroydenEstimator.leak"),
        (lambda: fw.LeakyBroydenEstimator(J_INIT, leak=-0.1), "LeakyBroydenEstimator.leak"),
        (lambda: fw.LeakyBroydenEstimator(J_INIT, J_prior=np.ones((3, 3))), "LeakyBroydenEstimator.J_prior"),
        (lambda: fw.FulcrumEstimator(J_INIT, window=1), "FulcrumEstimator.window"),
        (lambda: fw.FulcrumEstimator(J_INIT, min_spread=0.0), "FulcrumEstimator.min_spread_rad"),
        (lambda: fw.FulcrumEstimator(J_INIT, probe_length=-0.25), "FulcrumEstimator.probe_length_m"),
        (lambda: fw.TissueMotionEstimator(J_INIT, r_eps=0.0), "TissueMotionEstimator.r_eps"),
        (lambda: fw.TissueMotionConfig(measurement_noise_m=0.0), "TissueMotionConfig.measurement_noise_m"),
        (lambda: fw.TissueMotionConfig(J_memory_s=float("nan")), "TissueMotionConfig.J_memory_s"),
        (lambda: fw.TissueMotionConfig(initial_frequency_hz=0.05), "TissueMotionConfig.initial_frequency_hz"),
        (lambda: fw.TissueMotionConfig(frequency_step_hz=1e-4), "TissueMotionConfig.frequency_step_hz"),
        (lambda: fw.TissueMotionConfig(max_frequency_hz=0.09), "TissueMotionConfig.max_frequency_hz"),
        (lambda: fw.TissueMotionConfig(max_tissue_speed_m_s=-1.0), "TissueMotionConfig.max_tissue_speed_m_s"),
        (lambda: fw.TissueMotionConfig(frequency_memory_s=float("inf")), "TissueMotionConfig.frequency_memory_s"),
        (lambda: fw.EstimatorLimits(max_condition=1.0), "EstimatorLimits.max_condition"),
        (lambda: fw.EstimatorLimits(max_step_m=0.0), "EstimatorLimits.max_step_m"),
        (lambda: fw.EstimatorLimits(max_norm=float("nan")), "EstimatorLimits.max_norm"),
    ],
)
def test_out_of_range_parameter_names_it(make, field):
    with pytest.raises(fw.ConfigError) as info:
        make()
    assert field in str(info.value)


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_wrong_shapes_are_value_errors_naming_the_argument(name):
    estimator = ESTIMATORS[name](J_INIT)
    with pytest.raises(ValueError, match="dW: expected shape"):
        estimator.update([1e-3, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="dT: expected shape"):
        estimator.update([1e-3, 0.0, 0.0], np.zeros((3, 1)))
    with pytest.raises(ValueError, match="W: expected shape"):
        estimator.update_absolute(np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError, match="J0: expected shape"):
        ESTIMATORS[name](np.eye(2))
    with pytest.raises(TypeError):
        estimator.update("abc", [0, 0, 0])


def test_safe_inverse():
    assert fw.SAFE_INVERSE_MIN_SINGULAR_VALUE == 0.05
    broyden = fw.BroydenEstimator(J_INIT)
    np.testing.assert_allclose(broyden.safe_inverse(), np.linalg.inv(J_INIT), atol=1e-14)
    near = np.diag([-0.001, 1.0, -0.2])
    inv = fw.clamped_inverse(near)
    assert np.linalg.norm(inv, 2) == pytest.approx(20.0)  # gain capped at 1 / 0.05
    assert inv[0, 0] == pytest.approx(-20.0) and inv[2, 2] == pytest.approx(-5.0)
    np.testing.assert_array_equal(fw.clamped_inverse(np.full((3, 3), np.nan)), np.zeros((3, 3)))
    assert np.linalg.norm(broyden.safe_inverse(0.5), 2) == pytest.approx(2.0)
    assert fw.frobenius_condition_number(np.zeros((3, 3))) == np.inf


def test_health_record():
    broyden = fw.BroydenEstimator(J_INIT)
    h = broyden.health
    assert (h.updates_applied, h.skipped, h.rejected, h.reverted, h.primed) == (0, 0, 0, 0, 0)
    assert np.isnan(h.last_innovation)
    assert h.condition_number == pytest.approx(1 / 0.15)
    broyden.update([1e-3, 0, 0], [-3e-4, 0, 0])
    broyden.update([0, 0, 0], [0, 0, 0])
    broyden.update([np.nan, 0, 0], [0, 0, 0])
    h = broyden.health
    assert (h.updates_applied, h.skipped, h.rejected) == (1, 1, 1)
    assert h.last_innovation == 0.0  # dW = 0 and dT = 0: no surprise
    d = h.as_dict()
    assert d["last_status"] == "REJECTED" and d["updates_applied"] == 1
    broyden.reset()
    assert broyden.health.updates_applied == 0
    np.testing.assert_array_equal(broyden.J, J_INIT)


@pytest.mark.parametrize("name", sorted(set(ESTIMATORS) - {"tissue-motion"}))
def test_estimators_without_a_tissue_model_say_so(name):
    # They read all of dT as J dW: no tissue motion, whatever they were fed.
    e = ESTIMATORS[name](J_INIT)
    rng = np.random.default_rng(3)
    for _ in range(50):
        e.update(rng.normal(0, 1e-3, 3), rng.normal(0, 1e-3, 3))
    motion = e.tissue_motion
    assert motion.modelled is False
    assert np.isnan(motion.breathing_frequency_hz)
    for field in ("I_displacement_m", "I_velocity_m_s", "I_breathing_m", "I_breathing_amplitude_m"):
        assert np.array_equal(getattr(motion, field), np.zeros(3)), field


def test_tissue_motion_config_has_the_cpp_names_and_refuses_unknown_ones():
    import re
    from pathlib import Path

    header = (Path(__file__).resolve().parents[2] / "include/freewrist/estimation/tissue_motion_estimator.hpp").read_text()
    struct = header[header.index("struct TissueMotionConfig {"):header.index("void validate(")]
    cpp_fields = re.findall(r"^\s*double (\w+) = ", struct, flags=re.M)
    config = fw.TissueMotionConfig()
    assert list(config.as_dict()) == cpp_fields
    assert len(cpp_fields) == 16
    with pytest.raises(TypeError, match="unknown field 'measurement_noise'"):
        fw.TissueMotionConfig(measurement_noise=5e-6)
    # A field set after construction is validated when an estimator takes the config.
    config.frequency_memory_s = -1.0
    with pytest.raises(fw.ConfigError, match="TissueMotionEstimator.config.frequency_memory_s"):
        fw.TissueMotionEstimator(J_INIT, config)
    with pytest.raises(fw.ConfigError, match="TissueMotionConfig.frequency_memory_s"):
        config.validate()
    e = fw.TissueMotionEstimator(J_INIT, fw.TissueMotionConfig(J_change_per_m=3.0))
    assert e.config.J_change_per_m == 3.0 and e.name == "tissue-motion"
