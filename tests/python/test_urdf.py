"""The URDF export of ApolloModel: urdfdom's check_urdf accepts it, its
ros2_control block names the interfaces, and Pinocchio loading it (dev
comparator) computes our W, T, J_W, gravity and M to 1e-12 over random
poses, for the prototype and for a randomised robot. One mass model: the
tissue's probe weight is the model's probe, and the whole chain's gravity on
the passive joints is its gradient."""

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import freewrist as fw
from freewrist import cli

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from pinocchio_model import PinocchioApollo  # noqa: E402

import pinocchio  # noqa: E402,F401  (pin is in requirements-dev.txt: this test never skips)


def randomised_model(rng):
    """Another plausible robot: every mass property, offsets, a longer tilted probe, tilted gravity."""
    model = fw.ApolloModel()
    dh = np.array(model.dh)
    dh[:, 3] = rng.uniform(-0.5, 0.5, 6)  # theta offsets
    dh[1, 2] = rng.uniform(-0.05, 0.05)   # a d offset on the arm
    model.dh = dh
    model.link_masses = rng.uniform(0.5, 3.0, 3)
    model.link_centers_of_mass = rng.uniform(-0.1, 0.1, (3, 3))
    tip = np.array([0.01, -0.02, 0.3])
    model.probe_tip_in_frame6 = tip
    model.probe.mass_kg = rng.uniform(0.1, 0.8)
    model.probe.center_of_mass_m = rng.uniform(0.05, 0.5) * tip
    for link in model.wrist_links:
        link.mass_kg = rng.uniform(0.05, 0.3)
        a, b = rng.uniform(1e-4, 1e-3, 2)
        moments = [a, b, rng.uniform(abs(a - b), a + b)]  # physical: each below the sum of the others
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        link.inertia_about_com_kg_m2 = R @ np.diag(moments) @ R.T
    model.gravity = [0.5, -0.3, -9.8]
    model.validate()
    return model


