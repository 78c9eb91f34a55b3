"""Every estimator equals its independent NumPy re-implementation
(reference_estimators.py) to 1e-12, step by step over 1,000 random steps that
include bad samples; Algorithms 1 and 2 of the paper, transcribed literally,
equal freewrist.reconstruct."""

from __future__ import annotations

import numpy as np
import pytest

import freewrist as fw
import reference_estimators as ref

J_INIT = np.diag([-0.15, 1.0, -0.15])
J_COUPLED = np.array([[-0.22, 0.02, -0.03], [0.01, 1.0, 0.02], [-0.025, 0.01, -0.31]])
N_STEPS = 1000
TOL = 1e-12

BAD_KINDS = ["zero", "below_r_eps", "nan_dW", "nan_dT", "inf_dW", "inf_dT", "huge_dW", "huge_dT", "tiny_lateral"]


def random_steps(seed, J_true, n=N_STEPS, noise=1e-5, bad_fraction=0.12):
    """Random 10 ms steps (0.2-3 mm, all directions), dT = J_true dW + noise,
    with a sprinkling of every kind of bad or degenerate sample."""
    rng = np.random.default_rng(seed)
    dW = rng.normal(size=(n, 3))
    dW *= (rng.uniform(2e-4, 3e-3, n) / np.linalg.norm(dW, axis=1))[:, None]
    dT = dW @ J_true.T + noise * rng.normal(size=(n, 3))
    kinds = np.array([None] * n, dtype=object)
    for k in rng.choice(np.arange(5, n), size=int(bad_fraction * n), replace=False):
        kind = BAD_KINDS[rng.integers(len(BAD_KINDS))]
        kinds[k] = kind
        if kind == "zero":
            dW[k] = 0.0
            dT[k] = 0.0
        elif kind == "below_r_eps":
            dW[k] *= 5e-5 / np.linalg.norm(dW[k])
        elif kind == "nan_dW":
            dW[k, rng.integers(3)] = np.nan
        elif kind == "nan_dT":
            dT[k, rng.integers(3)] = np.nan
        elif kind == "inf_dW":
            dW[k, rng.integers(3)] = np.inf
        elif kind == "inf_dT":
            dT[k, rng.integers(3)] = -np.inf
        elif kind == "huge_dW":
            dW[k, rng.integers(3)] = 1e300
        elif kind == "huge_dT":
            dT[k, rng.integers(3)] = 1e300
        elif kind == "tiny_lateral":  # |dW| >= r_eps but one lateral component ~ 0
            dW[k, 2 * rng.integers(2)] = 1e-9
            dT[k] = J_true @ dW[k]
    return dW, dT, kinds


def run_pair(cpp, reference, dW, dT, craft=None, check_extra=None):
    """Drive both step by step; compare status, J, innovation every step."""
    counts = np.zeros(5, dtype=int)
    for k in range(len(dW)):
        dT_k = dT[k]
        if craft is not None:
            dT_k = craft(k, reference, dW[k], dT_k)
        status = cpp.update(dW[k], dT_k)
        expected = reference.update(dW[k], dT_k)
        assert int(status) == expected, f"step {k}: status {status} vs reference {expected}"
        assert np.all(np.isfinite(cpp.J)), f"step {k}: non-finite J"
        np.testing.assert_allclose(cpp.J, reference.J, rtol=0, atol=TOL, err_msg=f"step {k}")
        if status != fw.EstimatorStatus.REJECTED:
            assert cpp.health.last_innovation == pytest.approx(reference.last_innovation, rel=1e-9, abs=1e-15)
        if check_extra is not None:
            check_extra(k, cpp, reference)
        counts[int(status)] += 1
    health = cpp.health
    assert health.updates_applied == counts[ref.UPDATED]
    assert health.skipped == counts[ref.SKIPPED]
    assert health.rejected == counts[ref.REJECTED]
    assert health.reverted == counts[ref.REVERTED]
    return counts


