"""The CiA 402 CANopen stack from Python: the robot's configuration file and
its errors, the SimSession-like batch loop through CAN frames (the paper's
LOCKED and FREE behaviours as on SimBackend, to within the drives'
quantization), fault injection reaching FAULT with brakes on, SocketCAN."""

from pathlib import Path

import numpy as np
import pytest

import freewrist as fw

APOLLO_INI = Path(__file__).resolve().parents[2] / "config" / "apollo_cia402.ini"


def test_the_apollo_file_is_the_default_and_fits_the_model():
    config = fw.load_cia402_config(str(APOLLO_INI))
    default = fw.Cia402Config()
    assert config.source == str(APOLLO_INI)
    for name in ["interface", "bitrate", "sync_period_us", "master_node_id", "producer_ms", "consumer_timeout_ms",
                 "max_pdo_age_syncs", "transition_timeout_ms"]:
        assert getattr(config, name) == getattr(default, name), name
    assert [d.node_id for d in config.drives] == [1, 2, 3]
    assert [w.source for w in config.wrist] == [fw.WristEncoderSource.DRIVE_AUX] * 3
    model = fw.ApolloModel()
    config.validate_against(model)
    # 1 per mille of rated torque: 0.01 / 0.02 / 0.01 N m; the limits are 1000 per mille.
    np.testing.assert_allclose([d.joint_nm_per_permille for d in config.drives], [0.01, 0.02, 0.01], rtol=1e-12)
    np.testing.assert_allclose([d.rad_per_count for d in config.drives], 2 * np.pi / 819200, rtol=1e-15)
    load = config.bus_load()
    assert load["worst_case"] == pytest.approx(0.62975)
    assert load["worst_case"] <= config.max_worst_case_load == 0.70
    assert config.second_interface == "can1" and [d.bus for d in config.drives] == [1, 1, 2]
    assert not config.pdo.velocity_actual and config.pdo.wrist_every_n_syncs == 2


def _edited(old, new):
    text = APOLLO_INI.read_text()
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("rated_torque_mnm = 400\n", "", r"^robot\.ini:\d+: \[joint2\] rated_torque_mnm: missing \(required\)"),
        ("gear_ratio = 50\n", "gear_ratio = 0\n", r"^robot\.ini:\d+: \[joint1\] gear_ratio: must be a finite number > 0 \(got 0\)"),
        ("producer_ms = 20", "producer_ms = 20\nproducer_hz = 50",
         r"^robot\.ini:\d+: \[heartbeat\] producer_hz: unknown key \(known: producer_ms"),
        ("source = drive_aux\ndrive = joint2", "source = can_bus\ndrive = joint2",
         r"^robot\.ini:\d+: \[joint5\] source: must be drive_aux or cia406 \(got 'can_bus'\)"),
    ],
)
def test_configuration_errors_name_file_line_field_and_reason(old, new, message):
    with pytest.raises(fw.ConfigError, match=message):
        fw.parse_cia402_config(_edited(old, new), "robot.ini")


def test_a_file_error_names_the_file(tmp_path):
    path = tmp_path / "bad.ini"
    path.write_text(_edited("node_id = 3\n", "node_id = 1\n"))
    with pytest.raises(ValueError, match=r"bad\.ini:\d+: \[joint3\] node_id: node id 1 is already used"):
        fw.load_cia402_config(str(path))
    with pytest.raises(fw.ConfigError, match="cannot open"):
        fw.load_cia402_config(str(tmp_path / "missing.ini"))


def _force_bound(config):
    """Worst force at W of a per-mille rounding error (q/2 per joint): max |J_W^-T d| over the box."""
    J = fw.Kinematics().wrist_jacobian(fw.nominal_joints())
    half = 0.5 * np.array([d.joint_nm_per_permille for d in config.drives])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    return np.linalg.norm(np.linalg.solve(J.T, corners.T), axis=0).max()


