"""``freewrist replay LOG.csv``: run estimators of J over a recorded log and
score them as the paper does (Section 3, Algorithms 1-2, Figure 7).

The log is a CSV file with a header line (lines starting with ``#`` before or
between rows are comments). The header says what the columns are:

* ``t, W_x, W_y, W_z, T_x, T_y, T_z``: time (s) and the wrist centre W and
  probe tip T in the robot base frame (metres);
* ``t, q1, q2, q3, q4, q5, q6``: time (s) and the six joint angles (radians);
  W and T then come from ``Kinematics(ApolloModel())`` (batch calls).

Other columns are ignored. Time must increase strictly; the estimators
assume one sample every 10 ms (their r_eps is per sample), so a log with any
other or irregular period is resampled linearly onto a 10 ms grid, with a
warning (``--no-resample`` keeps the samples as they are, also with a
warning). Samples are expressed in the insertion frame of the first sample
(y along the probe axis, see ``InsertionFrame``) before estimation, and every
estimator runs in one C++ batch call (``reconstruct``).

Outputs in ``--out`` (default ``out/replay/<log name>``): ``statistics.json``
(per estimator: mean, std, RMS and max of the a-posteriori and a-priori
reconstruction errors in mm, status counts, final J, health) and
``figure7.png`` (measured W and T and the reconstructed T per axis, and the
error over time, like the paper's Figure 7).

Malformed logs raise ``LogFormatError`` (a ``ValueError``) whose message
names the file, the line and the column; the CLI prints it and exits with 2.
"""

from __future__ import annotations

import csv
import json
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
ESTIMATOR_NAMES = ["fixed", "alam", "broyden", "rls", "kalman", "leaky-broyden", "fulcrum"]
DEFAULT_ESTIMATORS = ["alam", "broyden"]
# A tolerance on the sample period below which the log counts as regular.
PERIOD_TOLERANCE = 0.05
# Positions beyond this are almost certainly not in metres.
MAX_PLAUSIBLE_POSITION_M = 5.0


class LogFormatError(ValueError):
    """A malformed replay log; the message names the file, line and column."""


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

    def __len__(self) -> int:
        return len(self.t)


# ------------------------------------------------------------------ reading


def _column_values(path, name, index, rows, lines) -> np.ndarray:
    strings = [row[index] for row in rows]
    try:
        values = np.array(strings, dtype=float)
    except ValueError:
        values = None
    if values is None:  # locate the first bad cell (the error path only)
        for k, cell in enumerate(strings):
            try:
                float(cell)
            except ValueError:
                shown = repr(cell.strip()) if cell.strip() else "an empty cell"
                raise LogFormatError(
                    f"{path}: line {lines[k]}, column {name!r} (column {index + 1}): {shown} is not a number"
                ) from None
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        k = bad[0]
        raise LogFormatError(
            f"{path}: line {lines[k]}, column {name!r} (column {index + 1}): non-finite value {strings[k].strip()!r}"
        )
    return values


