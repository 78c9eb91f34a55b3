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
          with its documented code (0, 3, 6, 7), never a signal or a hang;
  replay  `freewrist replay` as a subprocess and read_log/run_replay in the
          worker, on the sample logs of tests/data/logs mutated (CSV: cut
          lines, extra and missing columns, swapped and renamed headers,
          hostile cells, gaps, time backwards or repeated, every time unit
          given, wrong, named or detected, degrees and radians, W == T,
          non-UTF-8 bytes, NUL, empty, header only, 2 MiB+, long lines; MCAP:
          bit flips, truncation, wrong topics; the ROS 2 bag: its .db3 and
          metadata.yaml damaged), special paths, and hostile --map,
          --time-unit, --angle-unit, --topic: exit 2 with one error line
          naming the file or the option and nothing written, or statistics
          of finite numbers in whole JSON (the API's outcome the CLI's).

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
    names = [option] + ([text] if option == "--scenario" else []) + (["backend"] if option == "--backend" else [])

    def whole_summary():
        try:
            summary = json.loads(json_path.read_text())
        except (OSError, ValueError):
            return "half_written", f"exit {out.returncode} but no whole JSON summary"
        if summary.get("exit_code") != out.returncode:
            return "half_written", f"JSON says {summary.get('exit_code')}, exit {out.returncode}"
        return None

    outcome, why = classify_exit(out.returncode, stderr, names=names, valid=None if option == "--tip-move" else valid,
                                 accepted_codes=(0, 3, 6, 7), check_accepted=whole_summary)
    return outcome, f"{argv}: {why}"


def classify_exit(returncode: int, message: str, names, valid, refused_code: int = 2, accepted_codes=(0,),
                  check_accepted=None, check_refused=None) -> tuple[str, str]:
    """The outcome of a command (the rt and replay families), from its exit
    code and what it printed. A signal is a crash; a Python traceback, an
    unexpected exit code, or a refusal whose message names none of names (the
    option, the file) unclear; a refusal of a valid input unclear, an
    acceptance of an invalid one accepted_invalid (valid None: either may be
    right). check_accepted / check_refused: a callable returning None when the
    outputs are right, else (outcome, why) (half_written, accepted_invalid)."""
    if returncode < 0:
        return "crash", f"signal {-returncode}"
    if "Traceback (most recent call last)" in message:
        return "unclear", f"exit {returncode} with a traceback: {message.strip()[-200:]}"
    if returncode == refused_code:
        if valid is True:
            return "unclear", f"a valid input refused: {message.strip()[-200:]}"
        if not any(name and name in message for name in names):
            return "unclear", f"the message names none of {names}: {message.strip()[-200:]}"
        found = check_refused() if check_refused else None
        return found or ("refused", message.strip()[-160:])
    if returncode in accepted_codes:
        if valid is False:
            return "accepted_invalid", f"exit {returncode}: {message.strip()[-160:]}"
        found = check_accepted() if check_accepted else None
        return found or ("accepted", f"exit {returncode}")
    return "unclear", f"exit {returncode}: {message.strip()[-200:]}"


# ---------------------------------------------------------------- freewrist replay

LOG_DIR = ROOT / "tests" / "data" / "logs"
HOSTILE_CELLS = ["nan", "NaN", "inf", "-inf", "Infinity", "1e308", "-1e308", "1e400", "-1e400", "1e-320", "",
                 " ", "abc", "0x10", "1_000", "+", "1e", "--", "1,5", "\"0.1\"", "None", "\u0661", "0" * 400]
REPLAY_OPTION_VALUES = ["", " ", "S", "sec", "seconds", "msec", "µs", "n", "deg ", "degree", "radians", "RAD",
                        "--", "nan", "0", "s,ms", "\x7f", "x" * 300]
TIME_SCALES = {"s": 1.0, "ms": 1e3, "us": 1e6, "ns": 1e9}


