"""The orifice simulator from Python: the TissueElement trampoline (a Python
element gives the equilibrium of the C++ element it mirrors, and its
exceptions never cross into C++), every built-in scenario's equilibrium
(zero moment about W, f_W = -dE*/dW by finite differences) against an
independent NumPy check, J per scenario, creep hysteresis of the centre of
rotation, breathing, and the batch calls."""

import gc
import math

import numpy as np
import pytest

import freewrist as fw
import freewrist.scenarios as scenarios
from freewrist.tissue import PythonRing, instantaneous_centre, interaction_matrix, ring_window

L = 0.25
Y = np.array([0.0, 1.0, 0.0])


def lateral(k1, k2, angle_deg=0.0):
    a = math.radians(angle_deg)
    e1 = np.array([math.cos(a), 0.0, math.sin(a)])
    e2 = np.array([-math.sin(a), 0.0, math.cos(a)])
    return k1 * np.outer(e1, e1) + k2 * np.outer(e2, e2)


def cpp_ring(name, depth, K, **kw):
    return fw.RingConfig(name, fw.AnchorConfig(depth * Y), fw.SpringLawConfig(K), **kw)


def cervix(k=300.0):
    return fw.PointContactConfig("cervix", fw.AnchorConfig(L * Y), fw.SpringLawConfig(k * np.eye(3)))


# ---------------------------------------------------------------- the trampoline


def canal(python_rings: bool):
    """DESIGN row-3-like canal, the rings either C++ or Python."""
    env = fw.TissueEnvironment()
    rings = [("outer", 0.17, lateral(1000, 200, 20)), ("inner", 0.247, lateral(2000, 1200, -15))]
    for name, depth, K in rings:
        if python_rings:
            env.add_element(PythonRing(depth * Y, K))
        else:
            env.add_ring(cpp_ring(name, depth, K))
    env.add_point_contact(cervix())
    return env


@pytest.mark.parametrize("W", [[0.0, 0.0, 0.0], [0.012, -0.004, -0.007], [-0.02, 0.003, 0.01]])
def test_python_element_gives_the_same_equilibrium_as_the_cpp_element_it_mirrors(W):
    cpp, py = canal(False), canal(True)
    a = cpp.equilibrium(W, Y)
    b = py.equilibrium(W, Y)
    assert a.status == b.status == fw.EnvironmentStatus.OK
    np.testing.assert_allclose(b.axis, a.axis, atol=1e-12)
    np.testing.assert_allclose(b.force, a.force, atol=1e-9)
    assert b.energy == pytest.approx(a.energy, rel=1e-10, abs=1e-15)
    assert b.tangent_gradient < 1e-9
    # The terms themselves, off the equilibrium too (the second ring in its end fade).
    u = np.array([0.03, 1.0, -0.02]) / np.linalg.norm([0.03, 1.0, -0.02])
    for ta, tb in zip(cpp.terms(W, u), py.terms(W, u)):
        np.testing.assert_allclose(tb, ta, rtol=1e-11, atol=1e-14)
    Ja, _ = fw.interaction_matrix_fd(cpp, W, a.axis, L)
    Jb, _ = fw.interaction_matrix_fd(py, W, b.axis, L)
    np.testing.assert_allclose(Jb, Ja, atol=1e-7)


def test_python_ring_window_matches_cpp():
    for s in [-0.001, 0.0, 0.001, 0.0025, 0.1, 0.2455, 0.2499, 0.26]:
        np.testing.assert_allclose(ring_window(s, L, 0.005), fw.RingElement.window(s, L, 0.005), rtol=1e-13,
                                   atol=1e-10)
    assert ring_window(0.0025, L, 0.005)[0] == pytest.approx(0.5)


def test_python_element_runs_in_the_simulated_robot_and_stays_alive():
    W0 = fw.Kinematics().wrist_position(fw.nominal_active_joints())
    axis0 = fw.nominal_probe_axis()
    env = fw.TissueEnvironment()
    env.add_element(PythonRing(W0 + 0.2 * axis0, 500 * np.eye(3)))
    env.add_point_contact(fw.PointContactConfig("tip", fw.AnchorConfig(W0 + 0.25 * axis0),
                                                fw.SpringLawConfig(300 * np.eye(3))))
    session = fw.SimSession(environment=env)
    del env
    gc.collect()  # only C++ holds the environment and its Python element now
    assert session.enable() == fw.CommandStatus.ACCEPTED
    session.supervisor.request_mode(fw.Mode.FREE)
    tr = session.run(300, np.array([0.0, 1.0, 0.0]))
    assert session.backend.environment_failures == 0
    assert np.all(tr.mode == int(fw.Mode.FREE))
    assert np.ptp(tr.q_passive, axis=0).max() > 1e-3  # the wrist follows the Python tissue


