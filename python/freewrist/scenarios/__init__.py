"""Scenarios of the orifice simulator: TOML data files -> a C++ environment.

>>> import freewrist.scenarios as scenarios
>>> scenarios.available()
['foam_phantom', 'free_space', 'rectum', 'trocar', 'vagina']
>>> s = scenarios.load("vagina")          # a built-in name, or a path to a .toml file
>>> session = freewrist.SimSession(environment=s.environment)

A scenario's geometry is written in the *patient frame* P, placed relative to
the robot's nominal pose (DESIGN.md §2, NominalPose): its origin is the
orifice point, ``frame.wrist_to_origin_m`` (default 0.2 m,
``freewrist.WRIST_TO_ORIFICE``) from the nominal W along the nominal probe
axis; y_P is the nominal probe axis (the canal axis, into the patient), z_P is
the base's up made orthogonal to it, x_P = y_P x z_P. At the nominal pose P
has the axes of the paper's insertion frame (x_I = -y_O, y_I = x_O, z_I = z_O).

The file format, each built-in scenario and the source of every value are in
docs/tissue.md; a bad file raises :class:`ScenarioError` naming the file, the
field and the reason.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _core as core
from .. import tissue as _tissue
from .schema import ScenarioError, validate

__all__ = ["Scenario", "PatientFrame", "ScenarioError", "available", "build", "load", "read_raw", "data_dir",
           "nominal_frame"]

_DATA = Path(__file__).resolve().parent / "data"


def data_dir() -> Path:
    """Where the built-in scenario files are."""
    return _DATA


def available() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.stem for p in _DATA.glob("*.toml"))


@dataclass(frozen=True)
class PatientFrame:
    """The patient frame P in the base frame: origin O_p and R_OP (columns x_P, y_P, z_P)."""

    origin: np.ndarray
    R_OP: np.ndarray

    def point_to_base(self, P_p) -> np.ndarray:
        return self.origin + self.R_OP @ np.asarray(P_p, dtype=float)

    def vector_to_base(self, P_v) -> np.ndarray:
        return self.R_OP @ np.asarray(P_v, dtype=float)

    def point_to_patient(self, O_p) -> np.ndarray:
        return self.R_OP.T @ (np.asarray(O_p, dtype=float) - self.origin)

    @property
    def canal_axis(self) -> np.ndarray:
        """y_P in the base frame."""
        return self.R_OP[:, 1].copy()


def nominal_frame(model: core.ApolloModel | None = None, wrist_to_origin: float | None = None,
                  offset=(0.0, 0.0, 0.0)) -> tuple[PatientFrame, np.ndarray, np.ndarray]:
    """(patient frame, nominal W, nominal probe axis) for a robot model."""
    model = core.ApolloModel() if model is None else model
    kin = core.Kinematics(model)
    W = np.asarray(kin.wrist_position(core.nominal_active_joints()), dtype=float)
    axis = np.asarray(core.nominal_probe_axis(), dtype=float)
    R_OP = _tissue.insertion_rotation(axis).T
    d = core.WRIST_TO_ORIFICE if wrist_to_origin is None else wrist_to_origin
    origin = W + d * axis + R_OP @ np.asarray(offset, dtype=float)
    return PatientFrame(origin=origin, R_OP=R_OP), W, axis


@dataclass
class Scenario:
    """A loaded scenario: the C++ environment and what describes it."""

    name: str
    description: str
    model: str                 # "tissue" or "free_space"
    source: Path
    environment: core.WristEnvironment
    frame: PatientFrame
    nominal_wrist: np.ndarray  # W at the robot's nominal pose, base frame
    nominal_axis: np.ndarray   # the probe axis there
    probe_length: float
    elements: dict = field(default_factory=dict)  # name -> C++ element
    data: dict = field(default_factory=dict)      # the validated file, defaults filled in

    @property
    def R_IO(self) -> np.ndarray:
        """Base -> insertion frame of the nominal pose (= the patient axes)."""
        return self.frame.R_OP.T

    def equilibrium_axis(self, W=None, axis_guess=None) -> np.ndarray:
        """The probe axis the tissue settles on for a wrist at W (state unchanged)."""
        W = self.nominal_wrist if W is None else np.asarray(W, dtype=float)
        guess = self.nominal_axis if axis_guess is None else axis_guess
        if isinstance(self.environment, core.TissueEnvironment):
            eq = self.environment.equilibrium(W, guess)
            if eq.status != core.EnvironmentStatus.OK:
                raise RuntimeError(f"{self.name}: equilibrium at W = {W} returned {eq.status}")
            return np.asarray(eq.axis)
        status, axis, _ = self.environment.evaluate(0.0, W, guess)
        return np.asarray(axis)

    def interaction_matrix(self, W=None, axis=None, step: float = 1e-5) -> np.ndarray:
        """J = dT/dW by finite differences of the equilibrium, in the insertion frame of the nominal pose."""
        W = self.nominal_wrist if W is None else np.asarray(W, dtype=float)
        axis = self.equilibrium_axis(W) if axis is None else axis
        return _tissue.interaction_matrix(self.environment, W, axis, self.probe_length, R_IO=self.R_IO, step=step)

    def workspace(self) -> core.TargetingWorkspace:
        """Where tip targets may be (the [workspace] table; defaults: the paper's 40 deg cone, no tip limit).

        The cone's apex is the orifice point (the patient frame's origin), its
        axis the canal axis y_P; the tip's mobility is centred on the nominal tip.
        """
        spec = self.data.get("workspace") or {}
        ws = core.TargetingWorkspace()
        ws.apex = self.frame.origin
        ws.axis = self.frame.R_OP[:, 1]
        ws.half_angle = math.radians(spec.get("cone_half_angle_deg", 20.0))
        ws.max_depth = spec.get("max_depth_m", 0.20)
        ws.tip_rest = self.nominal_wrist + self.probe_length * np.asarray(self.nominal_axis)
        ws.tip_mobility_radius = spec.get("tip_mobility_radius_m", 0.0)
        ws.validate()
        return ws

    def reload(self) -> "Scenario":
        """A fresh copy (new environment, initial state) of the same file."""
        return load(self.source)


def _resolve(name_or_path) -> Path:
    if isinstance(name_or_path, Path) or any(c in str(name_or_path) for c in "/\\") or str(
            name_or_path).endswith(".toml"):
        path = Path(name_or_path)
        if not path.is_file():
            raise ScenarioError(path, "(file)", "not found")
        return path
    name = str(name_or_path)
    path = _DATA / f"{name}.toml"
    if not path.is_file():
        raise ScenarioError(f"{name}.toml", "(file)",
                            f"no built-in scenario {name!r} (available: {', '.join(available())})")
    return path


def _principal(angle_deg: float) -> np.ndarray:
    """Rotation of the patient frame's lateral axes by angle (x towards z) about y."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _stiffness(value, angle_deg: float) -> np.ndarray:
    K = np.diag(value) if not isinstance(value[0], list) else np.array(value, dtype=float)
    R = _principal(angle_deg)
    return R @ K @ R.T


