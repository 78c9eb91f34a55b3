"""One spelling per parameter: a field of the gains file is the C++ member and
the Python attribute of the same name, unit suffix included (docs/architecture.md)."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np

import freewrist as fw

ROOT = Path(__file__).resolve().parents[2]

# Bound value types whose every field carries its unit, as in C++.
CONFIG_TYPES = {
    fw.WristImpedanceGains: {"stiffness_n_m", "integral_gain_n_m_s", "damping_n_s_m", "integral_force_limit_n"},
    fw.SetpointLimits: {"max_speed_m_s", "max_acceleration_m_s2"},
    fw.MonitorConfig: {"encoder_jump_margin_rad", "following_error_limit_m", "velocity_mismatch_limit_rad_s",
                       "brake_wait_damping_nm_s_rad"},
    fw.TargetingWorkspace: {"half_angle_rad", "min_depth_m", "max_depth_m", "tip_mobility_radius_m", "O_apex",
                            "O_axis", "O_tip_rest"},
    fw.HandGrip: {"stiffness_n_m", "damping_n_s_m", "max_force_n"},
    fw.SimBackendConfig: {"physics_step_s", "viscous_friction_nm_s_rad", "coulomb_friction_nm",
                          "brake_holding_torque_nm", "initial_joints_rad"},
    fw.CreepConfig: {"time_constant_s", "max_drift_m"},
    fw.ShaftFrictionConfig: {"coulomb_n", "stick_stiffness_n_m"},
    fw.TissueSolverConfig: {"tolerance_nm", "max_step_rad"},
    fw.TissueEnvironmentConfig: {"probe_length_m"},
}

# The unsuffixed spellings the bindings used to have beside the C++ names.
OLD_SPELLINGS = {"stiffness", "damping", "integral_gain", "integral_force_limit", "max_speed", "max_acceleration",
                 "encoder_jump_margin", "following_error_limit", "velocity_mismatch_limit", "brake_wait_damping",
                 "half_angle", "min_depth", "max_depth", "tip_mobility_radius", "max_force", "physics_step",
                 "time_constant", "max_drift", "coulomb", "stick_stiffness", "tolerance", "max_step",
                 "probe_length", "period", "free_damping", "dwell", "max_wrist_step", "torque_rate_limit",
                 "viscous_friction", "coulomb_friction", "brake_holding_torque", "initial_joints", "apex", "axis",
                 "tip_rest", "mass", "com_distance", "gravity", "frequency", "phase", "amplitude", "rest_point",
                 "end_fade", "arc_length", "stiffening_length", "barrier_radius", "barrier_stiffness", "fulcrum"}


def _public(cls) -> set[str]:
    return {n for n in dir(cls) if not n.startswith("_")}


def test_bound_value_types_spell_their_fields_as_cpp_with_the_unit():
    for cls, fields in CONFIG_TYPES.items():
        names = _public(cls)
        assert fields <= names, (cls.__name__, sorted(fields - names))
        assert not names & OLD_SPELLINGS, (cls.__name__, sorted(names & OLD_SPELLINGS))
    for cls in (fw.ControllerConfig, fw.TargetingConfig, fw.SpringLawConfig, fw.AnchorMotion, fw.AnchorConfig,
                fw.RingConfig, fw.PointContactConfig, fw.ProbeWeightConfig, fw.TrocarConfig, fw.EstimatorLimits):
        assert not _public(cls) & OLD_SPELLINGS, (cls.__name__, sorted(_public(cls) & OLD_SPELLINGS))


def test_constructor_keywords_are_the_field_names():
    law = fw.SpringLawConfig(stiffness_n_m=np.eye(3) * 300.0, stiffening_length_m=0.01, barrier_radius_m=0.02,
                             barrier_stiffness_n_m=1e4)
    assert (law.stiffening_length_m, law.barrier_radius_m, law.barrier_stiffness_n_m) == (0.01, 0.02, 1e4)
    np.testing.assert_array_equal(law.stiffness_n_m, np.eye(3) * 300.0)
    motion = fw.AnchorMotion(amplitude_m=[0.0, 1e-3, 0.0], frequency_hz=0.25, phase_rad=0.5)
    assert (motion.frequency_hz, motion.phase_rad) == (0.25, 0.5) and motion.amplitude_m[1] == 1e-3
    creep = fw.CreepConfig(time_constant_s=30.0, fraction=0.5, max_drift_m=0.02)
    assert (creep.time_constant_s, creep.max_drift_m) == (30.0, 0.02)
    anchor = fw.AnchorConfig(rest_point_m=[0.0, 0.2, 0.0], creep=creep, motion=motion)
    ring = fw.RingConfig("r", anchor, law, end_fade_m=0.004)
    assert ring.end_fade_m == 0.004 and ring.anchor.rest_point_m[1] == 0.2
    weight = fw.ProbeWeightConfig(mass_kg=0.3, com_distance_m=0.1, gravity_m_s2=[0.0, 0.0, -9.8])
    assert (weight.mass_kg, weight.com_distance_m, weight.gravity_m_s2[2]) == (0.3, 0.1, -9.8)
    friction = fw.ShaftFrictionConfig(coulomb_n=0.3, stick_stiffness_n_m=1e4)
    assert (friction.coulomb_n, friction.stick_stiffness_n_m) == (0.3, 1e4)
    solver = fw.TissueSolverConfig(tolerance_nm=1e-9, max_step_rad=0.2)
    assert (solver.tolerance_nm, solver.max_step_rad) == (1e-9, 0.2)
    assert fw.EstimatorLimits(max_step_m=0.05).max_step_m == 0.05
    assert "max_step_m=0.05" in repr(fw.EstimatorLimits(max_step_m=0.05))


def _walk(obj, table: dict, path: str, seen: list):
    for key, value in table.items():
        name = f"{path}{key}"
        assert hasattr(obj, key), f"{name}: the gains file's field has no Python attribute of that name"
        attribute = getattr(obj, key)
        if isinstance(value, dict):
            _walk(attribute, value, name + ".", seen)
            continue
        seen.append(name)
        if isinstance(value, bool):
            assert attribute is value, name
        elif isinstance(value, (int, float)):
            assert math.isclose(float(attribute), float(value), rel_tol=1e-12), (name, attribute, value)
        elif isinstance(value, str):
            assert re.sub(r"_", "", str(getattr(attribute, "name", attribute))).lower() == value.replace("_", ""), name
        elif key == "fallback_J":
            expected = np.diag(value) if np.ndim(value) == 1 else np.asarray(value)
            np.testing.assert_allclose(np.asarray(attribute), expected, err_msg=name)
        else:
            np.testing.assert_allclose(np.asarray(attribute, float), np.asarray(value, float), err_msg=name)


def test_every_field_of_the_gains_file_is_the_python_attribute_of_the_same_name():
    # to_toml writes every field; config/controller.toml is the shipped file (the defaults).
    defaults = fw.ControllerConfig()
    seen: list[str] = []
    _walk(defaults, tomllib.loads(defaults.to_toml()), "", seen)
    assert len(seen) > 40 and "targeting.closed_loop_singular_value_ratio" in seen
    # The shipped file, read back: each of its keys is the attribute it sets.
    text = (ROOT / "config" / "controller.toml").read_text()
    shipped: list[str] = []
    _walk(fw.ControllerConfig.from_toml(text, "config/controller.toml"), tomllib.loads(text), "", shipped)
    assert set(shipped) <= set(seen)