class Exploding(fw.TissueElement):
    def __init__(self, after):
        fw.TissueElement.__init__(self)
        self.calls = 0
        self.after = after

    def terms(self, W, axis, length):
        self.calls += 1
        if self.calls > self.after:
            raise RuntimeError("tissue model blew up")
        return 0.0, np.zeros(3), np.zeros((3, 3)), np.zeros(3)


class WrongShape(fw.TissueElement):
    def __init__(self):
        fw.TissueElement.__init__(self)

    def terms(self, W, axis, length):
        return 0.0, np.zeros(2), np.zeros((3, 3)), np.zeros(3)


class Silent(fw.TissueElement):
    """Does not implement terms()."""

    def __init__(self):
        fw.TissueElement.__init__(self)


@pytest.mark.parametrize("element, message", [
    (Exploding(0), "tissue model blew up"),
    (WrongShape(), "grad_axis"),
    (Silent(), "not implemented"),
])
def test_python_exceptions_become_a_failing_status_not_a_crash(element, message):
    env = fw.TissueEnvironment()
    env.add_ring(cpp_ring("ring", 0.2, 500 * np.eye(3)))
    env.add_element(element)
    status, axis, force = env.evaluate(0.0, [0.01, 0.0, 0.0], Y)
    assert status == fw.EnvironmentStatus.NOT_CONVERGED
    assert env.last_equilibrium.failed_element == 1
    assert message in element.error
    assert element.failures >= 1
    np.testing.assert_allclose(axis, Y)  # the previous axis is held
    eq = env.equilibrium([0.01, 0.0, 0.0], Y)
    assert eq.status == fw.EnvironmentStatus.NOT_CONVERGED


def test_a_failing_python_element_inside_the_simulated_robot_is_counted_and_held():
    W0 = fw.Kinematics().wrist_position(fw.nominal_active_joints())
    axis0 = fw.nominal_probe_axis()
    env = fw.TissueEnvironment()
    env.add_ring(fw.RingConfig("ring", fw.AnchorConfig(W0 + 0.2 * axis0), fw.SpringLawConfig(500 * np.eye(3))))
    bomb = Exploding(after=50)
    env.add_element(bomb)
    session = fw.SimSession(environment=env)
    session.enable()
    tr = session.run(200)
    assert session.backend.environment_failures > 100
    assert session.backend.last_environment_status == fw.EnvironmentStatus.NOT_CONVERGED
    assert np.all(np.isfinite(tr.q_passive))
    assert "blew up" in bomb.error


# ---------------------------------------------------------------- every scenario


TISSUE = [n for n in scenarios.available() if n != "free_space"]


def numpy_energy(env, W, u):
    return env.terms(W, u / np.linalg.norm(u))[0]


def wrists(s):
    P = s.frame
    return [s.nominal_wrist,
            s.nominal_wrist + P.vector_to_base([0.012, -0.004, 0.008]),
            s.nominal_wrist + P.vector_to_base([-0.018, 0.006, -0.01])]


@pytest.mark.parametrize("name", TISSUE)
def test_every_scenario_has_zero_moment_about_W_and_force_is_minus_gradient_of_energy(name):
    s = scenarios.load(name)
    env = s.environment
    for W in wrists(s):
        eq = env.equilibrium(W, s.nominal_axis)
        assert eq.status == fw.EnvironmentStatus.OK
        u = np.asarray(eq.axis)
        E, g, H, gW, _ = env.terms(W, u)
        if env.has_trocar:
            # The fulcrum fixes the axis: the elements' moment is the fulcrum's
            # reaction (zero here, nothing else acts on the probe).
            np.testing.assert_allclose(u, (env.trocar_point - W) / np.linalg.norm(env.trocar_point - W), atol=1e-15)
            assert np.linalg.norm(eq.trocar_force) < 1e-12
        else:
            # The moment about W, recomputed here: u x dE/du.
            assert np.linalg.norm(np.cross(u, g)) < 1e-9
            # An independent check that it is a minimum: E along small rotations, in NumPy.
            for v in np.eye(3):
                v = v - (v @ u) * u
                if np.linalg.norm(v) < 1e-6:
                    continue
                v /= np.linalg.norm(v)
                for h in (1e-3, -1e-3):
                    assert numpy_energy(env, W, u + h * v) >= E - 1e-15
        # f_W = -dE*/dW, E* the energy at the equilibrium, by central differences.
        h = 1e-6
        dE = np.zeros(3)
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            dE[j] = (env.equilibrium(W + e, u).energy - env.equilibrium(W - e, u).energy) / (2 * h)
        np.testing.assert_allclose(eq.force, -dE, atol=1e-6 + 1e-6 * np.linalg.norm(dE))