def test_check_urdf_accepts_the_export_and_refuses_a_broken_one(tmp_path):
    assert shutil.which("check_urdf"), "check_urdf missing: scripts/setup.sh installs liburdfdom-tools"
    path = tmp_path / "apollo.urdf"
    path.write_text(fw.ApolloModel().to_urdf())
    done = subprocess.run(["check_urdf", str(path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "robot name is: apollo" in done.stdout
    assert "Successfully Parsed XML" in done.stdout
    for link in ["base_link", "link1", "link6", "wrist_centre", "probe", "probe_tip"]:
        assert link in done.stdout
    broken = tmp_path / "broken.urdf"
    broken.write_text(path.read_text().replace('<parent link="link5"/>', '<parent link="link9"/>'))
    assert subprocess.run(["check_urdf", str(broken)], capture_output=True).returncode != 0


def test_joints_limits_inertias_and_ros2_control_block():
    model = fw.ApolloModel()
    root = ET.fromstring(model.to_urdf())
    joints = {j.get("name"): j for j in root.findall("joint")}
    for i in range(6):
        joint = joints[f"joint{i + 1}"]
        assert joint.get("type") == "revolute" and joint.find("axis").get("xyz") == "0 0 1"
        limit = joint.find("limit")
        assert float(limit.get("lower")) == model.joint_position_min[i]
        assert float(limit.get("upper")) == model.joint_position_max[i]
        assert float(limit.get("effort")) == model.joint_torque_max[i]
        assert float(limit.get("velocity")) == model.joint_velocity_max[i]
    links = {link.get("name"): link for link in root.findall("link")}
    probe = links["probe"].find("inertial")
    assert float(probe.find("mass").get("value")) == model.probe.mass_kg
    np.testing.assert_array_equal([float(v) for v in probe.find("origin").get("xyz").split()],
                                  model.probe.center_of_mass_m)
    assert float(links["link4"].find("inertial/mass").get("value")) == model.wrist_links[0].mass_kg
    assert float(links["link2"].find("inertial/inertia").get("ixx")) == model.link_inertias[1][0, 0]
    total = sum(float(m.get("value")) for m in root.iter("mass"))
    assert total == pytest.approx(model.link_masses.sum() + model.passive_mass_kg, rel=1e-15)

    control = root.find("ros2_control")
    assert control.get("type") == "system"
    assert control.find("hardware/plugin").text == "mock_components/GenericSystem"
    by_joint = {j.get("name"): j for j in control.findall("joint")}
    assert list(by_joint) == [f"joint{i}" for i in range(1, 7)]
    for i in range(6):
        joint = by_joint[f"joint{i + 1}"]
        commands = joint.findall("command_interface")
        states = [s.get("name") for s in joint.findall("state_interface")]
        if i < 3:
            assert [c.get("name") for c in commands] == ["effort"]
            params = {p.get("name"): float(p.text) for p in commands[0].findall("param")}
            assert params == {"min": -model.joint_torque_max[i], "max": model.joint_torque_max[i]}
            assert states == ["position", "velocity", "effort"]
        else:  # the passive wrist: measured, never commanded
            assert commands == [] and states == ["position", "velocity"]
    plain = ET.fromstring(model.to_urdf(ros2_control=False, visuals=False, robot_name="apollo2"))
    assert plain.get("name") == "apollo2" and plain.find("ros2_control") is None and plain.find(".//visual") is None


@pytest.mark.parametrize("variant", ["apollo", "randomised"])
def test_pinocchio_on_the_urdf_agrees_with_ours_to_1e_12(variant):
    rng = np.random.default_rng(17)
    model = fw.ApolloModel() if variant == "apollo" else randomised_model(rng)
    ours = fw.Kinematics(model)
    ref = PinocchioApollo(model)
    assert ref.chain.nq == 6 and ref.arm.nq == 3
    worst = {}
    for _ in range(300):
        q = rng.uniform(-3.0, 3.0, 6)
        qa, qd = q[:3], rng.uniform(-2.0, 2.0, 3)
        pin = ref.pin
        pin.forwardKinematics(ref.chain, ref.chain_data, q)
        pin.updateFramePlacements(ref.chain, ref.chain_data)
        J_chain = pin.computeFrameJacobian(ref.chain, ref.chain_data, q, ref.chain_wrist_frame,
                                           pin.LOCAL_WORLD_ALIGNED)
        pairs = {
            "W": (ours.wrist_position(qa), ref.chain_data.oMf[ref.chain_wrist_frame].translation),
            "W (arm)": (ours.wrist_position(qa), ref.wrist_position(qa)),
            "T": (ours.tip_position(q), ref.tip_position(q)),
            "J_W": (ours.wrist_jacobian(qa), J_chain[:3, :3]),
            "J_W (arm)": (ours.wrist_jacobian(qa), ref.wrist_jacobian(qa)),
            "chain gravity": (ours.chain_gravity_torque(q), ref.chain_gravity_torque(q)),
            "chain M": (ours.chain_mass_matrix(q), ref.chain_mass_matrix(q)),
            "arm gravity": (ours.gravity_torque(qa), ref.gravity_torque(qa)),
            "arm M": (ours.mass_matrix(qa), ref.mass_matrix(qa)),
            "arm C qd": (ours.coriolis_torque(qa, qd), ref.coriolis_torque(qa, qd)),
        }
        for i in range(1, 8):  # every frame (7: the probe tip frame)
            name = f"link{i}" if i <= 6 else "probe_tip"
            pairs[f"frame {i}"] = (ours.frame(q, i), ref.chain_data.oMf[ref.chain.getFrameId(name)].homogeneous)
        for key, (a, b) in pairs.items():
            worst[key] = max(worst.get(key, 0.0), float(np.max(np.abs(np.asarray(a) - np.asarray(b)))))
    assert max(worst.values()) < 1e-12, worst


def test_one_mass_model_the_passive_gravity_is_the_tissues_probe_weight():
    """Joints 4-6 of the chain's gravity are dE/dq of the tissue's probe-weight
    energy E = -m g . (s_c u(q)) (the gimbal's weight passes through W); joints
    1-3 differ from the arm's lumped gravity by that weight's moment about W."""
    rng = np.random.default_rng(3)
    for model in [fw.ApolloModel(), randomised_model(rng)]:
        kin = fw.Kinematics(model)
        weight = fw.ProbeWeightConfig.of(model)
        assert weight.mass_kg == model.probe.mass_kg
        assert weight.com_distance_m == pytest.approx(model.probe_center_of_mass_distance_m, abs=1e-15)
        np.testing.assert_array_equal(weight.gravity_m_s2, model.gravity)
        g = np.asarray(model.gravity)

        def energy(q):
            return -weight.mass_kg * g @ (weight.com_distance_m * kin.probe_axis(q))

        for _ in range(20):
            q = rng.uniform(-2.5, 2.5, 6)
            tau = kin.chain_gravity_torque(q)
            h = 1e-6
            for j in range(3, 6):
                dq = np.zeros(6)
                dq[j] = h
                numeric = (energy(q + dq) - energy(q - dq)) / (2 * h)
                assert tau[j] == pytest.approx(numeric, abs=1e-8)
            W = kin.wrist_position(q)
            c = W + weight.com_distance_m * kin.probe_axis(q)
            moment = np.cross(c - W, -weight.mass_kg * g)
            for j in range(3):
                frame = kin.frame(q, j + 1)
                expected = kin.gravity_torque(q)[j] + frame[:3, 2] @ moment
                assert tau[j] == pytest.approx(expected, abs=1e-12)


def test_export_urdf_command(tmp_path, capsys):
    out = tmp_path / "apollo.urdf"
    assert cli.main(["export-urdf", "--out", str(out)]) == 0
    assert out.read_text() == fw.ApolloModel().to_urdf()
    assert str(out) in capsys.readouterr().out
    assert cli.main(["export-urdf"]) == 0
    assert capsys.readouterr().out == fw.ApolloModel().to_urdf()
    assert cli.main(["export-urdf", "--no-ros2-control", "--out", str(out)]) == 0
    assert "<ros2_control" not in out.read_text()
