"""The gains file from Python: the same C++ parser as freewrist-rt
(ControllerConfig.from_file / load_controller_config), errors naming the
file, the field and the reason; and the scenario loader's errors and data
as Python sees them (the loader itself is C++)."""

from pathlib import Path

import pytest

import freewrist as fw
import freewrist.scenarios as scenarios

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "config" / "controller.toml"


def test_the_shipped_gains_file_is_every_default():
    config = fw.ControllerConfig.from_file(str(SHIPPED), require_every_field=True)
    assert config.to_toml() == fw.ControllerConfig().to_toml()
    assert fw.load_controller_config(str(SHIPPED)).to_toml() == config.to_toml()


def test_a_partial_file_keeps_the_defaults_and_round_trips(tmp_path):
    path = tmp_path / "gains.toml"
    path.write_text("[impedance]\nstiffness_n_m = 250.0\n[watchdog]\nmax_consecutive_overruns = 9\n")
    config = fw.ControllerConfig.from_file(str(path))
    assert config.impedance.stiffness_n_m == 250.0
    assert config.watchdog.max_consecutive_overruns == 9
    assert config.impedance.damping_n_s_m == fw.ControllerConfig().impedance.damping_n_s_m
    again = fw.ControllerConfig.from_toml(config.to_toml(), "round trip", require_every_field=True)
    assert again.to_toml() == config.to_toml()


@pytest.mark.parametrize("text, field, reason", [
    ("[impedance]\nstifness_n_m = 1.0\n", "impedance.stifness_n_m", "unknown key"),
    ("period_s = 'fast'\n", "period_s", "must be a number"),
    ("[impedance]\nstiffness_n_m = -5.0\n", "impedance.stiffness_n_m", "must be finite and >= 0"),
    ("[targeting]\nestimator_decimation = 0.5\n", "targeting.estimator_decimation", "must be an integer"),
    ("period_s = [\n", "(syntax)", ""),
])
def test_bad_gains_name_the_file_the_field_and_the_reason(tmp_path, text, field, reason):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(fw.ConfigFileError) as info:
        fw.ControllerConfig.from_file(str(path))
    e = info.value
    assert (e.file, e.field) == (str(path), field), str(e)
    assert reason in e.reason
    assert str(e) == f"{path}: {field}: {e.reason}"
    assert isinstance(e, fw.ConfigError) and isinstance(e, ValueError)


def test_a_missing_gains_file():
    with pytest.raises(fw.ConfigFileError, match="not found"):
        fw.load_controller_config("/nonexistent/gains.toml")


def test_scenario_errors_are_config_file_errors_and_pickle():
    import pickle

    with pytest.raises(scenarios.ScenarioError) as info:
        scenarios.build({"scenario": {"name": "x"}}, "patient 7")
    e = info.value
    assert (e.file, e.field) == ("patient 7", "scenario.description")
    assert isinstance(e, fw.ConfigFileError)
    copy = pickle.loads(pickle.dumps(e))
    assert (copy.file, copy.field, copy.reason) == (e.file, e.field, e.reason)
    assert scenarios.ScenarioError("f.toml", "ring", "why").args == ("f.toml: ring: why",)


def test_build_from_a_modified_dict_and_the_normalised_data():
    raw = scenarios.read_raw("vagina")
    raw["ring"][0]["stiffness_n_m"] = [800, 0, 300.5]  # ints and floats mixed: written as floats
    raw["frame"]["wrist_to_origin_m"] = 0.21
    s = scenarios.build(raw, "variant")
    assert s.source == "variant"
    assert s.data["ring"][0]["stiffness_n_m"] == [800.0, 0.0, 300.5]
    assert s.data["ring"][0]["end_fade_m"] == 0.005       # a default filled in
    assert s.data["point_contact"][0]["arc_length_m"] is None
    assert s.data["solver"] is None and s.data["trocar"] is None
    assert s.data["frame"]["wrist_to_origin_m"] == 0.21
    assert list(s.elements) == ["introitus", "mid_canal", "cervix", "probe_weight"]
    ws = s.workspace()
    assert ws.tip_mobility_radius_m == pytest.approx(0.01)
    # The same text through the file loader gives the same environment.
    text = scenarios.to_toml(raw)
    again = fw.load_scenario_text(text, "text")
    assert again["data"] == s.data
