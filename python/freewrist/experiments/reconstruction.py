"""``freewrist reconstruction``: the paper's reconstruction study (Sec. 3) on the simulator.

Movement 1 (free space, the user holds the orientation) and movement 2 (a
gynecological sweep in the foam phantom) are recorded every 10 ms from the
simulated encoders (freewrist.protocols), expressed in the insertion frame of
their first sample, and every estimator reconstructs the tip from W alone
(Algorithms 1 and 2: T_rec,k = T_rec,k-1 + J_k dW_k) with the paper's
parameters. The scores are the paper's (a-posteriori, J_k already saw dT_k)
and the a-priori ones (J_k-1 dW_k: what a controller really has).

It also checks the simulator's physics (J by finite differences per
scenario) and plots the path of the instantaneous centre of rotation under
creep (Figure 13's phenomenon).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _core as core
from .. import protocols, replay, scenarios, tissue
from . import paper
from ..cli_args import seed as seed_arg

# Estimators of the study: (name as in freewrist replay, label, J0).
STUDY_ESTIMATORS = [
    ("alam", "ALAM (Algorithm 1)", paper.J_INIT),
    ("broyden", "Broyden (Algorithm 2)", paper.J_INIT),
    ("fixed", "fixed lever arm", paper.FIXED_LEVER_ARM_J),
    ("rls", "RLS, forgetting 0.99", paper.J_INIT),
    ("kalman", "Kalman on vec(J)", paper.J_INIT),
    ("leaky-broyden", "Broyden with leakage", paper.J_INIT),
    ("fulcrum", "fulcrum fit (Dong & Morel)", paper.J_INIT),
]

MOVEMENTS = {
    # name: (scenario, path builder)
    "movement 1": ("free_space", protocols.movement_1_path),
    "movement 2": ("foam_phantom", protocols.movement_2_path),
}


@dataclass
class MovementResult:
    name: str
    scenario: str
    recording: protocols.Recording
    replay: replay.ReplayResult


INITIAL_J = ("paper", "true")  # J_init of the online estimators: the paper's, or the scenario's true J


def record_movement(name: str, seed: int, quantize_encoders: bool = True) -> tuple[str, protocols.Recording]:
    scenario_name, build_path = MOVEMENTS[name]
    scenario = scenarios.load(scenario_name)
    path = build_path(seed=seed)
    return scenario_name, protocols.record(scenario.environment, path, seed=seed,
                                           quantize_encoders=quantize_encoders)


def reconstruct_recording(recording: protocols.Recording, label: str, initial_J: str = "paper",
                          scenario_name: str | None = None) -> replay.ReplayResult:
    """Every study estimator over a recording, through freewrist replay's machinery. initial_J "true":
    the online estimators start from the scenario's true J at the nominal pose (where the recording
    starts) instead of the paper's J_init (an ablation); the fixed lever arm keeps its J."""
    log = replay.ReplayLog(path=label, kind="positions", t=recording.t, O_W=recording.O_W, O_T=recording.O_T,
                           source_samples=len(recording.t), source_period_s={}, resampled=False)
    initial = {name: J0 for name, _, J0 in STUDY_ESTIMATORS}
    if initial_J == "true":
        J_true = np.asarray(scenarios.load(scenario_name).interaction_matrix())
        # ALAM's structure is diag(Jxx, 1, Jzz) (Eq. 5): its part of the true J.
        lever_arm = np.diag([J_true[0, 0], 1.0, J_true[2, 2]])
        initial = {name: (J0 if name == "fixed" else lever_arm if name == "alam" else J_true)
                   for name, J0 in initial.items()}
    elif initial_J != "paper":
        raise ValueError(f"initial_J: expected one of {', '.join(INITIAL_J)} (got {initial_J!r})")
    return replay.run_replay(log, list(initial), J0=initial, **paper.PARAMS)


def physics_checks(step: float = 1e-5) -> dict:
    """J by finite differences of each scenario's equilibrium at the nominal pose (insertion frame)."""
    checks = {}
    for name in scenarios.available():
        scenario = scenarios.load(name)
        J = scenario.interaction_matrix(step=step)
        checks[name] = np.asarray(J).tolist()
    return checks


