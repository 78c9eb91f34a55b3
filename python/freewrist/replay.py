"""``freewrist replay LOG``: run estimators of J over a recorded log and
score them as the paper does (Section 3, Algorithms 1-2, Figure 7).

The log is one of (docs/logs.md):

* a CSV file with a header line (lines starting with ``#`` are comments);
* a freewrist MCAP log (``freewrist-rt --mcap``, ``freewrist.logs.write_mcap``);
* a ROS 2 bag (a folder with ``metadata.yaml``, sqlite3 or MCAP storage) whose
  ``sensor_msgs/msg/JointState`` messages hold the joints (read with PyPI
  ``rosbags``, no ROS installation).

It must give either ``t, W_x, W_y, W_z, T_x, T_y, T_z`` (the wrist centre W
and probe tip T in the robot base frame, metres) or ``t, q1 .. q6`` (joint
angles; W and T then come from ``Kinematics(ApolloModel())``). ``--map
NAME=COLUMN`` names the log's own column (or a ROS 2 joint name) for each of
them: ``--map t=stamp_ns --map q1=shoulder_yaw``. Time units: ``--time-unit``
s, ms, us or ns; by default the format's (ROS 2 stamps: ns), the column name's
suffix (``t_ns``, ``time_ms``), or the one unit in which the median step is a
sample period between 0.5 ms and 0.5 s. Angle units: ``--angle-unit`` rad
(default) or deg. Implausible data is refused with the column and the value
(a position beyond 5 m, a joint beyond its range, W faster than 5 m/s, a log
longer than 28 hours) rather than replayed into a wrong answer.

Time must increase strictly; the estimators assume one sample every 10 ms
(their r_eps is per sample), so a log with any other or irregular period is
resampled linearly onto a 10 ms grid, with a warning (``--no-resample`` keeps
the samples as they are, also with a warning); a gap of more than 1 s
between two samples is refused rather than filled with invented samples. Samples are expressed in the
insertion frame of the first sample (y along the probe axis, see
``InsertionFrame``) before estimation, and every estimator runs in one C++
batch call (``reconstruct``).

Outputs in ``--out`` (default ``out/replay/<log name>``): ``statistics.json``
(per estimator: mean, std, RMS and max of the a-posteriori and a-priori
reconstruction errors in mm, status counts, final J, health) and
``figure7.png`` (measured W and T and the reconstructed T per axis, and the
error over time, like the paper's Figure 7; the modes a freewrist log records
shaded).

Malformed logs raise ``LogFormatError`` (a ``ValueError``) whose message
names the file, the line (or message) and the column; the CLI prints it and
exits with 2. What is not a regular file (a FIFO, a device) or a folder is
refused before it is opened; ``--map`` may not give one name two columns, nor
one column two names.
"""

from __future__ import annotations

import csv
import io
import json
import os
import stat
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _core as core
from .cli_args import finite_float, int_in

PERIOD_S = 0.01
POSITION_COLUMNS = ["W_x", "W_y", "W_z", "T_x", "T_y", "T_z"]
JOINT_COLUMNS = ["q1", "q2", "q3", "q4", "q5", "q6"]
TIME_COLUMN = "t"
CANONICAL_COLUMNS = [TIME_COLUMN] + POSITION_COLUMNS + JOINT_COLUMNS + ["mode"]
# One name per estimator: the C++ registry's (freewrist-rt --estimator takes the same names).
ESTIMATOR_NAMES = list(core.estimator_names())
DEFAULT_ESTIMATORS = ["alam", "broyden"]
# A tolerance on the sample period below which the log counts as regular.
PERIOD_TOLERANCE = 0.05
# Positions beyond this are not metres of a desk-sized robot.
MIN_PROBE_AXIS_M = 1e-3  # W and T closer than this at the first sample give no insertion axis
MAX_PLAUSIBLE_POSITION_M = 5.0
# W faster than this between two samples: the time unit (or the data) is wrong.
MAX_PLAUSIBLE_WRIST_SPEED_M_S = 5.0
# Joint angles may pass their mechanical stops by this much (encoder offsets).
JOINT_LIMIT_MARGIN_RAD = 0.1
# A replay holds at most this many 10 ms samples (28 hours): more is a wrong time unit.
MAX_REPLAY_SAMPLES = 10_000_000
# Resampling interpolates across a time step at most this long (100 of the estimators' periods, twice the
# longest sample period the unit detection takes): a longer gap would be filled with invented samples.
MAX_RESAMPLE_GAP_S = 1.0
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
ANGLE_UNITS = {"rad": 1.0, "deg": np.pi / 180.0}
# A time column named with a unit suffix says its unit (t_ns, stamp_us, time_ms, t_s).
_TIME_SUFFIXES = {"_ns": "ns", "_us": "us", "_ms": "ms", "_s": "s", "_sec": "s", "_nsec": "ns"}
# Detection from the median step: a sample period between 0.5 ms and 0.5 s (2 Hz .. 2 kHz) in
# exactly one unit (the units are 1000x apart, so each median falls in one window).
_DETECT_PERIOD_S = (5e-4, 0.5)


class LogFormatError(ValueError):
    """A malformed or implausible replay log; the message names the file, the
    line (or message) and the column, and the value."""


