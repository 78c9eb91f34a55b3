"""Summary tables and plots computed from a sweep's rows (rows.parquet), nothing else: the report and
an analyst's notebook read the same file.

Rows are grouped by estimator and by every parameter that takes more than one value in the sweep;
each group gets its record count, the counts of the study's count column (a move's outcome, a fault
case's ok) and the median and 95th percentile of each of the study's metrics over its finite values.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa

from . import studies
from .rows import TASK_COLUMNS, TIMING_COLUMNS
from .spec import NAMESPACES, SweepSpec


def parameter_columns(table: pa.Table) -> list:
    return [c for c in table.column_names if c.split(".", 1)[0] in NAMESPACES and "." in c]


def group_columns(table: pa.Table) -> list:
    """estimator (if any) and the parameter columns with more than one value."""
    columns = ["estimator"] if "estimator" in table.column_names and table.column("estimator").null_count < len(table) else []
    for c in parameter_columns(table):
        if len(set(map(_key, table.column(c).to_pylist()))) > 1:
            columns.append(c)
    return columns


def _key(v):
    return json.dumps(v, sort_keys=True) if isinstance(v, (list, dict)) else v


def _finite(values) -> np.ndarray:
    a = np.array([v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)], dtype=float)
    return a[np.isfinite(a)]


def summarize(study_name: str, table: pa.Table) -> dict:
    study = studies.STUDIES[study_name]
    status = table.column("task_status").to_pylist()
    task_ids = table.column("task_id").to_pylist()
    failed_tasks = sorted({t for t, s in zip(task_ids, status) if s == "failed"})
    ok_tasks = sorted({t for t, s in zip(task_ids, status) if s == "ok"})
    keys = group_columns(table)
    columns = {c: table.column(c).to_pylist() for c in keys}
    groups: dict = {}
    for i, s in enumerate(status):
        if s != "ok":
            continue
        groups.setdefault(tuple(_key(columns[c][i]) for c in keys), []).append(i)
    metrics = [m for m in study.metrics if m in table.column_names]
    metric_values = {m: table.column(m).to_pylist() for m in metrics}
    counts = table.column(study.count_column).to_pylist() if study.count_column in table.column_names else None
    # The closed loop's score (targeting.summarize_moves): within 0.5 mm among its reachable moves.
    scored = {"law", "reachable", "within_half_mm"} <= set(table.column_names)
    law, reachable, within = ((table.column(c).to_pylist() for c in ("law", "reachable", "within_half_mm"))
                              if scored else ([], [], []))
    out = []
    for key, idx in sorted(groups.items(), key=lambda kv: tuple(map(str, kv[0]))):
        entry = {"group": dict(zip(keys, key)), "records": len(idx)}
        if counts is not None:
            tally: dict = {}
            for i in idx:
                tally[str(counts[i])] = tally.get(str(counts[i]), 0) + 1
            entry["counts"] = dict(sorted(tally.items()))
        closed_reachable = [i for i in idx if scored and law[i] == "CLOSED_LOOP" and reachable[i] is True]
        if closed_reachable:
            entry["within_half_mm_reachable"] = [sum(within[i] is True for i in closed_reachable),
                                                 len(closed_reachable)]
        for m in metrics:
            a = _finite(metric_values[m][i] for i in idx)
            entry[m] = {"n": int(a.size), "median": float(np.median(a)) if a.size else math.nan,
                        "p95": float(np.percentile(a, 95)) if a.size else math.nan}
        out.append(entry)
    return {"study": study_name, "group_by": keys, "metrics": metrics, "count_column": study.count_column,
            "tasks_ok": len(ok_tasks), "tasks_failed": len(failed_tasks), "groups": out}


def summary_markdown(spec_name: str, summary: dict, failures: list | None = None) -> str:
    keys, metrics = summary["group_by"], summary["metrics"]
    lines = [f"## Sweep {spec_name} ({summary['study']}): {summary['tasks_ok']} tasks done,"
             f" {summary['tasks_failed']} failed", ""]
    scored = any("within_half_mm_reachable" in g for g in summary["groups"])
    header = [*(keys or ["all"]), "records", summary["count_column"] + "s",
              *(["closed loop: within 0.5 mm / reachable"] if scored else []),
              *[f"{m} median / p95" for m in metrics]]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for g in summary["groups"]:
        cells = [str(g["group"][k]) for k in keys] or ["all"]
        cells.append(str(g["records"]))
        cells.append(", ".join(f"{k} {v}" for k, v in g.get("counts", {}).items()))
        if scored:
            n_within, n = g.get("within_half_mm_reachable", (0, 0))
            cells.append(f"{n_within}/{n} ({100 * n_within / n:.0f} %)" if n else "–")
        cells += [f"{g[m]['median']:.3g} / {g[m]['p95']:.3g}" if g[m]["n"] else "–" for m in metrics]
        lines.append("| " + " | ".join(cells) + " |")
    if failures:
        lines += ["", f"Failed tasks ({len(failures)}):", ""]
        for task_id, error_type, message in failures[:50]:
            first = (message or "").splitlines()[0] if message else ""
            lines.append(f"- {task_id}: {error_type}: {first}")
        if len(failures) > 50:
            lines.append(f"- ... and {len(failures) - 50} more (rows with task_status = failed)")
    return "\n".join(lines)


def plot_summary(summary: dict, table: pa.Table, path=None, ax=None):
    """A box plot (whiskers p5-p95) of the first metric per group, on ax or a new
    Figure, saved to path when given; returns the Figure, or None if there is
    nothing to plot (freewrist.plotting: no pyplot, no backend switch)."""
    if not summary["metrics"] or not summary["groups"]:
        return None
    from .. import plotting

    metric, keys = summary["metrics"][0], summary["group_by"]
    values = table.column(metric).to_pylist()
    status = table.column("task_status").to_pylist()
    columns = {c: [_key(v) for v in table.column(c).to_pylist()] for c in keys}
    data, labels = [], []
    for g in summary["groups"]:
        key = tuple(g["group"][k] for k in keys)
        idx = [i for i in range(len(status)) if status[i] == "ok" and tuple(columns[c][i] for c in keys) == key]
        a = _finite(values[i] for i in idx)
        data.append(a if a.size else np.array([np.nan]))
        labels.append("\n".join(f"{k.split('.')[-1]}={g['group'][k]}" if k != "estimator" else str(g["group"][k])
                                for k in keys) or "all")
    fig, ax = plotting.axes_figure(ax, (max(6.0, 0.9 * len(data) + 2), 4.5))
    ax.boxplot(data, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(data) + 1))
    ax.set_xticklabels(labels, fontsize=7)
    finite = [d[np.isfinite(d)] for d in data if np.isfinite(d).any()]
    if finite and all(d.min() > 0 for d in finite):
        ax.set_yscale("log")
    ax.set_ylabel(f"{metric} (whiskers p5-p95)")
    ax.set_title(f"{summary['study']}: {metric} per group ({summary['tasks_ok']} tasks)")
    fig.tight_layout()
    return plotting.save(fig, path)


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    return v


def write_summary(spec: SweepSpec, table: pa.Table, out_dir) -> dict:
    out_dir = Path(out_dir)
    summary = summarize(spec.study, table)
    status = table.column("task_status").to_pylist()
    failures = [(t, e, m) for t, s, e, m in zip(table.column("task_id").to_pylist(), status,
                                                  table.column("task_error_type").to_pylist(),
                                                  table.column("task_error").to_pylist()) if s == "failed"]
    summary["failures"] = [{"task_id": t, "error_type": e, "error": m} for t, e, m in failures]
    (out_dir / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n", encoding="utf-8")
    markdown = summary_markdown(spec.name, summary, failures)
    (out_dir / "summary.md").write_text(markdown + "\n", encoding="utf-8")
    from ..plotting import PlottingUnavailable

    try:
        plot_summary(summary, table, out_dir / "summary.png")
    except PlottingUnavailable as error:
        print(f"freewrist sweep: summary.png not drawn: {error}", file=sys.stderr)
    return {"summary": summary, "markdown": markdown}


__all__ = ["summarize", "summary_markdown", "plot_summary", "write_summary", "TASK_COLUMNS", "TIMING_COLUMNS"]