def crafted_singular(every, alpha):
    """At every `every`-th step, a dT that makes the Broyden candidate singular:
    dT = J dW (1 - 1/alpha) gives J + (J dW - J dW/alpha - J dW) ... = J (I - dW dW^T/|dW|^2)."""

    def craft(k, reference, dW_k, dT_k):
        if k % every == every - 1 and np.all(np.isfinite(dW_k)) and np.linalg.norm(dW_k) >= 1e-4:
            return reference.J @ dW_k * (1.0 - 1.0 / alpha)
        return dT_k

    return craft


def test_fixed_matches_reference():
    dW, dT, _ = random_steps(1, J_COUPLED)
    counts = run_pair(fw.FixedEstimator(J_INIT), ref.RefFixed(J_INIT), dW, dT)
    assert counts[ref.UPDATED] > 800 and counts[ref.SKIPPED] > 0 and counts[ref.REJECTED] > 0


@pytest.mark.parametrize("alpha", [0.5, 1.0, 0.1])
def test_broyden_matches_reference(alpha):
    dW, dT, _ = random_steps(2, J_COUPLED)
    counts = run_pair(
        fw.BroydenEstimator(J_INIT, alpha=alpha),
        ref.RefBroyden(J_INIT, alpha=alpha),
        dW,
        dT,
        craft=crafted_singular(97, alpha) if alpha == 1.0 else None,
    )
    assert counts[ref.UPDATED] > 700 and counts[ref.SKIPPED] > 0 and counts[ref.REJECTED] > 0
    if alpha == 1.0:
        assert counts[ref.REVERTED] >= 5


@pytest.mark.parametrize("window,axis_eps,lam", [(1, 1e-5, 0.6), (5, 1e-5, 0.6), (20, 3e-4, 0.3), (1, 1e-5, 1.0)])
def test_alam_matches_reference(window, axis_eps, lam):
    J_true = np.diag([-0.25, 1.0, -0.4])
    dW, dT, kinds = random_steps(3 + window, J_true, noise=2e-6)
    cpp = fw.AdaptiveLeverArmEstimator(J_INIT, lam=lam, window=window, axis_eps=axis_eps)
    reference = ref.RefAlam(J_INIT, lam=lam, window=window, axis_eps=axis_eps)

    def structure(k, c, r):
        J = c.J
        assert J[1, 1] == 1.0 and np.count_nonzero(J - np.diag(np.diag(J))) == 0
        assert c.window_fill == min(len(r.samples), window)

    counts = run_pair(cpp, reference, dW, dT, check_extra=structure)
    assert counts[ref.UPDATED] > 700 and counts[ref.SKIPPED] > 0 and counts[ref.REJECTED] > 0
    assert np.any(kinds == "tiny_lateral")


def test_rls_matches_reference():
    dW, dT, _ = random_steps(4, J_COUPLED)

    def covariance(k, c, r):
        np.testing.assert_allclose(c.covariance, r.P, rtol=1e-9, atol=1e-9 * np.abs(r.P).max())

    counts = run_pair(
        fw.RlsEstimator(J_INIT, forgetting=0.97), ref.RefRls(J_INIT, forgetting=0.97), dW, dT, check_extra=covariance
    )
    assert counts[ref.UPDATED] > 700


def test_rls_trace_cap_matches_reference():
    # Excitation along x only: without the cap P would wind up in y and z.
    rng = np.random.default_rng(5)
    dW = np.zeros((N_STEPS, 3))
    dW[:, 0] = rng.choice([-1, 1], N_STEPS) * rng.uniform(2e-4, 2e-3, N_STEPS)
    dT = dW @ J_COUPLED.T
    cpp = fw.RlsEstimator(J_INIT, forgetting=0.95, p0=1e4)
    reference = ref.RefRls(J_INIT, forgetting=0.95, p0=1e4)
    run_pair(cpp, reference, dW, dT)
    assert np.trace(cpp.covariance) == pytest.approx(3e4, rel=1e-9)  # capped, not 1e4 * 0.95^-1000


def test_kalman_matches_reference():
    dW, dT, _ = random_steps(6, J_COUPLED)

    def covariance(k, c, r):
        np.testing.assert_allclose(c.covariance, r.P, rtol=1e-9, atol=1e-12 * np.abs(r.P).max())

    counts = run_pair(
        fw.KalmanEstimator(J_INIT, process_noise=1e-6, measurement_noise=1e-10),
        ref.RefKalman(J_INIT, process_noise=1e-6, measurement_noise=1e-10),
        dW,
        dT,
        check_extra=covariance,
    )
    assert counts[ref.UPDATED] > 700 and counts[ref.SKIPPED] > 0


