"""Tip targeting studies (paper Sec. 4) on the orifice simulator.

- ``freewrist targeting``: the paper's protocol (Sec. 4.1): a 40 mm square in
  the lateral plane of the insertion frame, targets 1-4 the side midpoints
  (20 mm from the centre), 5-8 the corners (28.3 mm); each move starts from
  the centre; 3 rounds, 24 moves; open loop (Eq. 4) with the fixed RCM
  J = diag(-1.55, 1, -1.55) against Broyden from the same start; and the
  Table 2 protocol (10 mm moves to targets 1-4, ALAM against J = diag(-0.8, 1, -0.8)).
- ``freewrist closed-loop``: Eq. 18 with a continuously updated J against a
  fixed one: final error, time to converge within 0.5 mm, and the path of the
  instantaneous rotation centre (Figure 13).

Every move runs in C++ (SimSession.run_until_move_ends); Python only sequences
the moves. Before targeting, the clinician sweeps the probe a little in FREE
mode (the estimator runs all along, as on the robot), then lets go.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import _core as core
from .. import protocols, replay, scenarios, tissue
from ..progress import Progress
from . import paper

SCENARIO = "targeting_phantom"
FIXED_RCM_J = np.array(paper.FIXED_LEVER_ARM_J)
TABLE2_FIXED_J = np.diag([-0.8, 1.0, -0.8])

# Targets in the lateral plane (x_I, z_I) of the insertion frame, metres.
SQUARE_HALF_SIDE_M = 0.020


def square_targets(half_side: float = SQUARE_HALF_SIDE_M) -> dict:
    """Targets 1-4: side midpoints; 5-8: corners (the paper's numbering order is ours)."""
    h = half_side
    return {1: (h, 0.0), 2: (0.0, h), 3: (-h, 0.0), 4: (0.0, -h),
            5: (h, h), 6: (-h, h), 7: (-h, -h), 8: (h, -h)}


@dataclass
class MoveRecord:
    target: int
    law: str
    status: str                 # the supervisor's answer to start_tip_move
    outcome: str
    desired_mm: list            # I_ displacement asked (x, y, z)
    achieved_mm: list           # I_ displacement obtained at T
    error_mm: float             # the paper's: |desired - achieved| in the lateral plane
    accuracy: float             # 1 - error / |desired|
    error_3d_mm: float          # |T_end - T_target|, the full 3-D error
    duration_s: float
    time_to_half_mm_s: float
    J_start: list = field(default_factory=list)


@dataclass
class TargetingRig:
    """A simulated session on a scenario with an estimator, ready to target."""

    scenario: scenarios.Scenario
    session: core.SimSession
    estimator: core.JacobianEstimator
    frame: core.InsertionFrame
    W_centre: np.ndarray
    T_centre: np.ndarray


def make_rig(estimator, scenario_name: str = SCENARIO, explore_seed: int | None = 7, scenario=None,
             config: core.ControllerConfig | None = None, explore_sweep_m=(0.008, 0.012)) -> TargetingRig:
    """Session on the scenario; if explore_seed is not None, a short FREE sweep by the hand first."""
    scenario = scenario or scenarios.load(scenario_name)
    scenario.environment.reset()
    backend = core.SimBackendConfig()
    environment = scenario.environment
    explore_ticks = 0
    if explore_seed is not None:
        path = protocols.movement_2_path(seed=explore_seed, sweep_m=explore_sweep_m)
        grip = core.HandGrip()
        grip.release_at_end = True
        environment, explore_ticks = protocols.hand_guided(scenario.environment, path, backend, 0.2, grip)
    session = core.SimSession(backend, controller_config=config or core.ControllerConfig(), environment=environment)
    if session.enable() != core.CommandStatus.ACCEPTED:
        raise RuntimeError("the supervisor refused to enable")
    supervisor = session.supervisor
    supervisor.attach_estimator(estimator)
    supervisor.set_workspace(scenario.workspace())
    if explore_ticks:
        supervisor.request_mode(core.Mode.FREE)
        session.run(explore_ticks)
        supervisor.request_mode(core.Mode.LOCKED)
    session.run(1000)  # settle, LOCKED
    record = supervisor.last_tick
    return TargetingRig(scenario, session, estimator, supervisor.insertion_frame,
                        np.array(record.O_W), np.array(record.O_T))


def return_to_centre(rig: TargetingRig, settle_s: float = 1.0, timeout_s: float = 8.0) -> None:
    """W back to the centre pose (ADJUSTMENT on W), then LOCKED: the next move starts from the centre."""
    supervisor = rig.session.supervisor
    supervisor.request_mode(core.Mode.ADJUSTMENT)
    supervisor.set_wrist_goal(rig.W_centre)
    period = rig.session.period
    for _ in range(int(timeout_s / 0.5)):
        rig.session.run(int(0.5 / period))
        if np.linalg.norm(supervisor.last_tick.O_W - rig.W_centre) < 0.3e-3:
            break
    supervisor.request_mode(core.Mode.LOCKED)
    rig.session.run(int(settle_s / period))


def run_move(rig: TargetingRig, I_offset, law, tolerance: float, timeout: float):
    """Start a tip move by I_offset (insertion frame, m) from where the tip is and run it to its end.
    Returns (status, T_start, trajectory or None if refused, move_result)."""
    supervisor = rig.session.supervisor
    T_start = np.array(supervisor.last_tick.O_T)
    target = T_start + rig.frame.vector_to_base(np.asarray(I_offset, float))
    status = supervisor.start_tip_move(target, law, tolerance, timeout)
    if status != core.CommandStatus.ACCEPTED:
        return status, T_start, None, None
    trajectory = rig.session.run_until_move_ends(int(round((timeout + 1.0) / rig.session.period)))
    return status, T_start, trajectory, supervisor.move_result


def move(rig: TargetingRig, I_offset, law, target_id: int = 0, tolerance: float | None = None,
         timeout: float = 30.0) -> MoveRecord:
    """One tip move by I_offset (insertion frame, m) from where the tip is, run to its end."""
    I_offset = np.asarray(I_offset, float)
    if tolerance is None:  # open loop cannot see T: its tolerance is on W, within joint friction's stick band
        tolerance = 0.3e-3 if law == core.TipLaw.OPEN_LOOP else 0.1e-3
    J_start = np.array(rig.estimator.J)
    status, T_start, _, result = run_move(rig, I_offset, law, tolerance, timeout)
    if status != core.CommandStatus.ACCEPTED:
        return MoveRecord(target_id, law.name, status.name, "REFUSED", (I_offset * 1e3).tolist(), [0.0] * 3,
                          float("nan"), float("nan"), float("nan"), 0.0, float("nan"), J_start.tolist())
    achieved = np.asarray(rig.frame.vector_to_insertion(np.asarray(result.T_end) - T_start))
    lateral = [0, 2]
    desired_norm = np.linalg.norm(I_offset[lateral])
    error = float(np.linalg.norm(I_offset[lateral] - achieved[lateral]))
    return MoveRecord(
        target=target_id, law=law.name, status=status.name, outcome=result.outcome.name,
        desired_mm=(I_offset * 1e3).tolist(), achieved_mm=(achieved * 1e3).tolist(),
        error_mm=error * 1e3, accuracy=1.0 - error / desired_norm if desired_norm > 0 else float("nan"),
        error_3d_mm=float(result.tip_error * 1e3), duration_s=float(result.t_end - result.t_start),
        time_to_half_mm_s=float(result.time_to_half_mm), J_start=J_start.tolist())


def square_protocol(estimator, law=core.TipLaw.OPEN_LOOP, rounds: int = 3, half_side: float = SQUARE_HALF_SIDE_M,
                    scenario_name: str = SCENARIO, explore_seed: int | None = 7, progress: Progress | None = None,
                    scenario=None, target_ids=None) -> list:
    """The paper's protocol: each target from the centre, `rounds` times around the square."""
    rig = make_rig(estimator, scenario_name, explore_seed, scenario=scenario)
    targets = square_targets(half_side)
    ids = list(target_ids or targets)
    records = []
    for _ in range(rounds):
        for target_id in ids:
            x, z = targets[target_id]
            records.append(move(rig, [x, 0.0, z], law, target_id))
            return_to_centre(rig)
            if progress:
                progress.advance()
    return records


def summarize(records: list) -> dict:
    """Mean accuracy and errors, per class of move (20 mm sides, 28.3 mm corners) and overall."""
    def stats(rs):
        ok = [r for r in rs if r.outcome != "REFUSED"]
        if not ok:
            return {"moves": 0}
        acc = np.array([r.accuracy for r in ok])
        err = np.array([r.error_mm for r in ok])
        err3 = np.array([r.error_3d_mm for r in ok])
        return {"moves": len(ok), "refused": len(rs) - len(ok), "accuracy_percent": float(100 * acc.mean()),
                "error_mm_mean": float(err.mean()), "error_mm_std": float(err.std()),
                "error_3d_mm_mean": float(err3.mean()), "error_3d_mm_p95": float(np.percentile(err3, 95)),
                "duration_s_mean": float(np.mean([r.duration_s for r in ok]))}
    return {"all": stats(records), "sides": stats([r for r in records if r.target <= 4]),
            "corners": stats([r for r in records if r.target >= 5])}


def paper_estimator(name: str):
    """An estimator by its replay name with the paper's parameters, or one of the fixed models of the studies."""
    fixed = {"fixed-rcm": FIXED_RCM_J, "fixed-0.8": TABLE2_FIXED_J}
    if name in fixed:
        return core.FixedEstimator(fixed[name])
    return replay.make_estimator(name, np.array(paper.J_INIT), **paper.PARAMS)


def run_targeting_study(rounds: int = 3, show_progress: bool = True) -> dict:
    """Figure 11 (24 open-loop moves, fixed RCM vs Broyden) and Table 2 (10 mm, ALAM vs J = -0.8)."""
    results = {"figure11": {}, "table2": {}}
    total = 2 * rounds * 8 + 2 * 4
    with Progress("targeting", total, enabled=show_progress) as bar:
        for name in ("fixed-rcm", "broyden"):
            records = square_protocol(paper_estimator(name), core.TipLaw.OPEN_LOOP, rounds, progress=bar)
            results["figure11"][name] = {"moves": [asdict(r) for r in records], "summary": summarize(records)}
        for name in ("fixed-0.8", "alam"):
            records = square_protocol(paper_estimator(name), core.TipLaw.OPEN_LOOP, 1, half_side=0.010,
                                      target_ids=[1, 2, 3, 4], progress=bar)
            results["table2"][name] = {"moves": [asdict(r) for r in records], "summary": summarize(records)}
    return results


# ------------------------------------------------------------------ closed loop (Eq. 18, Figure 13)

CLOSED_LOOP_SCENARIO = "foam_phantom"
CLOSED_LOOP_HALF_SIDE_M = 0.005


def run_closed_loop_study(targets=(1, 5, 3, 7), show_progress: bool = True,
                          scenario_name: str = CLOSED_LOOP_SCENARIO, half_side: float = CLOSED_LOOP_HALF_SIDE_M) -> dict:
    """Eq. 18 toward square targets, with the updated (Broyden) J against the fixed RCM J.

    On foam_phantom (the probe 5 cm in: J ~ diag(-0.24, 1, -0.24)), where the
    fixed RCM J = diag(-1.55, 1, -1.55) overestimates the lever arm ~6x, as the
    paper's fixed lever arm did in its movement 2 (16 mm of reconstruction error);
    J^-1 then scales the loop's gain down by the same factor. 5 mm moves: with a
    lever arm of -0.24, W travels 4x as far as the tip.
    """
    out = {}
    with Progress("closed loop", 2 * len(targets), enabled=show_progress) as bar:
        for name in ("broyden", "fixed-rcm"):
            estimator = paper_estimator(name)
            rig = make_rig(estimator, scenario_name)
            square = square_targets(half_side)
            moves, centres = [], []
            for target_id in targets:
                x, z = square[target_id]
                status, _, trajectory, result = run_move(rig, [x, 0.0, z], core.TipLaw.CLOSED_LOOP, 0.1e-3, 40.0)
                if result is None:
                    moves.append({"target": target_id, "status": status.name, "outcome": "REFUSED",
                                  "final_error_mm": float("nan"), "time_to_half_mm_s": float("nan"),
                                  "duration_s": 0.0})
                else:
                    moves.append({"target": target_id, "status": status.name, "outcome": result.outcome.name,
                                  "final_error_mm": float(result.tip_error * 1e3),
                                  "time_to_half_mm_s": float(result.time_to_half_mm),
                                  "duration_s": float(result.t_end - result.t_start)})
                    centres.append(_centre_path(rig, trajectory))
                return_to_centre(rig)
                bar.advance()
            out[name] = {"moves": moves, "centres": np.vstack(centres) if centres else np.zeros((0, 3))}
    b, f = out["broyden"]["moves"], out["fixed-rcm"]["moves"]
    t_b = np.nanmean([m["time_to_half_mm_s"] for m in b])
    t_f = np.nanmean([m["time_to_half_mm_s"] for m in f])
    out["speedup"] = float(t_f / t_b) if t_b > 0 else float("nan")
    return out


def _centre_path(rig: TargetingRig, trajectory, every: int = 100) -> np.ndarray:
    """Instantaneous rotation centre along a move, from the J the controller used (10 Hz), insertion frame
    (from the orifice); samples where J is the identity laterally (no finite centre) are left out."""
    W, T = np.asarray(trajectory.O_W)[::every], np.asarray(trajectory.O_T)[::every]
    centres = tissue.instantaneous_centre(np.asarray(trajectory.I_J)[::every], W, T - W, rig.scenario.probe_length)
    centres = centres[np.all(np.isfinite(centres), axis=1)]
    if not len(centres):
        return np.zeros((0, 3))
    I_origin = np.asarray(rig.frame.point_to_insertion(rig.scenario.frame.origin))
    return np.asarray(rig.frame.point_to_insertion(centres)) - I_origin


# ------------------------------------------------------------------ outputs

def plot_figure11(results: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(12, 4))
    width = 0.4
    for i, (name, colour) in enumerate((("fixed-rcm", "tab:orange"), ("broyden", "tab:blue"))):
        moves = results["figure11"][name]["moves"]
        x = np.arange(len(moves)) + (i - 0.5) * width
        ax.bar(x, [m["error_mm"] for m in moves], width, color=colour,
               label=f"{name}: mean accuracy {results['figure11'][name]['summary']['all']['accuracy_percent']:.1f} %")
    moves = results["figure11"]["broyden"]["moves"]
    ax.set_xticks(np.arange(len(moves)))
    ax.set_xticklabels([str(m["target"]) for m in moves])
    ax.set_xlabel("move (target number; 1-4: 20 mm, 5-8: 28.3 mm), 3 rounds")
    ax.set_ylabel("|desired - achieved| at T (mm)")
    ax.set_title("Open-loop targeting (Eq. 4): fixed RCM J vs Broyden (cf. the paper's Figure 11)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_closed_loop(results: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
    width = 0.4
    for i, (name, colour) in enumerate((("broyden", "tab:blue"), ("fixed-rcm", "tab:orange"))):
        moves = results[name]["moves"]
        x = np.arange(len(moves)) + (i - 0.5) * width
        a.bar(x, [m["time_to_half_mm_s"] for m in moves], width, color=colour, label=name)
    a.set_xticks(np.arange(len(results["broyden"]["moves"])))
    a.set_xticklabels([f"target {m['target']}" for m in results["broyden"]["moves"]])
    a.set_ylabel("time to |T - T_d| < 0.5 mm (s)")
    a.set_title(f"Closed loop at T (Eq. 18): the updated J converges {results['speedup']:.1f}x faster")
    a.legend()
    c = results["broyden"]["centres"] * 1e3
    if len(c):
        sc = b.scatter(c[:, 0], c[:, 1], c=np.arange(len(c)), cmap="viridis", s=8)
        fig.colorbar(sc, ax=b, label="sample (10 Hz, moves in sequence)")
    b.set_xlabel("x_I of the rotation centre (mm)")
    b.set_ylabel("y_I, depth from the orifice rest point (mm)")
    fixed = results["fixed-rcm"]["centres"]
    depth = f"; the fixed RCM J puts it at y_I = {np.median(fixed[:, 1]) * 1e3:.0f} mm" if len(fixed) else ""
    b.set_title(f"Instantaneous rotation centre seen by the updated J (cf. Figure 13){depth}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def targeting_markdown(results: dict) -> str:
    f11, t2 = results["figure11"], results["table2"]
    lines = [
        "## Open-loop targeting (paper Sec. 4.1-4.2, scenario targeting_phantom)",
        "",
        "| protocol | model | moves | mean accuracy | mean error (mm) | mean 3-D error (mm) | paper |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, ref in (("fixed-rcm", f"{paper.FIGURE11_ACCURACY['fixed']} %"),
                      ("broyden", f"{paper.FIGURE11_ACCURACY['broyden']} %")):
        s = f11[name]["summary"]["all"]
        lines.append(f"| Figure 11, 24 moves of 20 / 28.3 mm | {name} | {s['moves']} | {s['accuracy_percent']:.1f} % |"
                     f" {s['error_mm_mean']:.2f} ± {s['error_mm_std']:.2f} | {s['error_3d_mm_mean']:.2f} | {ref} |")
    for name, key in (("fixed-0.8", "fixed"), ("alam", "alam")):
        s = t2[name]["summary"]["all"]
        ref = paper.TABLE2_10MM[key]
        lines.append(f"| Table 2, 10 mm moves to targets 1-4 | {name} | {s['moves']} | {s['accuracy_percent']:.1f} % |"
                     f" {s['error_mm_mean']:.2f} ± {s['error_mm_std']:.2f} | {s['error_3d_mm_mean']:.2f} |"
                     f" {ref[0]} mm ({ref[1]} %) |")
    return "\n".join(lines)


def closed_loop_markdown(results: dict) -> str:
    lines = ["## Closed loop at T (paper Sec. 4.3, Eq. 18)", "",
             "| J | target | outcome | final error (mm) | time to 0.5 mm (s) |", "|---|---|---|---|---|"]
    for name in ("broyden", "fixed-rcm"):
        for m in results[name]["moves"]:
            lines.append(f"| {name} | {m['target']} | {m['outcome']} | {m['final_error_mm']:.3f} |"
                         f" {m['time_to_half_mm_s']:.2f} |")
    extent = {name: float(np.max(np.ptp(results[name]["centres"], axis=0)) * 1e3) if len(results[name]["centres"])
              else float("nan") for name in ("broyden", "fixed-rcm")}
    lines += ["", f"With the updated J the tip converges {results['speedup']:.1f}x faster (paper: ~"
                  f"{paper.CLOSED_LOOP_SPEEDUP:.0f}x). The rotation centre seen by the updated J spans"
                  f" {extent['broyden']:.1f} mm (paper: a ~{paper.ICR_AREA_MM:.0f} mm wide area)."]
    return "\n".join(lines)


def _jsonable(results: dict) -> dict:
    def conv(v):
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        if isinstance(v, list):
            return [conv(x) for x in v]
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v
    return conv(results)


def write_targeting(results: dict, out_dir: Path) -> list:
    out_dir.mkdir(parents=True, exist_ok=True)
    plot_figure11(results, out_dir / "figure11_targeting.png")
    (out_dir / "targeting.json").write_text(json.dumps(_jsonable(results), indent=2), encoding="utf-8")
    (out_dir / "targeting.md").write_text(targeting_markdown(results) + "\n", encoding="utf-8")
    return [out_dir / "figure11_targeting.png"]


def write_closed_loop(results: dict, out_dir: Path) -> list:
    out_dir.mkdir(parents=True, exist_ok=True)
    plot_closed_loop(results, out_dir / "figure13_closed_loop.png")
    (out_dir / "closed_loop.json").write_text(json.dumps(_jsonable(results), indent=2), encoding="utf-8")
    (out_dir / "closed_loop.md").write_text(closed_loop_markdown(results) + "\n", encoding="utf-8")
    return [out_dir / "figure13_closed_loop.png"]


def _targeting_command(args) -> int:
    results = run_targeting_study(rounds=args.rounds)
    write_targeting(results, Path(args.out))
    print(targeting_markdown(results))
    print(f"\nwritten to {args.out}")
    return 0


def _closed_loop_command(args) -> int:
    results = run_closed_loop_study()
    write_closed_loop(results, Path(args.out))
    print(closed_loop_markdown(results))
    print(f"\nwritten to {args.out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("targeting", help="open-loop targeting: the paper's 24-move square and Table 2")
    p.add_argument("--rounds", type=int, default=3, help="rounds of the square (default 3: 24 moves)")
    p.add_argument("--out", default="out/targeting", help="output folder (default out/targeting)")
    p.set_defaults(func=_targeting_command)
    p = subparsers.add_parser("closed-loop", help="closed loop at T (Eq. 18): updated vs fixed J, Figure 13")
    p.add_argument("--out", default="out/closed_loop", help="output folder (default out/closed_loop)")
    p.set_defaults(func=_closed_loop_command)
