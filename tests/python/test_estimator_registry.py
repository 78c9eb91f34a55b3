"""One estimator registry (C++, estimation/estimator_registry.hpp) behind every entry point: the
bindings' make_estimator, replay, the studies and freewrist-rt --estimator take the same names."""

import subprocess

import numpy as np
import pytest

import freewrist as fw
from freewrist import replay
from freewrist.experiments import targeting
from test_rt_cli import rt  # noqa: F401  (the built freewrist-rt, a fixture)

J0 = np.diag([-0.2, 1.0, -0.2])


def samples(seed, n=300):
    rng = np.random.default_rng(seed)
    W = np.cumsum(1e-3 * rng.standard_normal((n, 3)), axis=0)
    J = J0 + 0.05 * rng.standard_normal((3, 3))
    return W, W @ J.T


def test_every_entry_point_has_the_registrys_names():
    names = fw.estimator_names()
    assert names == ["fixed", "alam", "broyden", "rls", "kalman", "leaky-broyden", "fulcrum", "tissue-motion"]
    assert replay.ESTIMATOR_NAMES == names
    assert targeting.estimator_names()[:len(names)] == names
    for name in names:
        assert fw.make_estimator(name, J0).name == name


def test_freewrist_rt_takes_the_same_names(rt, tmp_path):
    for name in fw.estimator_names() + ["none"]:
        done = subprocess.run([rt, "--duration", "0.01", "--estimator", name, "--json", str(tmp_path / "x.json")],
                              capture_output=True, text=True, timeout=60)
        assert "--estimator" not in done.stderr, (name, done.stderr)
    done = subprocess.run([rt, "--duration", "0.01", "--estimator", "oracle"], capture_output=True, text=True)
    assert done.returncode != 0 and "--estimator" in done.stderr


@pytest.mark.parametrize("name, params, direct", [
    ("broyden", {"alpha": 0.3, "r_eps": 2e-4}, lambda: fw.BroydenEstimator(J0, alpha=0.3, r_eps=2e-4)),
    ("alam", {"lam": 0.4, "alam_window": 3}, lambda: fw.AdaptiveLeverArmEstimator(J0, lam=0.4, window=3)),
    ("rls", {"forgetting": 0.95}, lambda: fw.RlsEstimator(J0, forgetting=0.95)),
    ("kalman", {"process_noise": 1e-5, "measurement_noise": 1e-9},
     lambda: fw.KalmanEstimator(J0, process_noise=1e-5, measurement_noise=1e-9)),
    ("leaky-broyden", {"alpha": 0.4, "leak": 1e-2}, lambda: fw.LeakyBroydenEstimator(J0, alpha=0.4, leak=1e-2)),
    ("fulcrum", {"fulcrum_window": 20}, lambda: fw.FulcrumEstimator(J0, window=20)),
    ("tissue-motion", {"min_frequency_hz": 0.15}, lambda: fw.TissueMotionEstimator(
        J0, fw.TissueMotionConfig(min_frequency_hz=0.15))),
    ("fixed", {"alpha": 0.9}, lambda: fw.FixedEstimator(J0)),  # a parameter it has not: ignored
])
def test_the_registry_builds_what_the_constructor_builds(name, params, direct):
    W, T = samples(len(name))
    by_registry = fw.reconstruct(replay.make_estimator(name, J0, **params), W, T)
    by_hand = fw.reconstruct(direct(), W, T)
    np.testing.assert_array_equal(np.asarray(by_registry.J_history), np.asarray(by_hand.J_history))
    # and the defaults are the constructors'
    np.testing.assert_array_equal(np.asarray(fw.reconstruct(fw.make_estimator(name, J0), W, T).J_history),
                                  np.asarray(fw.reconstruct(fw.make_estimator(name, J0, **{k: None for k in params}),
                                                            W, T).J_history))


def test_bad_names_parameters_and_types_are_named():
    with pytest.raises(fw.ConfigError, match="expected one of fixed, alam"):
        fw.make_estimator("oracle", J0)
    with pytest.raises(ValueError, match="expected one of fixed, alam"):
        replay.make_estimator("oracle", J0)
    with pytest.raises(fw.ConfigError, match="alpha"):
        fw.make_estimator("broyden", J0, alpha=7.0)
    with pytest.raises(TypeError, match="unknown parameter 'alfa'"):
        fw.make_estimator("broyden", J0, alfa=0.3)
    with pytest.raises(TypeError, match="alpha: expected a number"):
        fw.make_estimator("broyden", J0, alpha="0.3")
    with pytest.raises(TypeError, match="fulcrum_window: expected an integer"):
        fw.make_estimator("fulcrum", J0, fulcrum_window=True)
    with pytest.raises(ValueError, match="J0"):
        fw.make_estimator("broyden", np.eye(2))