@pytest.mark.parametrize("leak", [1e-3, 0.05, 0.0])
def test_leaky_broyden_matches_reference(leak):
    prior = np.diag([-0.25, 1.0, -0.25])
    dW, dT, _ = random_steps(7, J_COUPLED)
    counts = run_pair(
        fw.LeakyBroydenEstimator(J_INIT, alpha=0.5, leak=leak, J_prior=prior),
        ref.RefLeakyBroyden(J_INIT, alpha=0.5, leak=leak, J_prior=prior),
        dW,
        dT,
    )
    assert counts[ref.UPDATED] > 700


def test_leaky_broyden_without_leak_is_broyden():
    dW, dT, _ = random_steps(8, J_COUPLED)
    leaky = fw.LeakyBroydenEstimator(J_INIT, alpha=0.5, leak=0.0)
    plain = fw.BroydenEstimator(J_INIT, alpha=0.5)
    for k in range(N_STEPS):
        assert leaky.update(dW[k], dT[k]) == plain.update(dW[k], dT[k])
        np.testing.assert_array_equal(leaky.J, plain.J)


def trocar_samples(seed, n=N_STEPS, L=0.25, pivot=(0.004, 0.2, -0.003), noise=2e-6, bad=True, from_origin=False):
    """Absolute W, T of a rigid probe through a (slowly drifting) pivot point.
    from_origin: the walk starts at W[0] = 0 (a pivot on +y then puts the first
    axis along y), otherwise it is centred on 0."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    phase = rng.uniform(0, 2 * np.pi, 3)
    W = np.stack(
        [0.02 * np.sin(2.1 * t + phase[0]), 0.008 * np.sin(0.9 * t + phase[1]), 0.02 * np.sin(1.7 * t + phase[2])],
        axis=1,
    )
    W += np.cumsum(rng.normal(scale=2e-4, size=(n, 3)), axis=0)  # hand tremor
    W -= W[0] if from_origin else W.mean(axis=0)
    p = np.asarray(pivot) + np.outer(np.linspace(0, 1, n), [0.002, 0.003, 0.0])
    u = p - W
    u /= np.linalg.norm(u, axis=1)[:, None]
    T = W + L * u + noise * rng.normal(size=(n, 3))
    kinds = np.array([None] * n, dtype=object)
    if bad:
        for k in rng.choice(np.arange(5, n), size=n // 12, replace=False):
            kind = ["nan_W", "nan_T", "degenerate", "stationary", "huge"][rng.integers(5)]
            kinds[k] = kind
            if kind == "nan_W":
                W[k, rng.integers(3)] = np.nan
            elif kind == "nan_T":
                T[k, rng.integers(3)] = np.nan
            elif kind == "degenerate":
                T[k] = W[k]
            elif kind == "stationary":
                W[k] = W[k - 1]
                T[k] = T[k - 1]
            elif kind == "huge":
                W[k, 0] = 1e300
    return W, T, kinds


def test_fulcrum_matches_reference_absolute():
    W, T, _ = trocar_samples(9)
    cpp = fw.FulcrumEstimator(J_INIT, window=40)
    reference = ref.RefFulcrum(J_INIT, window=40)
    counts = np.zeros(5, dtype=int)
    for k in range(len(W)):
        status = cpp.update_absolute(W[k], T[k])
        expected = reference.update_absolute(W[k], T[k])
        assert int(status) == expected, f"step {k}"
        np.testing.assert_allclose(cpp.J, reference.J, rtol=0, atol=TOL, err_msg=f"step {k}")
        if cpp.has_pivot:
            np.testing.assert_allclose(cpp.pivot, reference.pivot, rtol=0, atol=TOL)
        counts[int(status)] += 1
    assert counts[ref.UPDATED] > 700 and counts[ref.REJECTED] > 0 and counts[ref.SKIPPED] > 0
    assert counts[ref.PRIMED] == 1


def test_fulcrum_matches_reference_deltas():
    # The insertion frame at the first sample: W0 = 0 and the probe along +y,
    # the nominal pose update(dW, dT) integrates from.
    W, T, _ = trocar_samples(10, pivot=(0.0, 0.2, 0.0), bad=False, from_origin=True, noise=0.0)
    np.testing.assert_allclose(T[0], [0.0, 0.25, 0.0], atol=1e-15)
    dW = np.diff(W, axis=0)
    dT = np.diff(T, axis=0)
    cpp = fw.FulcrumEstimator(J_INIT, window=60)
    reference = ref.RefFulcrum(J_INIT, window=60)
    counts = run_pair(cpp, reference, dW, dT)
    assert counts[ref.UPDATED] > 700


def breathing_steps(seed, n=N_STEPS, hz=0.27, amplitude=(3e-4, 1e-4, 6e-4), drift=(2e-5, 0.0, -1e-5)):
    """random_steps with the tissue's own motion added to dT: a sinusoid per axis and a creep."""
    dW, dT, kinds = random_steps(seed, J_COUPLED, n=n)
    t = np.arange(n + 1) * 0.01
    d = np.outer(np.sin(2 * np.pi * hz * t + 0.4), amplitude) + np.outer(t, drift)
    return dW, dT + np.diff(d, axis=0), kinds


