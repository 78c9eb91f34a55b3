"""The project's own hostile-input campaign at the edges (docs/reliability.md).

Seeded: case i of seed s is built from numpy's default_rng([s, i]) alone, so a
case that fails is reproduced by its (seed, index). Families:

  loader  every file loader (scenario, gains, CiA 402) fed the shipped files
          mutated (bytes flipped, cut, duplicated, hostile numbers, nested
          tables, non-UTF-8 bytes, NUL, binary, empty, huge) and special
          paths (a directory, /dev/zero, /dev/full, /dev/null, a FIFO, a NUL
          in the path, missing): a result, or a ConfigError naming the file;
  api     the simulator and bindings at their edges (read times, stalls,
          batch sizes, drive fault codes, finite-difference steps, argument
          types, model geometry): a result within bounds or a ValueError /
          TypeError naming the argument, never a hang or a NaN served as OK;
  cli     every `freewrist` subcommand's options, invalid values parsed by
          the real parser: refused (SystemExit 2) naming the option; valid
          values accepted as the value asked for;
  rt      `freewrist-rt` as a subprocess with hostile options and files:
          exit 2 naming the option or file, or a short session that ends
          with its documented code (0, 3, 6, 7), never a signal or a hang.

Every case runs in a worker process that reports each outcome as it goes:
a worker that dies is a crash of the case it was running, one silent for
longer than the case timeout a hang; the campaign restarts a worker after
the case and goes on. Outcomes: "accepted", "refused" (good) and "crash",
"hang", "unclear" (a wrong exception type, or a message that names neither
the option nor the file), "accepted_invalid", "half_written" (bad).

  python tests/python/hostile_campaign.py --seed 7 --cases 12000   # prints the table
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SCENARIO_DIR = ROOT / "python" / "freewrist" / "scenarios" / "data"
CONFIG_DIR = ROOT / "config"
RT = Path(os.environ.get("FREEWRIST_RT", ROOT / "build" / "cmake" / "apps" / "freewrist-rt"))

GOOD = ("accepted", "refused")
BAD = ("crash", "hang", "unclear", "accepted_invalid", "half_written")

# Every loader gets the special paths, deep nesting and non-UTF-8 bytes (the
# TOML loaders check nesting and UTF-8 before cpptoml parses, and read bounded
# like the CiA 402 one).
SPECIAL_FILE_LOADERS = ("scenario", "gains", "cia402")
DEEP_NESTING_LOADERS = ("scenario", "gains", "cia402")
NON_UTF8_LOADERS = ("scenario", "gains", "cia402")

HOSTILE_NUMBERS = ["nan", "inf", "-inf", "1e308", "-1e308", "1e400", "1e-320", "-0.0", "0", "-1",
                   "99999999999999999999999", "0x10", "1_000", "+", "", "1e", "true", "\"3\"", "[]", "{}"]
HOSTILE_ARGS = ["", " ", "0", "-1", "-0", "nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e400", "1e-320",
                "4.9e-324", "99999999999999999999999", "-99999999999999999999999", "0x10", "1,2", "1e",
                "ten", "--", "1 2", "\u0661", "1" * 5000, "0.5", "1.5", "2**31", "9223372036854775808"]


# ---------------------------------------------------------------- case construction

def shipped_files() -> dict[str, list[Path]]:
    return {
        "scenario": sorted(SCENARIO_DIR.glob("*.toml")),
        "gains": [CONFIG_DIR / "controller.toml", CONFIG_DIR / "vm_gains.toml"],
        "cia402": [CONFIG_DIR / "apollo_cia402.ini"],
    }


def mutate(rng: np.random.Generator, data: bytes, loader: str) -> tuple[str, bytes]:
    """One hostile variant of a shipped file's bytes, and its name."""
    lines = data.split(b"\n")
    kind = rng.choice(["flip", "cut", "insert_bytes", "duplicate_line", "truncate", "swap_lines", "number",
                       "non_utf8", "nul", "binary", "empty", "huge", "nested", "drop_line", "long_line"])
    if kind == "flip" and data:
        b = bytearray(data)
        for _ in range(int(rng.integers(1, 8))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
        return kind, bytes(b)
    if kind == "cut" and data:
        i = int(rng.integers(len(data)))
        return kind, data[:i] + data[i + int(rng.integers(1, 200)):]
    if kind == "insert_bytes":
        i = int(rng.integers(len(data) + 1))
        return kind, data[:i] + rng.bytes(int(rng.integers(1, 64))) + data[i:]
    if kind == "duplicate_line" and lines:
        i = int(rng.integers(len(lines)))
        return kind, b"\n".join(lines[:i + 1] + [lines[i]] + lines[i + 1:])
    if kind == "truncate":
        return kind, data[:int(rng.integers(len(data) + 1))]
    if kind == "swap_lines" and len(lines) > 1:
        i, j = rng.integers(len(lines), size=2)
        lines[i], lines[j] = lines[j], lines[i]
        return kind, b"\n".join(lines)
    if kind == "number":
        # A value replaced by a hostile number (the field keeps its name).
        candidates = [k for k, line in enumerate(lines) if b"=" in line and not line.lstrip().startswith(b"#")]
        if candidates:
            k = candidates[int(rng.integers(len(candidates)))]
            key = lines[k].split(b"=", 1)[0]
            lines[k] = key + b"= " + str(rng.choice(HOSTILE_NUMBERS)).encode()
            return kind, b"\n".join(lines)
    if kind == "non_utf8":
        i = int(rng.integers(len(data) + 1))
        return kind, data[:i] + bytes(rng.choice([b"\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\x80\x80", b"\xfe"])) + data[i:]
    if kind == "nul":
        i = int(rng.integers(len(data) + 1))
        return kind, data[:i] + b"\x00" + data[i:]
    if kind == "binary":
        return kind, rng.bytes(int(rng.integers(1, 4096)))
    if kind == "empty":
        return kind, b""
    if kind == "huge":
        return kind, data + b"\n# " + b"x" * (1 << 20) + b"\n"
    if kind == "nested":
        depth = int(rng.integers(2, 60))
        if loader == "cia402":
            return kind, data + b"\n[" * depth + b"x" + b"]" * depth + b"\n"
        return kind, data + b"\nnest = " + b"[" * depth + b"1" + b"]" * depth + b"\n"
    if kind == "drop_line" and lines:
        del lines[int(rng.integers(len(lines)))]
        return kind, b"\n".join(lines)
    if kind == "long_line":
        return kind, data + b"\nlong = \"" + b"a" * int(rng.integers(1000, 100000)) + b"\"\n"
    return "identity", data


def special_paths(tmp: Path) -> dict[str, str]:
    fifo = tmp / "fifo.cfg"
    if not fifo.exists():
        os.mkfifo(fifo)
    loop = tmp / "loop.cfg"
    if not loop.is_symlink():
        loop.symlink_to(loop)
    return {"directory": str(tmp), "dev_zero": "/dev/zero", "dev_full": "/dev/full", "dev_null": "/dev/null",
            "fifo": str(fifo), "nul_in_path": "/etc/passwd\x00.toml", "empty_path": "", "missing": str(tmp / "nope"),
            "symlink_loop": str(loop)}


# ---------------------------------------------------------------- the loaders

def call_loader(fw, loader: str, path: str):
    if loader == "scenario":
        return fw.load_scenario_file(path, fw.ApolloModel())
    if loader == "gains":
        return fw.load_controller_config(path)
    return fw.load_cia402_config(path)


def names_the_file(message: str, path: str) -> bool:
    if not path:
        return "path" in message
    printable = path.replace("\x00", "\\x00")
    return Path(printable).name in message or printable in message


def run_loader_case(fw, rng: np.random.Generator, tmp: Path) -> tuple[str, str]:
    files = shipped_files()
    special = rng.random() < 0.08
    if special:
        loader = str(rng.choice(SPECIAL_FILE_LOADERS))
        name, path = list(special_paths(tmp).items())[int(rng.integers(len(special_paths(tmp))))]
        detail = f"{loader} {name}"
    else:
        loader = str(rng.choice(list(files)))
        source = files[loader][int(rng.integers(len(files[loader])))]
        kind, data = mutate(rng, source.read_bytes(), loader)
        if loader not in NON_UTF8_LOADERS:
            data = data.decode("utf-8", "ignore").encode("utf-8")
        if kind == "nested" and loader in DEEP_NESTING_LOADERS and rng.random() < 0.3:
            depth = int(rng.integers(1000, 120000))
            form = str(rng.choice(["inline_tables", "arrays", "dotted_key", "dotted_table"]))
            kind = f"deep {form} {depth}"
            if loader == "cia402":
                data = b"[" * depth
            elif form == "inline_tables":
                data = b"a = " + b"{b = " * depth + b"1" + b"}" * depth
            elif form == "arrays":
                data = b"a = " + b"[" * depth + b"]" * depth
            elif form == "dotted_key":
                data = b"a" + b".a" * (depth * 4) + b" = 1\n"
            else:
                data = b"[a" + b".a" * (depth * 4) + b"]\n"
        path = str(tmp / f"case{source.suffix}")
        Path(path).write_bytes(data)
        detail = f"{loader} {source.name} {kind}"
    try:
        result = call_loader(fw, loader, path)
        if special:  # none of them is a configuration file
            return "accepted_invalid", f"{detail}: accepted"
    except fw.ConfigError as error:
        message = str(error)
        return ("refused" if message and names_the_file(message, path) else "unclear"), f"{detail}: {message[:200]}"
    except Exception as error:  # noqa: BLE001 - any other type is the defect being counted
        return "unclear", f"{detail}: {type(error).__name__}: {str(error)[:200]}"
    if loader == "gains":
        result.validate()
    return "accepted", detail


# ---------------------------------------------------------------- the API edges

def hostile_float(rng: np.random.Generator) -> float:
    return float(rng.choice([0.0, -0.0, -1.0, 1e-320, 1e-12, 1e-3, 1.0, 10.0, 1e6, 1e16, 1e300, 1e308, -1e308,
                             math.inf, -math.inf, math.nan, float(rng.normal() * 10 ** rng.integers(-10, 20))]))


def run_api_case(fw, rng: np.random.Generator, tmp: Path) -> tuple[str, str]:
    kind = str(rng.choice(["read_times", "skip_ticks", "batch", "drive_fault", "fd_step", "types", "geometry",
                           "log_rate", "reset_joints"]))
    try:
        if kind == "read_times":
            b = fw.SimBackend()
            b.configure()
            b.activate()
            times = [hostile_float(rng) for _ in range(int(rng.integers(1, 5)))]
            for t in times:
                status, state = b.read(t)
                if status == fw.HalStatus.OK and not (np.isfinite(state.q_active).all()
                                                      and np.isfinite(state.q_passive).all()):
                    return "accepted_invalid", f"read({t}) served a non-finite state as OK ({times})"
            return "accepted", f"read {times}"
        if kind == "skip_ticks":
            s = fw.SimSession()
            s.enable()
            s.run(2)
            n = int(rng.choice([0, 1, 3, 10, 10**3, 10**6, 10**9, 10**12, 10**15]))
            s.skip_ticks(n)
            tr = s.run(2)
            if not np.isfinite(tr.tau_command).all():
                return "accepted_invalid", f"skip_ticks({n}): non-finite torque"
            if n >= 4 and s.supervisor.mode != fw.Mode.FAULT:
                return "accepted_invalid", f"skip_ticks({n}) did not latch a FAULT"
            return "accepted", f"skip_ticks({n}) -> {s.supervisor.fault_cause.name}"
        if kind == "batch":
            s = fw.SimSession()
            s.enable()
            n = int(rng.choice([-1, 0, 1, 5, 10**7, 10**9, 2**62]))
            tr = s.run(n)
            if not 0 <= n <= 10**6:
                return "accepted_invalid", f"run({n}) accepted"
            return "accepted", f"run({n}) -> {len(tr.t)} rows"
        if kind == "drive_fault":
            rig = fw.Cia402SimSession().rig
            code = int(rng.choice([-1, 0, 0x2310, 0xFFFF, 0x10000, 70000, 2**31]))
            rig.inject_drive_fault(int(rng.integers(0, 3)), code)
            if not 0 <= code <= 0xFFFF:
                return "accepted_invalid", f"inject_drive_fault code {code} accepted"
            return "accepted", f"drive fault {code:#x}"
        if kind == "fd_step":
            env = fw.FreeSpaceEnvironment([1.0, 0.0, 0.0])
            step, length = hostile_float(rng), hostile_float(rng)
            J, status = fw.interaction_matrix_fd(env, [0.19, 0.0, -0.14], [1.0, 0.0, 0.0], length, step)
            if status == fw.EnvironmentStatus.OK and not np.isfinite(J).all():
                return "accepted_invalid", f"interaction_matrix_fd(step={step}, L={length}) OK with non-finite J"
            return "accepted", f"fd step={step} L={length}"
        if kind == "types":
            value = [5, "x", [1, 2, 3], None, 1.5, {"a": 1}, object()][int(rng.integers(7))]
            which = int(rng.integers(2))
            if which == 0:
                fw.BroydenEstimator(np.eye(3), limits=value)
            else:
                fw.TissueEnvironment().add_element(value)
            if value is None and which == 0:
                return "accepted", "limits=None"
            return "accepted_invalid", f"type {type(value).__name__} accepted (case {which})"
        if kind == "geometry":
            m = fw.ApolloModel()
            dh = m.dh
            i, j = int(rng.integers(6)), int(rng.integers(4))
            dh[i, j] = hostile_float(rng)
            m.dh = dh
            m.validate()
            bound = 2 * math.pi if j in (0, 3) else (0.0 if i >= 4 else 10.0)  # rad, or m (rows 5-6: 0)
            if not abs(dh[i, j]) <= bound:
                return "accepted_invalid", f"dh[{i},{j}] = {dh[i, j]} accepted"
            return "accepted", f"dh[{i},{j}] = {dh[i, j]}"
        if kind == "log_rate":
            rate = hostile_float(rng)
            fw.run_rt_session("sim", None, fw.ControllerConfig(), None, None, script="hold", duration=0.002,
                              log_rate=rate)
            if not 0.01 <= rate <= 1000.0:
                return "accepted_invalid", f"log_rate {rate} accepted"
            return "accepted", f"log_rate {rate}"
        if kind == "reset_joints":
            b = fw.SimBackend()
            q = np.array(fw.SimBackendConfig().initial_joints_rad)
            joint = int(rng.integers(6))
            q[joint] = hostile_float(rng)
            model = fw.ApolloModel()
            lo, hi = model.joint_position_min[joint], model.joint_position_max[joint]
            b.reset(q)  # a state past the stops (+ the monitor's margin) is no pose: ConfigError
            if not lo - 0.01 <= q[joint] <= hi + 0.01:
                return "accepted_invalid", f"reset({q}) accepted"
            # An encoder off by a hostile amount: enable() trusts a reading only within the joint's range.
            b.inject(fw.InjectedFaultType.ENCODER_JUMP, joint=int(rng.integers(6)), t_start=0.0,
                     magnitude=hostile_float(rng))
            b.configure()
            b.activate()
            read_status, reading = b.read(0.0)
            b.deactivate()
            joints_read = np.concatenate([reading.q_active, reading.q_passive])
            in_range = read_status == fw.HalStatus.OK and all(
                lo - 0.01 <= qi <= hi + 0.01
                for qi, lo, hi in zip(joints_read, model.joint_position_min, model.joint_position_max))
            status = fw.Supervisor(b, fw.ApolloModel(), fw.ControllerConfig()).enable(0.0)
            if (status == fw.CommandStatus.ACCEPTED) != in_range:
                return ("accepted_invalid" if not in_range else "unclear"), f"reset {q}: enable {status.name}"
            if not in_range:
                return "refused", f"reset {q}: enable {status.name}"
            return "accepted", f"reset {q}"
    except (ValueError, TypeError) as error:  # ConfigError is a ValueError
        message = str(error)
        if not message or "Unable to cast" in message:
            return "unclear", f"{kind}: {type(error).__name__}: {message[:200]}"
        return "refused", f"{kind}: {message[:120]}"
    except Exception as error:  # noqa: BLE001
        return "unclear", f"{kind}: {type(error).__name__}: {str(error)[:200]}"
    return "accepted", kind


# ---------------------------------------------------------------- the freewrist CLI's options

# Each option's valid domain (a predicate on the parsed value), per subcommand.
CLI_OPTIONS = {
    ("targeting", "--rounds"): lambda v: isinstance(v, int) and 1 <= v <= 1000,
    ("monte-carlo", "--patients"): lambda v: isinstance(v, int) and 1 <= v <= 100_000,
    ("monte-carlo", "--seed"): lambda v: isinstance(v, int) and 0 <= v <= 2**32 - 1,
    ("monte-carlo", "--workers"): lambda v: isinstance(v, int) and 1 <= v <= 1024,
    ("monte-carlo", "--dask-local"): lambda v: isinstance(v, int) and 1 <= v <= 1024,
    ("report", "--patients"): lambda v: isinstance(v, int) and 1 <= v <= 100_000,
    ("report", "--seed"): lambda v: isinstance(v, int) and 0 <= v <= 2**32 - 1,
    ("reconstruction", "--seed"): lambda v: isinstance(v, int) and 0 <= v <= 2**32 - 1,
    ("stability", "--max-stiffness"): lambda v: isinstance(v, float) and 0 < v <= 1e7,
    ("demo", "--push"): lambda v: isinstance(v, float) and -1000 <= v <= 1000,
    ("report", "--target-patients"): lambda v: isinstance(v, int) and 1 <= v <= 100_000,
    ("targeting", "--min-singular-value"): lambda v: isinstance(v, float) and 0 < v <= 1e3,
    ("closed-loop", "--min-singular-value"): lambda v: isinstance(v, float) and 0 < v <= 1e3,
    ("sweep", "--workers"): lambda v: isinstance(v, int) and 1 <= v <= 1024,
    ("sweep", "--dask-local"): lambda v: isinstance(v, int) and 1 <= v <= 1024,
    ("ablation", "--patients"): lambda v: isinstance(v, int) and 1 <= v <= 100_000,
    ("ablation", "--seed"): lambda v: isinstance(v, int) and 0 <= v <= 2**32 - 1,
    ("ablation", "--rounds"): lambda v: isinstance(v, int) and 1 <= v <= 1000,
    ("ablation", "--workers"): lambda v: isinstance(v, int) and 1 <= v <= 1024,
    ("replay", "--alpha"): lambda v: isinstance(v, float) and math.isfinite(v),
    ("replay", "--r-eps"): lambda v: isinstance(v, float) and math.isfinite(v),
    ("replay", "--fulcrum-window"): lambda v: isinstance(v, int) and 1 <= v <= 100_000,
}


def run_cli_case(parser, rng: np.random.Generator) -> tuple[str, str]:
    import contextlib
    import io

    from freewrist import cli

    (command, option), valid = list(CLI_OPTIONS.items())[int(rng.integers(len(CLI_OPTIONS)))]
    if rng.random() < 0.3:
        text = str(rng.choice(["1", "2", "7", "12", "100", "0.5", "5", "-5", "1000", "2000"]))
    else:
        text = str(rng.choice(HOSTILE_ARGS))
    argv = [command, f"{option}={text}"] + (["log.csv"] if command == "replay" else [])
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            args = cli.parse(parser, argv)
    except SystemExit as exit_:
        message = err.getvalue()
        if exit_.code == 2 and option in message and "Traceback" not in message:
            return "refused", f"{argv}"
        return "unclear", f"{argv}: exit {exit_.code}: {message[-200:]}"
    value = getattr(args, option.lstrip("-").replace("-", "_"))
    try:
        ok = valid(value)
    except Exception:  # noqa: BLE001
        ok = False
    return ("accepted" if ok else "accepted_invalid"), f"{argv} -> {value!r}"


# ---------------------------------------------------------------- freewrist-rt

RT_OPTIONS = {
    "--duration": ("number", lambda v: 1e-3 <= v <= 1e7),
    "--log-rate": ("number", lambda v: 0.01 <= v <= 1000),
    "--ring": ("int", lambda v: 2 <= v <= 2**20 and v & (v - 1) == 0),
    "--priority": ("int", lambda v: 1 <= v <= 99),
    "--cpu": ("int", lambda v: 0 <= v <= 1023),
    "--tip-move": ("list3", lambda v: all(-1000 <= x <= 1000 for x in v)),
    "--J0": ("list39", None),
    "--script": ("name", {"demo", "hold"}),
    "--estimator": ("name", {"fixed", "alam", "broyden", "rls", "kalman", "leaky-broyden", "fulcrum", "none"}),
    "--backend": ("name", {"sim", "cia402-sim"}),
    "--scenario": ("name", {"vagina", "rectum", "foam_phantom", "targeting_phantom", "trocar", "free_space"}),
}


def rt_value_is_valid(option: str, text: str) -> bool:
    kind, check = RT_OPTIONS[option]
    try:
        if kind == "name":
            return text in check
        if kind == "number":
            v = float(text)
            return math.isfinite(v) and check(v) and text.strip() == text and text != ""
        if kind == "int":
            return text.strip() == text and text.lstrip("-").isdigit() and check(int(text))
        parts = text.split(",")
        values = [float(p) for p in parts]
        if not all(math.isfinite(v) for v in values):
            return False
        if kind == "list3":
            return len(values) == 3 and check(values)
        return len(values) in (3, 9)
    except ValueError:
        return False


def run_rt_case(rng: np.random.Generator, tmp: Path) -> tuple[str, str]:
    if not RT.is_file():
        return "unclear", f"{RT} is not built"
    option = list(RT_OPTIONS)[int(rng.integers(len(RT_OPTIONS)))]
    kind = RT_OPTIONS[option][0]
    pool = HOSTILE_ARGS + (["1,2,3", "0,nan,0", "1,2,3,4", "1e400,0,0", "-0.15,1,-0.15"] if kind.startswith("list")
                           else []) + (["demo", "hold", "sim", "rects", "Demo", "cia402:", "broyden"] if kind == "name"
                                       else [])
    text = str(rng.choice(pool))
    if len(text) > 200:
        text = text[:200]
    json_path = tmp / "rt.json"
    json_path.unlink(missing_ok=True)
    argv = [str(RT), "--quiet", "--no-rt", "--duration", "0.02", "--script", "hold", f"{option}={text}",
            "--json", str(json_path)]
    if option == "--duration" and rt_value_is_valid(option, text) and float(text) > 0.05:
        argv[argv.index(f"{option}={text}")] = "--duration=0.05"
    valid = rt_value_is_valid(option, text) or (option == "--duration" and "--duration=0.05" in argv)
    try:
        out = subprocess.run(argv, capture_output=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "hang", f"{argv}"
    stderr = out.stderr.decode("utf-8", "replace")
    if out.returncode < 0:
        return "crash", f"{argv}: signal {-out.returncode}"
    if out.returncode == 2:
        if valid and option not in ("--tip-move",):
            return "unclear", f"{argv}: a valid value refused: {stderr[-200:]}"
        named = option in stderr or (option == "--scenario" and text in stderr)
        if option in ("--backend",) and "backend" in stderr:
            named = True
        return ("refused" if named else "unclear"), f"{argv}: {stderr.strip()[:160]}"
    if out.returncode in (0, 3, 6, 7):
        if not valid and option != "--tip-move":
            return "accepted_invalid", f"{argv}: exit {out.returncode}"
        try:
            summary = json.loads(json_path.read_text())
        except (OSError, ValueError):
            return "half_written", f"{argv}: exit {out.returncode} but no whole JSON summary"
        if summary.get("exit_code") != out.returncode:
            return "half_written", f"{argv}: JSON says {summary.get('exit_code')}, exit {out.returncode}"
        return "accepted", f"{argv}: exit {out.returncode}"
    return "unclear", f"{argv}: exit {out.returncode}: {stderr[-200:]}"


# ---------------------------------------------------------------- the worker and the campaign

FAMILY_WEIGHTS = (("loader", 0.5), ("api", 0.2), ("cli", 0.29), ("rt", 0.01))


def family_of(seed: int, index: int) -> str:
    u = np.random.default_rng([seed, index, 0]).random()
    total = 0.0
    for name, weight in FAMILY_WEIGHTS:
        total += weight
        if u < total:
            return name
    return FAMILY_WEIGHTS[-1][0]


def worker(seed: int, start: int, stop: int, progress: Path, results: Path, tmp: Path) -> None:
    import freewrist as fw
    from freewrist import cli

    parser = cli.build_parser()
    with results.open("a", encoding="utf-8") as out:
        for i in range(start, stop):
            progress.write_text(str(i))
            family = family_of(seed, i)
            rng = np.random.default_rng([seed, i])
            case_dir = tmp / f"w{i % 4}"
            case_dir.mkdir(exist_ok=True)
            if family == "loader":
                outcome, detail = run_loader_case(fw, rng, case_dir)
            elif family == "api":
                outcome, detail = run_api_case(fw, rng, case_dir)
            elif family == "cli":
                outcome, detail = run_cli_case(parser, rng)
            else:
                outcome, detail = run_rt_case(rng, case_dir)
            out.write(json.dumps({"i": i, "family": family, "outcome": outcome, "detail": detail}) + "\n")
            out.flush()


def campaign(seed: int, cases: int, case_timeout_s: float = 60.0) -> dict:
    """Runs cases [0, cases) of seed; returns the counts and the bad outcomes."""
    counts: Counter = Counter()
    bad: list[dict] = []
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="freewrist-hostile-") as tmp_name:
        tmp = Path(tmp_name)
        progress, results = tmp / "progress", tmp / "results.jsonl"
        next_case = 0
        while next_case < cases:
            results.write_text("")
            progress.write_text(str(next_case))
            proc = subprocess.Popen([sys.executable, __file__, "--worker", str(seed), str(next_case), str(cases),
                                     str(progress), str(results), str(tmp)],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            last, last_change = next_case, time.monotonic()
            while proc.poll() is None:
                time.sleep(0.05)
                try:
                    now = int(progress.read_text() or last)
                except ValueError:
                    now = last
                if now != last:
                    last, last_change = now, time.monotonic()
                elif time.monotonic() - last_change > case_timeout_s:
                    proc.send_signal(signal.SIGKILL)
                    proc.wait()
                    break
            stderr = proc.stderr.read().decode("utf-8", "replace") if proc.stderr else ""
            done = set()
            for line in results.read_text().splitlines():
                record = json.loads(line)
                done.add(record["i"])
                counts[(record["family"], record["outcome"])] += 1
                if record["outcome"] in BAD:
                    bad.append(record)
            if proc.returncode == 0:
                break
            culprit = int(progress.read_text() or last)
            outcome = "hang" if proc.returncode == -signal.SIGKILL else "crash"
            if culprit not in done:
                record = {"i": culprit, "family": family_of(seed, culprit), "outcome": outcome,
                          "detail": f"worker exit {proc.returncode}: {stderr[-300:]}"}
                counts[(record["family"], outcome)] += 1
                bad.append(record)
            next_case = culprit + 1
    return {"seed": seed, "cases": cases, "counts": counts, "bad": bad, "seconds": time.monotonic() - started}


def table(result: dict) -> str:
    families = [name for name, _ in FAMILY_WEIGHTS]
    outcomes = list(GOOD) + list(BAD)
    lines = [f"hostile campaign, seed {result['seed']}: {result['cases']} calls in {result['seconds']:.0f} s",
             "| family | " + " | ".join(outcomes) + " |", "|---|" + "---|" * len(outcomes)]
    for family in families:
        lines.append(f"| {family} | " + " | ".join(str(result["counts"].get((family, o), 0)) for o in outcomes) + " |")
    total = {o: sum(result["counts"].get((f, o), 0) for f in families) for o in outcomes}
    lines.append("| all | " + " | ".join(str(total[o]) for o in outcomes) + " |")
    for record in result["bad"][:20]:
        lines.append(f"BAD {record['outcome']} case {record['i']} ({record['family']}): {record['detail']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv and argv[0] == "--worker":
        seed, start, stop = (int(a) for a in argv[1:4])
        worker(seed, start, stop, Path(argv[4]), Path(argv[5]), Path(argv[6]))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--cases", type=int, default=12000)
    args = parser.parse_args(argv)
    result = campaign(args.seed, args.cases)
    print(table(result))
    return 1 if result["bad"] else 0


if __name__ == "__main__":
    sys.exit(main())
