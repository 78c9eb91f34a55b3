"""``freewrist ablation``: a study run again with one effect turned off, beside the run as shipped.

Every "why our figures differ" sentence of the report rests on such a run: the sentence names an
effect, the ablation turns it off, and the report quotes both figures. Each row of an ablation is
also a plain study command (printed with it), so any figure can be reproduced alone:

    freewrist ablation monte-carlo --patients 12 --seed 1 --estimator broyden --estimator kalman
    freewrist ablation figure11
    freewrist ablation reconstruction

- ``monte-carlo``: per estimator, the Monte Carlo as shipped and with breathing off, creep off,
  exact encoders, the refusal threshold at 0.02 (and, for Broyden, alpha = 0.02: a longer memory);
- ``figure11``: the paper's bench with Broyden as shipped, without the FREE sweep, with linear foam,
  without shaft friction, with longer memories (alpha = 0.1, 0.05), and with other models on the same
  bench (Kalman, the default estimator, a fixed J equal to the true J at the centre);
- ``reconstruction``: the paper's movements 1 and 2 as shipped, with exact encoders, and with the
  online estimators started from the true J (reconstruction.run_reconstruction_ablation).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from ..progress import Progress
from . import monte_carlo, reconstruction, targeting
from .conditions import BASELINE, Conditions
from ..cli_args import int_in, seed as seed_arg


@dataclass(frozen=True)
class Variant:
    """One run of an ablation: an estimator under conditions."""

    label: str
    estimator: str
    conditions: Conditions = BASELINE


MONTE_CARLO_EFFECTS = (
    ("as shipped", BASELINE),
    ("breathing off", Conditions(breathing=False)),
    ("creep off", Conditions(creep=False)),
    ("exact encoders", Conditions(quantize_encoders=False)),
    ("refusal threshold 0.02", Conditions(min_singular_value=0.02)),
)
# Effects that belong to one estimator (its own parameters).
MONTE_CARLO_ESTIMATOR_EFFECTS = {
    "broyden": (("alpha 0.02 (a longer memory)", Conditions(estimator_params=(("alpha", 0.02),))),),
}


def monte_carlo_variants(estimators) -> list[Variant]:
    variants = []
    for name in estimators:
        variants += [Variant(label, name, c) for label, c in MONTE_CARLO_EFFECTS]
        variants += [Variant(label, name, c) for label, c in MONTE_CARLO_ESTIMATOR_EFFECTS.get(name, ())]
    return variants


def figure11_variants() -> list[Variant]:
    variants = [
        Variant("Broyden as shipped (the paper's row)", "broyden"),
        Variant("Broyden, no FREE sweep before the moves", "broyden", Conditions(explore=False)),
        Variant("Broyden, linear foam (no stiffening)", "broyden", Conditions(stiffening=False)),
        Variant("Broyden, no shaft friction", "broyden", Conditions(friction=False)),
        Variant("Broyden, alpha = 0.1 (a longer memory)", "broyden", Conditions(estimator_params=(("alpha", 0.1),))),
        Variant("Broyden, alpha = 0.05", "broyden", Conditions(estimator_params=(("alpha", 0.05),))),
        Variant("Kalman on vec(J)", "kalman"),
        Variant("fixed J = the true J at the centre", "fixed-true"),
    ]
    if all(v.estimator != targeting.DEFAULT_ESTIMATOR or not v.conditions.is_baseline for v in variants):
        variants.append(Variant(f"default estimator ({targeting.DEFAULT_ESTIMATOR})", targeting.DEFAULT_ESTIMATOR))
    return variants


def _command(study: str, variant: Variant, extra: list[str]) -> str:
    return " ".join([f"freewrist {study}", *extra, "--estimator", variant.estimator, *variant.conditions.cli_flags()])


def run_monte_carlo_ablation(patients: int = 12, seed: int = 1, estimators=("broyden", targeting.DEFAULT_ESTIMATOR),
                             laws=("OPEN_LOOP",), population: str = "vagina", variants=None, workers=None,
                             show_progress: bool = True) -> list[dict]:
    """Each variant's Monte Carlo summary per law: a list of {label, estimator, conditions, law, summary,
    command} in the variants' order. The errors are the 3-D error at the end (open loop) or the maximum
    over the hold window (closed loop), over done moves."""
    variants = list(variants or monte_carlo_variants(dict.fromkeys(estimators)))
    out = []
    for variant in variants:
        mc = monte_carlo.run_monte_carlo(patients, seed, [variant.estimator], workers, show_progress, population,
                                         laws, variant.conditions, scene=False)  # its summaries only
        extra = [f"--patients {patients}", f"--seed {seed}"]
        if population != "vagina":
            extra.append(f"--population {population}")
        if len(mc["laws"]) == 2:
            extra.append("--law both")
        elif mc["laws"] == ["CLOSED_LOOP"]:
            extra.append("--law closed")
        for law in mc["laws"]:
            out.append({"label": variant.label, "estimator": variant.estimator,
                        "conditions": variant.conditions.as_dict(), "law": law,
                        "summary": mc["summary"][law][variant.estimator],
                        "command": _command("monte-carlo", variant, extra)})
    return out


def run_figure11_ablation(rounds: int = 3, variants=None, show_progress: bool = True) -> list[dict]:
    """Figure 11's protocol under each variant: {label, estimator, conditions, summary, moves, command}."""
    variants = list(variants or figure11_variants())
    out = []
    with Progress("figure 11 ablation", len(variants) * rounds * 8, enabled=show_progress) as bar:
        for variant in variants:
            records = targeting.figure11_records(variant.estimator, rounds, variant.conditions, bar)
            extra = [] if rounds == 3 else [f"--rounds {rounds}"]
            out.append({"label": variant.label, "estimator": variant.estimator,
                        "conditions": variant.conditions.as_dict(), "summary": targeting.summarize_moves(records),
                        "moves": [asdict(r) for r in records], "command": _command("targeting", variant, extra)})
    return out