@dataclass
class ReplayLog:
    path: str
    kind: str  # "positions" or "joints"
    t: np.ndarray  # (N,) s, after resampling
    O_W: np.ndarray  # (N, 3) m, base frame
    O_T: np.ndarray  # (N, 3) m, base frame
    source_samples: int
    source_period_s: dict  # median, min, max of the recorded time steps
    resampled: bool
    warnings: list = field(default_factory=list)
    format: str = "csv"  # "csv", "mcap" (freewrist's) or "ros2" (a ROS 2 bag)
    time_unit: str = "s"
    time_unit_source: str = "given"  # "given", "format", "column name" or "detected"
    angle_unit: str = "rad"
    columns: dict = field(default_factory=dict)  # canonical name -> the source column / topic field it came from
    modes: np.ndarray | None = None  # (N,) mode names (FREE, LOCKED, ADJUSTMENT, ...) when the log records them
    q: np.ndarray | None = None  # (N, 6) joint angles (rad) when the log holds them (also beside W and T)

    def __len__(self) -> int:
        return len(self.t)

    def to_dataframe(self):
        """The replayed samples as a pandas DataFrame (t, W_x .. T_z, mode); needs pandas."""
        pd = _pandas()
        data = {"t": self.t}
        for i, name in enumerate(POSITION_COLUMNS):
            data[name] = (self.O_W if i < 3 else self.O_T)[:, i % 3]
        if self.modes is not None:
            data["mode"] = self.modes
        return pd.DataFrame(data)


def _pandas():
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("DataFrames need pandas: pip install 'freewrist[dataframes]' (or pip install pandas)") from None
    return pd


@dataclass
class _Table:
    """What a format reader found: columns by their source name, and where sample k is."""

    path: Path
    format: str
    columns: dict  # source name -> (N,) values (numbers or strings)
    where: list  # (N,) 'line 12' / 'message 3' for the messages
    header_where: str  # 'line 1' / 'topic /joint_states'
    defaults: dict  # canonical name -> source name for this format
    time_unit: str | None = None  # known from the format (ROS 2 stamps: ns)
    row_error: str | None = None  # a row that does not fit the header (raised once the columns are known)


# ------------------------------------------------------------------ reading


def parse_mapping(items) -> dict:
    """['q1=shoulder_yaw', 't=stamp_ns'] -> {'q1': 'shoulder_yaw', 't': 'stamp_ns'} (canonical -> source)."""
    mapping = {}
    for item in items or []:
        name, sep, source = str(item).partition("=")
        name, source = name.strip(), source.strip()
        if not sep or not name or not source:
            raise ValueError(f"--map: {item!r}: expected NAME=COLUMN (e.g. q1=shoulder_joint, t=stamp_ns)")
        if name not in CANONICAL_COLUMNS:
            raise ValueError(f"--map: {item!r}: {name!r} is not one of {', '.join(CANONICAL_COLUMNS)}")
        if mapping.get(name, source) != source:
            raise ValueError(f"--map: {name!r} is mapped twice ({mapping[name]!r}, {source!r})")
        mapping[name] = source
    return mapping


def _read_csv(path: Path) -> _Table:
    header = None
    header_line = 0
    rows, lines = [], []
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:  # named by its line (the csv reader only counts the lines it was given)
        line = data.count(b"\n", 0, error.start) + 1
        raise LogFormatError(f"{path}: line {line}: not UTF-8 text (byte 0x{data[error.start]:02x} at offset "
                             f"{error.start})") from None
    del data
    numbers = []  # the file's line number of each line the csv reader is given

    def without_comments(f):  # a comment is no CSV (the csv reader refused one over its 128 KiB field limit)
        for number, line in enumerate(f, 1):
            if not line.lstrip().startswith("#"):
                numbers.append(number)
                yield line

    with io.StringIO(text, newline="") as f:
        reader = csv.reader(without_comments(f))
        try:
            for row in reader:
                if not row or all(not cell.strip() for cell in row):
                    continue
                if row[0].lstrip().startswith("#"):
                    continue
                if header is None:
                    header = [cell.strip() for cell in row]
                    header_line = numbers[reader.line_num - 1]
                    continue
                rows.append(row)
                lines.append(numbers[reader.line_num - 1])
        except csv.Error as error:
            raise LogFormatError(f"{path}: line {numbers[reader.line_num - 1] if reader.line_num else 1}: "
                                 f"{_one_line(error)}") from None
    if header is None:
        raise LogFormatError(f"{path}: empty log: expected a header line")
    duplicates = sorted({name for name in header if header.count(name) > 1 and name})
    if duplicates:
        raise LogFormatError(f"{path}: line {header_line}: duplicate column(s) {', '.join(duplicates)}")
    row_error = None
    for row, line in zip(rows, lines):
        if len(row) != len(header):
            row_error = (f"{path}: line {line}: expected {len(header)} columns like the header (line {header_line}), "
                         f"got {len(row)}")
            break
    columns = {name: [row[i] if i < len(row) else "" for row in rows] for i, name in enumerate(header)}
    return _Table(path, "csv", columns, [f"line {n}" for n in lines], f"line {header_line}",
                  {name: name for name in CANONICAL_COLUMNS}, row_error=row_error)


def _read_freewrist_mcap(path: Path) -> _Table:
    from . import logs

    try:
        data = logs.read_mcap(path)
    except ValueError as error:  # read_mcap's own (naming the file), or a message's JSON or UTF-8 (naming nothing)
        if str(error).startswith(str(path)):
            raise LogFormatError(_one_line(error)) from None
        raise LogFormatError(f"{path}: not a readable freewrist MCAP log: {_one_line(error)}") from None
    except Exception as error:  # the mcap library's own errors on a corrupt file
        raise LogFormatError(f"{path}: not a readable MCAP file: {_one_line(error)}") from None
    data.pop("events", None)
    n = len(data["t"])
    return _Table(path, "mcap", data, [f"message {k + 1} of /freewrist/tick" for k in range(n)],
                  "topic /freewrist/tick", {name: name for name in CANONICAL_COLUMNS}, time_unit="s")


