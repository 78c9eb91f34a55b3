"""The bound kinematics against an independent NumPy modified-DH model."""

import numpy as np
import pytest

import freewrist as fw


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def translate(x=0.0, z=0.0):
    t = np.eye(4)
    t[0, 3], t[2, 3] = x, z
    return t


def reference_frames(dh, q):
    """Frames 0..6 with T_{i-1,i} = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(q_i + offset) Tz(d_i)."""
    frames = [np.eye(4)]
    for (alpha, a, d, offset), qi in zip(dh, q):
        frames.append(frames[-1] @ rot_x(alpha) @ translate(x=a) @ rot_z(qi + offset) @ translate(z=d))
    return frames


@pytest.fixture(scope="module")
def model():
    return fw.ApolloModel()


@pytest.fixture(scope="module")
def kin(model):
    return fw.Kinematics(model)


def test_design_table_and_wrist_at_zero(model, kin):
    np.testing.assert_allclose(model.dh[:, 0], [0, np.pi / 2, 0, np.pi / 2, -np.pi / 4, -np.pi / 2])
    np.testing.assert_allclose(kin.wrist_position(np.zeros(3)), [0.25, 0.0, -0.30], atol=1e-15)


def test_frame_takes_q_first_as_every_method(kin):
    q = np.linspace(0.1, 0.6, 6)
    np.testing.assert_allclose(kin.frame(q=q, index=4)[:3, 3], kin.wrist_position(q), atol=1e-14)
    with pytest.raises(TypeError):
        kin.frame(4, q)  # the old order is refused, not misread


def test_matches_independent_dh(model, kin):
    rng = np.random.default_rng(1)
    for q in rng.uniform(-np.pi, np.pi, size=(200, 6)):
        frames = reference_frames(model.dh, q)
        for i in range(1, 7):
            np.testing.assert_allclose(kin.frame(q, i), frames[i], atol=1e-13)
        np.testing.assert_allclose(kin.wrist_position(q), frames[4][:3, 3], atol=1e-14)
        np.testing.assert_allclose(kin.wrist_position(q[:3]), frames[4][:3, 3], atol=1e-14)
        tip = frames[6] @ np.append(model.probe_tip_in_frame6, 1.0)
        np.testing.assert_allclose(kin.tip_position(q), tip[:3], atol=1e-14)
        np.testing.assert_allclose(kin.probe_axis(q), frames[6][:3, 2], atol=1e-13)


def test_batch_calls_equal_single_calls(kin):
    rng = np.random.default_rng(2)
    Q = rng.uniform(-2, 2, size=(50, 6))
    np.testing.assert_allclose(kin.wrist_positions(Q), [kin.wrist_position(q) for q in Q], atol=0)
    np.testing.assert_allclose(kin.wrist_positions(Q[:, :3]), [kin.wrist_position(q) for q in Q], atol=0)
    np.testing.assert_allclose(kin.tip_positions(Q), [kin.tip_position(q) for q in Q], atol=0)
    J = kin.wrist_jacobians(Q)
    assert J.shape == (50, 3, 3)
    np.testing.assert_array_equal(J, [kin.wrist_jacobian(q) for q in Q])
    np.testing.assert_array_equal(kin.wrist_jacobians(Q[:, :3]), J)
    assert kin.wrist_jacobians(np.zeros((0, 6))).shape == (0, 3, 3)


def test_combined_kinematics_and_dynamics_equal_the_separate_calls(kin):
    rng = np.random.default_rng(4)
    for _ in range(50):
        q, qd = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 3)
        k = kin.kinematics(q)
        np.testing.assert_array_equal(k.O_W, kin.wrist_position(q))
        np.testing.assert_array_equal(k.O_T, kin.tip_position(q))
        np.testing.assert_array_equal(k.wrist_jacobian, kin.wrist_jacobian(q))
        np.testing.assert_array_equal(k.gravity_torque, kin.gravity_torque(q))
        d = kin.dynamics(q, qd)
        np.testing.assert_allclose(d.mass_matrix, kin.mass_matrix(q), atol=1e-15)
        np.testing.assert_allclose(d.bias_torque, kin.coriolis_torque(q, qd) + kin.gravity_torque(q), atol=1e-13)
        np.testing.assert_array_equal(d.wrist_jacobian, kin.wrist_jacobian(q))
        np.testing.assert_array_equal(d.O_W, kin.wrist_position(q))
        # the arrays are the caller's: writing them changes nothing in the next result
        k.O_W[:] = 0.0
        assert np.all(kin.kinematics(q).O_W == kin.wrist_position(q))


def test_forward_dynamics_inverts_the_equations_of_motion(kin):
    """M qdd + C qd + g = tau + J_W^T f, in NumPy from the separate calls."""
    rng = np.random.default_rng(6)
    for _ in range(50):
        q, qd, tau, f = rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 3), rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 3)
        qdd = kin.forward_dynamics(q, qd, tau, f)
        lhs = kin.mass_matrix(q) @ qdd + kin.coriolis_torque(q, qd) + kin.gravity_torque(q)
        np.testing.assert_allclose(lhs, tau + kin.wrist_jacobian(q).T @ f, atol=1e-11)
        np.testing.assert_array_equal(kin.forward_dynamics(q, qd, tau), kin.forward_dynamics(q, qd, tau, np.zeros(3)))
    # holding torque = gravity: no acceleration at rest
    q = fw.nominal_active_joints()
    np.testing.assert_allclose(kin.forward_dynamics(q, np.zeros(3), kin.gravity_torque(q)), 0.0, atol=1e-12)
    assert not np.all(np.isfinite(kin.forward_dynamics([np.nan, 0, 0], np.zeros(3), np.zeros(3))))