def test_the_trocar_scenario_is_the_lever_arm_and_free_space_the_identity():
    trocar = scenarios.load("trocar")
    np.testing.assert_allclose(trocar.interaction_matrix(), np.diag([-0.25, 1.0, -0.25]), atol=1e-7)
    free = scenarios.load("free_space")
    np.testing.assert_allclose(free.interaction_matrix(), np.eye(3), atol=1e-9)
    # Off the nominal pose, the trocar is still exactly the lever arm in the probe's own frame.
    W = trocar.nominal_wrist + trocar.frame.vector_to_base([0.01, 0.02, -0.015])
    F = trocar.environment.trocar_point
    d = np.linalg.norm(F - W)
    J = interaction_matrix(trocar.environment, W, (F - W) / d, L)
    np.testing.assert_allclose(J, np.diag([-(L - d) / d, 1.0, -(L - d) / d]), atol=1e-7)


def test_the_vagina_is_coupled_and_anisotropic_and_the_foam_is_not():
    J = scenarios.load("vagina").interaction_matrix()
    assert abs(J[0, 0] - J[2, 2]) > 0.02          # Jxx != Jzz
    assert abs(J[0, 2]) > 0.005 and abs(J[2, 0]) > 0.005  # coupled
    assert J[1, 1] == pytest.approx(1.0, abs=1e-3)
    assert -0.2 < J[0, 0] < -0.1 and -0.2 < J[2, 2] < -0.05  # of the paper's -0.15
    foam = scenarios.load("foam_phantom").interaction_matrix()
    assert abs(foam[0, 0] - foam[2, 2]) < 0.005      # isotropic foam
    assert abs(foam[0, 2]) < 1e-3


def test_single_ring_is_a_fixed_rcm_and_the_probe_weight_breaks_it():
    # The trap of docs/tissue.md and what gets out of it.
    env = fw.TissueEnvironment()
    env.add_ring(cpp_ring("ring", 0.2, 500 * np.eye(3)))
    J, _ = fw.interaction_matrix_fd(env, [0, 0, 0], Y, L)
    np.testing.assert_allclose(J, np.diag([-0.25, 1, -0.25]), atol=1e-7)
    env.add_probe_weight(fw.ProbeWeightConfig(0.25, 0.08))
    eq = env.equilibrium([0, 0, 0], Y)
    assert eq.axis[2] < -1e-3  # it sags
    assert eq.force[2] > 0.5   # the ring carries the weight's moment: an upward force at W


# ---------------------------------------------------------------- creep, breathing, batch


def sweep(env, s, there_and_back: bool):
    """W 25 mm to the side in 5 s, held 40 s, (back in 5 s, held 5 s)."""
    dt = 0.01
    t = np.arange(0.0, 60.0 if there_and_back else 45.0, dt)
    x = np.clip(t / 5.0, 0.0, 1.0) - (np.clip((t - 45.0) / 5.0, 0.0, 1.0) if there_and_back else 0.0)
    W = s.nominal_wrist + np.outer(0.025 * x, s.frame.vector_to_base([1.0, 0.0, 0.0]))
    status, axes, forces = env.run(t, W, s.nominal_axis)
    assert np.all(status == 0)
    return W, axes


def variant(tmp_path, name, creep: bool):
    """The built-in scenario with breathing off, and creep kept or removed."""
    kept, skip = [], False
    for line in (scenarios.data_dir() / f"{name}.toml").read_text().splitlines():
        if line.strip().endswith(".creep]") and not creep:
            skip = True
            continue
        if skip and line.strip().startswith("["):
            skip = False
        if not skip:
            kept.append(line.replace("frequency_hz = 0.25", "frequency_hz = 0.0"))
    path = tmp_path / f"{name}_{'creep' if creep else 'elastic'}.toml"
    path.write_text("\n".join(kept) + "\n")
    return path


def icr_at(s, W, axis):
    J = s.interaction_matrix(W, axis)
    return instantaneous_centre(J, W, axis, s.probe_length)