def tissue_motion_check(k, c, r):
    np.testing.assert_allclose(c.state, r.X, rtol=0, atol=1e-9 * np.abs(r.X).max(), err_msg=f"step {k}")
    np.testing.assert_allclose(c.covariance, r.P, rtol=1e-9, atol=1e-12 * np.abs(r.P).max(), err_msg=f"step {k}")
    assert c.breathing_frequency_hz == pytest.approx(r.f, abs=1e-9), f"step {k}"
    # Absolute tolerance: a billionth of the detection level (30 r) or of the peak, whichever is larger.
    np.testing.assert_allclose(c.bin_powers, r.power, rtol=1e-7, atol=1e-9 * max(r.power.max(), 30 * r.r),
                               err_msg=f"step {k}")
    motion, expected = c.tissue_motion, r.tissue_motion()
    assert motion.modelled
    for field in ("I_displacement_m", "I_velocity_m_s", "I_breathing_m", "I_breathing_amplitude_m"):
        np.testing.assert_allclose(getattr(motion, field), expected[field], rtol=1e-9, atol=1e-12,
                                   err_msg=f"step {k}: {field}")


@pytest.mark.parametrize("config", [{}, {"initial_frequency_hz": 0.6, "J_memory_s": float("inf")},
                                    {"J_change_per_m": 0.0, "frequency_step_hz": 0.02, "frequency_memory_s": 4.0,
                                     "measurement_noise_m": 2e-5, "max_tissue_speed_m_s": 0.05}])
def test_tissue_motion_matches_reference(config):
    dW, dT, kinds = breathing_steps(14)
    limits = fw.EstimatorLimits(max_condition=50.0)
    cpp = fw.TissueMotionEstimator(J_INIT, fw.TissueMotionConfig(**config), limits=limits)
    reference = ref.RefTissueMotion(J_INIT, max_condition=50.0, **config)
    counts = run_pair(cpp, reference, dW, dT, craft=crafted_revert_and_glitch(89, 97),
                      check_extra=tissue_motion_check)
    assert counts[ref.UPDATED] > 700 and counts[ref.SKIPPED] > 0 and counts[ref.REJECTED] > 0
    if config.get("J_change_per_m", 10.0) > 0:  # else J's gain along the step is too small to reach J_xx = 0
        assert counts[ref.REVERTED] >= 3
    # The glitches that pass the screening (5 mm in 10 ms) were refused by the plausibility gate.
    assert counts[ref.REJECTED] >= sum(1 for k in kinds if k in ("nan_dW", "nan_dT", "inf_dW", "inf_dT", "huge_dW",
                                                                 "huge_dT")) + 5