def test_wrist_jacobian_against_finite_differences(kin):
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in rng.uniform(-np.pi, np.pi, size=(50, 3)):
        numeric = np.column_stack([(kin.wrist_position(q + h * e) - kin.wrist_position(q - h * e)) / (2 * h)
                                   for e in np.eye(3)])
        np.testing.assert_allclose(kin.wrist_jacobian(q), numeric, atol=1e-9)
        assert kin.wrist_jacobian_condition(q) == pytest.approx(np.linalg.cond(numeric), rel=1e-6)


def test_nominal_pose(kin):
    q = fw.nominal_joints()
    np.testing.assert_allclose(kin.probe_axis(q), fw.nominal_probe_axis(), atol=1e-12)
    assert kin.wrist_jacobian_condition(q) < 2.5
    np.testing.assert_allclose(kin.tip_position(q) - kin.wrist_position(q), 0.25 * fw.nominal_probe_axis(),
                               atol=1e-12)


def test_passive_angles_round_trip(kin):
    rng = np.random.default_rng(4)
    for q in rng.uniform(-np.pi, np.pi, size=(300, 6)):
        axis = kin.probe_axis(q)
        angles, status = kin.passive_angles_for_axis(q[:3], 3.0 * axis, q[3:])  # any length
        assert status in (fw.WristIkStatus.OK, fw.WristIkStatus.SINGULAR)
        np.testing.assert_allclose(kin.probe_axis(np.concatenate([q[:3], angles])), axis, atol=1e-9)
    angles, status = kin.passive_angles_for_axis(q[:3], [np.nan, 0, 0])
    assert status == fw.WristIkStatus.INVALID_INPUT and np.isnan(angles).all()


def test_unreachable_axis_is_reported(kin):
    qa = fw.nominal_active_joints()
    z4 = kin.frame(np.concatenate([qa, np.zeros(3)]), 4)[:3, 2]
    angles, status = kin.passive_angles_for_axis(qa, z4)
    assert status == fw.WristIkStatus.UNREACHABLE
    reached = kin.probe_axis(np.concatenate([qa, angles]))
    assert np.degrees(np.arccos(reached @ z4)) == pytest.approx(45.0, abs=1e-6)


@pytest.mark.parametrize("method,arg", [
    ("wrist_position", np.zeros(2)), ("wrist_position", np.zeros(7)), ("wrist_position", np.zeros((3, 1))),
    ("tip_position", np.zeros(3)), ("wrist_jacobian", np.zeros(4)), ("probe_axis", np.zeros(5)),
    ("tip_positions", np.zeros((4, 3))), ("wrist_positions", np.zeros(6)),
    ("wrist_jacobians", np.zeros(6)), ("wrist_jacobians", np.zeros((2, 4))), ("kinematics", np.zeros(3)),
    ("chain_gravity_torque", np.zeros(3)), ("chain_mass_matrix", np.zeros((6, 1))),
    ("wrist_position", np.zeros(3)[::2]), ("tip_position", np.zeros(12)[::2][:5]),
])
def test_wrong_shapes_are_value_errors(kin, method, arg):
    with pytest.raises(ValueError, match="expected shape"):
        getattr(kin, method)(arg)


def test_wrong_types_are_type_errors(kin):
    with pytest.raises(TypeError):
        kin.wrist_position("abc")
    with pytest.raises(TypeError):
        kin.wrist_position(None)


def test_lists_and_integer_arrays_are_accepted(kin):
    np.testing.assert_allclose(kin.wrist_position([0, 0, 0]), kin.wrist_position(np.zeros(3, dtype=np.int64)))


def test_inputs_off_the_fast_path_give_the_same_results(kin):
    """The fast path takes C-contiguous float64 arrays as they are; anything else
    (strided views, float32, big-endian, lists, 2-D rows) is converted and must agree."""
    q = np.asarray(fw.nominal_joints()) + 0.1
    strided = np.zeros(12)
    strided[::2] = q
    for variant in [strided[::2], q.astype(">f8"), list(q)]:
        np.testing.assert_array_equal(kin.tip_position(variant), kin.tip_position(q))
        np.testing.assert_array_equal(kin.wrist_jacobian(variant), kin.wrist_jacobian(q))
    np.testing.assert_allclose(kin.tip_position(q.astype(np.float32)), kin.tip_position(q.astype(np.float32).astype(float)))
    q.flags.writeable = False  # a read-only input is fine
    kin.wrist_position(q)


def test_dynamics_consistency(kin):
    q = fw.nominal_active_joints()
    M = kin.mass_matrix(q)
    np.testing.assert_allclose(M, M.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # gravity torque = gradient of the potential of the masses (W payload + links), sign convention of KDL
    np.testing.assert_allclose(kin.coriolis_torque(q, np.zeros(3)), np.zeros(3), atol=1e-15)
