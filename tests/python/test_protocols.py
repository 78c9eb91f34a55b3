"""The simulated comanipulation protocols: recorded like the robot, seeded, reproducible."""

import numpy as np
import pytest

import freewrist as fw
from freewrist import protocols, scenarios


@pytest.fixture(scope="module")
def movement1():
    return protocols.record(scenarios.load("free_space").environment, protocols.movement_1_path(seed=3), seed=3)


def test_recorded_every_10ms_from_the_encoders(movement1):
    assert movement1.faults == 0
    np.testing.assert_allclose(np.diff(movement1.t), 0.01, atol=1e-9)
    # W and T are the robot's kinematics of the recorded (quantized) encoder angles.
    kin = fw.Kinematics()
    np.testing.assert_allclose(movement1.O_W, kin.wrist_positions(movement1.q), atol=1e-15)
    np.testing.assert_allclose(movement1.O_T, kin.tip_positions(movement1.q), atol=1e-15)
    res = fw.ApolloModel().encoder_resolution(0)
    assert np.all(np.abs(np.remainder(movement1.q[:, 0] / res + 0.5, 1.0) - 0.5) < 1e-6)


def test_movement1_translations_with_reversals_orientation_constant(movement1):
    frame = fw.InsertionFrame.from_points(movement1.O_W[0], movement1.O_T[0])
    I_W = np.asarray(frame.point_to_insertion(movement1.O_W))
    # Each axis is travelled both ways (direction reversals), laterally by 1-2 cm.
    for axis, amplitude in ((0, 0.009), (2, 0.009), (1, 0.004)):
        assert I_W[:, axis].max() > amplitude and I_W[:, axis].min() < -amplitude
    # Free space: the probe keeps its orientation, so T moves exactly like W (J = I).
    axes = (movement1.O_T - movement1.O_W) / np.linalg.norm(movement1.O_T - movement1.O_W, axis=1)[:, None]
    assert np.max(np.linalg.norm(axes - axes[0], axis=1)) < 2e-4  # wrist-encoder resolution
    # The hand's path is followed closely (the grip is compliant, a few mm at most).
    assert np.max(np.linalg.norm(movement1.O_W - movement1.O_W_hand, axis=1)) < 5e-3


def test_same_seed_same_recording_other_seed_other_path():
    env = scenarios.load("free_space").environment
    a = protocols.record(env, protocols.movement_1_path(seed=5), seed=5, encoder_noise_counts=1.0)
    b = protocols.record(env, protocols.movement_1_path(seed=5), seed=5, encoder_noise_counts=1.0)
    c = protocols.record(env, protocols.movement_1_path(seed=6), seed=6, encoder_noise_counts=1.0)
    np.testing.assert_array_equal(a.q, b.q)
    assert len(c.t) != len(a.t) or np.abs(c.q - a.q).max() > 1e-3


def test_movement2_in_the_phantom_tilts_the_probe():
    phantom = scenarios.load("foam_phantom")
    rec = protocols.record(phantom.environment, protocols.movement_2_path(seed=2), seed=2)
    assert rec.faults == 0
    axes = (rec.O_T - rec.O_W) / np.linalg.norm(rec.O_T - rec.O_W, axis=1)[:, None]
    tilt = np.degrees(np.arccos(np.clip(axes @ axes[0], -1, 1)))
    assert tilt.max() > 3.0  # the tissue turns the probe: W and T no longer move alike
    dW, dT = np.diff(rec.O_W, axis=0), np.diff(rec.O_T, axis=0)
    moving = np.linalg.norm(dW, axis=1) > 2e-4
    lateral_ratio = np.linalg.norm(dT[moving], axis=1) / np.linalg.norm(dW[moving], axis=1)
    assert np.median(lateral_ratio) < 0.6  # the lever arm shrinks lateral motion at the tip


def test_minimum_jerk_segment():
    seg = protocols.minimum_jerk([0, 0, 0], [1, 0, 0], 1.0, 0.01)
    assert seg.shape == (100, 3)
    np.testing.assert_allclose(seg[-1], [1, 0, 0])
    v = np.diff(seg[:, 0])
    assert np.all(v >= -1e-15) and np.argmax(v) in (48, 49, 50)
