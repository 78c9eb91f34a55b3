"""Validation of scenario files: a small declarative schema.

Every error is a :class:`ScenarioError` naming the file, the field (a dotted
path such as ``ring[1].stiffness_n_m[0]``) and the reason: a missing field, a
value of the wrong type or out of range, an unknown key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping


class ScenarioError(ValueError):
    """A scenario file is invalid. ``file``, ``field`` and ``reason`` say why."""

    def __init__(self, file, field: str, reason: str):
        self.file = str(file)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.file}: {field}: {reason}")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class Spec:
    required: bool = False
    default: Any = None

    def check(self, value: Any, path: str, file) -> Any:  # pragma: no cover - interface
        raise NotImplementedError

    def missing(self, path: str, file) -> Any:
        if self.required:
            raise ScenarioError(file, path, "missing (required)")
        return self.default


@dataclass
class Num(Spec):
    required: bool = False
    default: Any = None
    min: float | None = None
    min_exclusive: bool = False
    max: float | None = None
    integer: bool = False

    def check(self, value, path, file):
        if self.integer:
            if not isinstance(value, int) or isinstance(value, bool):
                raise ScenarioError(file, path, f"must be an integer (got {value!r})")
        elif not _is_number(value):
            raise ScenarioError(file, path, f"must be a number (got {value!r})")
        value = value if self.integer else float(value)
        if not math.isfinite(value):
            raise ScenarioError(file, path, f"must be finite (got {value!r})")
        if self.min is not None:
            if self.min_exclusive and not value > self.min:
                raise ScenarioError(file, path, f"must be > {self.min:g} (got {value:g})")
            if not self.min_exclusive and value < self.min:
                raise ScenarioError(file, path, f"must be >= {self.min:g} (got {value:g})")
        if self.max is not None and value > self.max:
            raise ScenarioError(file, path, f"must be <= {self.max:g} (got {value:g})")
        return value


@dataclass
class Str(Spec):
    required: bool = False
    default: Any = None
    choices: tuple | None = None

    def check(self, value, path, file):
        if not isinstance(value, str):
            raise ScenarioError(file, path, f"must be a string (got {value!r})")
        if self.choices is not None and value not in self.choices:
            raise ScenarioError(file, path, f"must be one of {', '.join(map(repr, self.choices))} (got {value!r})")
        return value


@dataclass
class Vec(Spec):
    """A list of ``n`` numbers, each checked by ``item``."""

    n: int = 3
    required: bool = False
    default: Any = None
    item: Num = field(default_factory=Num)

    def check(self, value, path, file):
        if not isinstance(value, list) or len(value) != self.n:
            raise ScenarioError(file, path, f"must be a list of {self.n} numbers (got {value!r})")
        return [self.item.check(v, f"{path}[{i}]", file) for i, v in enumerate(value)]


@dataclass
class Stiffness(Spec):
    """[k_x, k_y, k_z] (a diagonal, each >= 0) or a 3x3 list of lists (symmetric)."""

    required: bool = False
    default: Any = None

    def check(self, value, path, file):
        if isinstance(value, list) and len(value) == 3 and all(not isinstance(v, list) for v in value):
            return Vec(3, item=Num(min=0.0)).check(value, path, file)
        if isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) for r in value):
            rows = [Vec(3, item=Num()).check(r, f"{path}[{i}]", file) for i, r in enumerate(value)]
            for i in range(3):
                for j in range(i + 1, 3):
                    if abs(rows[i][j] - rows[j][i]) > 1e-9 * max(1.0, abs(rows[i][j])):
                        raise ScenarioError(file, path, "a 3x3 stiffness must be symmetric")
            for i in range(3):
                if rows[i][i] < 0.0:
                    raise ScenarioError(file, f"{path}[{i}][{i}]", f"must be >= 0 (got {rows[i][i]:g})")
            return rows
        raise ScenarioError(file, path, f"must be [k_x, k_y, k_z] or a 3x3 list of lists, N/m (got {value!r})")


@dataclass
class Table(Spec):
    fields: Mapping[str, Spec] = field(default_factory=dict)
    required: bool = False

    def missing(self, path, file):
        if self.required:
            raise ScenarioError(file, path, "missing table (required)")
        return None

    def check(self, value, path, file):
        if not isinstance(value, dict):
            raise ScenarioError(file, path or "(file)", f"must be a table (got {value!r})")
        for key in value:
            if key not in self.fields:
                allowed = ", ".join(self.fields)
                raise ScenarioError(file, _join(path, key), f"unknown key (allowed here: {allowed})")
        out = {}
        for key, spec in self.fields.items():
            sub = _join(path, key)
            out[key] = spec.check(value[key], sub, file) if key in value else spec.missing(sub, file)
        return out


@dataclass
class TableArray(Spec):
    table: Table = field(default_factory=Table)
    required: bool = False
    default: Any = field(default_factory=list)

    def missing(self, path, file):
        if self.required:
            raise ScenarioError(file, path, "missing (at least one is required)")
        return []

    def check(self, value, path, file):
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise ScenarioError(file, path, f"must be an array of tables ([[{path}]])")
        return [self.table.check(v, f"{path}[{i}]", file) for i, v in enumerate(value)]


# ---------------------------------------------------------------- the scenario schema

CREEP = Table(
    {
        "time_constant_s": Num(required=True, min=0.0, min_exclusive=True),
        "fraction": Num(required=True, min=0.0, max=1.0),
        "max_drift_m": Num(default=math.inf, min=0.0, min_exclusive=True),
    }
)


def _element_fields(**extra) -> dict:
    fields = {
        "name": Str(required=True),
        "position_m": Vec(3, required=True),
        "stiffness_n_m": Stiffness(required=True),
        "principal_angle_deg": Num(default=0.0, min=-360.0, max=360.0),
        "stiffening_length_m": Num(default=0.0, min=0.0),
        "breathing_gain": Num(default=1.0, min=0.0),
        "creep": CREEP,
        "source": Str(),
    }
    fields.update(extra)
    return fields


RING = Table(_element_fields(end_fade_m=Num(default=0.005, min=0.0, min_exclusive=True)))
POINT_CONTACT = Table(
    _element_fields(
        arc_length_m=Num(min=0.0),
        barrier_radius_m=Num(default=0.0, min=0.0),
        barrier_stiffness_n_m=Num(default=0.0, min=0.0),
        barrier=Str(default="lateral", choices=("lateral", "radial")),
    )
)

SCENARIO = Table(
    {
        "scenario": Table(
            {
                "name": Str(required=True),
                "description": Str(required=True),
                "model": Str(default="tissue", choices=("tissue", "free_space")),
                "clinical_use": Str(),
            },
            required=True,
        ),
        "frame": Table(
            {
                "wrist_to_origin_m": Num(min=0.0, min_exclusive=True),
                "offset_m": Vec(3, default=[0.0, 0.0, 0.0]),
            }
        ),
        "probe": Table(
            {
                "mass_kg": Num(required=True, min=0.0),
                "com_from_wrist_m": Num(required=True, min=0.0),
                "source": Str(),
            }
        ),
        "solver": Table(
            {
                "tolerance_nm": Num(default=1e-10, min=1e-14),
                "max_iterations": Num(default=50, min=1, max=10000, integer=True),
                "max_step_rad": Num(default=0.3, min=0.0, min_exclusive=True, max=3.0),
            }
        ),
        "friction": Table(
            {
                "coulomb_n": Num(required=True, min=0.0),
                "normal_coefficient": Num(default=0.0, min=0.0),
                "stick_stiffness_n_m": Num(default=1e4, min=0.0, min_exclusive=True),
                "source": Str(),
            }
        ),
        "breathing": Table(
            {
                "amplitude_m": Vec(3, required=True),
                "frequency_hz": Num(required=True, min=0.0),
                "phase_rad": Num(default=0.0),
                "source": Str(),
            }
        ),
        "workspace": Table(
            {
                "cone_half_angle_deg": Num(default=20.0, min=0.0, min_exclusive=True, max=89.0),
                "max_depth_m": Num(default=0.20, min=0.0, min_exclusive=True),
                "tip_mobility_radius_m": Num(default=0.0, min=0.0),
                "source": Str(),
            }
        ),
        "ring": TableArray(RING),
        "point_contact": TableArray(POINT_CONTACT),
        "trocar": Table(
            {
                "position_m": Vec(3, required=True),
                "breathing_gain": Num(default=1.0, min=0.0),
                "source": Str(),
            }
        ),
    }
)


def validate(data: dict, file) -> dict:
    """The normalised scenario (defaults filled in), or ScenarioError."""
    out = SCENARIO.check(data, "", file)
    model = out["scenario"]["model"]
    elements = ("ring", "point_contact", "trocar", "probe", "friction", "breathing", "solver")
    if model == "free_space":
        for key in elements:
            if key in data:
                raise ScenarioError(file, key, "not allowed when scenario.model = 'free_space'")
    else:
        if not out["ring"] and not out["point_contact"] and out["trocar"] is None:
            raise ScenarioError(file, "ring", "a tissue scenario needs at least one ring, point_contact or trocar")
        names = set()
        for kind in ("ring", "point_contact"):
            for i, element in enumerate(out[kind]):
                if element["name"] in names:
                    raise ScenarioError(file, f"{kind}[{i}].name", f"duplicate element name {element['name']!r}")
                names.add(element["name"])
        for i, contact in enumerate(out["point_contact"]):
            if contact["barrier_radius_m"] > 0.0 and not contact["barrier_stiffness_n_m"] > 0.0:
                raise ScenarioError(
                    file, f"point_contact[{i}].barrier_stiffness_n_m", "must be > 0 when barrier_radius_m > 0"
                )
    return out