def centre_path(scenario_name: str, t, O_W, sample_every: int) -> dict:
    """The instantaneous centre of rotation (ICR) along a W trajectory.

    The scenario's environment is driven along (t, O_W) in C++ (so creep and
    breathing advance as in a session), and every sample_every samples J is
    taken by finite differences of the equilibrium at that instant; the ICR is
    the point of the probe that J leaves (laterally) still (freewrist.tissue).
    """
    scenario = scenarios.load(scenario_name)
    env = scenario.environment
    env.reset()
    t, O_W = np.asarray(t, float), np.asarray(O_W, float)
    axis = np.asarray(scenario.nominal_axis, float)
    centres, times = [], []
    for start in range(0, len(t), sample_every):
        stop = min(start + sample_every, len(t))
        status, axes, _ = env.run(t[start:stop], O_W[start:stop], axis)
        if np.any(np.asarray(status) != int(core.EnvironmentStatus.OK)):
            raise RuntimeError(f"{scenario_name}: an equilibrium solve failed along the trajectory")
        axis = np.asarray(axes)[-1]
        W = O_W[stop - 1]
        J = tissue.interaction_matrix(env, W, axis, scenario.probe_length, R_IO=scenario.R_IO, t=t[stop - 1])
        centres.append(tissue.instantaneous_centre(J, W, axis, scenario.probe_length))
        times.append(t[stop - 1])
    centres = np.array(centres)
    origin = scenario.frame.origin  # the orifice rest point
    I_centres = (centres - origin) @ np.asarray(scenario.R_IO).T
    return {"scenario": scenario_name, "t": np.array(times), "O_centre": centres, "I_centre": I_centres,
            "moved_mm": float(np.linalg.norm(centres[-1] - centres[0]) * 1e3),
            "extent_mm": float(np.max(np.ptp(I_centres, axis=0)) * 1e3)}


def creep_centre_path(scenario_name: str = "vagina", offset_m=(0.02, 0.0, 0.01), hold_s: float = 60.0,
                      sample_s: float = 4.0) -> dict:
    """W held off-centre under creep: the ICR drifts. Sampled every breathing period (4 s)."""
    scenario = scenarios.load(scenario_name)
    W = scenario.nominal_wrist + np.asarray(scenario.R_IO).T @ np.asarray(offset_m, float)
    t = np.arange(0.0, hold_s + 1e-9, 1e-3)
    return centre_path(scenario_name, t, np.repeat(W[None, :], len(t), axis=0), int(round(sample_s / 1e-3)))


def record_and_reconstruct(seed: int = 1, quantize_encoders: bool = True, initial_J: str = "paper") -> dict:
    """Both movements recorded with the seed and every estimator over them: name -> MovementResult."""
    if initial_J not in INITIAL_J:
        raise ValueError(f"initial_J: expected one of {', '.join(INITIAL_J)} (got {initial_J!r})")
    movements = {}
    for name in MOVEMENTS:
        scenario_name, recording = record_movement(name, seed, quantize_encoders)
        if recording.faults:
            raise RuntimeError(f"{name}: the supervisor faulted during the recording")
        movements[name] = MovementResult(name, scenario_name, recording,
                                         reconstruct_recording(recording, name, initial_J, scenario_name))
    return movements


ABLATIONS = (  # (label, quantize_encoders, initial_J, command flags)
    ("as shipped", True, "paper", []),
    ("exact encoders", False, "paper", ["--no-quantisation"]),
    ("J_init = the true J", True, "true", ["--initial-J", "true"]),
)


def run_reconstruction_ablation(seed: int = 1) -> list[dict]:
    """ALAM's and Broyden's scores per movement as shipped, with exact encoders, and starting from the
    true J: {label, movement, estimator, a_posteriori_mm, a_priori_mm, command}."""
    rows = []
    for label, quantize, initial, flags in ABLATIONS:
        movements = record_and_reconstruct(seed, quantize, initial)
        for name, movement in movements.items():
            for key in ("alam", "broyden"):
                r = movement.replay.results[key]
                rows.append({"label": label, "movement": name, "estimator": key,
                             "a_posteriori_mm": float(r.statistics.mean * 1e3),
                             "a_priori_mm": float(r.statistics_apriori.mean * 1e3),
                             "command": " ".join(["freewrist reconstruction", f"--seed {seed}", *flags])})
    return rows


def ablation_markdown(rows: list[dict]) -> str:
    lines = ["| effect | movement | estimator | a-posteriori mean (mm) | a-priori mean (mm) | command |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['movement']} | {r['estimator']} | {r['a_posteriori_mm']:.3f} |"
                     f" {r['a_priori_mm']:.3f} | `{r['command']}` |")
    return "\n".join(lines)