class ReplaySamples:
    """The sample logs of tests/data/logs, split into comments, header and rows
    (once per worker), and the true SI values of the columns the cases check."""

    def __init__(self, tmp: Path):
        self.csv = {}
        for name in ("rt_demo.csv", "joints_ns_deg.csv"):
            lines = (LOG_DIR / name).read_text(encoding="utf-8").splitlines()
            comments = [line for line in lines if line.startswith("#")]
            body = [line for line in lines if line and not line.startswith("#")]
            self.csv[name] = (comments, body[0].split(","), [line.split(",") for line in body[1:]])
        self.mcap = {name: (LOG_DIR / name).read_bytes() for name in ("rt_demo.mcap", "sim_session.mcap")}
        self.bag = LOG_DIR / "ros2_joint_states"
        from freewrist import replay

        self.true_speed = {}  # W's fastest step in each CSV sample, m/s (the checks of a wrong time unit)
        for name, angle in (("rt_demo.csv", "rad"), ("joints_ns_deg.csv", "deg")):
            log = replay.read_log(LOG_DIR / name, resample=False, angle_unit=angle)
            self.true_speed[name] = float(np.max(np.linalg.norm(np.diff(log.O_W, axis=0), axis=1) / np.diff(log.t)))
        self.wrong_topic_mcap = tmp / "wrong_topic.mcap"
        if not self.wrong_topic_mcap.exists():
            from mcap.reader import make_reader
            from mcap.writer import Writer

            with open(LOG_DIR / "rt_demo.mcap", "rb") as f_in, open(self.wrong_topic_mcap, "wb") as f_out:
                writer = Writer(f_out)
                writer.start(profile="", library="hostile campaign")
                schemas, channels = {}, {}
                for schema, channel, message in make_reader(f_in).iter_messages():
                    if schema.id not in schemas:
                        schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
                    if channel.id not in channels:
                        channels[channel.id] = writer.register_channel(channel.topic.replace("freewrist", "fw"),
                                                                       channel.message_encoding, schemas[schema.id])
                    writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
                writer.finish()


def csv_text(comments, header, rows) -> bytes:
    return "\n".join(comments + [",".join(header)] + [",".join(row) for row in rows]).encode("utf-8") + b"\n"


