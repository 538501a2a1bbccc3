"""What a calibration writes: the summary (JSON, markdown), residual plots, a ROS params file."""

from __future__ import annotations

import datetime as _dt
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..model.config import SCHEMA, to_flat
from .calibrate import CHANNELS, SAMPLED, Fit
from .pyplot import pyplot

DPI = 110


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def summary(f: Fit) -> dict[str, Any]:
    """The fit as a JSON-ready mapping (NaN as None)."""
    return {
        "fitted": [
            {"name": u.name, "key": u.key, "log": None if u.log is None else f.logs[u.log].path.name, "unit": u.unit,
             "start": u.start, "value": _num(v), "stderr": _num(s), "ci95": [_num(lo), _num(hi)]}
            for u, v, s, (lo, hi) in zip(f.unknowns, f.value, f.stderr, f.interval, strict=True)
        ],
        "correlation": {"names": [u.name for u in f.unknowns], "matrix": [[_num(x) for x in row] for row in f.correlation]},
        "logs": [
            {"file": str(lg.path), "release_from": lg.release_source, "samples": {c: int(getattr(lg, c).t.size) for c in SAMPLED},
             "end_t_s": lg.end_t, "launch_speed": lg.launch_speed, "noise": f.noise[i], "rms": f.rms[i]}
            for i, lg in enumerate(f.logs)
        ],
        "chi2_reduced": f.chi2_reduced,
        "evaluations": f.evaluations,
        "status": f.status,
        "warnings": list(f.warnings),
    }  # fmt: skip


def _g(x: float | None) -> str:
    return "—" if x is None else f"{x:.6g}"


def markdown(s: dict[str, Any], pngs: list[str], params_file: str) -> str:
    """calibration.md: fitted values with intervals, correlations, RMS per channel, warnings."""
    lines = [f"# Calibration from {len(s['logs'])} launch log(s)", ""]
    for lg in s["logs"]:
        lines.append(f"- `{Path(lg['file']).name}`: {lg['samples']['position']} joint-state and {lg['samples']['pressure']} pressure "
                     f"samples over {lg['end_t_s']:.3f} s, launch speed {lg['launch_speed']:.4f} m/s, release from {lg['release_from']}")  # fmt: skip
    lines += ["", "## Fitted values (95 % intervals)", "", "| name | unit | start | fitted | ± 1 sigma | 95 % interval |", "|---|---|---:|---:|---:|---|"]
    for x in s["fitted"]:
        lo, hi = x["ci95"]
        lines.append(f"| {x['name']} | {x['unit']} | {_g(x['start'])} | {_g(x['value'])} | {_g(x['stderr'])} | [{_g(lo)}, {_g(hi)}] |")
    names = s["correlation"]["names"]
    lines += ["", "## Correlations", "", "| | " + " | ".join(f"({i + 1})" for i in range(len(names))) + " |", "|---|" + "---:|" * len(names)]
    for i, (name, row) in enumerate(zip(names, s["correlation"]["matrix"], strict=True)):
        lines.append(f"| ({i + 1}) {name} | " + " | ".join("—" if v is None else f"{v:+.3f}" for v in row) + " |")
    lines += ["", "## Residuals (model - measurement)", "", "| log | channel | noise used (1 sigma) | RMS |", "|---|---|---:|---:|"]
    for lg in s["logs"]:
        for c, unit in CHANNELS.items():
            lines.append(f"| {Path(lg['file']).name} | {c} | {_g(lg['noise'][c])} {unit} | {_g(lg['rms'][c])} {unit} |")
    lines += ["", f"Reduced chi-square {s['chi2_reduced']:.4g}; {s['evaluations']} model runs; {s['status']}", ""]
    if s["warnings"]:
        lines += ["## Warnings", ""] + [f"- {w}" for w in s["warnings"]] + [""]
    lines.append(f"Parameters for the node: `{params_file}` (`ros2 run catapult_twin sim --ros-args --params-file {params_file}`)")
    lines.append("")
    lines += [f"![residuals]({p})" for p in pngs]
    return "\n".join(lines) + "\n"


def residual_plot(f: Fit, i: int, path: Path) -> Path:
    """One log's measurement and fitted model (left) and residual (right), per sampled channel."""
    plt = pyplot()
    data, model, res = f.logs[i], f.model[i], f.residuals[i]
    scale = {"position": (1.0, "m"), "speed": (1.0, "m/s"), "pressure": (1e-6, "MPa")}
    fig, axes = plt.subplots(len(SAMPLED), 2, figsize=(13, 9), sharex="col")
    for row, channel in enumerate(SAMPLED):
        series = getattr(data, channel)
        k, unit = scale[channel]
        fitted = getattr(model, channel)
        n = fitted.size
        ax = axes[row, 0]
        ax.plot(series.t, series.y * k, ".", markersize=2, color="tab:gray", label="measured")
        ax.plot(series.t[:n], fitted * k, "-", linewidth=1, color="tab:blue", label="fitted model")
        ax.set_ylabel(f"{channel}, {unit}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax = axes[row, 1]
        ax.plot(series.t[:n], res[channel] * k, ".", markersize=2, color="tab:red")
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_ylabel(f"residual, {unit}")
        ax.set_title(f"RMS {f.rms[i][channel] * k:.3g} {unit} (noise used {f.noise[i][channel] * k:.3g})", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time since release, s")
    fig.suptitle(f"{data.path.name}: launch speed measured {data.launch_speed:.4f} m/s, model {model.launch_speed:.4f} m/s", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def params_yaml(f: Fit, sources: list[str]) -> str:
    """A ROS 2 params file for the node (config/catapult.params.yaml's layout): every physics key,
    the fitted ones replaced. A per-log key gets the mean over the logs, each log's value in a comment."""
    flat = to_flat(f.base)
    per_log: dict[str, list[float]] = {}
    for u, v in zip(f.unknowns, f.value, strict=True):
        if u.key is None:
            continue
        if u.log is None:
            flat[u.key] = float(v)
        else:
            per_log.setdefault(u.key, []).append(float(v))
    for key, vals in per_log.items():
        flat[key] = float(np.mean(vals))
    tree: dict[str, Any] = {}
    for key, value in flat.items():
        section, name = key.split(".")
        kind = SCHEMA[key].type
        tree.setdefault(section, {})[name] = kind(value) if kind in (int, float) else value
    head = [
        f"# Fitted by catapult-twin calibrate on {_dt.datetime.now(_dt.UTC).isoformat(timespec='seconds')} from:",
        *(f"#   {s}" for s in sources),
        "# fitted: " + ", ".join(sorted({u.key for u in f.unknowns if u.key is not None})),
    ]
    for key, vals in per_log.items():
        head.append(f"# {key}: mean of the logs' values " + ", ".join(f"{v:.6g}" for v in vals))
    head.append("# Use: ros2 run catapult_twin sim --ros-args --params-file THIS_FILE (keys: msg_docs/parameters.md)")
    body = yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False, default_flow_style=False)
    return "\n".join(head) + "\n" + body


__all__ = ["markdown", "params_yaml", "residual_plot", "summary"]