def read_log(path, period_s: float = PERIOD_S, resample: bool = True) -> ReplayLog:
    """Read and validate a replay log (see the module docstring)."""
    path = Path(path)
    header = None
    header_line = 0
    rows, lines = [], []
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            for row in reader:
                if not row or all(not cell.strip() for cell in row):
                    continue
                if row[0].lstrip().startswith("#"):
                    continue
                if header is None:
                    header = [cell.strip() for cell in row]
                    header_line = reader.line_num
                    continue
                rows.append(row)
                lines.append(reader.line_num)
        except csv.Error as error:
            raise LogFormatError(f"{path}: line {reader.line_num}: {error}") from None
    if header is None:
        raise LogFormatError(f"{path}: empty log: expected a header line")
    duplicates = sorted({name for name in header if header.count(name) > 1 and name})
    if duplicates:
        raise LogFormatError(f"{path}: line {header_line}: duplicate column(s) {', '.join(duplicates)}")
    index = {name: i for i, name in enumerate(header)}

    if all(c in index for c in POSITION_COLUMNS):
        kind, data_columns = "positions", POSITION_COLUMNS
    elif all(c in index for c in JOINT_COLUMNS):
        kind, data_columns = "joints", JOINT_COLUMNS
    else:
        closest = max((POSITION_COLUMNS, JOINT_COLUMNS), key=lambda cols: sum(c in index for c in cols))
        missing = [c for c in closest if c not in index]
        raise LogFormatError(
            f"{path}: line {header_line}: the header must name the columns t, W_x, W_y, W_z, T_x, T_y, T_z "
            f"(metres) or t, q1..q6 (radians); missing column(s): {', '.join(missing)}"
        )
    if TIME_COLUMN not in index:
        raise LogFormatError(f"{path}: line {header_line}: missing column(s): t (time, seconds)")
    for row, line in zip(rows, lines):
        if len(row) != len(header):
            raise LogFormatError(
                f"{path}: line {line}: expected {len(header)} columns like the header (line {header_line}), "
                f"got {len(row)}"
            )
    if len(rows) < 2:
        raise LogFormatError(f"{path}: {len(rows)} data row(s) after the header (line {header_line}): need at least 2")

    t = _column_values(path, TIME_COLUMN, index[TIME_COLUMN], rows, lines)
    data = np.column_stack([_column_values(path, c, index[c], rows, lines) for c in data_columns])
    dt = np.diff(t)
    not_increasing = np.flatnonzero(dt <= 0.0)
    if not_increasing.size:
        k = not_increasing[0] + 1
        raise LogFormatError(
            f"{path}: line {lines[k]}, column 't': time {t[k]:.9g} s is not after {t[k - 1]:.9g} s "
            f"(line {lines[k - 1]}): time must increase strictly"
        )

    warnings = []
    source_period = {"median": float(np.median(dt)), "min": float(dt.min()), "max": float(dt.max())}
    regular = bool(np.max(np.abs(dt - period_s)) <= PERIOD_TOLERANCE * period_s)
    resampled = False
    if not regular:
        described = (
            f"the log's time step is {source_period['median'] * 1e3:.3g} ms (min {source_period['min'] * 1e3:.3g},"
            f" max {source_period['max'] * 1e3:.3g} ms), not the estimators' {period_s * 1e3:g} ms"
        )
        if resample:
            n = int(np.floor((t[-1] - t[0]) / period_s + 1e-9)) + 1
            if n < 2:
                raise LogFormatError(f"{path}: the log lasts {t[-1] - t[0]:.3g} s: shorter than two {period_s} s periods")
            t_new = t[0] + period_s * np.arange(n)
            data = np.column_stack([np.interp(t_new, t, column) for column in data.T])
            t = t_new
            resampled = True
            warnings.append(f"{described}: resampled to {n} samples every {period_s * 1e3:g} ms (linear interpolation)")
        else:
            warnings.append(f"{described}: used as recorded (--no-resample); r_eps and the gains are per sample")

    if kind == "joints":
        kinematics = core.Kinematics(core.ApolloModel())
        O_W = np.asarray(kinematics.wrist_positions(data))
        O_T = np.asarray(kinematics.tip_positions(data))
    else:
        O_W, O_T = data[:, :3].copy(), data[:, 3:].copy()
        largest = max(np.abs(O_W).max(), np.abs(O_T).max())
        if largest > MAX_PLAUSIBLE_POSITION_M:
            warnings.append(f"positions reach {largest:.3g}: are they in metres?")
    return ReplayLog(str(path), kind, t, O_W, O_T, len(rows), source_period, resampled, warnings)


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
    """A freshly configured estimator by its replay name (see ESTIMATOR_NAMES).
    params: r_eps, alpha, lam, alam_window, forgetting, process_noise,
    measurement_noise, leak, fulcrum_window (None: the estimator's default)."""

    def pick(*keys):
        return {k: params[k] for k in keys if params.get(k) is not None}

    common = pick("r_eps")
    if name == "fixed":
        return core.FixedEstimator(J0, **common)
    if name == "alam":
        extra = pick("lam")
        if params.get("alam_window") is not None:
            extra["window"] = params["alam_window"]
        return core.AdaptiveLeverArmEstimator(J0, **common, **extra)
    if name == "broyden":
        return core.BroydenEstimator(J0, **common, **pick("alpha"))
    if name == "rls":
        return core.RlsEstimator(J0, **common, **pick("forgetting"))
    if name == "kalman":
        return core.KalmanEstimator(J0, **common, **pick("process_noise", "measurement_noise"))
    if name == "leaky-broyden":
        return core.LeakyBroydenEstimator(J0, **common, **pick("alpha", "leak"))
    if name == "fulcrum":
        extra = {"window": params["fulcrum_window"]} if params.get("fulcrum_window") is not None else {}
        return core.FulcrumEstimator(J0, **common, **extra)
    raise ValueError(f"unknown estimator {name!r}: expected one of {', '.join(ESTIMATOR_NAMES)}")


