"""Scenarios of the orifice simulator: TOML data files -> a C++ environment.

>>> import freewrist.scenarios as scenarios
>>> scenarios.available()
['foam_phantom', 'free_space', 'rectum', 'targeting_phantom', 'trocar', 'vagina']
>>> s = scenarios.load("vagina")          # a built-in name, or a path to a .toml file
>>> session = freewrist.SimSession(environment=s.environment)

The files are parsed, validated and built into the environment in C++
(``include/freewrist/sim/scenario_file.hpp``), the code the real-time runner
``freewrist-rt --scenario`` uses too: this module only finds the files and
wraps the result.

A scenario's geometry is written in the *patient frame* P, placed relative to
the robot's nominal pose (docs/model.md, NominalPose): its origin is the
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
import numbers
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _core as core
from .. import tissue as _tissue
from ..toml_files import read_toml

__all__ = ["Scenario", "PatientFrame", "ScenarioError", "available", "build", "load", "read_raw", "data_dir",
           "to_toml"]

_DATA = Path(__file__).resolve().parent / "data"

#: A scenario file is invalid: ``file``, ``field`` and ``reason`` say why (a ValueError,
#: raised by the C++ loader; ``ScenarioError(file, field, reason)`` also builds one).
ScenarioError = core.ScenarioError


def data_dir() -> Path:
    """Where the built-in scenario files are."""
    return _DATA


def available() -> list[str]:
    """Names of the built-in scenarios."""
    return list(core.scenario_names(str(_DATA)))


@dataclass(frozen=True)
class PatientFrame:
    """The patient frame P in the base frame: origin O_p and R_OP (columns x_P, y_P, z_P)."""

    origin: np.ndarray
    R_OP: np.ndarray

    def point_to_base(self, P_p) -> np.ndarray:
        return self.origin + self.R_OP @ np.asarray(P_p, dtype=float)

    def vector_to_base(self, P_v) -> np.ndarray:
        return self.R_OP @ np.asarray(P_v, dtype=float)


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
    data: dict = field(default_factory=dict)      # the validated file, defaults filled in (None: absent)
    _workspace: core.TargetingWorkspace | None = field(default=None, repr=False)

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
        axis the canal axis y_P; the tip's mobility is centred on the nominal
        tip. Built in C++ (scenario_workspace), as freewrist-rt does.
        """
        return self._workspace

    def reload(self) -> "Scenario":
        """A fresh copy (new environment, initial state) of the same file."""
        return load(self.source)


def _resolve(name_or_path) -> Path:
    return Path(core.resolve_scenario_file(str(name_or_path), [str(_DATA)]))


def _wrap(loaded: dict, source) -> Scenario:
    frame = PatientFrame(origin=np.asarray(loaded["frame_origin"]), R_OP=np.asarray(loaded["R_OP"]))
    return Scenario(name=loaded["name"], description=loaded["description"], model=loaded["model"], source=source,
                    environment=loaded["environment"], frame=frame,
                    nominal_wrist=np.asarray(loaded["nominal_wrist"]), nominal_axis=np.asarray(loaded["nominal_axis"]),
                    probe_length=float(loaded["probe_length"]), elements=dict(loaded["elements"]),
                    data=loaded["data"], _workspace=loaded["workspace"])


def load(name_or_path, model: core.ApolloModel | None = None) -> Scenario:
    """Build the environment of a scenario: a built-in name or a .toml path.

    ``model`` is the robot (default ApolloModel()): it places the patient frame
    (nominal pose) and gives the probe length and gravity. Raises ScenarioError
    (file, field, reason) for an invalid file.
    """
    path = _resolve(name_or_path)
    source = name_or_path if isinstance(name_or_path, Path) else path
    robot = core.ApolloModel() if model is None else model
    return _wrap(core.load_scenario_file(str(source), robot), source)


