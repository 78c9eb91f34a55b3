"""repr() of the bound types: what a value holds, never '<... object at 0x...>'."""

import inspect

import numpy as np
import pytest

import freewrist as fw
from freewrist import reprs


def constructible_classes():
    for name in sorted(fw.__all__):
        cls = getattr(fw, name)
        if inspect.isclass(cls) and cls.__module__.startswith("freewrist") and not issubclass(cls, BaseException):
            try:
                yield name, cls()
            except Exception:  # noqa: BLE001  (needs arguments: not a value type)
                continue


def test_no_bound_value_shows_an_address():
    shown = {name: repr(value) for name, value in constructible_classes()
             if name not in ("Kinematics", "SimBackend", "SimSession", "Cia402SimSession", "ScriptedBackend",
                             "TissueEnvironment", "TissueElement")}  # objects with behaviour, not values
    assert len(shown) > 20
    addresses = sorted(name for name, text in shown.items() if " object at 0x" in text)
    assert not addresses, f"bound types with no repr: {addresses}"


@pytest.mark.parametrize("name", reprs.VALUE_TYPES)
def test_a_value_types_repr_names_every_field_and_its_value(name):
    value = getattr(fw, name)()
    text = repr(value)
    assert text.startswith(f"{name}(") and text.endswith(")")
    for field in reprs._fields(type(value)):
        assert f"{field}=" in text, (name, field)


def test_the_repr_follows_the_value():
    gains = fw.WristImpedanceGains()
    gains.stiffness_n_m = 123.5
    assert "stiffness_n_m=123.5" in repr(gains)
    motion = fw.AnchorMotion(amplitude_m=np.array([0.1, -0.2, 0.3]), frequency_hz=0.25, phase_rad=0.0)
    assert "amplitude_m=[0.1, -0.2, 0.3]" in repr(motion) and "frequency_hz=0.25" in repr(motion)
    config = fw.ControllerConfig()
    config.targeting.dwell_s = 0.7
    assert "dwell_s=0.7" in repr(config)