def _read_ros2(path: Path, topic) -> _Table:
    from . import logs

    try:
        data = logs.read_ros2_bag(path, topic)
    except ValueError as error:
        if str(error).startswith(str(path)):
            raise LogFormatError(_one_line(error)) from None
        raise LogFormatError(f"{path}: not a readable ROS 2 bag: {_one_line(error)}") from None
    except ImportError:
        raise
    except Exception as error:  # rosbags' own errors on a damaged bag
        raise LogFormatError(f"{path}: not a readable ROS 2 bag: {_one_line(error)}") from None
    n = len(data["t_ns"])
    defaults = {"t": "t_ns"}
    defaults.update({f"q{i}": f"joint{i}" for i in range(1, 7)})
    return _Table(path, "ros2", data, [f"JointState message {k + 1}" for k in range(n)],
                  "the JointState topic", defaults, time_unit="ns")


def _one_line(error, limit: int = 300) -> str:
    """A library's message on one line (YAML's quotes the file over several), at most limit characters, with
    its type when it says little by itself (a KeyError's is the key)."""
    text = " ".join(str(error).split())
    if len(text) > limit:
        text = text[:limit] + " ..."
    return text if len(text) > 30 else f"{type(error).__name__}: {text}".rstrip(": ")


def _is_ros2_bag(path: Path) -> bool:
    return (path.is_dir() and (path / "metadata.yaml").exists()) or path.suffix == ".db3"


def _mcap_is_freewrist(path: Path) -> bool:
    from . import logs

    mcap_reader = logs._require("mcap.reader", "mcap")
    try:
        with open(path, "rb") as f:
            summary = mcap_reader.make_reader(f).get_summary()
    except Exception as error:
        raise LogFormatError(f"{path}: not a readable MCAP file: {_one_line(error)}") from None
    topics = {c.topic for c in summary.channels.values()} if summary else set()
    return "/freewrist/tick" in topics


def _values(table: _Table, name: str, source: str, numeric=True) -> np.ndarray:
    values = table.columns[source]
    if not numeric:
        return np.asarray(values, dtype=str)
    try:
        out = np.asarray(values, dtype=float)
    except (ValueError, TypeError):
        out = None
    if out is None:  # locate the first bad cell (the error path only)
        for k, cell in enumerate(values):
            try:
                float(cell)
            except (ValueError, TypeError):
                text = str(cell).strip()
                shown = repr(text) if text else "an empty cell"
                raise LogFormatError(f"{table.path}: {table.where[k]}, column {source!r}{_column_number(table, source)}: "
                                     f"{shown} is not a number") from None
    bad = np.flatnonzero(~np.isfinite(out))
    if bad.size:
        k = bad[0]
        raise LogFormatError(f"{table.path}: {table.where[k]}, column {source!r}{_column_number(table, source)}: "
                             f"non-finite value {str(values[k]).strip()!r}")
    return out


def _column_number(table: _Table, source: str) -> str:
    if table.format != "csv":
        return ""
    return f" (column {list(table.columns).index(source) + 1})"


def _time_unit(table: _Table, source: str, t: np.ndarray, given) -> tuple[str, str]:
    if given is not None:
        if given not in TIME_UNITS:
            raise ValueError(f"--time-unit: {given!r}: expected one of {', '.join(TIME_UNITS)}")
        return given, "given"
    if table.time_unit is not None and source == table.defaults.get(TIME_COLUMN):
        return table.time_unit, "format"
    for suffix, unit in _TIME_SUFFIXES.items():
        if source.lower().endswith(suffix):
            return unit, "column name"
    dt = np.median(np.diff(t))
    for unit, scale in TIME_UNITS.items():
        if _DETECT_PERIOD_S[0] <= dt * scale < _DETECT_PERIOD_S[1]:
            return unit, "detected"
    raise LogFormatError(
        f"{table.path}: column {source!r}: the median time step is {dt:.6g}, which is no sample period between "
        f"{_DETECT_PERIOD_S[0] * 1e3:g} ms and {_DETECT_PERIOD_S[1]:g} s in s, ms, us or ns: give --time-unit")


