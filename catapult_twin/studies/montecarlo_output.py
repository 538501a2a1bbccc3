"""What a Monte-Carlo study writes: the samples table (CSV, Parquet), summary.md and the JSON summary.

Every sample is one row: ``sample``, ``chunk``, the varied keys, then every BatchResult field
(whatever fields the model reports) and the study's ``speed_margin`` / ``outcome`` where the
model does not report them yet. The JSON is strict (NaN and inf become null).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from ..model import BatchResult
from .montecarlo import QUANTITIES, MonteCarlo, outcome_counts, probabilities, statistics, values


def columns(mc: MonteCarlo) -> dict[str, np.ndarray]:
    """Every column of the samples table, in order."""
    cols: dict[str, np.ndarray] = {"sample": np.arange(len(mc)), "chunk": mc.samples.chunk}
    for j, key in enumerate(mc.samples.keys):
        cols[key] = mc.samples.values[:, j]
    for f in fields(BatchResult):
        cols[f.name] = np.asarray(getattr(mc.result, f.name))
    cols.setdefault("speed_margin", mc.speed_margin)
    cols.setdefault("outcome", mc.outcome)
    return cols


def _cell(x) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "true" if x else "false"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return repr(float(x))
    return str(x)


def write_csv(mc: MonteCarlo, path: Path) -> Path:
    """samples.csv: a header row, then one row per sample (NaN as ``nan``)."""
    cols = columns(mc)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        data = list(cols.values())
        for i in range(len(mc)):
            w.writerow([_cell(c[i]) for c in data])
    return path


def write_parquet(mc: MonteCarlo, path: Path) -> Path | None:
    """samples.parquet when pyarrow is installed (None otherwise)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    table = pa.table({k: (v.astype(str) if v.dtype.kind in "UO" else v) for k, v in columns(mc).items()})
    pq.write_table(table, path)
    return path


def strict(obj: Any) -> Any:
    """``obj`` with NaN/inf floats as None and numpy scalars as Python ones (for allow_nan=False)."""
    if isinstance(obj, dict):
        return {str(k): strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def summary(mc: MonteCarlo, meta: dict[str, Any], sensitivity: dict[str, Any]) -> dict[str, Any]:
    """The study as one JSON-ready mapping (strict)."""
    s = mc.samples
    varies = meta.get("varies", ())
    out = {
        **{k: v for k, v in meta.items() if k != "varies"},
        "n": len(mc),
        "seed": s.seed,
        "chunk_size": s.chunk_size,
        "vary": [{"key": v.key, "dist": v.text.split("=", 1)[1], "unit": v.unit, "redrawn": s.redrawn[v.key]} for v in varies],
        "rejected_by_cross_checks": s.rejected,
        "limits": {"uav.min_launch_speed": mc.limits.min_launch_speed, "uav.max_accel_g": mc.limits.max_accel_g,
                   "uav.min_speed_margin": mc.limits.min_speed_margin},
        "runner": mc.runner,
        "elapsed_s": mc.elapsed,
        "statistics": {name: {"unit": unit, **statistics(values(mc, name))} for name, unit, _label in QUANTITIES},
        "probabilities": probabilities(mc),
        "outcomes": outcome_counts(mc),
        "sources": mc.sources,
        "sensitivity": sensitivity,
    }  # fmt: skip
    return strict(out)


def to_json(summary_: dict[str, Any]) -> str:
    """Strict JSON text (raises on NaN: ``strict`` removed them)."""
    return json.dumps(summary_, indent=2, allow_nan=False)


def _num(x) -> str:
    if x is None:
        return "—"
    if isinstance(x, int):
        return str(x)
    return f"{x:.4g}"


def _pct(p) -> str:
    return "—" if p is None else f"{100.0 * p:.3g} %"


def markdown(summary_: dict[str, Any], pngs: dict[str, str]) -> str:
    """summary.md: inputs, statistics, probabilities with intervals, sensitivity, figures."""
    lines = [f"# Monte-Carlo study: {summary_['n']} launches", ""]
    lines.append(f"- preset: `{summary_.get('preset', '?')}`, seed {summary_['seed']}, chunks of {summary_['chunk_size']}, "
                 f"run on {summary_['runner']} in {summary_['elapsed_s']:.1f} s")  # fmt: skip
    for k, v in (summary_.get("set") or {}).items():
        lines.append(f"- set `{k}` = {v}")
    for v in summary_["vary"]:
        lines.append(f"- vary `{v['key']}` ~ {v['dist']} ({v['unit']}), truncated to its range: {v['redrawn']} values redrawn")
    lines.append(f"- samples redrawn whole for failing the configuration's cross-checks: {summary_['rejected_by_cross_checks']}")
    lim = summary_["limits"]
    lines.append(f"- limits: uav.min_launch_speed {lim['uav.min_launch_speed']:g} m/s, uav.max_accel_g {lim['uav.max_accel_g']:g} g, "
                 f"uav.min_speed_margin {lim['uav.min_speed_margin']:g}")  # fmt: skip
    lines += ["", "## Statistics", "", "| quantity | unit | n | mean | std | 1 % | 5 % | 50 % | 95 % | 99 % |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, st in summary_["statistics"].items():
        cells = [name, st["unit"], str(st["n"])] + [_num(st[k]) for k in ("mean", "std", "p1", "p5", "p50", "p95", "p99")]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Probabilities (95 % Wilson intervals)", "", "| event | count | probability | 95 % interval | definition |", "|---|---:|---:|---|---|"]
    for name, pr in summary_["probabilities"].items():
        ci = "—" if pr["ci95"] is None else f"{_pct(pr['ci95'][0])} – {_pct(pr['ci95'][1])}"
        lines.append(f"| {name} | {_num(pr['k'])} / {pr['n']} | {_pct(pr['p'])} | {ci} | {pr['definition']} |")
    lines += ["", "Outcomes: " + ", ".join(f"{k} {v}" for k, v in summary_["outcomes"].items()), ""]
    for what, src in summary_["sources"].items():
        lines.append(f"- {what}: {src}")
    sens = summary_["sensitivity"]
    lines += ["", "## Sensitivity (Spearman rank correlation)", "", "| key | " + " | ".join(sens["spearman"]) + " |", "|---|" + "---:|" * len(sens["spearman"])]
    for v in summary_["vary"]:
        lines.append(f"| {v['key']} | " + " | ".join(_num(sens["spearman"][o][v["key"]]) for o in sens["spearman"]) + " |")
    sob = sens.get("sobol")
    if sob:
        lines += ["", f"## Sobol indices (SALib, {sob['runs']} runs, base {sob['n_base']})", ""]
        if sob.get("skipped"):
            lines.append(f"Not computed: {sob['skipped']}.")
        for out, idx in sob["indices"].items():
            if idx is None:
                lines.append(f"- {out}: not computed (some runs have no value)")
                continue
            lines += [f"### {out}", "", "| key | S1 | ± | ST | ± |", "|---|---:|---:|---:|---:|"]
            for k, s in idx.items():
                lines.append(f"| {k} | {s['S1']:.3f} | {s['S1_conf']:.3f} | {s['ST']:.3f} | {s['ST_conf']:.3f} |")
            lines.append("")
    lines.append("")
    for title, name in pngs.items():
        lines.append(f"![{title}]({name})")
    files = summary_.get("files")
    if files:
        lines += ["", "Files: " + ", ".join(f"`{f}`" for f in files.values())]
    return "\n".join(lines) + "\n"


__all__ = ["columns", "markdown", "strict", "summary", "to_json", "write_csv", "write_parquet"]