@dataclass
class ReplayResult:
    log: ReplayLog
    frame: object  # InsertionFrame at the first sample
    I_W: np.ndarray
    I_T: np.ndarray
    estimators: dict  # name -> estimator (final state)
    results: dict  # name -> ReconstructionResult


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


def plot_figure7(replay: ReplayResult, path) -> None:
    """Measured W (green) and T (red), reconstructed T (blue) per axis of the
    insertion frame, and the reconstruction error over time; one row per estimator."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = replay.log.t - replay.log.t[0]
    names = list(replay.results)
    # Displacements from the first sample, so that W and T share a scale
    # (T sits a probe length L further along y).
    W = (replay.I_W - replay.I_W[0]) * 1e3
    T = (replay.I_T - replay.I_T[0]) * 1e3
    fig, axes = plt.subplots(len(names), 4, figsize=(17, 3.2 * len(names)), squeeze=False, sharex=True)
    for row, name in enumerate(names):
        result = replay.results[name]
        for axis in range(3):
            ax = axes[row, axis]
            ax.plot(t, W[:, axis], color="tab:green", lw=1.0, label="W measured")
            ax.plot(t, T[:, axis], color="tab:red", lw=1.2, label="T measured")
            ax.plot(t, (result.T_rec[:, axis] - replay.I_T[0, axis]) * 1e3, color="tab:blue", lw=1.0, ls="--",
                    label="T reconstructed")
            ax.set_ylabel(f"{'xyz'[axis]}_I - {'xyz'[axis]}_I(0) (mm)")
            ax.set_title(f"{name}: {'xyz'[axis]} ({'along the probe' if axis == 1 else 'lateral'})", fontsize=9)
            if row == 0 and axis == 0:
                ax.legend(fontsize=8, loc="best")
        ax = axes[row, 3]
        s, sa = result.statistics, result.statistics_apriori
        ax.plot(t, np.linalg.norm(result.error, axis=1) * 1e3, color="tab:blue", lw=1.0,
                label=f"a posteriori {s.mean * 1e3:.3f} ± {s.std * 1e3:.3f} mm")
        ax.plot(t, np.linalg.norm(result.error_apriori, axis=1) * 1e3, color="0.5", lw=0.8, alpha=0.8,
                label=f"a priori {sa.mean * 1e3:.3f} ± {sa.std * 1e3:.3f} mm")
        ax.set_ylabel("|ε_T| (mm)")
        ax.set_title(f"{name}: reconstruction error", fontsize=9)
        ax.legend(fontsize=8, loc="upper left")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"freewrist replay {Path(replay.log.path).name}: measured vs reconstructed tip (insertion frame)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
    log = read_log(args.log, resample=not args.no_resample)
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
    if not args.no_plot:
        plot_figure7(replay, out_dir / "figure7.png")
    print(format_summary(replay, out_dir))
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="run estimators of J over a recorded log (W, T or joint angles) and score the reconstruction",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("log", metavar="LOG.csv", help="CSV with a header: t,W_x..T_z (m) or t,q1..q6 (rad)")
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
