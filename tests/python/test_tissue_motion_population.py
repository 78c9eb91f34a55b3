"""TissueMotionEstimator on simulated patients unlike the shipped scenarios (random populations,
freewrist.experiments.population): the breathing frequency within 0.02 Hz after 20 s on every patient
whose breathing moves the tip by >= 0.5 mm, with the robot LOCKED and while the clinician sweeps W, from
far initial frequencies; and, on the same data, J at least as good as Kalman's."""

from __future__ import annotations

import numpy as np
import pytest

import freewrist as fw
from freewrist import _core as core
from freewrist import protocols, scenarios
from freewrist.experiments import population

SEEDS = range(24)
MIN_TIP_BREATHING_M = 0.5e-3
TOLERANCE_HZ = 0.02
AFTER_S = 20.0
J_INIT = np.diag([-0.15, 1.0, -0.15])


def record(scenario, seconds=None, path=None, noise_seed=1):
    """(I_W, I_T) measured at 10 ms (quantised encoders), and the true tip (I_T_true), insertion frame."""
    scenario.environment.reset()
    backend = core.SimBackendConfig()
    backend.noise_seed = noise_seed
    environment, ticks = scenario.environment, int(round(seconds / 1e-3)) if seconds else 0
    if path is not None:
        environment, ticks = protocols.hand_guided(scenario.environment, path, backend, 0.5)
    session = core.SimSession(backend, environment=environment)
    assert session.enable() == core.CommandStatus.ACCEPTED
    if path is not None:
        session.supervisor.request_mode(core.Mode.FREE)
    trace = session.run(ticks)
    frame = session.supervisor.insertion_frame
    pick = slice(9, None, 10)
    to_I = lambda a: np.asarray(frame.point_to_insertion(np.asarray(a)[pick]))  # noqa: E731
    return to_I(trace.O_W), to_I(trace.O_T), to_I(trace.O_T_true)


def tip_breathing_m(I_T_true, frequency_hz):
    """Peak amplitude (norm over the axes) of the true tip's motion at the breathing frequency
    (least squares on sin, cos, a constant and a trend: the creep)."""
    t = np.arange(len(I_T_true)) * 0.01
    w = 2 * np.pi * frequency_hz
    X = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t), t - t.mean()], axis=1)
    coef, *_ = np.linalg.lstsq(X, I_T_true, rcond=None)
    return float(np.linalg.norm(np.hypot(coef[0], coef[1])))


def frequency_after(I_W, I_T, seconds, initial_frequency_hz):
    estimator = fw.TissueMotionEstimator(J_INIT, fw.TissueMotionConfig(initial_frequency_hz=initial_frequency_hz))
    n = int(round(seconds / 0.01)) + 1
    fw.reconstruct(estimator, I_W[:n], I_T[:n])
    return estimator.breathing_frequency_hz, estimator


@pytest.fixture(scope="module")
def patients():
    out = []
    for seed in SEEDS:
        raw = population.random_patient_data(seed)
        f = raw["breathing"]["frequency_hz"]
        patient = scenarios.build(raw, f"random patient {seed}")
        locked = record(patient, seconds=AFTER_S + 5.0)
        amplitude = tip_breathing_m(locked[2], f)
        sweep = record(patient, path=protocols.movement_2_path(seed=seed)) if amplitude >= MIN_TIP_BREATHING_M \
            else None
        out.append(dict(seed=seed, f=f, tip_m=amplitude, locked=locked, sweep=sweep, patient=patient))
    return out


def test_the_population_has_enough_patients_that_breathe_at_the_tip(patients):
    breathing = [p for p in patients if p["tip_m"] >= MIN_TIP_BREATHING_M]
    assert len(breathing) >= 4, [round(p["tip_m"] * 1e3, 2) for p in patients]
    assert any(p["tip_m"] < 0.1e-3 for p in patients)  # and some that barely do (not a tuned set)


@pytest.mark.parametrize("initial_frequency_hz", [0.1, 0.25, 0.6])
def test_breathing_frequency_within_0p02_hz_after_20_s_locked_and_sweeping(patients, initial_frequency_hz):
    misses = []
    for p in patients:
        if p["tip_m"] < MIN_TIP_BREATHING_M:
            continue
        for kind in ("locked", "sweep"):
            I_W, I_T, _ = p[kind]
            assert len(I_W) * 0.01 >= AFTER_S, (p["seed"], kind, len(I_W))
            f, _ = frequency_after(I_W, I_T, AFTER_S, initial_frequency_hz)
            if abs(f - p["f"]) > TOLERANCE_HZ:
                misses.append((p["seed"], kind, round(p["f"], 3), round(f, 3), round(p["tip_m"] * 1e3, 2)))
    assert not misses, misses


def test_J_on_the_sweeps_at_least_as_good_as_kalman(patients):
    # The true J of each patient at its nominal pose; the sweeps return there. Over the population the
    # tissue-motion estimate after the sweep is closer to it than Kalman's (which reads the breathing as J).
    ours, kalman = [], []
    for p in patients:
        if p["sweep"] is None:
            continue
        I_W, I_T, _ = p["sweep"]
        J_true = np.asarray(p["patient"].interaction_matrix())
        tm = fw.TissueMotionEstimator(J_INIT)
        fw.reconstruct(tm, I_W, I_T)
        ka = fw.KalmanEstimator(J_INIT)
        fw.reconstruct(ka, I_W, I_T)
        lateral = [0, 2]
        ours.append(np.abs(tm.J - J_true)[:, lateral].max())
        kalman.append(np.abs(ka.J - J_true)[:, lateral].max())
    assert len(ours) >= 4
    assert np.median(ours) <= np.median(kalman), (np.round(ours, 3), np.round(kalman, 3))