def load(name_or_path, model: core.ApolloModel | None = None) -> Scenario:
    """Build the environment of a scenario: a built-in name or a .toml path.

    ``model`` is the robot (default ApolloModel()): it places the patient frame
    (nominal pose) and gives the probe length and gravity. Raises ScenarioError
    (file, field, reason) for an invalid file.
    """
    path = _resolve(name_or_path)
    return build(read_raw(path), path, model)


def read_raw(name_or_path) -> dict:
    """The scenario file as parsed TOML (not yet validated): to derive variants from."""
    path = _resolve(name_or_path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(path, "(syntax)", str(e)) from None


def build(raw: dict, path, model: core.ApolloModel | None = None) -> Scenario:
    """Validate scenario data (as read_raw returns it, possibly modified) and build its environment.

    ``path`` names the data in errors (a file, or a label such as "patient 7").
    """
    data = validate(raw, path)
    robot = core.ApolloModel() if model is None else model
    frame_spec = data["frame"] or {"wrist_to_origin_m": None, "offset_m": [0.0, 0.0, 0.0]}
    frame, W0, axis0 = nominal_frame(robot, frame_spec["wrist_to_origin_m"], frame_spec["offset_m"])
    L = float(robot.probe_length)
    meta = data["scenario"]

    common = dict(name=meta["name"], description=meta["description"], model=meta["model"], source=path,
                  frame=frame, nominal_wrist=W0, nominal_axis=axis0, probe_length=L, data=data)
    if meta["model"] == "free_space":
        return Scenario(environment=core.FreeSpaceEnvironment(axis0), **common)

    solver = data["solver"] or {"tolerance_nm": 1e-10, "max_iterations": 50, "max_step_rad": 0.3}
    friction = data["friction"]
    try:
        config = core.TissueEnvironmentConfig(
            probe_length=L,
            solver=core.TissueSolverConfig(solver["tolerance_nm"], solver["max_iterations"], solver["max_step_rad"]),
            friction=core.ShaftFrictionConfig(friction["coulomb_n"], friction["normal_coefficient"],
                                              friction["stick_stiffness_n_m"]) if friction else
            core.ShaftFrictionConfig())
    except core.ConfigError as e:
        raise ScenarioError(path, "solver/friction", str(e)) from None
    env = core.TissueEnvironment(config)
    breathing = data["breathing"]

    def motion(gain: float) -> core.AnchorMotion:
        if breathing is None or gain == 0.0:
            return core.AnchorMotion()
        return core.AnchorMotion(frame.vector_to_base(breathing["amplitude_m"]) * gain, breathing["frequency_hz"],
                                 breathing["phase_rad"])

    def anchor(spec: dict) -> core.AnchorConfig:
        creep = spec["creep"]
        creep_config = (core.CreepConfig(creep["time_constant_s"], creep["fraction"], creep["max_drift_m"])
                        if creep else core.CreepConfig())
        return core.AnchorConfig(frame.point_to_base(spec["position_m"]), creep_config,
                                 motion(spec["breathing_gain"]))

    def law(spec: dict, **barrier) -> core.SpringLawConfig:
        K = frame.R_OP @ _stiffness(spec["stiffness_n_m"], spec["principal_angle_deg"]) @ frame.R_OP.T
        return core.SpringLawConfig(K, spec["stiffening_length_m"], **barrier)

    elements = {}
    for kind in ("ring", "point_contact"):
        for i, spec in enumerate(data[kind]):
            try:
                if kind == "ring":
                    elements[spec["name"]] = env.add_ring(
                        core.RingConfig(spec["name"], anchor(spec), law(spec), spec["end_fade_m"]))
                else:
                    barrier = dict(barrier_radius=spec["barrier_radius_m"],
                                   barrier_stiffness=spec["barrier_stiffness_n_m"],
                                   barrier_axis=frame.canal_axis if spec["barrier"] == "lateral" else np.zeros(3))
                    elements[spec["name"]] = env.add_point_contact(
                        core.PointContactConfig(spec["name"], anchor(spec), law(spec, **barrier),
                                                spec["arc_length_m"]))
            except core.ConfigError as e:
                raise ScenarioError(path, f"{kind}[{i}]", str(e)) from None
    probe = data["probe"]
    if probe is not None and probe["mass_kg"] > 0.0:
        try:
            elements["probe_weight"] = env.add_probe_weight(
                core.ProbeWeightConfig(probe["mass_kg"], probe["com_from_wrist_m"], robot.gravity))
        except core.ConfigError as e:
            raise ScenarioError(path, "probe", str(e)) from None
    trocar = data["trocar"]
    if trocar is not None:
        try:
            env.set_trocar(core.TrocarConfig(frame.point_to_base(trocar["position_m"]),
                                             motion(trocar["breathing_gain"])))
        except core.ConfigError as e:
            raise ScenarioError(path, "trocar", str(e)) from None
    return Scenario(environment=env, elements=elements, **common)