def test_locked_and_free_through_canopen_match_simbackend_within_the_quantization():
    can = fw.Cia402SimSession(config=fw.load_cia402_config(str(APOLLO_INI)))
    sim = fw.SimSession()
    assert can.enable() == fw.CommandStatus.ACCEPTED, can.backend.error_message
    assert sim.enable() == fw.CommandStatus.ACCEPTED
    W_set = can.supervisor.last_tick.O_W_setpoint.copy()
    np.testing.assert_array_equal(W_set, sim.supervisor.last_tick.O_W_setpoint)

    push = np.array([0.0, 0.0, -5.0])
    a, b = can.run(8000, push), sim.run(8000, push)
    error = np.linalg.norm(a.O_W_true - W_set, axis=1)
    assert 5e-3 < error.max() < 20e-3
    assert error[-1000:].max() < 1e-4
    assert np.all(a.status != int(fw.TickStatus.FAULT))
    bound = 2.0 * _force_bound(can.backend.config) / fw.ControllerConfig().impedance.stiffness_n_m
    assert np.linalg.norm(a.O_W_true - b.O_W_true, axis=1).max() < bound

    free = fw.Cia402SimSession()
    assert free.enable() == fw.CommandStatus.ACCEPTED
    assert free.supervisor.request_mode(fw.Mode.FREE) == fw.CommandStatus.ACCEPTED
    W0 = free.rig.physics.true_wrist_position.copy()
    still = free.run(5000)
    assert np.linalg.norm(still.O_W_true - W0, axis=1).max() < 1e-3
    free.run(1000, [0.0, 2.0, 0.0])
    assert free.rig.physics.true_wrist_position[1] - W0[1] > 0.01


def test_a_drive_fault_reaches_fault_in_one_tick_with_brakes_on_and_recovers():
    s = fw.Cia402SimSession()
    assert s.enable() == fw.CommandStatus.ACCEPTED
    s.run(25)
    s.rig.inject_drive_fault(1, 0x2310)
    assert s.ticks_until_fault(10) == 1
    assert s.supervisor.mode == fw.Mode.FAULT
    assert s.backend.fault["kind"] == fw.Cia402FaultKind.EMERGENCY
    assert s.backend.fault["emcy_code"] == 0x2310
    assert "node 2 (joint2): EMCY 0x2310 continuous over-current" in s.backend.error_message
    assert s.rig.all_brakes_engaged and s.rig.physics.brakes_engaged
    np.testing.assert_array_equal(s.rig.applied_torque, np.zeros(3))
    assert s.rig.drive_state(1) == fw.DriveState.FAULT
    assert s.recover() == fw.CommandStatus.ACCEPTED, s.backend.error_message
    assert s.enable() == fw.CommandStatus.ACCEPTED, s.backend.error_message
    tr = s.run(200)
    assert np.all(tr.mode == int(fw.Mode.LOCKED))


@pytest.mark.parametrize(
    "inject, kind, ticks",
    [
        (lambda rig: rig.drop_tpdos(3, -1), fw.Cia402FaultKind.STALE_PDO, 3),
        (lambda rig: rig.inject_foreign_frames(0, 5), fw.Cia402FaultKind.EMERGENCY, 2),
        (lambda rig: rig.set_bus_off(True), fw.Cia402FaultKind.BUS_OFF, 1),
        (lambda rig: rig.inject_drive_fault(0, 0x4310, emergency=False), fw.Cia402FaultKind.DRIVE_FAULT, 2),
    ],
)
def test_injected_faults_and_their_latency(inject, kind, ticks):
    s = fw.Cia402SimSession()
    assert s.enable() == fw.CommandStatus.ACCEPTED
    s.run(10)
    inject(s.rig)
    assert s.ticks_until_fault(100) == ticks
    assert s.backend.fault["kind"] == kind, s.backend.error_message
    assert s.backend.lifecycle_state == fw.LifecycleState.ERROR


def test_socketcan_on_a_missing_interface_is_a_config_error():
    with pytest.raises(fw.ConfigError, match=r"SocketCanTransport.interface 'fwnocan0'"):
        fw.SocketCanTransport("fwnocan0")
    assert fw.emcy_description(0x8130) == "life guard or heartbeat error"
    assert fw.sdo_abort_description(0x06020000) == "object does not exist in the object dictionary"