def read_log(path, period_s: float = PERIOD_S, resample: bool = True, mapping=None, time_unit=None,
             angle_unit: str = "rad", topic=None, model=None) -> ReplayLog:
    """Read and validate a replay log (see the module docstring): a CSV file, a
    freewrist MCAP log, or a ROS 2 bag (a folder with metadata.yaml, or its
    .db3). mapping: canonical name -> source column / joint name (parse_mapping);
    time_unit: s, ms, us or ns (None: from the format, the column's name, or the
    median step); angle_unit: rad or deg. Implausible data (positions beyond
    5 m, joints beyond their limits, W faster than 5 m/s, a replay of more than
    10 million samples) is refused with a LogFormatError naming the column and
    the value."""
    if isinstance(path, str) and not path:
        raise LogFormatError("the log's path is empty")
    if "\x00" in str(path):
        raise LogFormatError(f"{str(path)!r}: a path with a NUL byte")
    path = Path(path)
    if angle_unit not in ANGLE_UNITS:
        raise ValueError(f"--angle-unit: {angle_unit!r}: expected one of {', '.join(ANGLE_UNITS)}")
    mapping = dict(mapping or {})
    unknown = [name for name in mapping if name not in CANONICAL_COLUMNS]
    if unknown:
        raise ValueError(f"mapping: {', '.join(unknown)}: not one of {', '.join(CANONICAL_COLUMNS)}")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if not path.is_dir() and not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO blocks in open(), /dev/zero never ends
        raise LogFormatError(f"{path}: not a regular file (a FIFO, a device?): a log is a file or a ROS 2 bag folder")
    if _is_ros2_bag(path):
        table = _read_ros2(path, topic)
    elif path.suffix == ".mcap" and not path.is_dir():
        if _mcap_is_freewrist(path):
            table = _read_freewrist_mcap(path)
        else:
            raise LogFormatError(f"{path}: an MCAP file without freewrist's /freewrist/tick topic: a ROS 2 recording "
                                 "is read as its bag folder (with metadata.yaml)")
    elif path.is_dir():
        raise LogFormatError(f"{path}: a folder without metadata.yaml: not a ROS 2 bag")
    else:
        table = _read_csv(path)

    absent = [f"{source} (as {name})" for name, source in mapping.items() if source not in table.columns]
    if absent:  # a column asked for by name is there (else a positions log fell back on its joints, unsaid)
        have = f" (the log has: {', '.join(list(table.columns)[:20])})" if table.format != "csv" else ""
        raise LogFormatError(f"{table.path}: {table.header_where}: --map: missing column(s): {', '.join(absent)}{have}")
    names = {name: mapping.get(name, table.defaults.get(name, name)) for name in CANONICAL_COLUMNS}
    if TIME_COLUMN not in mapping and names[TIME_COLUMN] not in table.columns:
        # t with its unit in the name (t_ns, t_ms, t_us, t_s): the time, when it is the only one.
        suffixed = [c for c in (f"t_{u}" for u in TIME_UNITS) if c in table.columns]
        if len(suffixed) == 1:
            names[TIME_COLUMN] = suffixed[0]
    present = {name for name, source in names.items() if source in table.columns}
    if set(POSITION_COLUMNS) <= present:
        kind, data_columns = "positions", POSITION_COLUMNS
    elif set(JOINT_COLUMNS) <= present:
        kind, data_columns = "joints", JOINT_COLUMNS
    else:
        closest = max((POSITION_COLUMNS, JOINT_COLUMNS), key=lambda cols: sum(c in present for c in cols))
        missing = [names[c] if names[c] == c else f"{names[c]} (as {c})" for c in closest if c not in present]
        have = ", ".join(list(table.columns)[:20])
        raise LogFormatError(
            f"{table.path}: {table.header_where}: the header must name the columns t, W_x, W_y, W_z, T_x, T_y, T_z "
            f"(metres) or t, q1..q6 (radians), or --map them; missing column(s): {', '.join(missing)}"
            + (f" (the log has: {have})" if table.format != "csv" else ""))
    used = {}
    for name in [TIME_COLUMN] + data_columns:  # one source column for two of them is a --map mistake
        if names[name] in used and names[name] in table.columns:
            raise LogFormatError(f"{table.path}: --map: column {names[name]!r} would be both {used[names[name]]} and "
                                 f"{name}")
        used[names[name]] = name
    if TIME_COLUMN not in present:
        raise LogFormatError(f"{table.path}: {table.header_where}: missing column(s): {names[TIME_COLUMN]} (time)"
                             + ("" if names[TIME_COLUMN] == TIME_COLUMN else " (as t)"))
    if table.row_error:
        raise LogFormatError(table.row_error)
    n_rows = len(table.where)
    if n_rows < 2:
        raise LogFormatError(f"{table.path}: {n_rows} data row(s) after the header ({table.header_where}): need at least 2")

    t_source = names[TIME_COLUMN]
    t_raw = _values(table, TIME_COLUMN, t_source)
    data = np.column_stack([_values(table, c, names[c]) for c in data_columns])
    dt_raw = np.diff(t_raw)
    not_increasing = np.flatnonzero(dt_raw <= 0.0)
    if not_increasing.size:
        k = not_increasing[0] + 1
        raise LogFormatError(
            f"{table.path}: {table.where[k]}, column {t_source!r}: time {t_raw[k]:.9g} is not after {t_raw[k - 1]:.9g} "
            f"({table.where[k - 1]}): time must increase strictly"
        )
    unit, unit_source = _time_unit(table, t_source, t_raw, time_unit)
    # Relative to the first sample before scaling: epoch nanoseconds keep their precision.
    t = (t_raw - t_raw[0]) * TIME_UNITS[unit]
    dt = np.diff(t)
    warnings = []
    if unit_source == "detected" and unit != "s":
        warnings.append(f"time column {t_source!r} read as {unit} (detected from its median step "
                        f"{np.median(dt_raw):.6g}: {np.median(dt) * 1e3:.3g} ms); --time-unit sets it")

    locations = {c: names[c] for c in data_columns}
    model = model or core.ApolloModel()
    q = None
    if kind == "joints":
        scale = ANGLE_UNITS[angle_unit]
        data = data * scale
        q = data
        lower = np.asarray(model.joint_position_min) - JOINT_LIMIT_MARGIN_RAD
        upper = np.asarray(model.joint_position_max) + JOINT_LIMIT_MARGIN_RAD
        outside = (data < lower) | (data > upper)
        if outside.any():
            k = int(np.flatnonzero(outside.any(axis=1))[0])  # the first sample out of range, its first joint
            j = int(np.flatnonzero(outside[k])[0])
            value = data[k, j] / scale
            as_degrees = data / scale * ANGLE_UNITS["deg"]
            # Degrees when no radian joint could be that large and every value fits as degrees.
            degrees_fit = bool(np.all((as_degrees >= lower) & (as_degrees <= upper))
                               and np.max(np.abs(data / scale)) > np.pi + JOINT_LIMIT_MARGIN_RAD)
            hint = " — degrees? give --angle-unit deg" if angle_unit == "rad" and degrees_fit else ""
            raise LogFormatError(
                f"{table.path}: {table.where[k]}, column {names[JOINT_COLUMNS[j]]!r}: {value:.6g} {angle_unit} is "
                f"outside joint {j + 1}'s range [{np.degrees(lower[j] + JOINT_LIMIT_MARGIN_RAD):.0f}, "
                f"{np.degrees(upper[j] - JOINT_LIMIT_MARGIN_RAD):.0f}] deg{hint}")
    else:
        big = np.abs(data) > MAX_PLAUSIBLE_POSITION_M
        if big.any():
            k, j = np.argwhere(big)[0]
            raise LogFormatError(
                f"{table.path}: {table.where[k]}, column {names[data_columns[j]]!r}: {data[k, j]:.6g} is beyond "
                f"{MAX_PLAUSIBLE_POSITION_M:g} m from the base: positions must be in metres (millimetres? divide by 1000)")

    span = t[-1] - t[0]
    if span / period_s + 1 > MAX_REPLAY_SAMPLES:
        raise LogFormatError(
            f"{table.path}: column {t_source!r}: the log spans {span:.6g} s ({unit}), more than "
            f"{MAX_REPLAY_SAMPLES * period_s / 3600:.0f} hours at {period_s * 1e3:g} ms per sample: is the time unit right? "
            "give --time-unit")

    if kind == "joints":
        kinematics = core.Kinematics(model)
        O_W = np.asarray(kinematics.wrist_positions(data))
        O_T = np.asarray(kinematics.tip_positions(data))
    else:
        O_W, O_T = data[:, :3].copy(), data[:, 3:].copy()
        if set(JOINT_COLUMNS) <= present:  # the joints beside W and T (freewrist's logs): kept for drawing the robot
            try:
                q = np.column_stack([_values(table, c, names[c]) for c in JOINT_COLUMNS]) * ANGLE_UNITS[angle_unit]
            except LogFormatError:
                q = None
    speed = np.linalg.norm(np.diff(O_W, axis=0), axis=1) / dt
    fast = np.flatnonzero(speed > MAX_PLAUSIBLE_WRIST_SPEED_M_S)
    if fast.size:
        k = fast[0] + 1
        raise LogFormatError(
            f"{table.path}: {table.where[k]}: W moves {speed[k - 1]:.3g} m/s since {table.where[k - 1]} "
            f"(column {t_source!r} read as {unit}): more than {MAX_PLAUSIBLE_WRIST_SPEED_M_S:g} m/s — is the time "
            "unit right (--time-unit)?")

    axis_length = float(np.linalg.norm(O_T[0] - O_W[0]))
    if not axis_length >= MIN_PROBE_AXIS_M:  # the insertion frame's axis is W -> T at the first sample
        raise LogFormatError(
            f"{table.path}: {table.where[0]}: T is {axis_length:.3g} m from W (at least {MIN_PROBE_AXIS_M:g} m needed): "
            "the insertion frame's axis runs from W to T at the first sample; are the W and T columns right (--map)?")

    modes = None
    if "mode" in present:
        modes = _values(table, "mode", names["mode"], numeric=False)

    source_period = {"median": float(np.median(dt)), "min": float(dt.min()), "max": float(dt.max())}
    regular = bool(np.max(np.abs(dt - period_s)) <= PERIOD_TOLERANCE * period_s)
    resampled = False
    if not regular:
        described = (
            f"the log's time step is {source_period['median'] * 1e3:.3g} ms (min {source_period['min'] * 1e3:.3g},"
            f" max {source_period['max'] * 1e3:.3g} ms), not the estimators' {period_s * 1e3:g} ms"
        )
        if resample:
            gap = int(np.argmax(dt))
            if dt[gap] > MAX_RESAMPLE_GAP_S:
                raise LogFormatError(
                    f"{table.path}: {table.where[gap + 1]}, column {t_source!r}: a gap of {dt[gap]:.3g} s since "
                    f"{table.where[gap]} (read as {unit}): resampling to {period_s * 1e3:g} ms would invent "
                    f"{dt[gap] / period_s:.3g} samples across it (at most {MAX_RESAMPLE_GAP_S:g} s): split the log, "
                    "or --no-resample keeps the samples as recorded")
            n = int(np.floor(span / period_s + 1e-9)) + 1
            if n < 2:
                raise LogFormatError(f"{table.path}: the log lasts {span:.3g} s: shorter than two {period_s} s periods")
            t_new = period_s * np.arange(n)
            if modes is not None:  # the mode in force at each new sample (the last recorded one)
                modes = modes[np.searchsorted(t, t_new + 1e-12, side="right") - 1]
            O_W = np.column_stack([np.interp(t_new, t, column) for column in O_W.T])
            O_T = np.column_stack([np.interp(t_new, t, column) for column in O_T.T])
            if q is not None:
                q = np.column_stack([np.interp(t_new, t, column) for column in q.T])
            t = t_new
            resampled = True
            warnings.append(f"{described}: resampled to {n} samples every {period_s * 1e3:g} ms (linear interpolation)")
        else:
            warnings.append(f"{described}: used as recorded (--no-resample); r_eps and the gains are per sample")
    return ReplayLog(str(path), kind, t, O_W, O_T, n_rows, source_period, resampled, warnings, table.format, unit,
                     unit_source, angle_unit, locations | {TIME_COLUMN: t_source}, modes, q)


