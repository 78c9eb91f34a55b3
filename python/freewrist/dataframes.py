"""pandas DataFrames of freewrist's results (optional: pip install 'freewrist[dataframes]').

``Trajectory.to_dataframe()`` (attached to the bound class here), and
``ReplayLog.to_dataframe()`` / ``ReplayResult.to_dataframe()`` in
freewrist.replay. Columns are named as in the CSV log (``W_x``, ``q1``,
``tau1``, ``J_xx`` ...; base frame, SI units); enums become their names.
"""

from __future__ import annotations

import numpy as np

from . import _core as core

_VECTORS = [("O_W", "W"), ("O_T", "T"), ("O_W_true", "W_true"), ("O_T_true", "T_true"),
            ("O_W_setpoint", "Wd"), ("O_T_setpoint", "Td"), ("O_force_at_W", "F_W"),
            ("O_external_force", "F_external")]
_ENUMS = [("mode", core.Mode), ("status", core.TickStatus), ("fault", core.FaultCause), ("move", core.MoveOutcome)]


def pandas():
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("DataFrames need pandas: pip install 'freewrist[dataframes]' (or pip install pandas)") from None
    return pd


def trajectory_to_dataframe(trajectory):
    """One row per tick: t, mode/status/fault/move (names), W_x..T_z, the true W and
    T, the set-points, the forces, q1..q6, qd1..qd3, tau1..tau3 (commanded),
    tau_requested1..3, J_xx..J_zz (insertion frame), estimator_fallback, brakes."""
    pd = pandas()
    data = {"t": np.asarray(trajectory.t)}
    for name, enum in _ENUMS:
        names = {int(v): v.name for v in enum.__members__.values()}
        data[name] = [names[int(v)] for v in np.asarray(getattr(trajectory, name))]
    for attribute, prefix in _VECTORS:
        values = np.asarray(getattr(trajectory, attribute))
        for i, axis in enumerate("xyz"):
            data[f"{prefix}_{axis}"] = values[:, i]
    q = np.column_stack([trajectory.q_active, trajectory.q_passive])
    for i in range(6):
        data[f"q{i + 1}"] = q[:, i]
    for attribute, prefix in [("qd_filtered", "qd"), ("tau_command", "tau"), ("tau_requested", "tau_requested")]:
        values = np.asarray(getattr(trajectory, attribute))
        for i in range(3):
            data[f"{prefix}{i + 1}"] = values[:, i]
    J = np.asarray(trajectory.I_J)
    for r, row in enumerate("xyz"):
        for c, col in enumerate("xyz"):
            data[f"J_{row}{col}"] = J[:, 3 * r + c]
    for flag in ("estimator_fallback", "brakes_engaged", "brake_failure"):
        data[flag] = np.asarray(getattr(trajectory, flag)).astype(bool)
    return pd.DataFrame(data)


core.Trajectory.to_dataframe = trajectory_to_dataframe
