"""ApolloModel from Python: defaults, overrides, validation naming the field."""

import numpy as np
import pytest

import freewrist as fw


def test_default_model_values():
    m = fw.ApolloModel()
    assert m.probe_length == pytest.approx(0.25)
    np.testing.assert_allclose(m.gravity, [0, 0, -9.81])
    assert m.joint_torque_max[:3].min() > 0 and np.all(m.joint_torque_max[3:] == 0)
    assert m.link_inertias.shape == (3, 3, 3)
    m.validate()


def test_keyword_overrides_are_validated():
    probe = fw.LinkInertia(0.45, [0, 0, 0.1], np.diag([2e-3, 2e-3, 5e-5]))
    m = fw.ApolloModel(probe=probe, probe_tip_in_frame6=[0, 0, 0.3])
    assert m.probe.mass_kg == 0.45 and m.probe_length == pytest.approx(0.3)
    assert m.passive_mass_kg == pytest.approx(0.45 + 0.35)
    with pytest.raises(fw.ConfigError, match=r"probe\.mass_kg"):
        fw.ApolloModel(probe=fw.LinkInertia(-1.0))
    with pytest.raises(fw.ConfigError, match=r"probe\.center_of_mass_m: must lie on the probe axis"):
        fw.ApolloModel(probe=fw.LinkInertia(0.25, [0.01, 0, 0.08]))
    with pytest.raises(fw.ConfigError, match="probe_tip_in_frame6"):
        fw.ApolloModel(probe_tip_in_frame6=[0, 0, np.nan])
    with pytest.raises(fw.ConfigError, match=r"joint_limits\[1\].position_min"):
        fw.ApolloModel(joint_position_min=[-1, 5, -1, -1, -1, -1])
    with pytest.raises(TypeError, match="unknown field"):
        fw.ApolloModel(wrist_mass=1.0)
    with pytest.raises(ValueError, match="expected shape"):
        fw.ApolloModel(link_masses=[1.0, 2.0])


def test_config_error_is_a_value_error():
    assert issubclass(fw.ConfigError, ValueError)


def test_invalid_model_rejected_by_kinematics():
    m = fw.ApolloModel()
    m.link_masses = [1.0, -2.0, 1.0]
    with pytest.raises(fw.ConfigError, match=r"links\[1\].mass_kg"):
        fw.Kinematics(m)


def test_every_public_name_has_a_docstring():
    for name in ["ApolloModel", "Kinematics", "SimSession", "Supervisor", "SimBackend", "JointBackend",
                 "ControllerConfig", "Trajectory"]:
        assert getattr(fw, name).__doc__ and len(getattr(fw, name).__doc__) > 40, name