def test_the_rotation_centre_is_the_lever_arm_pivot_batched_and_nan_without_one():
    W, u = np.array([0.1, 0.0, -0.1]), np.array([0.0, 1.0, 0.0])
    for j in (-0.25, -1.55, 0.5):
        np.testing.assert_allclose(instantaneous_centre(np.diag([j, 1.0, j]), W, 3 * u, L), W + L / (1 - j) * u,
                                   atol=1e-15)
    batch = np.stack([np.diag([-0.25, 1.0, -0.25]), np.eye(3), np.diag([1.0 + 1e-6, 1.0, 1.0])])
    centres = instantaneous_centre(batch, np.tile(W, (3, 1)), np.tile(u, (3, 1)), L)
    assert centres.shape == (3, 3)
    np.testing.assert_allclose(centres[0], W + L / 1.25 * u, atol=1e-15)
    assert np.isnan(centres[1]).all() and np.isnan(centres[2]).all()  # J = I laterally: no finite centre
    rows = instantaneous_centre(batch.reshape(3, 9), W, u, L)  # (N, 9) rows as in a Trajectory
    np.testing.assert_array_equal(np.isnan(rows), np.isnan(centres))


@pytest.mark.parametrize("name", ["vagina", "rectum"])
def test_under_creep_the_centre_of_rotation_moves_and_remembers_the_history(name, tmp_path):
    moved, drift = {}, {}
    for creep in (True, False):
        s = scenarios.load(variant(tmp_path, name, creep))
        contacts = [e for e in s.environment.elements if isinstance(e, (fw.RingElement, fw.PointContactElement))]
        assert any(e.config.anchor.creep.enabled for e in contacts) == creep
        before = icr_at(s, s.nominal_wrist, s.equilibrium_axis())
        W, axes = sweep(s.environment, s, there_and_back=True)
        assert np.linalg.norm(W[-1] - s.nominal_wrist) < 1e-12  # back where W started
        moved[creep] = np.linalg.norm(icr_at(s, W[-1], axes[-1]) - before)
        drift[creep] = max(np.linalg.norm(e.creep_point - e.config.anchor.rest_point_m) for e in contacts)
    assert moved[False] < 1e-6          # quasi-static elasticity has no memory
    assert drift[False] == 0.0
    assert moved[True] > 0.3e-3         # creep: the rest points followed the probe
    assert 0.5e-3 < drift[True] <= 0.02  # and drifted, within the configured 2 cm
    print(f"{name}: ICR moved {moved[True] * 1e3:.2f} mm, rest points drifted up to {drift[True] * 1e3:.2f} mm")


def test_breathing_moves_the_probe_at_its_frequency():
    s = scenarios.load("vagina")
    t = np.arange(0.0, 40.0, 0.01)
    W = np.tile(s.nominal_wrist, (len(t), 1))
    status, axes, forces = s.environment.run(t, W, s.nominal_axis)
    assert np.all(status == 0)
    z = axes[:, 2] - axes[:, 2].mean()
    spectrum = np.abs(np.fft.rfft(z * np.hanning(len(z))))
    f = np.fft.rfftfreq(len(z), 0.01)
    assert f[np.argmax(spectrum)] == pytest.approx(0.25, abs=0.03)
    tip_motion = L * np.ptp(axes[:, 2])
    assert 0.5e-3 < tip_motion < 5e-3  # millimetres at the tip


def test_batch_calls_match_single_calls_and_reset_restores_the_state():
    s = scenarios.load("vagina")
    env = s.environment
    Ws = s.nominal_wrist + np.linspace(0, 0.01, 20)[:, None] * np.array([0.0, 1.0, 0.5])
    status, axes, forces, energy = env.equilibria(Ws, s.nominal_axis)
    assert np.all(status == 0)
    for k in (0, 7, 19):
        eq = env.equilibrium(Ws[k], s.nominal_axis)
        np.testing.assert_allclose(axes[k], eq.axis, atol=1e-11)
        np.testing.assert_allclose(forces[k], eq.force, atol=1e-8)
    t = np.arange(len(Ws)) * 1.0
    first = env.run(t, Ws, s.nominal_axis)
    env.reset()
    second = env.run(t, Ws, s.nominal_axis)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="t: expected shape"):
        env.run(t[:-1], Ws, s.nominal_axis)
    with pytest.raises(ValueError, match="W"):
        env.equilibrium([0.0, 0.0], s.nominal_axis)
