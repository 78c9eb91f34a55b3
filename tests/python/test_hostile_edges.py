"""The edges' defects, one test each: what a hostile caller found at the
simulator, the bindings, the runner and the command line, and what each must
do instead (docs/reliability.md, "Promises at the edges"). Anything that
could hang runs in a subprocess with a timeout, so that a regression fails
instead of stalling the suite."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import freewrist as fw
import freewrist.scenarios as scenarios

PY = sys.executable
ROOT = Path(__file__).resolve().parents[2]
RT = Path(os.environ.get("FREEWRIST_RT", ROOT / "build" / "cmake" / "apps" / "freewrist-rt"))


def run_python(code: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=timeout)


def run_cli(*args: str, cwd=None, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "freewrist", *args], capture_output=True, text=True, timeout=timeout, cwd=cwd)


def tolerant_gains():
    config = fw.ControllerConfig()
    config.watchdog.max_tick_interval_periods = 500.0
    config.watchdog.max_consecutive_overruns = 1000000
    return config


# ---------------------------------------------------------------- the simulator: bounded work per call

def test_a_read_far_ahead_fails_at_once_instead_of_integrating_for_years():
    code = """
import freewrist as fw
b = fw.SimBackend()
b.configure(); b.activate()
print(b.read(0.0)[0] == fw.HalStatus.OK, b.read(1e16)[0] == fw.HalStatus.OK)
"""
    out = run_python(code, timeout=30)  # the unbounded loop took 1e19 steps
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False"]


def test_reads_at_extreme_times_fail_and_never_serve_nan():
    b = fw.SimBackend()
    b.configure()
    b.activate()
    status, _ = b.read(-1e308)
    assert status != fw.HalStatus.OK
    status, state = b.read(1e308)
    assert status != fw.HalStatus.OK
    b2 = fw.SimBackend()
    b2.configure()
    b2.activate()
    assert b2.read(0.0)[0] == fw.HalStatus.OK
    status, state = b2.read(5.0)  # within max_read_interval_s: integrated, finite
    assert status == fw.HalStatus.OK and np.isfinite(state.q_active).all()
    assert b2.read(5.0 + fw.SimBackendConfig().max_read_interval_s + 1.0)[0] != fw.HalStatus.OK


def test_a_huge_stall_is_a_latched_read_fault_not_a_hang():
    code = """
