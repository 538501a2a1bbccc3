"""Monte-Carlo figures (matplotlib, Agg): histograms of the summarised quantities, the sensitivity chart."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .montecarlo import QUANTITIES, MonteCarlo, values
from .pyplot import pyplot
from .sensitivity import OUTPUTS

DPI = 110


def histograms(mc: MonteCarlo, path: Path) -> Path:
    """histograms.png: one panel per quantity, with the safety limits drawn where they apply."""
    plt = pyplot()
    lim = mc.limits
    lines = {"launch_speed": (lim.min_launch_speed, "uav.min_launch_speed"),
             "speed_margin": (lim.min_speed_margin, "uav.min_speed_margin"),
             "peak_launch_accel_g": (lim.max_accel_g, "uav.max_accel_g")}  # fmt: skip
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    for ax, (name, unit, label) in zip(axes.ravel(), QUANTITIES, strict=False):
        x = values(mc, name)
        x = x[np.isfinite(x)]
        if x.size:
            ax.hist(x, bins=min(60, max(10, int(np.sqrt(x.size)))), color="tab:blue", alpha=0.8)
            ax.axvline(np.median(x), color="black", linewidth=1, label=f"median {np.median(x):.4g}")
        else:
            ax.text(0.5, 0.5, "no values", transform=ax.transAxes, ha="center")
        if name in lines:
            value, key = lines[name]
            ax.axvline(value, color="tab:red", linestyle="--", label=f"{key} = {value:g}")
        ax.set_xlabel(label if unit == "-" else f"{label}, {unit}")
        ax.set_ylabel("samples")
        ax.set_title(f"{label} ({x.size} of {len(mc)} finite)", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    # the last panel: how the runs ended
    ax = axes.ravel()[-1]
    names, counts = np.unique(mc.outcome, return_counts=True)
    ax.bar(names, counts, color="tab:gray")
    ax.set_title("outcome", fontsize=10)
    ax.set_ylabel("samples")
    ax.tick_params(axis="x", rotation=20)
    fig.suptitle(f"Monte-Carlo, {len(mc)} launches, seed {mc.samples.seed}", fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _bars(ax, keys, vals, title, errors=None) -> None:
    order = np.argsort([-abs(v) if v is not None else 0.0 for v in vals])
    ks = [keys[i] for i in order][::-1]
    vs = [0.0 if vals[i] is None else vals[i] for i in order][::-1]
    es = None if errors is None else [errors[i] for i in order][::-1]
    colors = ["tab:red" if v < 0 else "tab:blue" for v in vs]
    ax.barh(ks, vs, xerr=es, color=colors, alpha=0.85)
    ax.axvline(0.0, color="black", linewidth=0.8)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, axis="x")


def sensitivity_chart(mc: MonteCarlo, sens: dict[str, Any], path: Path) -> Path:
    """sensitivity.png: Spearman rho of each key with launch speed and peak g; Sobol S1/ST under it when asked."""
    plt = pyplot()
    keys = list(mc.samples.keys)
    sob = (sens.get("sobol") or {}).get("indices") or {}
    rows = 2 if any(sob.get(o) for o, _ in OUTPUTS) else 1
    fig, axes = plt.subplots(rows, len(OUTPUTS), figsize=(6.5 * len(OUTPUTS), 0.5 * len(keys) * rows + 2.5 * rows), squeeze=False)
    for j, (name, label) in enumerate(OUTPUTS):
        rho = [sens["spearman"][name][k] for k in keys]
        _bars(axes[0, j], keys, rho, f"{label}: Spearman rank correlation")
        axes[0, j].set_xlim(-1.05, 1.05)
        if rows == 2:
            idx = sob.get(name)
            ax = axes[1, j]
            if not idx:
                ax.text(0.5, 0.5, "Sobol indices not computed", transform=ax.transAxes, ha="center")
                continue
            y = np.arange(len(keys))
            s1 = [idx[k]["S1"] for k in keys]
            st = [idx[k]["ST"] for k in keys]
            ax.barh(y - 0.2, s1, 0.4, xerr=[idx[k]["S1_conf"] for k in keys], label="first order S1")
            ax.barh(y + 0.2, st, 0.4, xerr=[idx[k]["ST_conf"] for k in keys], label="total ST")
            ax.set_yticks(y, keys)
            ax.set_title(f"{label}: Sobol indices (95 % bootstrap)", fontsize=10)
            ax.grid(alpha=0.3, axis="x")
            ax.legend(fontsize=8)
    fig.suptitle("Which varied key moves the launch most", fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


__all__ = ["histograms", "sensitivity_chart"]