def crafted_revert_and_glitch(every_revert, every_glitch):
    """At every `every_revert`-th step, a 3 mm step along x and a dT that takes J_xx to about zero: the
    candidate's condition number exceeds limits.max_condition (the plausibility gate lets it through), the
    update is REVERTED. At every `every_glitch`-th step, 5 mm more at the tip: no tissue moves so fast, the
    gate REJECTS it."""

    def craft(k, reference, dW_k, dT_k):
        if not (np.all(np.isfinite(dW_k)) and np.all(np.isfinite(dT_k)) and np.abs(dT_k).max() < 1.0):
            return dT_k
        if k % every_revert == every_revert - 1:
            dW_k[:] = [3e-3, 0.0, 0.0]
            return reference.J @ dW_k - np.array([reference.J[0, 0] * 3e-3, 0.0, 0.0])
        if k % every_glitch == every_glitch - 1:
            return dT_k + np.array([0.0, 5e-3, 0.0])
        return dT_k

    return craft


def test_tissue_motion_absolute_samples_and_sequences_match_reference():
    dW, dT, _ = breathing_steps(15, n=600)
    W = np.vstack([np.zeros(3), np.cumsum(np.nan_to_num(dW, nan=0.0, posinf=0.0, neginf=0.0), axis=0)])
    W = np.where(np.abs(W) > 1.0, 0.0, W)
    T = W @ J_COUPLED.T + [0.0, 0.25, 0.0]
    T[1:] += np.cumsum(np.diff(np.outer(np.sin(2 * np.pi * 0.3 * np.arange(601) * 0.01), [4e-4, 0, 7e-4]), axis=0),
                       axis=0)
    W[77, 1] = np.nan  # a lost sample
    cpp = fw.TissueMotionEstimator(J_INIT)
    reference = ref.RefTissueMotion(J_INIT)
    for k in range(len(W)):
        if k in (200, 400):  # a new sequence: the displacement restarts, the rest is kept
            cpp.begin_sequence()
            reference.begin_sequence()
            np.testing.assert_array_equal(cpp.tissue_motion.I_displacement_m, np.zeros(3))
        status = cpp.update_absolute(W[k], T[k])
        assert int(status) == reference.update_absolute(W[k], T[k]), f"sample {k}"
        tissue_motion_check(k, cpp, reference)
        np.testing.assert_allclose(cpp.J, reference.J, rtol=0, atol=TOL)
    assert cpp.health.primed == 3 and cpp.health.rejected == 1


# ------------------------------------------------------------------ the paper's algorithms, as printed


def algorithm_1(W, T, J_init, r_eps=0.0001, lam=0.6):
    """Algorithm 1 (ALAM, 10 ms), line by line. J_inst = dT_k / dW_k element-wise on
    the two lateral rows (the two unknowns of Eq. 5-6; J_yy = 1 by Eq. 5)."""
    J = [np.array(J_init, float)]
    T_rec = [np.array(T[0], float)]
    for k in range(1, len(W)):
        dW_k = W[k] - W[k - 1]
        dT_k = T[k] - T[k - 1]
        if np.linalg.norm(dW_k) >= r_eps:
            J_inst = np.diag([dT_k[0] / dW_k[0], 1.0, dT_k[2] / dW_k[2]])
            J_k = (1 - lam) * J[k - 1] + lam * J_inst
        else:
            J_k = J[k - 1]
        J.append(J_k)
        dT_rec_k = J_k @ dW_k
        T_rec.append(T_rec[k - 1] + dT_rec_k)
    return np.array(T_rec), np.array(J)


def algorithm_2(W, T, J_init, r_eps=0.0001, alpha=0.5):
    """Algorithm 2 (Broyden, 10 ms), line by line."""
    J = [np.array(J_init, float)]
    T_rec = [np.array(T[0], float)]
    for k in range(1, len(W)):
        dW_k = W[k] - W[k - 1]
        dT_k = T[k] - T[k - 1]
        if np.linalg.norm(dW_k) >= r_eps:
            J_k = J[k - 1] + alpha * np.outer(dT_k - J[k - 1] @ dW_k, dW_k) / np.linalg.norm(dW_k) ** 2
        else:
            J_k = J[k - 1]
        J.append(J_k)
        dT_rec_k = J_k @ dW_k
        T_rec.append(T_rec[k - 1] + dT_rec_k)
    return np.array(T_rec), np.array(J)


