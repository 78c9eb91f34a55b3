"""freewrist: control software of a free-wrist comanipulator for targeted biopsies.

The classes and functions here are the C++ library itself (``freewrist._core``),
bound with pybind11: the code that runs on the robot, called from Python for
tests, the orifice simulator and the experiments. Units are SI (metres,
radians, newtons, seconds); vectors are in the robot base frame unless their
name says otherwise (``I_`` for the insertion frame).
"""

from ._core import *  # noqa: F401,F403  (the bound C++ API is the package API)
from ._core import ConfigError, __version__  # noqa: F401
from . import dataframes as _dataframes  # noqa: F401  (Trajectory.to_dataframe)
from . import reprs as _reprs  # noqa: F401  (the value types' repr)

__all__ = [name for name in dir() if not name.startswith("_")]
