"""Sweep plots: lines over one key, heat maps of launch speed and peak g over two."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .pyplot import pyplot
from .sweep import Sweep

#: The two quantities a sweep plot shows: (LaunchResult field, label with unit).
SHOWN = (("launch_speed", "launch speed, m/s"), ("peak_launch_accel_g", "peak UAV acceleration, g"))


def _title(sweep: Sweep) -> str:
    if sweep.target_speed is None:
        return "sweep"
    return f"sweep, charge pressure solved for {sweep.target_speed:g} m/s"


def plot_sweep(sweep: Sweep, path: str | Path, dpi: int = 100) -> Path:
    """PNG of the sweep: one key -> line plots; two keys -> heat maps (NaN cells blank).

    Shown: launch speed (or, with a target speed, the charge pressure solved for) and peak g.
    """
    plt = pyplot()
    path = Path(path)
    res = sweep.result
    quantities = [(getattr(res, f), label) for f, label in SHOWN]
    if sweep.charge_pressure_gauge is not None:
        # the launch speed is the target everywhere: show the pressure that achieves it instead
        quantities[0] = (sweep.charge_pressure_gauge / 1e6, "charge pressure, MPa (gauge)")
    fig, axes = plt.subplots(1, len(quantities), figsize=(5.2 * len(quantities), 4.2))
    if len(sweep.axes) == 1:
        x = sweep.axes[0]
        for ax, (values, label) in zip(axes, quantities, strict=True):
            ax.plot(x.values, values, "o-" if len(x.values) <= 40 else "-", label=label.split(",")[0])
            ax.set_xlabel(x.label)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    else:
        ax0, ax1 = sweep.axes
        for ax, (values, label) in zip(axes, quantities, strict=True):
            z = np.ma.masked_invalid(values.reshape(sweep.shape).T)  # rows: second key, columns: first key
            mesh = ax.pcolormesh(ax0.values, ax1.values, z, shading="nearest", cmap="viridis")
            fig.colorbar(mesh, ax=ax, label=label)
            ax.set_xlabel(ax0.label)
            ax.set_ylabel(ax1.label)
            ax.set_title(label.split(",")[0])
    fig.suptitle(_title(sweep), fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
