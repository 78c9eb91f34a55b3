"""The LOCKED loop's linear stability analysis, and the C++ simulation that confirms it."""

import numpy as np
import pytest

import freewrist as fw
from freewrist import stability


def linear_plant_config():
    """The simulated plant without its nonlinear parts (Coulomb friction, quantization)."""
    cfg = fw.SimBackendConfig()
    cfg.coulomb_friction_nm = [0.0, 0.0, 0.0]
    cfg.quantize_encoders = False
    return cfg


def locked_against_spring(config, stiffness, push_ticks=1000, ticks=8000, push_n=5.0):
    W0 = fw.Kinematics(fw.ApolloModel()).wrist_position(fw.nominal_active_joints())
    env = fw.WristSpringEnvironment(fw.nominal_probe_axis(), W0, stiffness * np.eye(3))
    session = fw.SimSession(linear_plant_config(), controller_config=config, environment=env)
    assert session.enable() == fw.CommandStatus.ACCEPTED
    session.run(push_ticks, [0.0, 0.0, -push_n])
    trajectory = session.run(ticks, [0.0, 0.0, 0.0])
    return trajectory, np.linalg.norm(trajectory.O_W_true - W0, axis=1)


def test_default_gains_stable_over_the_tissue_range_with_margin():
    margins = stability.locked_loop_margins(stiffness_range=(0.0, 2000.0))
    assert margins.stable
    assert margins.slowest.spectral_radius < 1.0
    assert margins.least_damped.min_damping_ratio > 0.3
    assert margins.gain_margin > 5.0
    # Conservative: without the plant's viscous friction too.
    bare = stability.locked_loop_margins(viscous_friction=[0.0, 0.0, 0.0])
    assert bare.stable and bare.least_damped.min_damping_ratio > 0.25


def test_pi_without_enough_damping_is_found_unstable():
    config = fw.ControllerConfig()
    config.impedance.damping_n_s_m = 0.5      # Routh: k_d k_p = 150 < m k_i = 0.86 * 5000
    config.impedance.integral_gain_n_m_s = 5000.0
    margins = stability.locked_loop_margins(config=config, viscous_friction=[0.0, 0.0, 0.0])
    assert not margins.stable


def test_analysis_predicts_the_simulated_decay_time():
    # The slowest pole at 2000 N/m is the integral working against the tissue
    # (tau ~ (k_p + K) / k_i); the C++ simulation of the same loop decays at that rate.
    cfg = linear_plant_config()
    predicted = stability.locked_loop_margins(viscous_friction=cfg.viscous_friction_nm_s_rad, stiffness_range=(2000.0, 2000.0),
                                              samples=1).slowest.slowest_time_constant_s
    trajectory, error = locked_against_spring(fw.ControllerConfig(), 2000.0)
    t = trajectory.t - trajectory.t[0]
    i1, i2 = np.searchsorted(t, 2.0), np.searchsorted(t, 6.0)
    measured = (t[i2] - t[i1]) / np.log(error[i1] / error[i2])
    assert measured == pytest.approx(predicted, rel=0.03)


def test_simulation_of_an_unstable_design_diverges():
    config = fw.ControllerConfig()
    config.impedance.damping_n_s_m = 0.5
    config.impedance.integral_gain_n_m_s = 5000.0
    config.impedance.integral_force_limit_n = 50.0
    margins = stability.locked_loop_margins(config=config, viscous_friction=linear_plant_config().viscous_friction_nm_s_rad,
                                            stiffness_range=(0.0, 0.0), samples=1)
    assert not margins.stable
    _, error = locked_against_spring(config, 0.0, push_ticks=10, push_n=1.0, ticks=3000)
    # A 10 ms, 1 N nudge: the oscillation grows instead of decaying (until the torque limits bound it).
    assert error[2000:].max() > 10 * error[:300].max()
    _, error_default = locked_against_spring(fw.ControllerConfig(), 0.0, push_ticks=10, push_n=1.0, ticks=3000)
    assert error_default[2000:].max() < 0.5 * error_default[:300].max()


def test_cli_prints_the_margins(capsys):
    from freewrist.cli import main
    assert main(["stability"]) == 0
    out = capsys.readouterr().out
    assert "STABLE over the whole range" in out and "gain margin" in out