def read_raw(name_or_path) -> dict:
    """The scenario file as parsed TOML (not yet validated): to derive variants from (then build())."""
    return read_toml(_resolve(name_or_path), "scenario file", ScenarioError)


def build(raw: dict, name, model: core.ApolloModel | None = None) -> Scenario:
    """Validate scenario data (as read_raw returns it, possibly modified) and build its environment.

    ``name`` names the data in errors and is the scenario's ``source`` (a file, or a label such as
    "patient 7"). The data goes to the C++ loader as TOML text (see :func:`to_toml`). A stable API
    (docs/experiments.md).
    """
    robot = core.ApolloModel() if model is None else model
    return _wrap(core.load_scenario_text(to_toml(raw), str(name), robot), name)


# ---------------------------------------------------------------- dict -> TOML


def _key(name) -> str:
    name = str(name)
    if name and all(c.isalnum() or c in "_-" for c in name) and name.isascii():
        return name
    return _string(name)


def _string(text: str) -> str:
    out = ['"']
    for c in text:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04x}")
        elif 0xD800 <= ord(c) <= 0xDFFF:  # a lone surrogate has no UTF-8 form: TOML cannot hold it
            raise ScenarioError("(data)", "(value)", f"cannot be written as TOML: a lone surrogate in {text!r}")
        else:
            out.append(c)
    out.append('"')
    return "".join(out)


# TOML integers are signed 64-bit.
_INT64 = (-(2**63), 2**63 - 1)


def _float(x: float) -> str:
    """The shortest text that reads back as exactly x, in a form every TOML reader takes.

    repr() gives the shortest round trip, but writes exponents with leading
    zeros ('5e-05'), which TOML 0.5 readers (cpptoml) reject; the exponent is
    written without them ('5e-5'), and without '+'.
    """
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    text = repr(float(x))
    mantissa, e, exponent = text.partition("e")
    if e:
        sign = "-" if exponent.startswith("-") else ""
        return f"{mantissa}e{sign}{int(exponent.lstrip('+-'))}"
    return text if "." in text else text + ".0"


def _value(value, as_float: bool = False) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        if as_float:
            return _float(float(value))
        if not _INT64[0] <= int(value) <= _INT64[1]:
            raise ScenarioError("(data)", "(value)", f"cannot be written as TOML: {value} is beyond a 64-bit integer")
        return str(int(value))
    if isinstance(value, numbers.Real):
        return _float(float(value))
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, dict):
        items = [f"{_key(k)} = {_value(v)}" for k, v in value.items() if v is not None]
        return "{" + ", ".join(items) + "}"
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(value)
        # TOML 0.5 (cpptoml) arrays are homogeneous: a list mixing ints and floats is written as floats.
        mixed = any(isinstance(v, numbers.Real) and not isinstance(v, (numbers.Integral, bool, np.bool_))
                    for v in items)
        return "[" + ", ".join(_value(v, as_float=mixed) for v in items) + "]"
    raise ScenarioError("(data)", "(value)", f"cannot be written as TOML (got {value!r})")


def _table_body(table: dict) -> list[str]:
    return [f"{_key(k)} = {_value(v)}" for k, v in table.items() if v is not None]


def to_toml(data: dict) -> str:
    """Scenario data (a dict as read_raw returns it) as TOML text.

    Top-level tables become [table] sections and lists of tables [[array]]
    sections; tables nested inside them are written inline. A None value is
    left out (the same as a missing key).
    """
    if not isinstance(data, dict):
        raise ScenarioError("(data)", "(file)", f"must be a table (got {data!r})")
    lines, sections = [], []
    for key, value in data.items():
        if value is None:
            continue
        if isinstance(value, dict):
            sections.append([f"[{_key(key)}]", *_table_body(value)])
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for element in value:
                sections.append([f"[[{_key(key)}]]", *_table_body(element)])
        else:
            lines.append(f"{_key(key)} = {_value(value)}")
    for section in sections:
        lines.append("")
        lines.extend(section)
    return "\n".join(lines) + "\n"