def _frame_bits(n):
    """CAN 2.0A data frame of n bytes: 47 + 8 n nominal, + floor((34 + 8 n - 1) / 4) stuff bits at worst."""
    return 47 + 8 * n, 47 + 8 * n + (34 + 8 * n - 1) // 4


def _independent_loads(plan, n_phases):
    """Each bus's worst period and mean, summed here from the frame list alone."""
    out = []
    for b, bus in enumerate(plan["buses"], start=1):
        frames = [f for f in plan["frames"] if f["bus"] == b]
        async_worst = sum(f["per_period"] * _frame_bits(f["data_bytes"])[1] for f in frames if not f["cyclic"])
        periods = []
        for k in range(n_phases):
            periods.append(async_worst + sum(_frame_bits(f["data_bytes"])[1] for f in frames
                                             if f["cyclic"] and k % f["every_n_syncs"] == f["phase"]))
        mean = sum(f["per_period"] * _frame_bits(f["data_bytes"])[1] for f in frames)
        out.append((max(periods), mean, bus["capacity_bits_per_period"]))
    return out


@pytest.mark.parametrize("velocity, every, cyclic, second", [
    (False, 2, True, True), (True, 1, True, False), (False, 3, False, False), (False, 5, True, True), (True, 1, False, True)])
def test_the_bus_plan_against_an_independent_sum(velocity, every, cyclic, second):
    config = fw.Cia402Config()
    config.pdo.velocity_actual, config.pdo.wrist_every_n_syncs, config.pdo.cyclic_controlword = velocity, every, cyclic
    config.max_worst_case_load = 2.0
    if not second:
        config.second_interface = ""
        drives = config.drives
        drives[2].bus = 1
        config.drives = drives
    plan = config.bus_plan()
    assert len(plan["buses"]) == (2 if second else 1)
    for bus, (worst, mean, capacity) in zip(plan["buses"], _independent_loads(plan, every)):
        assert bus["worst_bits_per_period"] == pytest.approx(worst, abs=1e-9)
        assert bus["mean_worst_bits_per_period"] == pytest.approx(mean, abs=1e-9)
        assert bus["worst_case"] == pytest.approx(worst / capacity)
    # Every frame once: SYNC per bus, RPDO1, TPDO1 and RPDO2 per drive, TPDO2 when it carries something.
    names = [f["name"] for f in plan["frames"]]
    assert sum("TPDO2" in n for n in names) == 3
    assert sum(n.startswith("SYNC") for n in names) == len(plan["buses"])


def test_the_simulated_bus_measures_the_plan():
    s = fw.Cia402SimSession()
    assert s.enable() == fw.CommandStatus.ACCEPTED
    s.run(4000)
    plan = s.backend.config.bus_plan()
    for b in (0, 1):
        st = s.bus_statistics(b)
        assert st["periods"] == 4000
        assert st["late_cyclic_frames"] == 0 and st["dropped_frames"] == 0
        # The same frames: the plan's mean with worst-case stuffing; the exact bits below it.
        assert st["mean_worst_bits"] == pytest.approx(plan["buses"][b]["mean_worst_bits_per_period"], abs=0.5)
        assert plan["buses"][b]["mean_bits_per_period"] < st["mean_bits"] < st["mean_worst_bits"]
    assert s.backend.late_tpdos == 0 and s.rig.window_discards == 0
    assert [s.backend.sample_age_syncs(j) for j in (1, 2, 3)] == [0, 0, 0]
    assert sorted(s.backend.sample_age_syncs(j) for j in (4, 5, 6)) in ([0, 0, 1], [0, 1, 1])


def test_a_plan_over_the_ceiling_is_refused_naming_its_costliest_frames():
    config = fw.Cia402Config()
    config.pdo.velocity_actual = True
    config.pdo.wrist_every_n_syncs = 1
    config.second_interface = ""
    drives = config.drives
    drives[2].bus = 1
    config.drives = drives
    with pytest.raises(fw.ConfigError, match=r"\[bus\] max_worst_case_load: the plan needs 1163 bits .* 116\.3 %.*"
                                             r"the costliest frames: joint1 TPDO1"):
        config.validate()