def paper_like_log(seed, n=1500, J_true=None):
    """A hand-guided-like log: smooth lateral and axial motion with pauses (steps
    below r_eps), every lateral component of a moving step well above axis_eps."""
    rng = np.random.default_rng(seed)
    J_true = np.diag([-0.3, 1.0, -0.2]) if J_true is None else J_true
    t = np.arange(n) * 0.01
    v = np.stack([np.sin(1.3 * t + 0.2), 0.3 * np.sin(0.7 * t), np.cos(0.9 * t + 0.5)], axis=1) * 0.08
    v[:, 0] += np.sign(v[:, 0]) * 0.01  # keep |dW_x|, |dW_z| >= 1e-4
    v[:, 2] += np.sign(v[:, 2]) * 0.01
    v[(t > 5) & (t < 6)] = 0.0  # a pause: skipped steps
    dW = v * 0.01
    W = np.vstack([np.zeros(3), np.cumsum(dW, axis=0)])[:n] + [0.0, -0.25, 0.0]
    T = W @ J_true.T + 1e-6 * rng.normal(size=(n, 3))
    return W, T


def test_algorithm_1_exactly_as_printed():
    W, T = paper_like_log(11)
    T_rec_paper, J_paper = algorithm_1(W, T, J_INIT)
    estimator = fw.AdaptiveLeverArmEstimator(J_INIT, lam=0.6, r_eps=1e-4)
    result = fw.reconstruct(estimator, W, T)
    dW = np.linalg.norm(np.diff(W, axis=0), axis=1)
    assert np.sum(dW < 1e-4) > 50 and np.sum(dW >= 1e-4) > 1000  # both branches of the algorithm ran
    lateral = np.abs(np.diff(W, axis=0)[dW >= 1e-4][:, [0, 2]])
    assert lateral.min() >= 1e-5  # no guard triggered: the comparison is with the algorithm as printed
    np.testing.assert_allclose(result.J_history, J_paper, rtol=0, atol=TOL)
    np.testing.assert_allclose(result.T_rec, T_rec_paper, rtol=0, atol=TOL)
    np.testing.assert_allclose(result.error, T - T_rec_paper, rtol=0, atol=TOL)
    # and the estimate is the true one (diagonal J; 1 um noise over >= 0.1 mm steps)
    np.testing.assert_allclose(estimator.J, np.diag([-0.3, 1.0, -0.2]), atol=1e-2)


def test_algorithm_2_exactly_as_printed():
    W, T = paper_like_log(12, J_true=J_COUPLED)
    T_rec_paper, J_paper = algorithm_2(W, T, J_INIT)
    estimator = fw.BroydenEstimator(J_INIT, alpha=0.5, r_eps=1e-4)
    result = fw.reconstruct(estimator, W, T)
    np.testing.assert_allclose(result.J_history, J_paper, rtol=0, atol=TOL)
    np.testing.assert_allclose(result.T_rec, T_rec_paper, rtol=0, atol=TOL)
    np.testing.assert_allclose(result.error, T - T_rec_paper, rtol=0, atol=TOL)
    assert result.statistics.mean < 1e-3


def test_algorithm_1_division_guard_is_the_only_difference():
    """With a lateral component of exactly 0 (|dW| >= r_eps), Algorithm 1 as printed
    divides by zero and poisons J forever; the guarded ALAM keeps that axis."""
    W, T = paper_like_log(13)
    W = W.copy()
    T = T.copy()
    W[400:, 2] = W[400, 2]  # z stops moving: dW_z = 0 exactly from here on, x and y still move
    T[400:, 2] = T[400, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        _, J_paper = algorithm_1(W, T, J_INIT)
    assert not np.all(np.isfinite(J_paper[-1]))
    result = fw.reconstruct(fw.AdaptiveLeverArmEstimator(J_INIT), W, T)
    assert np.all(np.isfinite(result.J_history))
    np.testing.assert_allclose(result.J_history[:401], J_paper[:401], rtol=0, atol=TOL)
    assert result.J_history[-1][2, 2] == pytest.approx(result.J_history[400][2, 2], abs=0)