def separator(header: str) -> str:
    """The Markdown separator row of a header row."""
    return "|" + "---|" * (header.count("|") - 1)


def _f(x, digits=2) -> str:
    import math
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def monte_carlo_ablation_markdown(rows: list[dict]) -> str:
    header = (f"| effect | estimator | law | {targeting.ACCOUNTING_HEADER} | median error (mm) | p95 error (mm) |"
              " within 0.5 mm / reachable | command |")
    lines = [header, separator(header)]
    for r in rows:
        s = r["summary"]
        within = (f"{s['within_half_mm_reachable']}/{s['reachable']}" if r["law"] == "CLOSED_LOOP" and s["reachable"]
                  else "–")
        error_key = "error_3d_mm" if r["law"] == "OPEN_LOOP" else "hold_error_max_mm"
        lines.append(f"| {r['label']} | {r['estimator']} | {r['law'].lower().replace('_', ' ')} |"
                     f" {targeting.accounting_cells(s)} | {_f(s[error_key + '_median'])} | {_f(s[error_key + '_p95'])} |"
                     f" {within} | `{r['command']}` |")
    return "\n".join(lines)


def figure11_ablation_markdown(rows: list[dict]) -> str:
    header = f"| variant | {targeting.ACCOUNTING_HEADER} | mean accuracy | mean 3-D error (mm) | command |"
    lines = [header, separator(header)]
    for r in rows:
        s = r["summary"]
        lines.append(f"| {r['label']} | {targeting.accounting_cells(s)} | {_f(s['accuracy_percent'], 1)} % |"
                     f" {_f(s['error_3d_mm_mean'])} | `{r['command']}` |")
    return "\n".join(lines)


def _run(args) -> int:
    if args.study == "monte-carlo":
        laws = {"open": ["OPEN_LOOP"], "closed": ["CLOSED_LOOP"], "both": list(monte_carlo.LAWS)}[args.law]
        estimators = args.estimator or ["broyden", targeting.DEFAULT_ESTIMATOR]
        rows = run_monte_carlo_ablation(args.patients, args.seed, estimators, laws, args.population,
                                        workers=args.workers)
        text = monte_carlo_ablation_markdown(rows)
    elif args.study == "figure11":
        rows = run_figure11_ablation(args.rounds)
        text = figure11_ablation_markdown(rows)
    else:
        rows = reconstruction.run_reconstruction_ablation(args.seed)
        text = reconstruction.ablation_markdown(rows)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"ablation_{args.study}.json").write_text(json.dumps(targeting._jsonable(rows), indent=2), encoding="utf-8")
    (out / f"ablation_{args.study}.md").write_text(text + "\n", encoding="utf-8")
    print(text)
    print(f"\nwritten to {out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("ablation", help="a study with each effect turned off, beside the run as shipped")
    p.add_argument("study", choices=("monte-carlo", "figure11", "reconstruction"))
    p.add_argument("--patients", type=int_in(1, 100_000), default=12, help="monte-carlo: patients (default 12)")
    p.add_argument("--seed", type=seed_arg, default=1,
                   help="monte-carlo: seed of the patients; reconstruction: of the movements (default 1)")
    p.add_argument("--estimator", action="append", choices=targeting.estimator_names(),
                   help=f"monte-carlo: estimator (repeatable; default broyden and {targeting.DEFAULT_ESTIMATOR})")
    p.add_argument("--law", choices=("open", "closed", "both"), default="open", help="monte-carlo: tip law")
    p.add_argument("--population", choices=monte_carlo.POPULATIONS, default="vagina")
    p.add_argument("--rounds", type=int_in(1, 1000), default=3, help="figure11: rounds of the square (default 3)")
    p.add_argument("--workers", type=int_in(1, 1024), help="monte-carlo: worker processes (default: every core)")
    p.add_argument("--out", default="out/ablation", help="output folder (default out/ablation)")
    p.set_defaults(func=_run)
