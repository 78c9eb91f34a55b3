"""``repr()`` of the bound value types (configurations, gains, limits, states): the type and every
field by its name, ``ControllerConfig(period_s=0.001, ...)``, so a notebook shows what a value holds
instead of ``<... object at 0x...>``. Attached to the bound classes here, in one place; the types
with a hand-written C++ ``__repr__`` (the estimators, results, statuses) keep theirs.
"""

from __future__ import annotations

import numpy as np

from . import _core as core

#: The bound value types given a field repr: plain data, every field a property.
VALUE_TYPES = [
    "AnchorMotion", "Cia402Config", "Cia402DriveConfig", "Cia402PdoPlan", "Cia402WristEncoderConfig",
    "ControllerConfig", "CreepConfig", "HandGrip", "IdentificationConfig", "InsertionFrame", "JointState",
    "MonitorConfig", "SetpointLimits", "ShaftFrictionConfig", "SimBackendConfig", "TargetingConfig",
    "TargetingWorkspace", "TissueEnvironmentConfig", "TissueSolverConfig", "WatchdogConfig", "WristImpedanceGains",
]


def _fields(cls) -> list[str]:
    return [name for name, value in vars(cls).items() if isinstance(value, property) and not name.startswith("_")]


def _value_repr(value) -> str:
    if isinstance(value, np.ndarray):
        return repr(value.tolist())
    return repr(value)


def field_repr(self) -> str:
    fields = _fields(type(self))
    return f"{type(self).__name__}({', '.join(f'{name}={_value_repr(getattr(self, name))}' for name in fields)})"


for _name in VALUE_TYPES:
    getattr(core, _name).__repr__ = field_repr