import freewrist as fw
s = fw.SimSession()
s.enable(); s.run(5)
s.skip_ticks(10**12)
s.run(2)
print(s.supervisor.mode.name, s.supervisor.fault_cause.name)
"""
    out = run_python(code, timeout=30)
    assert out.returncode == 0, out.stderr
    mode, cause = out.stdout.split()
    assert mode == "FAULT" and cause in ("WATCHDOG", "BACKEND_READ_ERROR")


def test_max_read_interval_is_validated():
    c = fw.SimBackendConfig()
    for bad in (0.0, -1.0, float("nan"), float("inf"), 1e6):
        c.max_read_interval_s = bad
        with pytest.raises(fw.ConfigError, match="max_read_interval_s"):
            fw.SimBackend(c)


# ---------------------------------------------------------------- state accessors are snapshots

def test_sim_backend_state_accessors_are_copies():
    s = fw.SimSession()
    s.enable()
    s.supervisor.request_mode(fw.Mode.FREE)
    b = s.backend
    before = {name: getattr(b, name) for name in ("true_q_active", "true_qd_active", "true_q_passive",
                                                  "applied_torque")}
    frozen = {name: np.array(v, copy=True) for name, v in before.items()}
    s.run(200, np.array([[0.0, 5.0, 0.0]]))
    moved = 0
    for name, value in before.items():
        np.testing.assert_array_equal(value, frozen[name], err_msg=f"{name} changed after it was read")
        moved += not np.array_equal(getattr(b, name), frozen[name])
    assert moved >= 3  # the simulation did move: the snapshots are not merely constant
    J = s.supervisor.jacobian_in_base
    J_frozen = J.copy()
    s.run(50, np.array([[0.0, -5.0, 0.0]]))
    np.testing.assert_array_equal(J, J_frozen)


# ---------------------------------------------------------------- joint stops

def test_the_plant_has_joint_stops():
    """3 N m on joint 2 for 0.5 s with the brakes released used to take q2 to -2.41 rad."""
    model = fw.ApolloModel()
    b = fw.SimBackend()
    b.configure()
    b.activate()
    b.set_brakes(False)
    t = 0.0
    b.read(t)
    lowest = np.inf
    for _ in range(500):
        b.write(t, [0.0, -3.0, 0.0])
        t += 1e-3
        status, state = b.read(t)
        assert status == fw.HalStatus.OK
        lowest = min(lowest, b.true_q_active[1])
    q_min = model.joint_position_min[1]
    assert lowest < q_min + 0.05            # it did reach the stop
    assert lowest > q_min - 3e-3            # and the stop held (the impact's overshoot into 1e5 N m/rad)
    assert abs(b.true_q_active[1] - q_min) < 2e-4  # at rest on the stop
    assert b.joint_stop_hits > 0
    assert np.isfinite(state.q_active).all() and np.isfinite(b.true_qd_active).all()


def test_joint_stop_parameters_are_validated():
    c = fw.SimBackendConfig()
    c.joint_stop_stiffness_nm_rad = -1.0
    with pytest.raises(fw.ConfigError, match="joint_stop_stiffness_nm_rad"):
        fw.SimBackend(c)


class CountingElement(fw.TissueElement):
    """A weak spring that counts its resets."""

    def __init__(self):
        fw.TissueElement.__init__(self)
        self.resets = 0

    def terms(self, W, axis, length):
        return 0.0, np.zeros(3), np.zeros((3, 3)), np.zeros(3)

    def reset(self):
        self.resets += 1


def test_sim_backend_reset_resets_the_environment():
    """docs/tissue.md: SimBackend.reset() resets its environment (then solves it at the backend's time)."""
    env = scenarios.load("vagina").environment
    element = CountingElement()
    env.add_element(element)
    b = fw.SimBackend(fw.SimBackendConfig(), env)
    after_construction = element.resets
    assert after_construction >= 1
    b.configure()
    b.activate()
    for k in range(100):
        b.read(k * 1e-3)
    b.reset(fw.SimBackendConfig().initial_joints_rad)
    assert element.resets == after_construction + 1
    b.set_environment(env)
    assert element.resets == after_construction + 2


# ---------------------------------------------------------------- bindings: threads, types, ranges

def test_reconstruct_from_two_threads_on_one_estimator_is_never_silently_wrong():
    rng = np.random.default_rng(4)
    W = np.cumsum(rng.normal(0, 1e-3, (4000, 3)), axis=0)
    T = W @ np.diag([-0.2, 1.1, -0.3]).T + rng.normal(0, 1e-5, W.shape)
    for make in (lambda: fw.BroydenEstimator(np.diag([-0.15, 1.0, -0.15])),
                 lambda: fw.RlsEstimator(np.diag([-0.15, 1.0, -0.15])),
                 lambda: fw.AdaptiveLeverArmEstimator(np.diag([-0.15, 1.0, -0.15])),
                 lambda: fw.FulcrumEstimator(np.diag([-0.15, 1.0, -0.15]))):
        reference = fw.reconstruct(make(), W, T).J_history
        shared = make()
        results, errors = [], []

        def work():
            try:
                for _ in range(3):
                    results.append(fw.reconstruct(shared, W, T).J_history)
            except RuntimeError as error:  # a refusal is allowed; a wrong history is not
                errors.append(error)

        threads = [threading.Thread(target=work) for _ in range(2)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        assert results or errors
        for history in results:
            np.testing.assert_array_equal(history, reference)
        for error in errors:
            assert "in use" in str(error)


def test_an_estimator_in_a_running_session_refuses_other_threads():
    s = scenarios.load("foam_phantom")
    estimator = fw.BroydenEstimator(np.diag([-0.25, 1.0, -0.25]))
    done = threading.Event()
    refusals, calls = [], [0]

    def poke():
        while not done.is_set():
            try:
                estimator.update([1e-3, 0, 0], [1e-3, 0, 0])
                calls[0] += 1
            except RuntimeError as error:
                refusals.append(str(error))

    th = threading.Thread(target=poke)
    th.start()
    try:
        report = fw.run_rt_session("sim", s.environment, tolerant_gains(), estimator, s.workspace(), script="hold",
                                   duration=0.3)
    finally:
        done.set()
        th.join()
    assert report.exit_code == 0, report.summary()
    assert refusals, "no call was refused while the session ran"
    assert all("in use by run_rt_session" in r for r in refusals)
    estimator.update([1e-3, 0, 0], [1e-3, 0, 0])  # free again afterwards


def test_wrong_argument_types_are_type_errors_naming_the_argument():
    with pytest.raises(TypeError, match="limits"):
        fw.BroydenEstimator(np.eye(3), limits=5)
    with pytest.raises(TypeError, match="element"):
        fw.TissueEnvironment().add_element([1, 2, 3])


def test_drive_fault_codes_are_not_truncated():
    rig = fw.Cia402SimSession().rig
    with pytest.raises(ValueError, match="error_code"):
        rig.inject_drive_fault(0, 70000)
    with pytest.raises(ValueError, match="error_code"):
        rig.inject_drive_fault(0, -1)
    rig.inject_drive_fault(0, 0x2310)


def test_interaction_matrix_fd_refuses_bad_steps():
    env = scenarios.load("vagina").environment
    W = np.array([0.19, 0.0, -0.14])
    axis = np.array([1.0, 0.0, 0.0])
    for kwargs, name in (({"step": 0.0}, "step"), ({"step": float("nan")}, "step"), ({"step": -1e-5}, "step"),
                         ({"probe_length": float("inf")}, "probe_length"), ({"probe_length": 0.0}, "probe_length")):
        args = {"probe_length": 0.2, **kwargs}
        with pytest.raises(ValueError, match=name):
            fw.interaction_matrix_fd(env, W, axis, **args)
    J, status = fw.interaction_matrix_fd(env, W, axis, 0.2)
    assert np.isfinite(J).all()


def test_apollo_model_refuses_absurd_finite_geometry():
    m = fw.ApolloModel()
    dh = m.dh
    dh[1, 1] = 1e200  # a_{i-1} of joint 2: a 1e200 m link
    m.dh = dh
    with pytest.raises(fw.ConfigError, match=r"dh\[1\]\.a_prev_m"):
        m.validate()


def test_cia402_loader_refuses_nul_paths_directories_and_devices(tmp_path):
    with pytest.raises(fw.ConfigError, match="NUL"):
        fw.load_cia402_config("\x00")
    with pytest.raises(fw.ConfigError, match="NUL"):
        fw.load_cia402_config("/etc/passwd\x00.ini")
    with pytest.raises(fw.ConfigError, match="directory"):
        fw.load_cia402_config(str(tmp_path))
    with pytest.raises(fw.ConfigError, match="not a regular file"):
        fw.load_cia402_config("/dev/zero")
    big = tmp_path / "big.ini"
    big.write_bytes(b"#" * (2 << 20))
    with pytest.raises(fw.ConfigError, match="too large"):
        fw.load_cia402_config(str(big))
    fifo = tmp_path / "fifo.ini"
    os.mkfifo(fifo)
    with pytest.raises(fw.ConfigError, match="not a regular file"):
        fw.load_cia402_config(str(fifo))


def test_non_utf8_bytes_in_a_cia402_file_are_a_config_error(tmp_path):
    bad = tmp_path / "bad.ini"
    bad.write_bytes(b"[bus]\n\xff\xfe = 1\n")
    with pytest.raises(fw.ConfigError) as error:
        fw.load_cia402_config(str(bad))
    assert "bad.ini" in str(error.value)


TOML_LOADERS = {
    "gains": lambda path: fw.load_controller_config(path),
    "scenario": lambda path: fw.load_scenario_file(path, fw.ApolloModel()),
}


@pytest.mark.parametrize("loader", sorted(TOML_LOADERS))
def test_toml_loaders_refuse_nul_paths_directories_and_devices(tmp_path, loader):
    load = TOML_LOADERS[loader]
    shipped = str(scenarios.data_dir() / "vagina.toml") if loader == "scenario" else str(ROOT / "config" / "controller.toml")
    with pytest.raises(fw.ConfigFileError, match="NUL"):  # was: the file before the NUL, parsed
        load("/etc/passwd\x00.toml")
    with pytest.raises(fw.ConfigFileError, match="NUL"):
        load(shipped + "\x00.toml")
    with pytest.raises(fw.ConfigFileError, match="is a directory"):  # was: "all defaults"
        load(str(tmp_path))
    for device in ("/dev/zero", "/dev/null"):  # was: read without bound / empty = defaults
        with pytest.raises(fw.ConfigFileError, match="not a regular file") as error:
            load(device)
        assert error.value.file == device and error.value.field == "(file)"
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(fw.ConfigFileError, match="not a regular file"):  # never opened: no hang
        load(str(fifo))
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (2 << 20))
    with pytest.raises(fw.ConfigFileError, match="too large"):
        load(str(big))


@pytest.mark.parametrize("loader", sorted(TOML_LOADERS))
@pytest.mark.parametrize("text, reason", [
    ("a = " + "{b = " * 40000 + "1" + "}" * 40000, "nested more than 64 deep at line 1"),
    ("a = " + "[" * 120000 + "]" * 120000, "nested more than 64 deep at line 1"),
    ("a" + ".a" * 520000 + " = 1\n", "more than 64 parts at line 1"),
    ("[a" + ".a" * 520000 + "]\n", "more than 64 parts at line 1"),
])
def test_deeply_nested_toml_is_a_syntax_error_not_a_stack_overflow(tmp_path, loader, text, reason):
    path = tmp_path / "deep.toml"
    path.write_text(text)
    # In a subprocess: a regression is a SIGSEGV, which must fail this test, not kill the suite.
    call = "fw.load_controller_config(p)" if loader == "gains" else "fw.load_scenario_file(p, fw.ApolloModel())"
    out = run_python(f"import freewrist as fw\np = {str(path)!r}\ntry:\n    {call}\n"
                     f"except fw.ConfigFileError as e:\n    print(e.field, '|', e.reason)\n")
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    assert out.stdout.startswith("(syntax) | ") and reason in out.stdout, out.stdout


@pytest.mark.parametrize("loader", sorted(TOML_LOADERS))
def test_non_utf8_bytes_in_a_toml_file_are_a_config_error_naming_file_and_line(tmp_path, loader):
    shipped = (scenarios.data_dir() / "vagina.toml") if loader == "scenario" else ROOT / "config" / "controller.toml"
    text = shipped.read_bytes()
    bad = tmp_path / "b\xe9ad.toml"  # the name is not ASCII either
    bad.write_bytes(text[:200] + b"\n# \xff\xfe\n" + text[200:])
    line = text[:200].count(b"\n") + 2
    with pytest.raises(fw.ConfigFileError) as error:  # was: UnicodeDecodeError
        TOML_LOADERS[loader](str(bad))
    assert error.value.field == "(syntax)"
    assert f"byte 0xff at line {line}, column 3" in error.value.reason
    assert "b\xe9ad.toml" in str(error.value)


def test_freewrist_rt_refuses_a_deeply_nested_gains_file(tmp_path):
    deep = tmp_path / "d.toml"
    deep.write_text("a = " + "{b = " * 40000 + "1" + "}" * 40000)
    out = subprocess.run([str(RT), "--duration", "0.05", "--gains", str(deep)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, (out.returncode, out.stderr)  # was: SIGSEGV (exit 139)
    assert "d.toml: (syntax): arrays and inline tables nested more than 64 deep" in out.stderr


PYTHON_TOML_READERS = {  # what Python parses with tomllib: read through the C++ bounded reader
    "read_raw": "import freewrist.scenarios as m\nread, Error = m.read_raw, m.ScenarioError",
    "load_spec": "import freewrist.sweep.spec as m\nread, Error = m.load_spec, m.SpecError",
}


@pytest.mark.parametrize("reader", sorted(PYTHON_TOML_READERS))
@pytest.mark.parametrize("name, data, reason", [
    ("deep.toml", b"a = " + b"{b = " * 40000 + b"1" + b"}" * 40000, "(syntax): arrays and inline tables nested more"),
    ("long_key.toml", b"a" + b".a" * 520000 + b" = 1\n", "(syntax): a dotted key or table name of more than 64"),
    ("bytes.toml", b"name = 'x'\n\xff\n", "(syntax): not UTF-8 (a TOML file is): byte 0xff at line 2, column 1"),
    ("", None, "(file): is a directory"),
    ("/dev/zero", None, "(file): not a regular file"),
    ("/etc/passwd\x00.toml", None, "(file): the path contains a NUL byte"),
])
def test_python_toml_readers_have_the_loaders_bounds(tmp_path, reader, name, data, reason):
    # tomllib took minutes over the long dotted key (a hang), raised RecursionError on
    # the deep one, UnicodeDecodeError on the byte, and read a directory or /dev/zero.
    path = tmp_path / name if data is not None else (str(tmp_path) if not name else name)
    if data is not None:
        path.write_bytes(data)
    out = run_python(PYTHON_TOML_READERS[reader] + f"\ntry:\n    read({str(path)!r})\n"
                     "except Error as e:\n    print('refused:', e)\n", timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("refused: ") and reason in out.stdout, out.stdout


def test_check_toml_text_names_line_and_column():
    fw.check_toml_text("a = [[1], [2]]\n", "ok.toml")
    with pytest.raises(fw.ConfigFileError, match=r"x.toml: \(syntax\): .* at line 2, column 69"):
        fw.check_toml_text("a = 1\nb = " + "[" * (fw.MAX_TOML_NESTING + 1), "x.toml")
    assert fw.read_toml_file(str(ROOT / "config" / "controller.toml")).startswith("#")


# A reading an encoder gets wrong (one turn off, or absurd), simulated by an ENCODER_JUMP from the start.
@pytest.mark.parametrize("joint, q", [(0, 10.0), (1, -2.2), (2, -3.0), (4, 3.3), (0, 1e308), (1, -1e308)])
def test_enable_refuses_a_joint_reading_outside_its_range(joint, q):
    backend = fw.SimBackend()
    start = fw.SimBackendConfig().initial_joints_rad[joint]
    backend.inject(fw.InjectedFaultType.ENCODER_JUMP, joint=joint, t_start=0.0, magnitude=q - start)
    supervisor = fw.Supervisor(backend, fw.ApolloModel(), fw.ControllerConfig())
    assert supervisor.enable(0.0) == fw.CommandStatus.REJECTED_JOINT_OUT_OF_RANGE  # was ACCEPTED, torque on
    assert supervisor.mode == fw.Mode.DISABLED
    assert backend.brakes_engaged
    assert supervisor.tick(0.001) == fw.TickStatus.DISABLED
    np.testing.assert_array_equal(backend.applied_torque, np.zeros(3))
    backend.clear_injected_faults()  # the same plant, trusted readings: enabled
    assert supervisor.enable(0.002) == fw.CommandStatus.ACCEPTED


@pytest.mark.parametrize("joint, q", [(0, 10.0), (1, -2.2), (2, 1e16), (3, -1e308), (5, 3.2), (0, 2.63)])
def test_reset_refuses_a_state_past_the_joint_stops(joint, q):
    """The simulator's state past a stop (+ the monitor's 0.01 rad) is no pose: reset() refuses it naming
    the joint, and the backend keeps its previous state."""
    backend = fw.SimBackend()
    joints = np.array(fw.SimBackendConfig().initial_joints_rad)
    before = backend.true_q_active
    joints[joint] = q
    with pytest.raises(fw.ConfigError, match=rf"SimBackend.reset: joints_rad\[{joint}\]: .* outside joint {joint}'s range"):
        backend.reset(joints)
    np.testing.assert_array_equal(backend.true_q_active, before)
    config = fw.SimBackendConfig()
    config.initial_joints_rad = joints
    with pytest.raises(fw.ConfigError, match=rf"SimBackendConfig.initial_joints_rad\[{joint}\]"):
        fw.SimBackend(config)
    model = fw.ApolloModel()  # on the stop, and within the margin: a pose
    joints[joint] = model.joint_position_max[joint] + 0.005
    backend.reset(joints)  # (the passive angles then follow the probe's axis in the environment)
    if joint < 3:
        assert backend.true_q_active[joint] == joints[joint]


# ---------------------------------------------------------------- the runner from Python

def test_an_unwritable_log_is_exit_6(tmp_path):
    s = scenarios.load("free_space")
    report = fw.run_rt_session("sim", s.environment, tolerant_gains(), None, None, script="hold", duration=0.05,
                               log="/dev/full")
    assert report.exit_code == 6, report.summary()
    assert "/dev/full" in report.error + report.log_error


@pytest.mark.parametrize("rate", [1e-300, 0.0, -1.0, float("nan"), float("inf"), 1e6])
def test_log_rates_outside_the_range_are_refused(rate):
    with pytest.raises(fw.ConfigError, match="log_rate"):
        fw.run_rt_session("sim", None, tolerant_gains(), None, None, script="hold", duration=0.05, log_rate=rate)


def test_a_tip_move_cut_by_the_session_end_is_reported_and_exit_7():
    s = scenarios.load("vagina")
    estimator = fw.BroydenEstimator(np.diag([-0.15, 1.0, -0.15]))
    # hold: the move starts at 50 % of 0.4 s and its timeout is 10 s.
    report = fw.run_rt_session("sim", s.environment, tolerant_gains(), estimator, s.workspace(), script="hold",
                               duration=0.4, tip_move=[0.0, 0.02, 0.0])
    assert report.tip_move_requested
    if report.tip_move_status == fw.CommandStatus.ACCEPTED and report.tip_move_outcome == fw.MoveOutcome.ACTIVE:
        assert report.tip_move_cut_by_end and report.exit_code == 7, report.summary()
        assert "CUT by the session's end" in report.summary()
    else:  # the move ended (or was refused) before the end: said so, not exit 7
        assert report.exit_code in (0, 3) and "tip move:" in report.summary()


# ---------------------------------------------------------------- the command line

def assert_clear_refusal(out: subprocess.CompletedProcess, *names: str, code: int = 2):
    assert out.returncode == code, (out.returncode, out.stdout[-2000:], out.stderr[-2000:])
    assert "Traceback" not in out.stderr and "Traceback" not in out.stdout, out.stderr
    for name in names:
        assert name in out.stderr, out.stderr


@pytest.mark.parametrize("args, name", [
    (["targeting", "--rounds", "0"], "--rounds"),
    (["targeting", "--rounds", "-3"], "--rounds"),
    (["monte-carlo", "--patients", "0"], "--patients"),
    (["monte-carlo", "--workers", "-1"], "--workers"),
    (["monte-carlo", "--seed", "-1"], "--seed"),
    (["report", "--patients", "0"], "--patients"),
    (["reconstruction", "--seed", "99999999999999999999999"], "--seed"),
    (["stability", "--max-stiffness", "-1"], "--max-stiffness"),
    (["stability", "--max-stiffness", "0"], "--max-stiffness"),
    (["stability", "--max-stiffness", "nan"], "--max-stiffness"),
    (["demo", "--push", "inf"], "--push"),
    (["demo", "--push", "1e6"], "--push"),
])
def test_cli_refuses_bad_arguments_before_writing_anything(tmp_path, args, name):
    out = run_cli(*args, "--out", str(tmp_path / "out"), cwd=tmp_path) if args[0] in (
        "targeting", "monte-carlo", "report", "reconstruction") else run_cli(*args, cwd=tmp_path)
    assert_clear_refusal(out, name)
    assert not (tmp_path / "out").exists()


def test_demo_that_faults_says_why_and_exits_non_zero(tmp_path):
    out = run_cli("demo", "--push", "20", "--json", str(tmp_path / "d.json"))
    summary = json.loads((tmp_path / "d.json").read_text())
    if summary["final_mode"] == "FAULT":
        assert out.returncode == 3 and summary["fault"] != "none"
        assert f"FAULT {summary['fault']}" in out.stdout and "Traceback" not in out.stderr
    else:
        assert out.returncode == 0 and summary["fault"] == "none"
    out = run_cli("demo", "--push", "1000", "--json", str(tmp_path / "e.json"))
    summary = json.loads((tmp_path / "e.json").read_text())
    assert summary["final_mode"] == "FAULT" and out.returncode == 3
    assert "deflected W by at most" not in out.stdout
    assert summary["fault"] in out.stdout