def run_reconstruction_study(seed: int = 1, quantize_encoders: bool = True, initial_J: str = "paper") -> dict:
    movements = record_and_reconstruct(seed, quantize_encoders, initial_J)
    m2 = movements["movement 2"]
    sweep = centre_path(m2.scenario, m2.recording.t, m2.recording.O_W, sample_every=10)
    return {"movements": movements, "physics": physics_checks(), "creep": creep_centre_path(), "sweep_centre": sweep}


# ------------------------------------------------------------------ outputs

def _mm(stats) -> tuple[float, float]:
    return stats.mean * 1e3, stats.std * 1e3


def results_table(study: dict) -> str:
    lines = [
        "| movement | estimator | a-posteriori mean ± std (mm) | a-priori mean ± std (mm) | max (mm) | paper (mm) |",
        "|---|---|---|---|---|---|",
    ]
    for name, movement in study["movements"].items():
        for key, label, _ in STUDY_ESTIMATORS:
            r = movement.replay.results[key]
            post, prior = _mm(r.statistics), _mm(r.statistics_apriori)
            ref = paper.RECONSTRUCTION_MM.get((name, key))
            ref_text = f"{ref[0]:.3f} ± {ref[1]:.3f}" if ref else "–"
            lines.append(f"| {name} ({movement.scenario}) | {label} | {post[0]:.3f} ± {post[1]:.3f} |"
                         f" {prior[0]:.3f} ± {prior[1]:.3f} | {r.statistics.max * 1e3:.2f} | {ref_text} |")
    return "\n".join(lines)


def ordering_checks(study: dict) -> dict:
    """The paper's ordering on movement 2: ALAM and Broyden >= 10x better than the fixed lever arm."""
    results = study["movements"]["movement 2"].replay.results
    fixed = results["fixed"].statistics.mean
    return {key: float(fixed / results[key].statistics.mean) for key in ("alam", "broyden")}


def plot_centre_paths(paths: dict, path=None, fig=None):
    """Figure 13 style: the rotation centre in the insertion frame (lateral x vs
    depth y), per case, equal axes. Returns the Figure (saved to path when given)."""
    from .. import plotting

    fig = plotting.new_figure((5.5 * len(paths), 5), fig)
    axes = fig.subplots(1, len(paths), squeeze=False)
    for ax, (title, centre) in zip(axes[0], paths.items()):
        c = centre["I_centre"] * 1e3
        ax.plot(c[:, 0], c[:, 1], color="0.7", lw=0.8)
        sc = ax.scatter(c[:, 0], c[:, 1], c=centre["t"], cmap="viridis", s=12)
        fig.colorbar(sc, ax=ax, label="t (s)")
        ax.set_xlabel("x_I, lateral (mm)")
        ax.set_ylabel("y_I, depth from the orifice rest point (mm)")
        ax.set_title(f"{title} ({centre['scenario']})\nextent {centre['extent_mm']:.1f} mm,"
                     f" moved {centre['moved_mm']:.2f} mm", fontsize=10)
        ax.set_aspect("equal", adjustable="datalim")
    fig.suptitle("Instantaneous centre of rotation of the probe (cf. the paper's Figure 13)")
    fig.tight_layout()
    return plotting.save(fig, path)