# ------------------------------------------------------------------ estimation


def parse_J0(text) -> np.ndarray:
    """'a,b,c' (a diagonal) or nine comma-separated values (row-major)."""
    if text is None:
        return np.array(core.PAPER_J_INIT)
    try:
        values = [float(v) for v in str(text).replace(";", ",").split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--J0: {text!r}: expected 3 (diagonal) or 9 (row-major) numbers") from None
    if len(values) == 3:
        return np.diag(values)
    if len(values) == 9:
        return np.array(values).reshape(3, 3)
    raise ValueError(f"--J0: {text!r}: expected 3 (diagonal) or 9 (row-major) numbers, got {len(values)}")


def make_estimator(name: str, J0, **params):
    """A freshly configured estimator by name (ESTIMATOR_NAMES): the C++ registry's
    (freewrist.make_estimator, which freewrist-rt uses too). params: r_eps, alpha, lam,
    alam_window, forgetting, process_noise, measurement_noise, leak, fulcrum_window, and
    for tissue-motion any TissueMotionConfig field by its name (None: the estimator's
    default; a parameter the estimator does not have is ignored)."""
    if name not in ESTIMATOR_NAMES:
        raise ValueError(f"unknown estimator {name!r}: expected one of {', '.join(ESTIMATOR_NAMES)}")
    tissue_fields = core.TissueMotionConfig().as_dict()
    tissue = {k: v for k, v in params.items() if k in tissue_fields and v is not None}
    registry = {k: v for k, v in params.items() if k not in tissue_fields}
    if tissue:
        registry["tissue_motion"] = core.TissueMotionConfig(**tissue)
    return core.make_estimator(name, J0, **registry)


@dataclass
class ReplayResult:
    log: ReplayLog
    frame: object  # InsertionFrame at the first sample
    I_W: np.ndarray
    I_T: np.ndarray
    estimators: dict  # name -> estimator (final state)
    results: dict  # name -> ReconstructionResult

    def to_dataframe(self):
        """One row per sample: t (s), the insertion-frame W and T (I_W_x .. I_T_z, m),
        the mode when recorded, and per estimator <name>_error_m (a posteriori,
        |T - T_rec|), <name>_error_apriori_m and <name>_status. Needs pandas."""
        pd = _pandas()
        data = {"t": self.log.t}
        for i, axis in enumerate("xyz"):
            data[f"I_W_{axis}"] = self.I_W[:, i]
        for i, axis in enumerate("xyz"):
            data[f"I_T_{axis}"] = self.I_T[:, i]
        if self.log.modes is not None:
            data["mode"] = self.log.modes
        names = {int(v): v.name for v in core.EstimatorStatus.__members__.values()}
        for name, result in self.results.items():
            data[f"{name}_error_m"] = np.linalg.norm(result.error, axis=1)
            data[f"{name}_error_apriori_m"] = np.linalg.norm(result.error_apriori, axis=1)
            data[f"{name}_status"] = [names[int(v)] for v in np.asarray(result.status)]
        return pd.DataFrame(data)


def run_replay(log: ReplayLog, names, J0=None, up=(0.0, 0.0, 1.0), **params) -> ReplayResult:
    """Express the log in the insertion frame of its first sample and run each
    estimator over it (one batch call each). J0: one initial J for all (default
    the paper's), or a dict name -> J0."""
    if not isinstance(J0, dict):
        J0 = dict.fromkeys(names, np.array(core.PAPER_J_INIT) if J0 is None else np.asarray(J0, dtype=float))
    frame = core.InsertionFrame.from_points(log.O_W[0], log.O_T[0], up)
    I_W = np.asarray(frame.point_to_insertion(log.O_W))
    I_T = np.asarray(frame.point_to_insertion(log.O_T))
    estimators, results = {}, {}
    for name in names:
        estimator = make_estimator(name, np.asarray(J0[name], dtype=float), **params)
        results[name] = core.reconstruct(estimator, I_W, I_T)
        estimators[name] = estimator
    return ReplayResult(log, frame, I_W, I_T, estimators, results)


def _stats_mm(stats) -> dict:
    return {
        "mean_mm": stats.mean * 1e3,
        "std_mm": stats.std * 1e3,
        "rms_mm": stats.rms * 1e3,
        "max_mm": stats.max * 1e3,
    }


def statistics_document(replay: ReplayResult) -> dict:
    """Everything statistics.json holds (JSON-serialisable)."""
    log = replay.log
    document = {
        "log": {
            "path": log.path,
            "kind": log.kind,
            "samples": len(log),
            "source_samples": log.source_samples,
            "duration_s": float(log.t[-1] - log.t[0]),
            "period_s": PERIOD_S,
            "source_period_s": log.source_period_s,
            "resampled": log.resampled,
            "warnings": list(log.warnings),
        },
        "frame": {
            "description": "insertion frame of the first sample: y along the probe (W -> T), x and z lateral",
            "R_IO": np.asarray(replay.frame.R_IO).tolist(),
            "origin_m": np.asarray(replay.frame.origin).tolist(),
            "used_fallback": bool(replay.frame.used_fallback),
        },
        "estimators": {},
    }
    for name, result in replay.results.items():
        estimator = replay.estimators[name]
        document["estimators"][name] = {
            "class": type(estimator).__name__,
            "r_eps_m": estimator.r_eps,
            "a_posteriori": _stats_mm(result.statistics),
            "a_priori": _stats_mm(result.statistics_apriori),
            "status_counts": result.status_counts(),
            "J0": np.asarray(estimator.J0).tolist(),
            "J_final": np.asarray(estimator.J).tolist(),
            "health": estimator.health.as_dict(),
        }
    return document


def direction_changes(t, W, window_s: float = 0.2, min_turn_deg: float = 60.0, min_gap_s: float = 0.5) -> np.ndarray:
    """Times where W's motion turns by more than min_turn_deg (the corners of a
    protocol's path, the paper's markers in Figure 7): the direction of the
    displacement over the next window_s against the one over the last, where
    both move at least a fifth of the median such displacement; at least
    min_gap_s apart."""
    t, W = np.asarray(t, float), np.asarray(W, float)
    if len(t) < 3:
        return np.zeros(0)
    step = max(1, int(round(window_s / np.median(np.diff(t)))))
    if len(t) <= 2 * step:
        return np.zeros(0)
    before = W[step:-step] - W[:-2 * step]
    after = W[2 * step:] - W[step:-step]
    nb, na = np.linalg.norm(before, axis=1), np.linalg.norm(after, axis=1)
    moving = (nb > 0.2 * np.median(nb)) & (na > 0.2 * np.median(na)) & (nb > 1e-6) & (na > 1e-6)
    cos = np.einsum("ij,ij->i", before, after) / np.where(moving, nb * na, 1.0)
    turning = moving & (cos < np.cos(np.radians(min_turn_deg)))
    times, last = [], -np.inf
    indices = np.flatnonzero(turning)
    runs = np.split(indices, np.flatnonzero(np.diff(indices) > 1) + 1) if indices.size else []
    for run in runs:
        k = run[np.argmin(cos[run])]  # the sharpest point of each turn
        if t[k + step] - last >= min_gap_s:
            times.append(t[k + step])
            last = t[k + step]
    return np.asarray(times)


def _j_text(J) -> str:
    J = np.asarray(J, float)
    if np.allclose(J, np.diag(np.diag(J)), atol=1e-12):
        return "diag(" + ", ".join(f"{v:.3g}" for v in np.diag(J)) + ")"
    return "[" + "; ".join(", ".join(f"{v:.3g}" for v in row) for row in J) + "]"


def plot_figure7(replay: ReplayResult, path=None, fig=None):
    """Measured W (green) and T (red), reconstructed T (blue) per axis of the
    insertion frame, and the reconstruction error over time; one row per
    estimator, panels lettered (a), (b), ...; dotted lines where W's motion
    changes direction (the paper's markers); the modes the log records (FREE,
    LOCKED, ADJUSTMENT) shaded; a fixed estimator's J (the paper's Figure 8)
    and every other's J0 in its row's first title. Draws into fig (a Figure or
    SubFigure) or a new Figure, saves it to path when given, returns it
    (freewrist.plotting: no pyplot, no backend switch)."""
    from . import plotting

    t = replay.log.t - replay.log.t[0]
    names = list(replay.results)
    # Displacements from the first sample, so that W and T share a scale
    # (T sits a probe length L further along y).
    W = (replay.I_W - replay.I_W[0]) * 1e3
    T = (replay.I_T - replay.I_T[0]) * 1e3
    turns = direction_changes(t, replay.I_W)
    fig = plotting.new_figure((17, 3.4 * len(names) + 0.8), fig)
    axes = np.atleast_2d(fig.subplots(len(names), 4, squeeze=False, sharex=True))
    modes = replay.log.modes
    letters = iter("abcdefghijklmnopqrstuvwxyz" * 4)

    def decorate(ax, first):
        if modes is not None:
            plotting.shade_modes(ax, t, modes, label=first)
        for k, turn in enumerate(turns):
            ax.axvline(turn, color="0.35", lw=0.7, ls=":", zorder=1,
                       label="direction change" if first and k == 0 else None)
        ax.text(0.01, 0.97, f"({next(letters)})", transform=ax.transAxes, fontsize=10, fontweight="bold",
                va="top", ha="left")

    for row, name in enumerate(names):
        result = replay.results[name]
        estimator = replay.estimators[name]
        fixed = type(estimator).__name__ == "FixedEstimator"
        about_j = f"J = {_j_text(estimator.J)}" if fixed else f"J0 = {_j_text(estimator.J0)}"
        for axis in range(3):
            ax = axes[row, axis]
            decorate(ax, row == 0 and axis == 0)
            ax.plot(t, W[:, axis], color="tab:green", lw=1.0, label="W measured")
            ax.plot(t, T[:, axis], color="tab:red", lw=1.2, label="T measured")
            ax.plot(t, (result.T_rec[:, axis] - replay.I_T[0, axis]) * 1e3, color="tab:blue", lw=1.0, ls="--",
                    label="T reconstructed")
            ax.set_ylabel(f"{'xyz'[axis]}_I - {'xyz'[axis]}_I(0) (mm)")
            title = f"{name}: {'xyz'[axis]} ({'along the probe' if axis == 1 else 'lateral'})"
            if axis == 0:
                title += f", {about_j}"
            ax.set_title(title, fontsize=9)
            if row == 0 and axis == 0:
                ax.legend(fontsize=7, loc="lower left", framealpha=0.7)
        ax = axes[row, 3]
        decorate(ax, False)
        s, sa = result.statistics, result.statistics_apriori
        ax.plot(t, np.linalg.norm(result.error_apriori, axis=1) * 1e3, color="0.5", lw=0.8, alpha=0.8)
        ax.plot(t, np.linalg.norm(result.error, axis=1) * 1e3, color="tab:blue", lw=1.0)
        # The statistics in the title (no legend box over the a-priori curve's start).
        ax.set_title(f"{name}: |ε_T|, a posteriori (blue) {s.mean * 1e3:.3f} ± {s.std * 1e3:.3f} mm,\n"
                     f"a priori (grey) {sa.mean * 1e3:.3f} ± {sa.std * 1e3:.3f} mm", fontsize=9)
        ax.set_ylabel("|ε_T| (mm)")
        ax.set_ylim(bottom=0.0)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    notes = []
    if modes is not None:
        notes.append("shaded: the recorded mode")
    if len(turns):
        notes.append("dotted: W changes direction")
    fig.suptitle(f"freewrist replay {Path(replay.log.path).name}: measured vs reconstructed tip (insertion frame)"
                 + (f" ({'; '.join(notes)})" if notes else ""))
    fig.tight_layout()
    return plotting.save(fig, path)


def format_summary(replay: ReplayResult, out_dir) -> str:
    log = replay.log
    lines = [
        f"freewrist replay {log.path}: {len(log)} samples over {log.t[-1] - log.t[0]:.2f} s ({log.kind}),"
        " insertion frame of the first sample",
        f"  {'estimator':<14} {'a posteriori (paper), mm':<34} {'a priori (controller), mm':<34} statuses",
        f"  {'':<14} {'mean ± std       rms      max':<34} {'mean ± std       rms      max':<34}",
    ]
    for name, result in replay.results.items():
        cells = []
        for s in (result.statistics, result.statistics_apriori):
            cells.append(f"{s.mean * 1e3:7.3f} ± {s.std * 1e3:<7.3f} {s.rms * 1e3:7.3f} {s.max * 1e3:8.3f}")
        counts = {k: v for k, v in result.status_counts().items() if v}
        lines.append(f"  {name:<14} {cells[0]:<34} {cells[1]:<34} {counts}")
    lines.append(f"  written to {out_dir}")
    return "\n".join(lines)


# ------------------------------------------------------------------ command


def _command(args) -> int:
    names = []
    for name in args.estimator or DEFAULT_ESTIMATORS:
        for n in ESTIMATOR_NAMES if name == "all" else [name]:
            if n not in names:
                names.append(n)
    log = read_log(args.log, resample=not args.no_resample, mapping=parse_mapping(args.map),
                   time_unit=args.time_unit, angle_unit=args.angle_unit, topic=args.topic)
    if log.format != "csv" or log.time_unit != "s":
        print(f"freewrist replay: {log.format} log, {log.kind}, time from {log.columns['t']!r} in {log.time_unit} "
              f"({log.time_unit_source})", file=sys.stderr)
    for warning in log.warnings:
        print(f"freewrist replay: warning: {warning}", file=sys.stderr)
    params = {
        "r_eps": args.r_eps,
        "alpha": args.alpha,
        "lam": args.lam,
        "alam_window": args.alam_window,
        "forgetting": args.forgetting,
        "process_noise": args.process_noise,
        "measurement_noise": args.measurement_noise,
        "leak": args.leak,
        "fulcrum_window": args.fulcrum_window,
    }
    replay = run_replay(log, names, J0=parse_J0(args.J0), up=args.up, **params)
    out_dir = Path(args.out) if args.out else Path("out") / "replay" / Path(args.log).stem
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "statistics.json", "w", encoding="utf-8") as f:
        json.dump(statistics_document(replay), f, indent=2)
    print(format_summary(replay, out_dir))
    if not args.no_plot:
        from .plotting import PlottingUnavailable

        try:
            plot_figure7(replay, out_dir / "figure7.png")
        except PlottingUnavailable as error:
            print(f"freewrist replay: no figure: {error}", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="run estimators of J over a recorded log (W, T or joint angles) and score the reconstruction",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("log", metavar="LOG",
                        help="a CSV file (t,W_x..T_z in m or t,q1..q6), a freewrist MCAP log, or a ROS 2 bag folder")
    parser.add_argument("--map", action="append", metavar="NAME=COLUMN",
                        help="the log's column (or ROS 2 joint name) for t, W_x..T_z, q1..q6 or mode (repeatable)")
    parser.add_argument("--time-unit", choices=list(TIME_UNITS),
                        help="unit of the time column (default: the format's, the column name's suffix, or detected)")
    parser.add_argument("--angle-unit", choices=list(ANGLE_UNITS), default="rad",
                        help="unit of the joint angles (default rad)")
    parser.add_argument("--topic", help="the JointState topic of a ROS 2 bag (default: its only one)")
    parser.add_argument("--estimator", action="append", choices=ESTIMATOR_NAMES + ["all"], metavar="NAME",
                        help=f"estimator to run (repeatable; {', '.join(ESTIMATOR_NAMES)} or all;"
                             f" default: {' and '.join(DEFAULT_ESTIMATORS)})")
    parser.add_argument("--out", metavar="DIR", help="output folder (default out/replay/<log name>)")
    parser.add_argument("--J0", metavar="VALUES",
                        help="initial J in the insertion frame: 3 numbers (diagonal) or 9 (row-major);"
                             " default the paper's diag(-0.15, 1, -0.15); 'fixed' keeps it. Negative first value:"
                        " write --J0=-0.15,1,-0.15")
    parser.add_argument("--r-eps", type=finite_float, help="skip threshold on |dW| per sample, m (default 1e-4)")
    parser.add_argument("--alpha", type=finite_float, help="Broyden gain (default 0.5)")
    parser.add_argument("--lam", type=finite_float, help="ALAM filter gain lambda (default 0.6)")
    parser.add_argument("--alam-window", type=int_in(1, 100_000), help="ALAM least-squares window, samples (default 1)")
    parser.add_argument("--forgetting", type=finite_float, help="RLS forgetting factor (default 0.99)")
    parser.add_argument("--process-noise", type=finite_float, help="Kalman process noise per update (default 1e-6)")
    parser.add_argument("--measurement-noise", type=finite_float, help="Kalman measurement noise, m^2 (default 1e-10)")
    parser.add_argument("--leak", type=finite_float, help="leaky Broyden leak per update (default 1e-3)")
    parser.add_argument("--fulcrum-window", type=int_in(1, 100_000), help="fulcrum window, samples (default 50)")
    parser.add_argument("--up", type=finite_float, nargs=3, default=(0.0, 0.0, 1.0), metavar=("X", "Y", "Z"),
                        help="reference up vector of the insertion frame, base frame (default 0 0 1)")
    parser.add_argument("--no-resample", action="store_true",
                        help="do not resample a log whose period is not 10 ms (warn only)")
    parser.add_argument("--no-plot", action="store_true", help="do not write figure7.png")
    parser.set_defaults(func=_command)