def replay_csv_case(rng: np.random.Generator, samples: ReplaySamples, path: Path):
    """A mutated sample CSV: (kind, bytes, extra argv, must) where must is
    "refuse", "accept" or None (either, the outputs checked), and the facts the
    checks of an accepted log need (the true duration in s, the joints' true
    unit)."""
    name = str(rng.choice(list(samples.csv)))
    comments, header, rows = samples.csv[name]
    header, rows = list(header), [list(row) for row in rows]
    joints = name == "joints_ns_deg.csv"  # t_ns, q1..q6 in degrees; rt_demo.csv: t (s), W, T (m) and q1..q6 (rad)
    extra = ["--angle-unit", "deg"] if joints else []
    used = ["t_ns"] + [f"q{i}" for i in range(1, 7)] if joints else ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"]
    facts = {"source": name, "angle": "deg" if joints else "rad", "given_angle": "deg" if joints else "rad"}
    kind = str(rng.choice(["identity", "truncate_line", "extra_column", "missing_column", "swap_header",
                           "rename_header", "cell", "gap", "non_monotonic", "duplicate_row", "time_unit",
                           "angle_unit", "w_is_t", "non_utf8", "nul", "empty", "header_only", "huge", "long_line",
                           "binary", "crlf", "no_newline"]))
    must = None
    k = int(rng.integers(len(rows)))
    if kind == "identity":
        must = "accept"
    elif kind == "truncate_line":
        line = ",".join(rows[k])
        rows[k] = line[:int(rng.integers(len(line)))].split(",")
    elif kind == "extra_column":
        if rng.random() < 0.5:
            rows[k].insert(int(rng.integers(len(rows[k]) + 1)), str(rng.choice(["0", "1.5", "x", ""])))
            must = "refuse"
        else:  # a whole new column, named: accepted as an unused one
            at = int(rng.integers(len(header) + 1))
            header.insert(at, "extra")
            for row in rows:
                row.insert(at, "0")
            must = "accept"
    elif kind == "missing_column":
        j = int(rng.integers(len(header)))
        if rng.random() < 0.5:
            del rows[k][j]
            must = "refuse"
        else:
            dropped = header.pop(j)
            for row in rows:
                del row[j]
            must = "refuse" if dropped in used and (joints or dropped == "t") else None  # rt_demo.csv: q1..q6
    elif kind == "swap_header":
        i, j = (int(v) for v in rng.choice(len(header), size=2, replace=False))
        header[i], header[j] = header[j], header[i]
    elif kind == "rename_header":
        j = int(rng.integers(len(header)))
        was = header[j]
        header[j] = str(rng.choice(["", "T", "w_x", was.upper(), was + " ", "\u00e9", was + "_s", "t_ms", "#x"]))
        if was in used[:1] and header[j].strip() not in (was, "t_s" if was == "t" else "t_ns"):
            must = None if header[j] in ("t_ms", "t_s") else "refuse"  # t in another unit: read, or refused
        elif was in used[1:] and header[j].strip() != was:
            must = "refuse" if joints else None  # rt_demo.csv holds q1..q6 too: replayed from the joints
    elif kind == "cell":
        column = str(rng.choice(used)) if rng.random() < 0.7 else str(rng.choice(header))
        j = header.index(column)
        value = str(rng.choice(HOSTILE_CELLS))
        rows[k][j] = value
        try:
            finite = math.isfinite(float(value.strip('"')))  # a quoted cell is its text (CSV)
        except ValueError:
            finite = False
        if column in used and (not finite or (not joints and column != "t" and abs(float(value.strip('"'))) > 5.0)):
            must = "refuse"
        kind = f"cell {column}={value[:20]!r} row {k}"
    elif kind == "gap":
        gap = float(rng.choice([0.02, 0.5, 1.5, 60.0, 3600.0, 9000.0, 1e5, 1e9, 1e300]))
        j = header.index(used[0])
        scale = 1e9 if joints else 1.0
        for row in rows[k + 1:]:
            value = float(row[j]) + gap * scale  # 1e300 s in ns: inf, written as such
            row[j] = str(int(value)) if joints and math.isfinite(value) else repr(value)
        kind = f"gap {gap:g} s after row {k}"
    elif kind == "non_monotonic":
        i = min(k, len(rows) - 2)
        j = header.index(used[0])
        rows[i][j], rows[i + 1][j] = rows[i + 1][j], rows[i][j]
        must = "refuse"
    elif kind == "duplicate_row":
        rows.insert(k, list(rows[k]))
        must = "refuse"
    elif kind == "time_unit":
        unit = str(rng.choice(list(TIME_SCALES)))
        j = header.index(used[0])
        for row in rows:
            seconds = float(row[j]) * (1e-9 if joints else 1.0)
            row[j] = repr(seconds * TIME_SCALES[unit]) if unit != "ns" else str(int(round(seconds * 1e9)))
        how = str(rng.choice(["given", "wrong", "named", "detected"]))
        header[j] = "t"
        if how == "given":
            extra += ["--time-unit", unit]
            must = "accept"
        elif how == "wrong":
            wrong = str(rng.choice([u for u in TIME_SCALES if u != unit]))
            extra += ["--time-unit", wrong]
            facts["time_factor"] = TIME_SCALES[unit] / TIME_SCALES[wrong]  # the duration read / the true one
            facts["true_speed_m_s"] = samples.true_speed[name]
        elif how == "named":
            header[j] = f"t_{unit}"
            must = "accept"
        else:
            must = "accept"  # the samples' periods (40 ms, 10 ms) are detected in every unit
        kind = f"time in {unit}, {how}"
    elif kind == "angle_unit":
        if not joints:
            name, joints = "joints_ns_deg.csv", True
            comments, header, rows = samples.csv[name]
            header, rows = list(header), [list(row) for row in rows]
            facts["source"] = name
        to = str(rng.choice(["deg", "rad"]))
        if to == "rad":
            for row in rows:
                for i in range(1, 7):
                    row[header.index(f"q{i}")] = repr(math.radians(float(row[header.index(f"q{i}")])))
        given = str(rng.choice(["deg", "rad", "none"]))
        extra = [] if given == "none" else ["--angle-unit", given]
        facts.update(angle=to, given_angle="rad" if given == "none" else given)
        # The samples' -90 deg is no radian: degrees read as radians must be refused; radians read as
        # degrees are small angles, as plausible as any (nothing to see).
        must = {("deg", "rad"): "refuse", ("rad", "deg"): None}.get((to, facts["given_angle"]), "accept")
        kind = f"angles in {to}, --angle-unit {given}"
    elif kind == "w_is_t":
        if joints:
            return replay_csv_case(rng, samples, path)
        which = str(rng.choice(["first", "all"]))
        for row in rows[:1] if which == "first" else rows:
            for axis in "xyz":
                row[header.index(f"T_{axis}")] = row[header.index(f"W_{axis}")]
        must = "refuse"
        kind = f"w_is_t {which}"
    data = csv_text(comments, header, rows)
    if kind == "non_utf8":
        i = int(rng.integers(len(data) + 1))
        data = data[:i] + bytes(rng.choice([b"\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\x80", b"\xfe\xfe"])) + data[i:]
        must = "refuse"
    elif kind == "nul":
        i = int(rng.integers(len(data) + 1))
        data = data[:i] + b"\x00" + data[i:]
    elif kind == "empty":
        data, must = b"", "refuse"
    elif kind == "header_only":
        data, must = csv_text(comments, header, []), "refuse"
    elif kind == "huge":
        if rng.random() < 0.5:  # a 2 MiB+ comment
            data = data + b"# " + b"x" * int(rng.integers(2 << 20, 3 << 20)) + b"\n"
            must = "accept"
        else:  # the rows repeated, on in time, past 2 MiB
            j = header.index(used[0])
            span = (float(rows[-1][j]) - float(rows[0][j])) + float(rows[1][j]) - float(rows[0][j])
            more = []
            for copy in range(1, (2 << 20) // len(data) + 2):
                for row in rows:
                    row = list(row)
                    value = float(row[j]) + copy * span
                    row[j] = str(int(value)) if joints else repr(value)
                    more.append(row)
            data = csv_text(comments, header, rows + more)
            # W jumps back at each copy's start: refused (speed) or accepted, either way the outputs checked
    elif kind == "long_line":
        length = int(rng.integers(1000, 1 << 20))
        if rng.random() < 0.5:
            data = data + b"# " + b"y" * length + b"\n"
            must = "accept"
        else:
            cells = [b"1" * length] + [b"0"] * (len(header) - 1)
            data = data + b",".join(cells) + b"\n"
            must = "refuse"
        kind = f"long_line {length}"
    elif kind == "binary":
        data, must = rng.bytes(int(rng.integers(1, 4096))), None
    elif kind == "crlf":
        data, must = data.replace(b"\n", b"\r\n"), "accept"
    elif kind == "no_newline":
        data, must = data.rstrip(b"\n"), "accept"
    path.write_bytes(data)
    return f"{name} {kind}", extra, must, facts


def replay_case(rng: np.random.Generator, samples: ReplaySamples, tmp: Path):
    """(what, LOG path, extra argv, must, facts) for one case."""
    family = str(rng.choice(["csv", "csv", "csv", "csv", "mcap", "bag", "special", "options"]))
    if family == "csv":
        path = tmp / "case.csv"
        what, extra, must, facts = replay_csv_case(rng, samples, path)
        return what, str(path), extra, must, facts
    if family == "mcap":
        name = str(rng.choice(list(samples.mcap)))
        data = bytearray(samples.mcap[name])
        kind = str(rng.choice(["flip", "truncate", "wrong_topic", "identity", "as_csv", "garbage_tail"]))
        path = tmp / ("case.csv" if kind == "as_csv" else "case.mcap")
        must = None
        if kind == "flip":
            for _ in range(int(rng.integers(1, 10))):
                data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
        elif kind == "truncate":
            data = data[:int(rng.integers(len(data)))]
            must = "refuse"  # the summary and the footer are gone
        elif kind == "wrong_topic":
            data, must = bytearray(samples.wrong_topic_mcap.read_bytes()), "refuse"
        elif kind == "identity":
            must = "accept"
        elif kind == "as_csv":
            must = "refuse"
        else:
            data += rng.bytes(int(rng.integers(1, 512)))
        path.write_bytes(bytes(data))
        return f"{name} {kind}", str(path), [], must, {"source": name}
    if family == "bag":
        import shutil

        bag = tmp / "bag"
        shutil.rmtree(bag, ignore_errors=True)
        shutil.copytree(samples.bag, bag)
        kind = str(rng.choice(["flip_db3", "truncate_db3", "empty_db3", "no_db3", "metadata", "no_metadata",
                               "topic", "map", "identity", "db3_path"]))
        db3, metadata = bag / "ros2_joint_states.db3", bag / "metadata.yaml"
        extra, must, path = [], None, bag
        if kind == "flip_db3":
            data = bytearray(db3.read_bytes())
            for _ in range(int(rng.integers(1, 10))):
                data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
            db3.write_bytes(bytes(data))
        elif kind == "truncate_db3":
            db3.write_bytes(db3.read_bytes()[:int(rng.integers(db3.stat().st_size))])
        elif kind == "empty_db3":
            db3.write_bytes(b"")
            must = "refuse"
        elif kind == "no_db3":
            db3.unlink()
            must = "refuse"
        elif kind == "metadata":
            kind_m, data = mutate(rng, metadata.read_bytes(), "metadata")
            metadata.write_bytes(data)
            kind = f"metadata {kind_m}"
        elif kind == "no_metadata":
            metadata.unlink()
            must = "refuse"
        elif kind == "topic":
            extra, must = ["--topic", str(rng.choice(["/nope", "", "/joint_states ", "joint_states"]))], "refuse"
        elif kind == "map":
            extra = ["--map", f"q{int(rng.integers(1, 7))}={rng.choice(['joint7', 'joint1', '', 'JOINT2', 'q1'])}"]
        elif kind == "identity":
            must = "accept"
        else:
            path = db3
            must = "accept"
        return f"ros2 bag {kind} {extra}", str(path), extra, must, {"source": "ros2_joint_states"}
    if family == "special":
        paths = special_paths(tmp)
        paths.pop("dev_full")
        paths.update({"empty_db3_name": str(tmp / "nope.db3"), "dot_mcap_directory": str(tmp / "d.mcap")})
        (tmp / "d.mcap").mkdir(exist_ok=True)
        name = str(rng.choice(sorted(paths)))
        return f"special {name}", paths[name], [], "refuse", {}
    # hostile option values on the valid positions log
    path = str(LOG_DIR / "rt_demo.csv")
    option = str(rng.choice(["--map", "--map", "--time-unit", "--angle-unit", "--topic"]))
    must = "refuse"
    if option == "--map":
        form = str(rng.choice(["unknown_name", "unknown_column", "no_equals", "duplicate_name", "same_column",
                               "identity", "empty"]))
        if form == "unknown_name":
            extra = ["--map", f"{rng.choice(['q9', 'W', 'x', 'T_w', 'time', 'Q1'])}=t"]
        elif form == "unknown_column":
            extra = ["--map", f"{rng.choice(['t', 'W_x', 'T_z', 'q3'])}={rng.choice(['nope', 'w_x', 'W_x '])}"]
            must = "refuse"
        elif form == "no_equals":
            extra = ["--map", str(rng.choice(["t", "=t", "t=", "=", "t==", ""]))]
            must = None if extra[1] == "t==" else "refuse"
        elif form == "duplicate_name":
            extra = ["--map", "t=t", "--map", f"t={rng.choice(['t_wake', 'W_x', 'latency_us'])}"]
        elif form == "same_column":
            a, b = (str(v) for v in rng.choice(["W_x", "W_y", "T_x", "T_z", "t"], size=2, replace=False))
            extra = ["--map", f"{a}={b}"]
        elif form == "identity":
            extra, must = ["--map", "t=t", "--map", "W_x=W_x"], "accept"
        else:
            extra = ["--map=" + str(rng.choice(REPLAY_OPTION_VALUES))]
        what = f"--map {form} {extra}"
    else:
        value = str(rng.choice(REPLAY_OPTION_VALUES + (["s", "ms", "us", "ns"] if option == "--time-unit" else [])
                               + (["rad", "deg"] if option == "--angle-unit" else [])))
        extra = [f"{option}={value}"]
        if option == "--time-unit" and value in TIME_SCALES:
            must = "accept" if value == "s" else None
        if option == "--angle-unit" and value in ("rad", "deg"):
            must = None  # the log's q1..q6 are extras beside W and T
        if option == "--topic":
            must = None  # a CSV log has no topic
        what = f"{option} {value!r}"
    return what, path, extra, must, {"source": "rt_demo.csv"}


def finite_json(text: str):
    """The document, or None when it is not whole JSON of finite numbers."""
    def refuse(constant):
        raise ValueError(constant)
    try:
        document = json.loads(text, parse_constant=refuse)
    except ValueError:
        return None

    def walk(value):
        if isinstance(value, dict):
            return all(walk(v) for v in value.values())
        if isinstance(value, list):
            return all(walk(v) for v in value)
        return not isinstance(value, float) or math.isfinite(value)
    return document if walk(document) else None


def check_replay_document(document, facts) -> tuple[str, str] | None:
    """What an accepted replay wrote: finite statistics for every estimator,
    and no implausible log read as plausible (a wrong time or angle unit that
    the documented checks would see)."""
    if document is None:
        return "half_written", "statistics.json is not whole JSON of finite numbers"
    log = document.get("log", {})
    if not log.get("samples", 0) >= 2 or not document.get("estimators"):
        return "accepted_invalid", f"statistics.json with {log.get('samples')} samples"
    for name, entry in document["estimators"].items():
        if not all(math.isfinite(entry[part][key]) and entry[part][key] >= 0 for part in ("a_posteriori", "a_priori")
                   for key in ("mean_mm", "rms_mm", "max_mm")):
            return "accepted_invalid", f"{name}: statistics {entry['a_posteriori']}"
    factor = facts.get("time_factor")  # the duration read / the true one (a wrong --time-unit)
    if factor:
        from freewrist import replay

        speed = facts["true_speed_m_s"] / factor
        longest_s = replay.MAX_REPLAY_SAMPLES * replay.PERIOD_S
        if speed > replay.MAX_PLAUSIBLE_WRIST_SPEED_M_S or log["duration_s"] > longest_s:
            return "accepted_invalid", f"time read {factor:g}x its duration (W at {speed:.3g} m/s), accepted"
    if facts.get("angle") == "deg" and facts.get("given_angle") == "rad":
        return "accepted_invalid", "degrees (joints at -90) accepted as radians"
    return None


def replay_names(path: str, extra) -> list[str]:
    """What a refusal may name: the file (its name or the whole path; an empty
    path the word "path"), or an option of the case."""
    printable = path.replace("\x00", "\\x00")
    names = [printable, Path(printable).name] if path else ["path"]
    return [n for n in names if n not in ("", ".")] + [a.split("=")[0] for a in extra if a.startswith("--")]


def run_replay_case(rng: np.random.Generator, tmp: Path, samples: ReplaySamples) -> tuple[str, str]:
    import resource
    import shutil

    what, path, extra, must, facts = replay_case(rng, samples, tmp)
    out_dir = tmp / "replay_out"
    shutil.rmtree(out_dir, ignore_errors=True)
    estimators = [str(e) for e in rng.choice(["alam", "broyden", "fixed", "rls", "kalman", "leaky-broyden",
                                              "fulcrum", "tissue-motion"], size=int(rng.integers(1, 3)),
                                             replace=False)]
    plot = rng.random() < 0.03
    valid = {"accept": True, "refuse": False}.get(must)
    names = replay_names(path, extra)

    def outputs_written():  # a refusal writes nothing
        left = sorted(p.name for p in out_dir.rglob("*")) if out_dir.exists() else []
        return ("half_written", f"refused, but left {left}") if left else None

    def outputs_whole():
        try:
            text = (out_dir / "statistics.json").read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            return "half_written", "exit 0 without statistics.json"
        found = check_replay_document(finite_json(text), facts)
        if not found and plot and not (out_dir / "figure7.png").read_bytes().startswith(b"\x89PNG"):
            return "half_written", "figure7.png is not a PNG"
        return found

    cli_outcome = None
    if "\x00" not in path:  # argv cannot hold a NUL byte: the API alone
        argv = [sys.executable, "-m", "freewrist", "replay", path, "--out", str(out_dir)] + extra + \
            [a for e in estimators for a in ("--estimator", e)] + ([] if plot else ["--no-plot"])

        def limit_memory():  # a runaway allocation is a MemoryError (a traceback), not the machine's swap
            resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))

        try:
            out = subprocess.run(argv, capture_output=True, timeout=60, cwd=tmp, preexec_fn=limit_memory)
        except subprocess.TimeoutExpired:
            return "hang", f"{what}: {argv[3:]}"
        stderr = out.stderr.decode("utf-8", "replace")
        errors = [line for line in stderr.splitlines() if line.startswith("freewrist replay: error: ")]
        message = errors[-1] if len(errors) == 1 else stderr
        one_line = len(errors) == 1 and stderr.rstrip("\n").endswith(errors[-1])  # nothing after the error line
        outcome, why = classify_exit(out.returncode, message, names, valid, check_accepted=outputs_whole,
                                     check_refused=outputs_written)
        if outcome in BAD:
            return outcome, f"{what}: cli {argv[4:]}: {why}"
        if outcome == "refused" and not one_line:
            return "unclear", f"{what}: cli {argv[4:]}: not one error line: {stderr[-200:]}"
        cli_outcome = outcome
    # The same through the Python API (read_log, run_replay, statistics_document), classified alike.
    from freewrist import replay

    code, message, document = 0, "", None
    try:
        mapping = replay.parse_mapping([extra[i + 1] for i, a in enumerate(extra) if a == "--map"]
                                       + [a.split("=", 1)[1] for a in extra if a.startswith("--map=")])
        options = dict(a.split("=", 1) if "=" in a else (a, None) for a in extra if a.startswith("--"))
        for i, a in enumerate(extra):
            if a.startswith("--") and "=" not in a and i + 1 < len(extra):
                options[a] = extra[i + 1]
        log = replay.read_log(path, mapping=mapping, time_unit=options.get("--time-unit"),
                              angle_unit=options.get("--angle-unit", "rad"), topic=options.get("--topic"))
        document = finite_json(json.dumps(replay.statistics_document(replay.run_replay(log, estimators))))
    except (ValueError, OSError) as error:  # LogFormatError is a ValueError
        code, message = 2, str(error)
    except Exception as error:  # noqa: BLE001 - any other type is the defect being counted
        code, message = 1, f"{type(error).__name__}: {error}"
    outcome, why = classify_exit(code, message, names, valid,
                                 check_accepted=lambda: check_replay_document(document, facts))
    if cli_outcome is not None and outcome != cli_outcome and outcome in GOOD:
        return "unclear", f"{what}: the CLI {cli_outcome}, the API {outcome}: {why}"
    return outcome, f"{what}: api: {why}"


# ---------------------------------------------------------------- the worker and the campaign

FAMILY_WEIGHTS = (("loader", 0.5), ("api", 0.2), ("cli", 0.27), ("rt", 0.01), ("replay", 0.02))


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
    samples = None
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
            elif family == "rt":
                outcome, detail = run_rt_case(rng, case_dir)
            else:
                samples = samples or ReplaySamples(tmp)
                outcome, detail = run_replay_case(rng, case_dir, samples)
            detail = " ".join(detail.split())[:600]  # one line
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
