"""Scenario files: the built-ins load (from the installed package), their frame
sits where the nominal pose says, bad files are rejected naming the file, the
field and the reason, and a loaded scenario drives the simulated robot."""

import importlib.resources
from pathlib import Path
import textwrap

import numpy as np
import pytest

import freewrist as fw
import freewrist.scenarios as scenarios
from freewrist.scenarios import ScenarioError

BUILT_IN = ["foam_phantom", "free_space", "rectum", "targeting_phantom", "trocar", "vagina"]


def test_available_lists_the_built_ins_shipped_in_the_package():
    assert scenarios.available() == BUILT_IN
    # The TOML files are package data of the installed wheel, not read from the source tree.
    data = importlib.resources.files("freewrist.scenarios") / "data"
    for name in BUILT_IN:
        assert (data / f"{name}.toml").is_file()
    assert scenarios.data_dir() == scenarios.data_dir().resolve()


@pytest.mark.parametrize("name", BUILT_IN)
def test_every_built_in_loads_with_its_metadata(name):
    s = scenarios.load(name)
    assert s.name == name
    assert s.description
    assert s.source.name == f"{name}.toml"
    assert s.probe_length == pytest.approx(fw.ApolloModel().probe_length)
    # The patient frame: 0.2 m from the nominal W along the nominal probe axis
    # (0.11 m on the targeting bench, where the probe goes in deeper),
    # with the insertion frame's axes (x_I = -y_O, y_I = x_O, z_I = z_O).
    depth = 0.11 if name == "targeting_phantom" else fw.WRIST_TO_ORIFICE
    np.testing.assert_allclose(s.frame.origin, s.nominal_wrist + depth * s.nominal_axis, atol=1e-15)
    np.testing.assert_allclose(s.frame.R_OP, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(s.nominal_wrist, [0.1915, 0.0, -0.1393], atol=1e-3)
    if name == "free_space":
        assert isinstance(s.environment, fw.FreeSpaceEnvironment)
    else:
        assert isinstance(s.environment, fw.TissueEnvironment)
        eq = s.environment.equilibrium(s.nominal_wrist, s.nominal_axis)
        assert eq.status == fw.EnvironmentStatus.OK
        # near the nominal axis (the probe weight tilts it by ~1 deg on the deeper bench)
        assert np.degrees(np.arccos(np.clip(eq.axis @ s.nominal_axis, -1, 1))) < 1.5


def test_elements_are_named_and_placed_in_the_patient_frame():
    s = scenarios.load("vagina")
    assert list(s.elements) == ["introitus", "mid_canal", "cervix", "probe_weight"]
    np.testing.assert_allclose(s.elements["introitus"].rest_point, s.frame.origin, atol=1e-15)
    np.testing.assert_allclose(s.elements["cervix"].rest_point, s.frame.point_to_base([0, 0.05, 0]), atol=1e-15)
    # Anisotropy of the introitus: 900 N/m left-right, 300 antero-posterior, turned by 20 deg.
    K = s.elements["introitus"].config.law.stiffness_n_m
    K_P = s.frame.R_OP.T @ K @ s.frame.R_OP
    assert np.linalg.eigvalsh(K_P) == pytest.approx([0.0, 300.0, 900.0])
    cervix = s.elements["cervix"].config
    assert cervix.law.barrier_radius_m == 0.01
    np.testing.assert_allclose(cervix.law.barrier_axis, s.nominal_axis)
    assert cervix.at_tip
    assert s.data["friction"]["coulomb_n"] == 0.3
    # Loading twice gives independent environments.
    assert scenarios.load("vagina").environment is not s.environment


def test_load_from_a_path_and_a_model_with_a_longer_probe(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text((scenarios.data_dir() / "trocar.toml").read_text())
    model = fw.ApolloModel(probe_tip_in_frame6=[0.0, 0.0, 0.3])
    s = scenarios.load(path, model=model)
    assert s.source == path
    assert s.probe_length == pytest.approx(0.3)
    np.testing.assert_allclose(s.interaction_matrix(), np.diag([-0.5, 1.0, -0.5]), atol=1e-7)  # -(0.3-0.2)/0.2
    assert s.reload().environment is not s.environment


def test_a_loaded_scenario_drives_the_simulated_robot():
    s = scenarios.load("vagina")
    session = fw.SimSession(environment=s.environment)
    assert session.enable() == fw.CommandStatus.ACCEPTED
    locked = session.run(1000)
    session.supervisor.request_mode(fw.Mode.FREE)
    free = session.run(1000, np.array([0.0, 1.5, 0.0]))
    for tr in (locked, free):
        assert np.all(tr.mode != int(fw.Mode.FAULT))
    assert session.backend.environment_failures == 0
    assert np.ptp(free.q_passive, axis=0).max() > 5 * fw.ApolloModel().encoder_resolution(3)


# ---------------------------------------------------------------- bad files

GOOD = (Path(__file__).resolve().parents[1] / "data" / "scenario_good.toml").read_text(encoding="utf-8")


def write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_the_good_file_loads(tmp_path):
    s = scenarios.load(write(tmp_path, GOOD, "good.toml"))
    assert list(s.elements) == ["introitus", "cervix"]


# One case of each kind: the C++ parser's full list is in
# tests/cpp/test_scenario_file.cpp; here, that its ScenarioError reaches Python
# whole (file, field, reason, a ValueError).
@pytest.mark.parametrize("edit, field, reason", [
    (lambda t: t.replace('description = "a test canal"\n', ""), "scenario.description", "missing"),
    (lambda t: t.replace("[500.0, 0.0, 300.0]", "[500.0, 0.0, -300.0]"), "ring[0].stiffness_n_m[2]", ">= 0"),
    (lambda t: t + '\n[probe]\ncom_from_wrist_m = 0.1\n', "probe.com_from_wrist_m", "the robot model's"),
    (lambda t: t.replace("barrier_radius_m = 0.01", "barier_radius_m = 0.01"), "point_contact[0].barier_radius_m",
     "unknown key"),
    (lambda t: t.split("[[ring]]")[0], "ring", "at least one ring"),
    (lambda t: t.replace("[[ring]]", "[[ring]"), "(syntax)", ""),
])
def test_bad_files_are_rejected_naming_the_file_the_field_and_the_reason(tmp_path, edit, field, reason):
    path = write(tmp_path, edit(GOOD))
    with pytest.raises(ScenarioError) as info:
        scenarios.load(path)
    e = info.value
    assert e.file == str(path)
    assert e.field == field, str(e)
    assert reason in e.reason, str(e)
    assert str(path) in str(e) and field in str(e)
    assert isinstance(e, ValueError)


def test_unknown_names_and_missing_files():
    with pytest.raises(ScenarioError, match="no built-in scenario 'uterus'.*available: foam_phantom"):
        scenarios.load("uterus")
    with pytest.raises(ScenarioError, match="not found"):
        scenarios.load("/nonexistent/scenario.toml")