def _scene_3d(movement: "MovementResult", path=None):
    from .. import logs, plotting

    scenario = scenarios.load(movement.scenario)
    rings = [(r.name, logs.ring_points(r)) for r in logs.scene_rings(scenario)]
    result = movement.replay.results["broyden"]
    W, T = np.asarray(movement.replay.log.O_W), np.asarray(movement.replay.log.O_T)
    J = np.asarray(result.J_history).reshape(len(W), 3, 3)
    centres = tissue.instantaneous_centre(J, W, T - W, scenario.probe_length)
    return plotting.plot_scene_3d(W, T, rings, centres[::10], probe_every=max(1, len(W) // 12),
                                  title=f"{movement.name} in {movement.scenario}: W, T, the probe, the rings and the"
                                        " rotation centre from Broyden's J", path=path)


def _subset(result: replay.ReplayResult, keys) -> replay.ReplayResult:
    return replay.ReplayResult(result.log, result.frame, result.I_W, result.I_T,
                               {k: result.estimators[k] for k in keys}, {k: result.results[k] for k in keys})


def explanation(study: dict, ablation: list | None = None) -> str:
    """The differences from the paper, each resting on the ablation runs when given (their figures quoted)."""
    ratios = ordering_checks(study)
    results = {name: m.replay.results for name, m in study["movements"].items()}
    m1, m2 = results["movement 1"], results["movement 2"]
    fixed_mm = m2["fixed"].statistics.mean * 1e3
    lines = [
        "Why our figures differ from the paper's:",
        "- The phantom is simulated (two stiffening foam faces, creep, friction, probe weight) and the hand is a"
        " compliant spring along a planned path; the paper's phantom and human hand are not reproducible.",
        f"- Movement 1 (J = I, J_init = diag(-0.15, 1, -0.15)): ALAM {m1['alam'].statistics.mean * 1e3:.2f} mm and"
        f" Broyden {m1['broyden'].statistics.mean * 1e3:.2f} mm; the paper's Broyden (0.26 mm) beat its ALAM"
        " (0.72 mm). Reconstruction integrates J dW, so an error made while J is still wrong stays as an offset.",
    ]
    if ablation:
        rows = {(r["label"], r["movement"], r["estimator"]): r for r in ablation}

        def value(label, movement, key, score="a_posteriori_mm"):
            r = rows.get((label, movement, key))
            return r[score] if r else float("nan")

        true1 = [value("J_init = the true J", "movement 1", k) for k in ("alam", "broyden")]
        lines.append(
            f"  Started from the true J (`--initial-J true`) the same movement scores ALAM {true1[0]:.3f} mm and"
            f" Broyden {true1[1]:.3f} mm: movement 1's error is the initial J's, integrated while J converges"
            " (movement 2 from the true J: ALAM"
            f" {value('J_init = the true J', 'movement 2', 'alam'):.3f}, Broyden"
            f" {value('J_init = the true J', 'movement 2', 'broyden'):.3f} mm, against"
            f" {value('as shipped', 'movement 2', 'alam'):.3f} and {value('as shipped', 'movement 2', 'broyden'):.3f}"
            " as shipped: there the initial J is not what limits them).")
        changes = [abs(value("exact encoders", m, k, sc) - value("as shipped", m, k, sc))
                   for m in MOVEMENTS for k in ("alam", "broyden") for sc in ("a_posteriori_mm", "a_priori_mm")]
        worst = max(changes)
        lines.append(
            f"- The encoders' quantisation is not a cause: with exact encoders (`--no-quantisation`) no score of"
            f" ALAM or Broyden moves by more than {worst:.3f} mm (table above); the gap between the a-priori and"
            " the a-posteriori scores is the estimate's one-sample lag (J_k-1 against J_k), not the encoders."
            if worst < 0.05 else
            f"- With exact encoders (`--no-quantisation`) the scores move by up to {worst:.3f} mm (table above):"
            " the encoders' quantisation is part of the error.")
    lines.append(
        f"- Movement 2: ALAM and Broyden are {ratios['alam']:.0f}x and {ratios['broyden']:.0f}x better than the"
        " fixed lever arm (the paper: 71x and 70x). The fixed lever arm's own error matches the paper's"
        f" ({fixed_mm:.1f} mm against 16.4 mm: our fixed J = diag(-1.55, 1, -1.55) is as far from the phantom's"
        " J ~ diag(-0.24, 1, -0.24) as the paper's was from theirs); the ratios differ through ALAM's and"
        f" Broyden's own errors, {m2['alam'].statistics.mean * 1e3:.2f} and {m2['broyden'].statistics.mean * 1e3:.2f} mm"
        " here against 0.23 and 0.24 mm in the paper.")
    return "\n".join(lines)


def write_outputs(study: dict, out_dir: Path, ablation: list | None = None) -> dict:
    from .. import plotting

    out_dir.mkdir(parents=True, exist_ok=True)
    figures, drawings = {}, {}
    for name, movement in study["movements"].items():
        slug = name.replace(" ", "")
        figures[f"figure7_{slug}"] = out_dir / f"figure7_{slug}.png"
        drawings[f"figure7_{slug}"] = (replay.plot_figure7, _subset(movement.replay, ["alam", "broyden"]))
        np.savetxt(out_dir / f"{slug}.csv",
                   np.column_stack([movement.recording.t, movement.recording.O_W, movement.recording.O_T]),
                   delimiter=",", header=",".join([replay.TIME_COLUMN] + replay.POSITION_COLUMNS), comments="")
    figures["figure8_fixed_lever_arm"] = out_dir / "figure8_fixed_lever_arm.png"
    drawings["figure8_fixed_lever_arm"] = (replay.plot_figure7, _subset(study["movements"]["movement 2"].replay,
                                                                         ["fixed"]))
    # The scene in 3-D (as freewrist view draws it): movement 2's W and T, the probe, the rings, the centres.
    m2 = study["movements"]["movement 2"]
    figures["scene3d_movement2"] = out_dir / "scene3d_movement2.png"
    drawings["scene3d_movement2"] = (_scene_3d, m2)
    figures["figure13_rotation_centre"] = out_dir / "figure13_rotation_centre.png"
    drawings["figure13_rotation_centre"] = (plot_centre_paths, {"movement 2 sweep": study["sweep_centre"],
                                                                "creep, W held off-centre": study["creep"]})

    document = {
        "movements": {name: replay.statistics_document(m.replay) for name, m in study["movements"].items()},
        "ordering_movement2_fixed_over": ordering_checks(study),
        "physics_J_insertion_frame": study["physics"],
        "rotation_centre": {key: {"scenario": study[key]["scenario"], "moved_mm": study[key]["moved_mm"],
                                  "extent_mm": study[key]["extent_mm"]} for key in ("sweep_centre", "creep")},
    }
    with open(out_dir / "reconstruction.json", "w", encoding="utf-8") as f:
        json.dump(document, f, indent=2, default=float)
    markdown = "\n\n".join([
        "# Reconstruction study (paper Sec. 3) on the orifice simulator",
        "Parameters as the paper: r_eps = 0.1 mm, lambda = 0.6, alpha = 0.5, J_init = diag(-0.15, 1, -0.15);"
        " the fixed lever arm is J = diag(-1.55, 1, -1.55).",
        results_table(study),
        *([f"The same study with one effect off (`freewrist reconstruction --no-quantisation`, `--initial-J true`):",
           ablation_markdown(ablation)] if ablation else []),
        explanation(study, ablation),
        "J of each scenario at the nominal pose, by finite differences of the equilibrium (insertion frame):\n\n"
        + "\n".join(f"- {k}: {np.array2string(np.array(v), precision=3, suppress_small=True)}"
                    for k, v in study["physics"].items()),
        f"Rotation centre (figure13_rotation_centre.png): during the movement 2 sweep it spans"
        f" {study['sweep_centre']['extent_mm']:.1f} mm (the paper: a ~2 cm wide area in its closed-loop moves);"
        f" in {study['creep']['scenario']}, with W held off-centre, creep moves it"
        f" {study['creep']['moved_mm']:.2f} mm in {study['creep']['t'][-1]:.0f} s.",
        "Figures: " + ", ".join(f"{p.name}" for p in figures.values()),
    ])
    (out_dir / "reconstruction.md").write_text(markdown + "\n", encoding="utf-8")
    # The figures last: without matplotlib the tables and JSON above are written all the same.
    for key, (plot, data) in drawings.items():
        if not plotting.figure_or_note(plot, data, figures[key], command="reconstruction"):
            del figures[key]
    return {"markdown": markdown, "figures": figures}


def _command(args) -> int:
    study = run_reconstruction_study(seed=args.seed, quantize_encoders=not args.no_quantisation,
                                     initial_J=args.initial_J)
    out_dir = Path(args.out)
    written = write_outputs(study, out_dir)
    print(results_table(study))
    print()
    print(explanation(study))
    print(f"\nwritten to {out_dir}: reconstruction.md, reconstruction.json, "
          + ", ".join(p.name for p in written["figures"].values()))
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("reconstruction",
                                   help="the paper's reconstruction study (movements 1 and 2) on the simulator")
    parser.add_argument("--seed", type=seed_arg, default=1, help="seed of the movements and encoders (default 1)")
    parser.add_argument("--out", default="out/reconstruction", help="output folder (default out/reconstruction)")
    parser.add_argument("--no-quantisation", action="store_true", help="ablation: exact encoders")
    parser.add_argument("--initial-J", choices=INITIAL_J, default="paper",
                        help="ablation: the online estimators start from the paper's J_init (default) or the true J")
    parser.set_defaults(func=_command)
