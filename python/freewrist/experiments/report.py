"""``freewrist report``: every study on the built-in defaults, in one Markdown report with its PNGs.

This is the README's main job. It runs, in order: the demo session (FREE and
LOCKED), the stability margin of the LOCKED loop, the reconstruction study
(movements 1 and 2), open-loop targeting (Figure 11, Table 2) with its
ablations, the closed loop at T (Eq. 18, Figure 13), the Monte Carlo over
randomised patients (open and closed loop) with its ablations, the project's
target figures (a larger vagina population and a random one) and the figures
behind the choice of the default estimator, and puts our figures beside the
paper's. Every "why our figures differ" sentence quotes the run that turns the
named effect off (freewrist.experiments.ablation), with its command.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .. import demo, scenarios, stability
from . import ablation, monte_carlo, paper, reconstruction, targeting
from .ablation import Variant
from .conditions import Conditions
from .targeting import DEFAULT_ESTIMATOR
from ..cli_args import int_in, seed as seed_arg

# The project's targets (the report prints each beside the paper's).
TARGET_REFUSAL_RATE = 0.10        # refused / reachable moves, Monte Carlo, default estimator
TARGET_WITHIN_RATE = 0.95         # closed loop within 0.5 mm of a base-frame target / reachable targets
TARGET_OPEN_MEDIAN_MM = 1.0       # open-loop 3-D error over done moves
TARGET_OPEN_P95_MM = 2.5
TARGET_FIGURE11_ACCURACY = 95.0   # %, the paper's 91.1 %
TARGET_FIGURE11_ERROR_3D_MM = 2.5


def _f(x, digits: int = 2) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def run_report(out_dir: Path, patients: int = 12, seed: int = 1, show_progress: bool = True,
               target_patients: int = 40, target_seed: int = 0) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    sections = ["# freewrist: the paper's studies on the orifice simulator",
                "Chalard, Fazel and Vitrani, Front. Robot. AI 8:780505 (2021), reproduced on freewrist's simulator: "
                "the C++ library that runs on the robot, driving a simulated Apollo whose passive wrist follows "
                "simulated tissue. The paper's figures are for orientation: their robot and phantom, not ours; "
                "what must hold is the ordering. Every move of every study is accounted: reachable or not (from "
                "the simulator's truth), done (ARRIVED or TIMEOUT), aborted or refused with its cause; errors are "
                f"over done moves only. The default estimator (targeting.DEFAULT_ESTIMATOR) is `{DEFAULT_ESTIMATOR}`."]

    summary, _ = demo.run_demo()
    sections += ["## The torque loop (demo session)", "```", demo.format_summary(summary), "```"]

    margins = stability.locked_loop_margins()
    sections += ["## Stability of the LOCKED loop", "```", stability.format_margins(margins), "```"]

    study = reconstruction.run_reconstruction_study(seed=seed)
    written = reconstruction.write_outputs(study, out_dir / "reconstruction",
                                           reconstruction.run_reconstruction_ablation(seed))
    sections += [written["markdown"].replace("# Reconstruction study", "## Reconstruction study", 1)]
    sections += [f"![{p.stem}](reconstruction/{p.name})" for p in written["figures"].values()]

    results = targeting.run_targeting_study(show_progress=show_progress)
    figures = targeting.write_targeting(results, out_dir / "targeting")
    f11_ablation = ablation.run_figure11_ablation(show_progress=show_progress)
    t2_true = targeting.table2_records("fixed-true")
    sections += [targeting.targeting_markdown(results),
                 "Figure 11's bench under each ablation (`freewrist ablation figure11`):",
                 ablation.figure11_ablation_markdown(f11_ablation),
                 targeting_explanation(results, f11_ablation, t2_true)]
    sections += [f"![{p.stem}](targeting/{p.name})" for p in figures]

    closed = targeting.run_closed_loop_study(show_progress=show_progress)
    figures = targeting.write_closed_loop(closed, out_dir / "closed_loop")
    sections += [targeting.closed_loop_markdown(closed)]
    sections += [f"![{p.stem}](closed_loop/{p.name})" for p in figures]

    mc = monte_carlo.run_monte_carlo(patients=patients, seed=seed, show_progress=show_progress,
                                     laws=monte_carlo.LAWS, out_dir=out_dir / "monte_carlo")
    figures = monte_carlo.write_monte_carlo(mc, out_dir / "monte_carlo")
    mc_ablation = ablation.run_monte_carlo_ablation(patients, seed, ("broyden", DEFAULT_ESTIMATOR),
                                                    show_progress=show_progress)
    mc_ablation += ablation.run_monte_carlo_ablation(
        patients, seed, laws=("CLOSED_LOOP",), show_progress=show_progress,
        variants=[Variant(label, DEFAULT_ESTIMATOR, c) for label, c in ablation.MONTE_CARLO_EFFECTS[:3]]
        + [Variant("J = the true J at the centre (fixed)", "fixed-true")])
    sections += [monte_carlo.monte_carlo_markdown(mc)]
    sections += [f"![{p.stem}](monte_carlo/{p.name})" for p in figures]
    sections += [f"The Monte Carlo with one effect off at a time (`freewrist ablation monte-carlo --patients {patients}"
                 f" --seed {seed}`, and `--law closed` for the closed-loop rows):",
                 ablation.monte_carlo_ablation_markdown(mc_ablation), monte_carlo_explanation(mc, mc_ablation)]

    runs = {"vagina": mc}
    # their tables only: no 3-D figure of theirs is drawn
    runs["vagina_large"] = monte_carlo.run_monte_carlo(target_patients, target_seed, [DEFAULT_ESTIMATOR],
                                                       show_progress=show_progress, laws=monte_carlo.LAWS,
                                                       scene=False)
    runs["random"] = monte_carlo.run_monte_carlo(target_patients, target_seed, [DEFAULT_ESTIMATOR],
                                                 show_progress=show_progress, population="random",
                                                 laws=monte_carlo.LAWS, scene=False)
    sections += [targets_markdown(runs, results)]
    sections += [monte_carlo.monte_carlo_markdown(runs["random"])]

    figure11_all = {name: results["figure11"][name]["summary"]["all"] for name in results["figure11"]}
    for name in monte_carlo.ESTIMATORS:
        if name not in figure11_all:
            figure11_all[name] = targeting.summarize_moves(targeting.figure11_records(name))
    sections += [default_estimator_markdown(mc, figure11_all)]

    sections += [f"_Generated by `freewrist report` in {time.monotonic() - started:.0f} s (seed {seed})._"]
    report = out_dir / "REPORT.md"
    report.write_text("\n\n".join(sections) + "\n", encoding="utf-8")
    return report


# ------------------------------------------------------------------ explanations from the ablations

def _by_label(rows: list, estimator: str | None = None, law: str | None = None) -> dict:
    return {r["label"]: r for r in rows if (estimator is None or r["estimator"] == estimator)
            and (law is None or r.get("law", law) == law)}


def _as_rows(records) -> list:
    from dataclasses import asdict

    return [asdict(r) if not isinstance(r, dict) else r for r in records]


def _axial_miss_mm(moves, targets) -> float:
    """Mean |achieved - desired| along the probe (y_I) over the done moves to these targets."""
    import numpy as np

    rows = [m for m in moves if m["target"] in targets and m["outcome"] in targeting.DONE]
    return float(np.mean([abs(m["achieved_mm"][1] - m["desired_mm"][1]) for m in rows])) if rows else float("nan")


def targeting_explanation(results: dict, f11_ablation: list, t2_true_records: list) -> str:
    t2_true = targeting.summarize_moves(t2_true_records)
    f11, t2 = results["figure11"], results["table2"]
    b, f = f11["broyden"]["summary"]["all"], f11["fixed-rcm"]["summary"]["all"]
    rows = {r["label"]: r["summary"] for r in f11_ablation}
    shipped = rows["Broyden as shipped (the paper's row)"]["accuracy_percent"]

    def delta(label):
        return rows[label]["accuracy_percent"] - shipped

    bench_effects = ["Broyden, no FREE sweep before the moves", "Broyden, linear foam (no stiffening)",
                     "Broyden, no shaft friction"]
    memory = ["Broyden, alpha = 0.1 (a longer memory)", "Broyden, alpha = 0.05"]
    others = [r["label"] for r in f11_ablation if not r["label"].startswith("Broyden")]
    small = [label for label in bench_effects if abs(delta(label)) < 2.0]
    large = [label for label in bench_effects if abs(delta(label)) >= 2.0]
    best = max(rows, key=lambda label: rows[label]["accuracy_percent"])

    def quote(label):
        return f"{label.replace('Broyden, ', '')} {rows[label]['accuracy_percent']:.1f} % ({delta(label):+.1f} points)"

    beats = b["accuracy_percent"] > f["accuracy_percent"]
    lines = [
        "Why our figures differ from the paper's (each figure from the ablation table above):",
        f"- Broyden {'beats' if beats else 'does not beat'} the fixed RCM ({b['accuracy_percent']:.1f} % vs"
        f" {f['accuracy_percent']:.1f} %){', as in' if beats else ', unlike'} the paper"
        f" ({paper.FIGURE11_ACCURACY['broyden']} % vs {paper.FIGURE11_ACCURACY['fixed']} %). The bench"
        " (targeting_phantom) puts the foam 0.11 m from W, where the lateral J is about -1.19 (the reconstruction"
        " study's J table): the fixed RCM's -1.55 overestimates it, so the moves fall short, as the paper's did.",
        f"- Broyden's own shortfall against the paper's {paper.FIGURE11_ACCURACY['broyden']} %: turning off the"
        " effects once blamed for it " + ("changes little: " if small and not large else "gives: ")
        + "; ".join(quote(label) for label in bench_effects) + ". A longer memory instead: "
        + "; ".join(quote(label) for label in memory) + "; and on the same foam "
        + "; ".join(f"{label} {rows[label]['accuracy_percent']:.1f} %" for label in others)
        + f". The best of these runs is {best} ({rows[best]['accuracy_percent']:.1f} %)"
        + (": the shortfall is Broyden's short memory (alpha = 0.5: each sample moves J half-way to fit it), not"
           " the bench." if all(delta(m) > 2.0 for m in memory) and not large else "."),
    ]
    fixed_true = rows.get("fixed J = the true J at the centre")
    if fixed_true is not None:
        moves = next(r["moves"] for r in f11_ablation if r["label"] == "fixed J = the true J at the centre")
        axial = [_axial_miss_mm(_as_rows(t2_true_records), (1, 2, 3, 4)),
                 _axial_miss_mm(moves, (1, 2, 3, 4)), _axial_miss_mm(moves, (5, 6, 7, 8))]
        lines.append(
            f"- The full 3-D error exceeds the lateral one even with the true J at the centre ({fixed_true['error_3d_mm_mean']:.2f}"
            f" mm 3-D against {fixed_true['error_mm_mean']:.2f} mm lateral): the miss is along the probe, and it grows"
            f" {'faster than' if axial[1] > 2.2 * axial[0] else 'with'} the move: {axial[0]:.2f} mm for 10 mm moves, {axial[1]:.2f} mm for 20 mm, {axial[2]:.2f} mm"
            " for 28.3 mm (a J is the linearisation at the centre; pivoting the probe changes the tip's depth by a"
            " higher-order amount). An estimator that keeps updating during the move corrects part of it through J's"
            f" axial row (Kalman: {rows['Kalman on vec(J)']['error_3d_mm_mean']:.2f} mm). No run turns the"
            " higher-order term off yet: that needs an open loop with a rigid-probe rotation model. The paper"
            " scores the lateral displacement only.")
    ref = paper.TABLE2_10MM["fixed"]
    s08, salam = t2["fixed-0.8"]["summary"]["all"], t2["alam"]["summary"]["all"]
    J_bench = np.asarray(scenarios.load(targeting.SCENARIO).interaction_matrix())
    lateral = 0.5 * (J_bench[0, 0] + J_bench[2, 2])
    lines.append(
        f"- Table 2: the constant J = diag(-0.8, 1, -0.8) misses by {s08['error_mm_mean']:.2f} mm"
        f" ({100 - s08['accuracy_percent']:.0f} %; paper {ref[0]} mm, {ref[1]} %): it is"
        f" {100 * (1 - 0.8 / abs(lateral)):.0f} % short of this bench's lateral J ({lateral:.2f}); with J equal to the"
        " true J at the centre the same moves miss by"
        f" {_f(t2_true['error_mm_mean'])} mm (`freewrist targeting --estimator fixed-true`). ALAM:"
        f" {salam['error_mm_mean']:.2f} mm (paper {paper.TABLE2_10MM['alam'][0]} mm).")
    return "\n".join(lines)


def monte_carlo_explanation(mc: dict, mc_ablation: list) -> str:
    import numpy as np

    J = np.array([r["true_J"] for r in mc["records"]])
    lateral = np.concatenate([J[:, 0, 0], J[:, 2, 2]]) if len(J) else np.array([np.nan])
    lines = ["Reading the Monte Carlo (no paper reports this; each figure from the ablation table above):",
             f"- In the vagina scenario the cervix holds the tip: laterally the true J at the nominal pose is only"
             f" {lateral.min():.2f} to {lateral.max():.2f} over these patients, so W must travel"
             f" {1 / np.abs(lateral).max():.0f}-{1 / np.abs(lateral).min():.0f}x as far as the tip; some targets are"
             " not reachable at all (the true J's smallest singular value is below the refusal threshold, or the"
             " true W step exceeds its limit), and they are counted apart."]
    for name in dict.fromkeys(r["estimator"] for r in mc_ablation):
        rows = _by_label(mc_ablation, name, "OPEN_LOOP")
        if "as shipped" not in rows:
            continue
        s0 = rows["as shipped"]["summary"]
        effects = [label for label in rows if label != "as shipped"]
        rate = {label: rows[label]["summary"]["refusal_rate_reachable"] for label in rows}
        parts = "; ".join(f"{label}: {rows[label]['summary']['refused_reachable']}/{rows[label]['summary']['reachable']}"
                          f" ({100 * rate[label]:.0f} %)" for label in effects)
        causes = ", ".join(f"{k.replace('REJECTED_', '').lower()} {v}" for k, v in s0["refused_causes"].items())
        text = (f"- {name}, open loop: refuses {s0['refused_reachable']}/{s0['reachable']} reachable moves"
                f" ({100 * rate['as shipped']:.0f} %) as shipped (all refusals by cause: {causes or 'none'}). With one"
                f" effect off: {parts}.")
        if effects:
            closes = min(effects, key=lambda label: rate[label])
            if rate[closes] < rate["as shipped"]:
                text += (f" The effect whose removal lowers the refusals most: {closes}"
                         f" ({100 * (rate[closes] - rate['as shipped']):+.0f} points).")
            else:
                text += " No single effect's removal lowers them."
        lines.append(text)
    closed = _by_label(mc_ablation, DEFAULT_ESTIMATOR, "CLOSED_LOOP")
    if "as shipped" in closed:
        s0 = closed["as shipped"]["summary"]
        effects = "; ".join(f"{label}: {r['summary']['within_half_mm_reachable']}/{r['summary']['reachable']}"
                            f" ({100 * r['summary']['within_rate_reachable']:.0f} %)"
                            for label, r in closed.items() if label != "as shipped")
        truth = [r for r in mc_ablation if r["estimator"] == "fixed-true" and r["law"] == "CLOSED_LOOP"]
        if truth:
            st = truth[0]["summary"]
            effects += (f"; and with a fixed J equal to the true J at the centre (`{truth[0]['command']}`):"
                        f" {st['within_half_mm_reachable']}/{st['reachable']} ({100 * st['within_rate_reachable']:.0f} %),"
                        f" hold error p95 {st['hold_error_max_mm_p95']:.2f} mm")
        text = (f"- {DEFAULT_ESTIMATOR}, closed loop: within 0.5 mm of the base-frame target over the hold on"
                f" {s0['within_half_mm_reachable']}/{s0['reachable']} reachable targets"
                f" ({100 * s0['within_rate_reachable']:.0f} %) as shipped; with one effect off: {effects}.")
        gains = {label: r["summary"]["within_rate_reachable"] - s0["within_rate_reachable"]
                 for label, r in closed.items() if label != "as shipped"}
        if gains:
            label = max(gains, key=gains.get)
            text += (f" The effect that costs the closed loop most is the one whose removal helps most: {label}"
                     f" ({100 * gains[label]:+.0f} points).")
        if truth and truth[0]["summary"]["within_rate_reachable"] < TARGET_WITHIN_RATE + 0.03:
            text += (" Even the true J, fixed (it models no tissue motion: its closed loop is feedback alone),"
                     " holds the targets at most about as often as the target asks, with its hold errors at the"
                     " 0.5 mm edge: against breathing the feedback alone is short, whatever the J; the default"
                     " estimator feeds its estimate of the tissue's motion forward (`--no-feedforward` turns it"
                     " off).")
        lines.append(text)
    return "\n".join(lines)


# ------------------------------------------------------------------ targets and the default estimator

def _target_row(label, value_text, met, paper_text, command) -> str:
    return f"| {label} | {value_text} | {'met' if met else '**not met**'} | {paper_text} | `{command}` |"


def targets_markdown(runs: dict, results: dict) -> str:
    lines = [f"## The project's target figures (default estimator: {DEFAULT_ESTIMATOR})", "",
             "| target | measured | | paper | command |", "|---|---|---|---|---|"]
    names = {"vagina": "vagina", "vagina_large": "vagina", "random": "random population"}
    for key, mc in runs.items():
        if DEFAULT_ESTIMATOR not in mc["summary"]["OPEN_LOOP"]:
            continue
        who = f"{names[key]}, {mc['patients']} patients seed {mc['seed']}"
        so = mc["summary"]["OPEN_LOOP"][DEFAULT_ESTIMATOR]
        command = monte_carlo.command_line({**mc, "estimators": [DEFAULT_ESTIMATOR], "laws": ["OPEN_LOOP"]})
        rate = so["refusal_rate_reachable"]
        lines.append(_target_row(f"{who}: open loop, refused / reachable < {100 * TARGET_REFUSAL_RATE:.0f} %",
                                 f"{so['refused_reachable']}/{so['reachable']} ({100 * rate:.0f} %)",
                                 rate < TARGET_REFUSAL_RATE, "– (not reported)", command))
        if key != "random":
            lines.append(_target_row(f"{who}: open-loop median 3-D error < {TARGET_OPEN_MEDIAN_MM} mm, p95 <"
                                     f" {TARGET_OPEN_P95_MM} mm",
                                     f"{_f(so['error_3d_mm_median'])} / {_f(so['error_3d_mm_p95'])} mm (n = {so['done']})",
                                     so["error_3d_mm_median"] < TARGET_OPEN_MEDIAN_MM
                                     and so["error_3d_mm_p95"] < TARGET_OPEN_P95_MM, "–", command))
        sc = mc["summary"]["CLOSED_LOOP"][DEFAULT_ESTIMATOR]
        command = monte_carlo.command_line({**mc, "estimators": [DEFAULT_ESTIMATOR], "laws": ["CLOSED_LOOP"]})
        rate = sc["refusal_rate_reachable"]
        lines.append(_target_row(f"{who}: closed loop, refused / reachable < {100 * TARGET_REFUSAL_RATE:.0f} %",
                                 f"{sc['refused_reachable']}/{sc['reachable']} ({100 * rate:.0f} %)",
                                 rate < TARGET_REFUSAL_RATE, "–", command))
        lines.append(_target_row(f"{who}: closed loop within 0.5 mm of a base-frame target on >="
                                 f" {100 * TARGET_WITHIN_RATE:.0f} % of reachable targets",
                                 f"{sc['within_half_mm_reachable']}/{sc['reachable']}"
                                 f" ({100 * sc['within_rate_reachable']:.0f} %)",
                                 sc["within_rate_reachable"] >= TARGET_WITHIN_RATE, "zero final error (Sec. 4.3)",
                                 command))
    s = results["figure11"][DEFAULT_ESTIMATOR]["summary"]["all"]
    lines.append(_target_row(f"Figure 11's bench: accuracy >= {TARGET_FIGURE11_ACCURACY:.0f} % and mean 3-D error <"
                             f" {TARGET_FIGURE11_ERROR_3D_MM} mm",
                             f"{s['accuracy_percent']:.1f} %, {s['error_3d_mm_mean']:.2f} mm (n = {s['done']})",
                             s["accuracy_percent"] >= TARGET_FIGURE11_ACCURACY
                             and s["error_3d_mm_mean"] < TARGET_FIGURE11_ERROR_3D_MM,
                             f"{paper.FIGURE11_ACCURACY['broyden']} % (Broyden)",
                             f"freewrist targeting --estimator {DEFAULT_ESTIMATOR}"))
    return "\n".join(lines)


def default_estimator_markdown(mc: dict, figure11: dict) -> str:
    """The figures the default estimator is chosen on (every estimator of the Monte Carlo)."""
    so, sc = mc["summary"]["OPEN_LOOP"], mc["summary"].get("CLOSED_LOOP", {})
    lines = ["## Choice of the default estimator", "",
             f"The default of targeting and closed loop is the best estimator measured (`{DEFAULT_ESTIMATOR}`,"
             " targeting.DEFAULT_ESTIMATOR); a fixed J is calibrated for one anatomy (fixed-nominal is the"
             " vagina's average patient, 8x off on the bench), so the candidates are the online estimators."
             f" Figures: the Monte Carlo above (`{monte_carlo.command_line(mc)}`) and Figure 11's bench"
             " (`freewrist targeting --estimator NAME`).", "",
             "| estimator | MC open loop: refused / reachable | MC open: median / p95 3-D (mm) |"
             " MC closed loop: within 0.5 mm / reachable | Figure 11: done / moves | Figure 11 accuracy |"
             " Figure 11 mean 3-D (mm) |",
             "|---|---|---|---|---|---|---|"]
    for name in so:
        o, c, f = so[name], sc.get(name), figure11.get(name)
        closed = (f"{c['within_half_mm_reachable']}/{c['reachable']} ({100 * c['within_rate_reachable']:.0f} %)"
                  if c else "–")
        done_text = f"{f['done']}/{f['moves']}" if f else "–"
        lines.append(f"| {name} | {o['refused_reachable']}/{o['reachable']} ({100 * o['refusal_rate_reachable']:.0f} %)"
                     f" | {_f(o['error_3d_mm_median'])} / {_f(o['error_3d_mm_p95'])} | {closed} |"
                     f" {done_text} |"
                     f" {_f(f['accuracy_percent'], 1) if f else '–'} % | {_f(f['error_3d_mm_mean']) if f else '–'} |")
    online = [n for n in so if not n.startswith("fixed")]
    if online:
        def finite(x, worst):
            return x if x is not None and math.isfinite(x) else worst
        best_refusal = min(online, key=lambda n: finite(so[n]["refusal_rate_reachable"], math.inf))
        best_closed = max(online, key=lambda n: finite(sc[n]["within_rate_reachable"], -math.inf)) if sc else None
        best_f11 = max((n for n in online if n in figure11),
                       key=lambda n: finite(figure11[n]["accuracy_percent"], -math.inf))
        lines += ["", f"Among the online estimators: fewest refusals {best_refusal}; most closed-loop targets"
                      f" within 0.5 mm {best_closed}; best Figure 11 accuracy {best_f11}."
                  + ("" if DEFAULT_ESTIMATOR in {best_refusal, best_closed, best_f11} else
                     f" The default ({DEFAULT_ESTIMATOR}) is best on none of them: it must be changed.")]
    return "\n".join(lines)


def _command(args) -> int:
    report = run_report(Path(args.out), patients=args.patients, seed=args.seed, target_patients=args.target_patients)
    print(report.read_text(encoding="utf-8"))
    print(f"report written to {report}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="every study on the built-in defaults: one Markdown report with PNGs")
    p.add_argument("--out", default="out/report", help="output folder (default out/report)")
    p.add_argument("--patients", type=int_in(1, 100_000), default=12, help="Monte Carlo patients (default 12)")
    p.add_argument("--seed", type=seed_arg, default=1, help="seed of every study (default 1)")
    p.add_argument("--target-patients", type=int_in(1, 100_000), default=40,
                   help="patients of the target figures' larger populations (default 40, seed 0)")
    p.set_defaults(func=_command)
