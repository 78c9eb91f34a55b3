"""The insertion frame: y along the probe, documented lateral axes and
fallback, transforms of vectors, points and J (I_J = R O_J R^T)."""

from __future__ import annotations

import numpy as np
import pytest

import freewrist as fw


def test_nominal_pose_frame():
    frame = fw.InsertionFrame.from_probe_axis([1.0, 0.0, 0.0])
    # x_I = -y_O, y_I = x_O (the probe), z_I = z_O (up)
    np.testing.assert_allclose(frame.R_IO, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    assert not frame.used_fallback
    np.testing.assert_allclose(frame.R_OI, frame.R_IO.T)


def test_the_model_nominal_pose_gives_the_same_frame():
    kin = fw.Kinematics(fw.ApolloModel())
    q = fw.nominal_joints()
    W, T = kin.wrist_position(q), kin.tip_position(q)
    frame = fw.InsertionFrame.from_points(W, T)
    np.testing.assert_allclose(frame.axis, fw.nominal_probe_axis(), atol=1e-12)
    np.testing.assert_allclose(frame.point_to_insertion(T), [0, np.linalg.norm(T - W), 0], atol=1e-12)
    np.testing.assert_allclose(frame.R_IO, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_random_axes_give_a_rotation_with_y_on_the_axis(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    frame = fw.InsertionFrame.from_probe_axis(axis * rng.uniform(0.1, 3.0))
    R = frame.R_IO
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(frame.vector_to_insertion(axis / np.linalg.norm(axis)), [0, 1, 0], atol=1e-14)
    np.testing.assert_allclose(frame.axis, axis / np.linalg.norm(axis), atol=1e-15)
    if not frame.used_fallback:
        # z_I is the lateral direction closest to up: it has no component along x_I x up
        z = R[2]
        assert z[2] > 0
        up_lateral = np.array([0, 0, 1.0]) - (np.array([0, 0, 1.0]) @ R[1]) * R[1]
        np.testing.assert_allclose(z, up_lateral / np.linalg.norm(up_lateral), atol=1e-14)


def test_fallback_near_the_up_vector():
    for axis in ([0.0, 0.0, 1.0], [0.05, 0.0, -1.0], [0.0, 0.09, 1.0]):
        frame = fw.InsertionFrame.from_probe_axis(axis)
        assert frame.used_fallback
        np.testing.assert_allclose(frame.R_IO @ frame.R_IO.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(frame.vector_to_insertion(np.array(axis) / np.linalg.norm(axis)), [0, 1, 0],
                                   atol=1e-14)
    assert not fw.InsertionFrame.from_probe_axis([0.2, 0.0, 1.0]).used_fallback  # 11 deg: no fallback
    custom = fw.InsertionFrame.from_probe_axis([1.0, 0.0, 0.0], up=[1.0, 0.0, 0.0])
    assert custom.used_fallback


def test_points_vectors_and_J():
    rng = np.random.default_rng(1)
    W = np.array([0.3, 0.1, -0.2])
    T = W + 0.25 * np.array([0.8, 0.5, -0.33]) / np.linalg.norm([0.8, 0.5, -0.33])
    frame = fw.InsertionFrame.from_points(W, T)
    np.testing.assert_allclose(frame.origin, W)
    np.testing.assert_allclose(frame.point_to_insertion(W), 0, atol=1e-15)
    np.testing.assert_allclose(frame.point_to_insertion(T), [0, 0.25, 0], atol=1e-15)
    P = rng.normal(size=(10, 3))
    I_P = frame.point_to_insertion(P)
    assert I_P.shape == (10, 3)
    np.testing.assert_allclose(I_P, (P - W) @ frame.R_IO.T, atol=1e-15)
    np.testing.assert_allclose(frame.point_to_base(I_P), P, atol=1e-15)
    np.testing.assert_allclose(frame.vector_to_base(frame.vector_to_insertion(P)), P, atol=1e-15)
    I_J = np.array([[-0.18, 0.0, -0.017], [0.0, 1.0, 0.0], [-0.03, 0.0, -0.141]])
    O_J = frame.J_to_base(I_J)
    np.testing.assert_allclose(O_J, frame.R_IO.T @ I_J @ frame.R_IO, atol=1e-15)
    np.testing.assert_allclose(frame.J_to_insertion(O_J), I_J, atol=1e-15)
    # consistency: mapping a base displacement in either frame gives the same tip displacement
    O_dW = rng.normal(size=3) * 1e-3
    np.testing.assert_allclose(frame.vector_to_insertion(O_J @ O_dW), I_J @ frame.vector_to_insertion(O_dW),
                               atol=1e-17)


def test_frame_errors():
    with pytest.raises(fw.ConfigError, match="InsertionFrame.axis"):
        fw.InsertionFrame.from_probe_axis([0.0, 0.0, 0.0])
    with pytest.raises(fw.ConfigError, match="InsertionFrame.axis"):
        fw.InsertionFrame.from_probe_axis([np.nan, 0.0, 1.0])
    with pytest.raises(fw.ConfigError, match="InsertionFrame.T"):
        fw.InsertionFrame.from_points([0, 0, 0], [np.inf, 0, 0])
    with pytest.raises(ValueError, match="v: expected shape"):
        fw.InsertionFrame().vector_to_insertion(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="J: expected shape"):
        fw.InsertionFrame().J_to_insertion(np.zeros(3))
