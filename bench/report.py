"""Every benchmark of freewrist in one run and one table (scripts/bench.sh runs this).

    python bench/report.py --build build/cmake [--min-time 0.2] [--json FILE] [--markdown FILE]

It runs the C++ Google Benchmark executables of the build (bench_core,
bench_rt, bench_estimation, bench_tissue, bench_session, bench_cia402 and,
when `pin` is installed and the build has it, bench_pinocchio) with JSON
output, measures the Python side in this process (binding overhead, batch
calls against Python loops, the NumPy and Pinocchio references), and prints
one table: each figure, its reference, their ratio (all measured in this
run) and, where docs/benchmarks.md sets one, the target and whether it is met. The
machines are shared: figures are for trends, never asserted by a test.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests" / "python"))

import freewrist as fw  # noqa: E402
from bench_estimation import best_of  # noqa: E402

# ---------------------------------------------------------------- C++


def run_cpp(build: Path, name: str, min_time: float, filter_: str | None = None) -> dict:
    """{benchmark name: record} of one executable (empty if it is not built)."""
    exe = build / "bench" / name
    if not exe.exists():
        return {}
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as out:
        path = out.name
    cmd = [str(exe), f"--benchmark_min_time={min_time}", f"--benchmark_out={path}", "--benchmark_out_format=json"]
    if filter_:
        cmd.append(f"--benchmark_filter={filter_}")
    print(f"==> C++: {name}", file=sys.stderr, flush=True)
    done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{name} failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
    with open(path) as f:
        data = json.load(f)
    os.unlink(path)
    return {b["name"]: b for b in data["benchmarks"]}


def ns(record: dict) -> float:
    """Real time per iteration in ns."""
    unit = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[record.get("time_unit", "ns")]
    return record["real_time"] * unit


# ---------------------------------------------------------------- Python


def per_call_ns(fn, n: int, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter_ns()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter_ns() - start) / n)
    return best


def python_figures(quick: bool) -> dict:
    from numpy_tick import NumpyLockedTick

    import bench_estimation as be
    import bench_tick as bt

    out = {}
    n_calls = 2000 if quick else 20000
    model, config = fw.ApolloModel(), fw.ControllerConfig()
    kin = fw.Kinematics(model)
    q6 = np.asarray(fw.nominal_joints())
    q3 = q6[:3].copy()

    # One bound call from Python against the same work in C++ (binding overhead).
    out["py_wrist_position_ns"] = per_call_ns(lambda: kin.wrist_position(q3), n_calls)
    out["py_four_calls_ns"] = per_call_ns(
        lambda: (kin.wrist_position(q3), kin.tip_position(q6), kin.wrist_jacobian(q3), kin.gravity_torque(q3)), n_calls)
    out["py_kinematics_call_ns"] = per_call_ns(lambda: kin.kinematics(q6), n_calls)
    tick = NumpyLockedTick(model, config, q3, kin.wrist_position(q3), kin.gravity_torque(q3))
    out["numpy_kinematics_ns"] = per_call_ns(lambda: tick.kinematics(q3, q6[3:]), n_calls // 4)
    try:
        from pinocchio_model import PinocchioApollo

        ref = PinocchioApollo(model)
        out["py_pin_four_calls_ns"] = per_call_ns(
            lambda: (ref.wrist_position(q3), ref.tip_position(q6), ref.wrist_jacobian(q3), ref.gravity_torque(q3)),
            n_calls)
    except ImportError:
        out["py_pin_four_calls_ns"] = None

    # The batch API against a Python loop over single calls.
    rng = np.random.default_rng(0)
    Q = q6 + 0.1 * rng.standard_normal((20000 if quick else 200000, 6))
    t_batch = best_of(lambda: kin.tip_positions(Q))
    Q_loop = Q[:5000]
    t_loop = best_of(lambda: [kin.tip_position(row) for row in Q_loop], 1)
    out["batch_tip_positions_ns"] = t_batch / len(Q) * 1e9
    out["loop_tip_position_ns"] = t_loop / len(Q_loop) * 1e9

    # The control tick: C++ (timed in C++) against the same tick in NumPy.
    numpy_tick = bt.numpy_tick_ns(2000 if quick else 5000)
    out["numpy_tick_median_ns"] = float(np.median(numpy_tick))

    # Batch reconstruction through Python (a fresh ~170 MB result per call)
    # against the NumPy reference (the tests' independent re-implementation).
    W, T = be.make_log(200000 if quick else 1000000)
    broyden = fw.BroydenEstimator(np.asarray(fw.PAPER_J_INIT))
    t = best_of(lambda: fw.reconstruct(broyden, W, T))
    out["py_reconstruct_samples_per_s"] = len(W) / t
    n_ref = 5000 if quick else 20000
    t_ref = best_of(lambda: be.ref.reconstruct(be.ref.RefBroyden(np.asarray(fw.PAPER_J_INIT)), W[:n_ref], T[:n_ref]), 1)
    out["numpy_reconstruct_samples_per_s"] = n_ref / t_ref
    dW, dT = np.diff(W[:n_ref], axis=0), np.diff(T[:n_ref], axis=0)
    t_update = best_of(lambda: [broyden.update(a, b) for a, b in zip(dW, dT)])
    out["py_update_call_ns"] = t_update / len(dW) * 1e9
    return out


# ---------------------------------------------------------------- the table


class Table:
    def __init__(self):
        self.rows = []

    def section(self, title):
        self.rows.append(("section", title))

    def add(self, what, value, unit, reference=None, ref_label="", target=None, met=None):
        """ratio: how many times faster the measured figure is than the reference
        (reference / measured for times, measured / reference for rates)."""
        ratio = None
        if value is not None and reference:
            ratio = reference / value if unit == "ns" else value / reference
        self.rows.append(("row", what, value, unit, reference, ref_label, ratio, target, met))

    def render(self) -> str:
        def fmt(v, unit):
            if v is None:
                return "n/a"
            if unit == "ns":
                return f"{v / 1e3:.2f} us" if v >= 1e4 else f"{v:.1f} ns"
            if unit == "M/s":
                return f"{v / 1e6:.2f} M/s"
            if unit == "x":
                return f"{v:.0f}x"
            return f"{v:.3g} {unit}"

        lines = ["| what | measured | reference | speed-up | target | met |", "|---|---|---|---|---|---|"]
        for row in self.rows:
            if row[0] == "section":
                lines.append(f"| **{row[1]}** | | | | | |")
                continue
            _, what, value, unit, reference, ref_label, ratio, target, met = row
            ref = f"{fmt(reference, unit)} ({ref_label})" if reference is not None else (ref_label or "")
            r = "" if ratio is None else (f"{ratio:.0f}x" if ratio >= 10 else f"{ratio:.2f}x")
            m = "" if met is None else ("yes" if met else "**NO**")
            lines.append(f"| {what} | {fmt(value, unit)} | {ref} | {r} | {target or ''} | {m} |")
        return "\n".join(lines)

    def as_json(self):
        keys = ["what", "value", "unit", "reference", "reference_label", "ratio", "target", "met"]
        return [dict(zip(keys, row[1:])) for row in self.rows if row[0] == "row"]


def sweep_figures(patients: int) -> dict | None:
    """bench_sweep.py on `patients` x 6 estimators: local process pool vs a Dask LocalCluster (2 workers)."""
    if patients <= 0:
        return None
    try:
        import bench_sweep
    except ImportError as e:  # pyarrow / dask missing (the `sweep` extra)
        print(f"==> sweep benchmark skipped: {e}", file=sys.stderr)
        return None
    print(f"==> Python: sweep engine, {patients} patients x 6 estimators, local pool vs Dask LocalCluster",
          file=sys.stderr, flush=True)
    return bench_sweep.run(patients, 2)


def build_table(c: dict, py: dict, sw: dict | None = None) -> Table:
    t = Table()
    core, rt, est, tissue, session, cia, pin = (c.get(k, {}) for k in
                                                 ("core", "rt", "estimation", "tissue", "session", "cia402", "pin"))

    t.section("control tick (C++, each tick timed in C++)")
    ctrl = rt.get("BM_TickDistribution_Controller/iterations:1")
    if ctrl:
        med, p99 = ctrl["median_ns"], ctrl["p99_ns"]
        t.add("controller alone (ScriptedBackend, LOCKED): median", med, "ns", py["numpy_tick_median_ns"],
              "the same tick in pure NumPy", "<= 5 us", med <= 5000)
        t.add("controller alone: p99", p99, "ns", None, "", "<= 20 us", p99 <= 20000)
        t.add("controller alone: p99.9", ctrl["p999_ns"], "ns", None, f"max {ctrl['max_ns'] / 1e3:.1f} us")
    base = rt.get("BM_TickDistribution_ControllerEstimator/none/iterations:1")
    for name in ("broyden", "alam", "kalman", "tissue-motion"):
        rec = rt.get(f"BM_TickDistribution_ControllerEstimator/{name}/iterations:1")
        if not rec:
            continue
        med = rec["median_ns"]
        target = "<= 1 us" if name == "tissue-motion" else None
        t.add(f"controller with {name} (FREE, arm moving; an update every 10th tick): median", med, "ns",
              base["median_ns"] if base else None, "no estimator", target, (med <= 1000) if target else None)
        t.add(f"  with {name}: the ticks that run an update (1 in 10): median", rec.get("update_tick_median_ns"),
              "ns", None, f"p99 of all ticks {rec['p99_ns']:.0f} ns, max {rec['max_ns'] / 1e3:.1f} us")
    sim = rt.get("BM_TickDistribution_SimulatedTissueEstimator/iterations:1")
    if sim:
        t.add("with the simulated plant (physics, two rings, Broyden): median", sim["median_ns"], "ns")
        t.add("with the simulated plant: p99", sim["p99_ns"], "ns")
    counting, plain = cia.get("BM_Cia402SupervisorTick/counting_bits:1"), cia.get("BM_Cia402SupervisorTick/counting_bits:0")
    if counting:
        t.add("through the CiA 402 stack and its simulated rig", ns(counting), "ns",
              ns(plain) if plain else None, "the simulated buses not counting bits")

    t.section("kinematics and gravity, per call (C++)")
    names = [("W (wrist_position)", "WristPosition"), ("T (tip_position)", "TipPosition"),
             ("J_W (wrist_jacobian)", "WristJacobian"), ("gravity torque", "GravityTorque")]
    ours_sum = pin_sum = 0.0
    have_pin = bool(pin)
    for label, key in names:
        ours = ns(pin[f"Ours_{key}"]) if have_pin else ns(core[f"BM_{key}"])
        kdl = rt.get(f"BM_Kdl_{key}")
        if have_pin:
            ref = ns(pin[f"Pinocchio_{key}"])
            ours_sum += ours
            pin_sum += ref
            t.add(label, ours, "ns", ref, "Pinocchio")
        else:
            t.add(label, ours, "ns", None, "Pinocchio not built (pip install pin)")
        if kdl:
            t.add(f"  {label}: ours vs KDL's own solver on our chain", ours, "ns", ns(kdl), "KDL")
    if have_pin:
        t.add("W + T + J_W + gravity", ours_sum, "ns", pin_sum, "Pinocchio", "within 2x of Pinocchio",
              ours_sum <= 2.0 * pin_sum)
        for label, key in [("mass matrix", "MassMatrix"), ("C(q, qd) qd", "CoriolisTorque")]:
            t.add(label, ns(pin[f"Ours_{key}"]), "ns", ns(pin[f"Pinocchio_{key}"]), "Pinocchio")
    if "BM_PlantDynamics_Combined" in rt:
        comb, four = ns(rt["BM_PlantDynamics_Combined"]), ns(rt["BM_PlantDynamics_FourCalls"])
        t.add("plant step: dynamics() (M, C qd + g, J_W at once)", comb, "ns", four, "four separate calls")
    if "BM_TickKinematics_OnePass" in rt:
        t.add("a tick's kinematics() (W, T, J_W, g at once)", ns(rt["BM_TickKinematics_OnePass"]), "ns",
              ns(rt["BM_TickKinematics_FourCalls"]), "four separate calls")

    t.section("kinematics and gravity through Python (W, T, J_W, gravity: 4 calls)")
    t.add("our bindings", py["py_four_calls_ns"], "ns", py["numpy_kinematics_ns"], "pure NumPy")
    if py.get("py_pin_four_calls_ns"):
        t.add("our bindings vs Pinocchio's", py["py_four_calls_ns"], "ns", py["py_pin_four_calls_ns"],
              "Pinocchio (Python, on the exported URDF)", "as fast as Pinocchio",
              py["py_four_calls_ns"] <= py["py_pin_four_calls_ns"])
    t.add("one combined Kinematics.kinematics(q) (W, T, J_W, g)", py["py_kinematics_call_ns"], "ns",
          py["py_four_calls_ns"], "the four calls")

    t.section("estimators of J: one update (C++)")
    for key, label in [("Fixed", "fixed"), ("Alam", "ALAM"), ("AlamWindow20", "ALAM, 20-sample window"),
                       ("Broyden", "Broyden"), ("BroydenViaInterface", "Broyden through the interface"),
                       ("Rls", "RLS"), ("Kalman", "Kalman"), ("LeakyBroyden", "leaky Broyden"),
                       ("TissueMotion", "tissue motion (mean; the bank every 10th update)")]:
        rec = est.get(f"BM_Update_{key}")
        if rec:
            v = ns(rec)
            target = "<= 100 ns" if key == "Broyden" else None
            t.add(label, v, "ns", None, "", target, (v <= 100) if target else None)
    if "BM_UpdateAbsolute_Fulcrum/50" in est:
        t.add("fulcrum (50-sample window, absolute samples)", ns(est["BM_UpdateAbsolute_Fulcrum/50"]), "ns")

    t.section("batch reconstruction (samples/s)")
    rec = est.get("BM_Reconstruct_Broyden/1048576")
    if rec:
        rate = rec["items_per_second"]
        t.add("Broyden, C++, 1 M samples, result reused", rate, "M/s", py["numpy_reconstruct_samples_per_s"],
              "NumPy reference", ">= 10 M/s", rate >= 10e6)
    for key, label in [("Fixed", "fixed"), ("Alam", "ALAM"), ("Rls", "RLS"), ("Kalman", "Kalman")]:
        r = est.get(f"BM_Reconstruct_{key}/1048576")
        if r:
            t.add(f"{label}, C++, 1 M samples", r["items_per_second"], "M/s")
    fresh = rt.get("BM_ReconstructBroyden_FreshResult")
    if fresh:
        t.add("Broyden, C++, a fresh result each call (as the binding)", fresh["items_per_second"], "M/s",
              rt["BM_ReconstructBroyden_ReusedResult"]["items_per_second"], "reused")
    t.add("Broyden through Python (freewrist.reconstruct)", py["py_reconstruct_samples_per_s"], "M/s",
          py["numpy_reconstruct_samples_per_s"], "NumPy reference")

    t.section("orifice simulator: one equilibrium solve (C++, warm-started at 1 kHz)")
    for name in ("trocar", "foam_phantom", "vagina", "rectum"):
        warm, cold = tissue.get(f"BM_TissueWarm/{name}"), tissue.get(f"BM_TissueCold/{name}")
        if warm:
            t.add(name, ns(warm), "ns", ns(cold) if cold else None, "cold, 20 deg off")

    t.section("1 kHz closed-loop simulation (C++): simulated seconds per wall second")
    for key, label in [("BM_SessionTissueWithEstimator", "two rings, Broyden, ADJUSTMENT moves"),
                       ("BM_SessionVaginaScenarioWithEstimator", "vagina scenario file, Broyden"),
                       ("BM_SessionFreeSpaceNoEstimator", "free space, no estimator")]:
        r = session.get(key)
        if r:
            speed = r["sim_s_per_wall_s"]
            target = ">= 200x" if key == "BM_SessionTissueWithEstimator" else None
            t.add(label, speed, "x", None, "", target, (speed >= 200) if target else None)

    t.section("Python bindings")
    c_w = ns(pin["Ours_WristPosition"]) if pin else ns(core["BM_WristPosition"])
    t.add("one bound call (Kinematics.wrist_position) from Python", py["py_wrist_position_ns"], "ns", c_w,
          "the call in C++")
    overhead = py["py_wrist_position_ns"] - c_w
    t.add("  overhead per call", overhead, "ns", None, "", "<= 400 ns", overhead <= 400)
    bro = est.get("BM_Update_Broyden")
    t.add("one bound BroydenEstimator.update() from Python", py["py_update_call_ns"], "ns",
          ns(bro) if bro else None, "the update in C++")
    t.add("tip_positions (N, 6) batch, per sample", py["batch_tip_positions_ns"], "ns", py["loop_tip_position_ns"],
          "a Python loop of tip_position")
    t.add("reconstruct batch, per sample", 1e9 / py["py_reconstruct_samples_per_s"], "ns", py["py_update_call_ns"],
          "a Python loop of update()")

    if sw:
        local, dask = sw["local"], sw["dask"]
        t.section(f"sweep engine: vagina Monte Carlo, {sw['tasks']} tasks on 2 workers (bench/bench_sweep.py)")
        t.add("local process pool: tasks/s (start-up included)", local["throughput_tasks_s"], "tasks/s")
        t.add("Dask LocalCluster: tasks/s (start-up included)", dask["throughput_tasks_s"], "tasks/s",
              local["throughput_tasks_s"], "local pool", ">= 0.90x the pool", sw["dask_over_local_throughput"] >= 0.9)
        t.add("Dask: idle gap per task on a worker / the task's own time", 100 * dask["gap_over_own"], "%", None,
              f"local pool: {100 * local['gap_over_own']:.2f} %", "< 5 %", dask["gap_over_own"] < 0.05)
        t.add("Dask: end-to-end per task - own time, / own time", 100 * dask["e2e_overhead_over_own"], "%", None,
              f"task's own time {dask['task_own_s_mean']:.2f} s, start-up {dask['startup_s']:.1f} s")
        growth = max(b - a for a, b, _ in dask["worker_rss_mb"])
        t.add("Dask: worker RSS growth, first to last task", growth, "MB", None,
              f"{max(n for _, _, n in dask['worker_rss_mb'])} tasks on a worker at most")
        t.add("rows identical (local pool, Dask)", 1.0 if sw["same_rows"] else 0.0, "", None, "", "identical",
              sw["same_rows"])
    return t


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--build", type=Path, default=HERE.parent / "build" / "cmake", help="the CMake build folder")
    parser.add_argument("--min-time", type=float, default=0.2, help="--benchmark_min_time of the C++ benchmarks")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    parser.add_argument("--markdown", type=Path, help="also write the table as Markdown")
    parser.add_argument("--sweep-patients", type=int, default=None,
                        help="patients of the sweep benchmark (x 6 estimators; default 10, --quick 2; 0: skip it)")
    args = parser.parse_args(argv)
    min_time = 0.05 if args.quick else args.min_time

    cpp = {
        "core": run_cpp(args.build, "bench_core", min_time),
        "rt": run_cpp(args.build, "bench_rt", min_time),
        "estimation": run_cpp(args.build, "bench_estimation", min_time),
        "tissue": run_cpp(args.build, "bench_tissue", min_time),
        "session": run_cpp(args.build, "bench_session", min_time),
        "cia402": run_cpp(args.build, "bench_cia402", min_time),
        "pin": run_cpp(args.build, "bench_pinocchio", min_time),
    }
    if not cpp["core"]:
        print(f"error: no benchmark executables in {args.build / 'bench'} (build with -DFREEWRIST_BUILD_BENCHMARKS=ON)",
              file=sys.stderr)
        return 1
    print("==> Python: bindings, batch calls, NumPy and Pinocchio references", file=sys.stderr, flush=True)
    py = python_figures(args.quick)
    sweep_patients = args.sweep_patients if args.sweep_patients is not None else (2 if args.quick else 10)
    sw = sweep_figures(sweep_patients)
    table = build_table(cpp, py, sw)
    text = table.render()
    header = (f"freewrist benchmarks ({time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} CPUs, "
              f"load {os.getloadavg()[0]:.1f}); every ratio is measured in this run")
    print(header)
    print(text)
    missed = [r for r in table.as_json() if r["met"] is False]
    print(f"\ntargets: {sum(r['met'] is True for r in table.as_json())} met, {len(missed)} missed"
          + ("" if not missed else ": " + "; ".join(r["what"] for r in missed)))
    if args.json:
        args.json.write_text(json.dumps({"header": header, "rows": table.as_json(), "python": py, "sweep": sw},
                                        indent=2, default=str))
    if args.markdown:
        args.markdown.write_text(header + "\n\n" + text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
