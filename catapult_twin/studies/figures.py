"""The paper's Figures 6-12 drawn from a ``reproduce.Study`` (units on every axis, legends)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .paper import (
    ELEVATIONS,
    GAPS,
    HEIGHT_RATIOS,
    HISTORY_SPAN,
    MASSES,
    PRESSURES,
    RATING,
    TARGET_SPEED,
    THRUST_RATIOS,
    VOLUMES,
    Study,
)
from .pyplot import pyplot

#: Line colours per UAV mass, kg.
COLOURS = {50.0: "tab:blue", 250.0: "tab:red"}
#: Figure size for two side-by-side panels, inches.
PAIR = (11.0, 4.2)


def _label(mass: float) -> str:
    return f"M = {mass:g} kg"


def _window(series: dict[str, np.ndarray], span: float = HISTORY_SPAN) -> slice:
    return slice(0, int(np.searchsorted(series["t"], span, side="right")))


def _mark_separation(ax, st: Study, mass: float) -> None:
    sep = st.cases[mass].run.separation
    if sep is not None:
        ax.axvline(sep.t, color=COLOURS[mass], ls=":", lw=1.0)


def _decorate(fig, axes, heading: str, **legend) -> None:
    """Every panel gridded, with its legend (``legend``: more legend options); the figure's ``heading``."""
    for ax in np.ravel(axes):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, **legend)
    fig.suptitle(heading, fontsize=11)


def _finish(fig, path: Path, dpi: int) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def fig6(st: Study, path: Path, dpi: int) -> Path:
    """Trolley and piston speed vs time, 50 and 250 kg at the designed pressure."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=PAIR, sharey=True)
    for ax, mass, tag in zip(axes, MASSES, "ab", strict=True):
        case = st.cases[mass]
        s = case.run.series
        w = _window(s)
        ax.plot(s["t"][w], s["v"][w], color="tab:blue", label="trolley v")
        ax.plot(s["t"][w], s["v_p"][w], color="tab:orange", label="piston v_p")
        _mark_separation(ax, st, mass)
        p = case.params.receiver.charge_pressure_gauge / 1e6
        ax.set_title(f"({tag}) M = {mass:g} kg, p = {p:.2f} MPa (gauge)")
        ax.set_xlabel("time after release, s")
    axes[0].set_ylabel("speed, m/s")
    title = f"Fig. 6 - trolley and piston speed, pressure designed for {TARGET_SPEED:g} m/s"
    _decorate(fig, axes, title, loc="lower left", title="dotted: separation", title_fontsize=8)
    return _finish(fig, path, dpi)


def fig7(st: Study, path: Path, dpi: int) -> Path:
    """Trolley and piston acceleration vs time."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=PAIR)
    for mass in MASSES:
        s = st.cases[mass].run.series
        w = _window(s)
        axes[0].plot(s["t"][w], s["a"][w], color=COLOURS[mass], label=_label(mass), lw=1.0)
        axes[1].plot(s["t"][w], s["a_p"][w], color=COLOURS[mass], label=_label(mass), lw=1.0)
        for ax in axes:
            _mark_separation(ax, st, mass)
    axes[0].set_title("(a) trolley acceleration")
    axes[0].set_ylabel("a, m/s²")
    axes[1].set_title("(b) piston acceleration")
    axes[1].set_ylabel("a_p, m/s²")
    for ax in axes:
        ax.set_xlabel("time after release, s")
    _decorate(fig, axes, "Fig. 7 - accelerations during launch and braking", title="dotted: separation", title_fontsize=8)
    return _finish(fig, path, dpi)


def fig8(st: Study, path: Path, dpi: int) -> Path:
    """Trolley travel and piston travel vs time and vs the cable angle."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=PAIR)
    for mass in MASSES:
        s = st.cases[mass].run.series
        w = _window(s)
        c = COLOURS[mass]
        axes[0].plot(s["t"][w], s["s"][w], color=c, label=f"trolley s, {_label(mass)}")
        axes[0].plot(s["t"][w], s["x_p"][w], color=c, ls="--", label=f"piston x_p, {_label(mass)}")
        axes[1].plot(np.degrees(s["beta"][w]), s["s"][w], color=c, label=f"trolley s, {_label(mass)}")
        axes[1].plot(np.degrees(s["beta"][w]), s["x_p"][w], color=c, ls="--", label=f"piston x_p, {_label(mass)}")
        sep = st.cases[mass].run.result.separation_travel
        brake = st.cases[mass].run.result.braking_distance
        axes[0].axhline(sep + brake, color=c, ls=":", lw=1.0)
    axes[0].set_title("(a) vs time (dotted: furthest trolley travel)")
    axes[0].set_xlabel("time after release, s")
    axes[1].set_title("(b) vs the cable angle (kinematics: both masses on one curve)")
    axes[1].set_xlabel("cable angle β, deg (< 0 past the pulley)")
    for ax in axes:
        ax.set_ylabel("travel, m")
    _decorate(fig, axes, "Fig. 8 - trolley and piston travel: launch, then self-braking past the pulley")
    return _finish(fig, path, dpi)


def fig9(st: Study, path: Path, dpi: int) -> Path:
    """Pressure vs time for gaps 0-1 mm; launch speed vs gap at fixed pressure; compensating pressure."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15.0, 4.2))
    cmap = plt.get_cmap("viridis")
    gaps = sorted(st.gap_history)
    for i, gap in enumerate(gaps):
        h = st.gap_history[gap]
        axes[0].plot(h["t"], h["p"] / 1e6, color=cmap(i / max(1, len(gaps) - 1)), label=f"gap {gap * 1e3:.2f} mm")
    p50 = st.cases[50.0].params.receiver.charge_pressure_gauge / 1e6
    axes[0].set_title(f"(a) gas pressure, M = 50 kg, {p50:.2f} MPa charge")
    axes[0].set_xlabel("time after release, s")
    axes[0].set_ylabel("pressure, MPa (absolute)")
    for mass in MASSES:
        p = st.cases[mass].params.receiver.charge_pressure_gauge / 1e6
        axes[1].plot(GAPS * 1e3, st.gap_speed[mass], "o-", color=COLOURS[mass], label=f"{_label(mass)}, {p:.2f} MPa")
        axes[2].plot(GAPS * 1e3, st.gap_pressure[mass] / 1e6, "o-", color=COLOURS[mass], label=_label(mass))
    axes[1].set_title("(b) launch speed at fixed charge pressure")
    axes[1].set_ylabel("launch speed, m/s")
    axes[2].axhline(RATING / 1e6, color="k", ls="--", lw=1.0, label="3.0 MPa rating")
    axes[2].set_title(f"(c) charge pressure for {TARGET_SPEED:g} m/s")
    axes[2].set_ylabel("charge pressure, MPa (gauge)")
    for ax in axes[1:]:
        ax.set_xlabel("radial piston gap δ, mm")
    _decorate(fig, axes, "Fig. 9 - air leakage through the piston gap")
    return _finish(fig, path, dpi)


def fig10(st: Study, path: Path, dpi: int) -> Path:
    """Launch speed vs elevation at fixed pressure; pressure needed vs elevation."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=PAIR)
    for mass in MASSES:
        p = st.cases[mass].params.receiver.charge_pressure_gauge / 1e6
        axes[0].plot(ELEVATIONS, st.elevation_speed[mass], "o-", color=COLOURS[mass], label=f"{_label(mass)}, {p:.2f} MPa")
        rel = 100.0 * (st.elevation_pressure[mass] / st.elevation_pressure[mass][0] - 1.0)
        axes[1].plot(ELEVATIONS, rel, "o-", color=COLOURS[mass], label=_label(mass))
    axes[1].fill_between([0.0, 30.0], [0.0, 6.0], [0.0, 9.0], color="0.85", label="paper: 2-3 % per 10°")
    axes[0].set_title("(a) launch speed at fixed charge pressure")
    axes[0].set_ylabel("launch speed, m/s")
    axes[1].set_title(f"(b) extra charge pressure for {TARGET_SPEED:g} m/s")
    axes[1].set_ylabel("pressure increase over level, %")
    for ax in axes:
        ax.set_xlabel("elevation φ, deg")
    _decorate(fig, axes, "Fig. 10 - launcher elevation")
    return _finish(fig, path, dpi)


def fig11(st: Study, path: Path, dpi: int) -> Path:
    """Launch speed and UAV acceleration vs engine power and vs charge pressure."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11.0, 7.5))
    for mass in MASSES:
        c = COLOURS[mass]
        axes[0, 0].plot(st.engine_power[mass] / 1e3, st.thrust_speed[mass], "o-", color=c, label=_label(mass))
        axes[1, 0].plot(st.engine_power[mass] / 1e3, st.thrust_accel_g[mass], "o-", color=c, label=_label(mass))
        axes[0, 1].plot(PRESSURES / 1e6, st.pressure_speed[mass], "o-", color=c, label=_label(mass))
        axes[1, 1].plot(PRESSURES / 1e6, st.pressure_accel_g[mass], "o-", color=c, label=_label(mass))
    axes[0, 0].set_title(f"(a) engine power (static thrust ratio k_T {THRUST_RATIOS[0]:g}-{THRUST_RATIOS[-1]:g})")
    axes[0, 1].set_title("(b) charge pressure (thrust k_T = 0.2)")
    axes[0, 1].axhline(TARGET_SPEED, color="k", ls=":", lw=1.0, label=f"{TARGET_SPEED:g} m/s")
    for ax in axes[:, 0]:
        ax.set_xlabel("engine power N, kW (eq. 19)")
    for ax in axes[:, 1]:
        ax.set_xlabel("charge pressure, MPa (gauge)")
    for ax in axes[0]:
        ax.set_ylabel("launch speed, m/s")
    for ax in axes[1]:
        ax.set_ylabel("peak UAV acceleration, g")
    _decorate(fig, axes, "Fig. 11 - engine power and charge pressure (other parameters at the designed case)")
    return _finish(fig, path, dpi)


def fig12(st: Study, path: Path, dpi: int) -> Path:
    """Launch speed vs receiver volume; peak piston acceleration vs H/d."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=PAIR)
    for mass in MASSES:
        p = st.cases[mass].params.receiver.charge_pressure_gauge / 1e6
        axes[0].plot(VOLUMES * 1e3, st.volume_speed[mass], "o-", color=COLOURS[mass], label=f"{_label(mass)}, {p:.2f} MPa")
        axes[1].plot(HEIGHT_RATIOS, st.height_piston_accel[mass], "o-", color=COLOURS[mass], label=f"{_label(mass)}, {p:.2f} MPa")
    axes[0].axvspan(30.0, 40.0, color="0.9", label="paper's optimum 30-40 L")
    axes[1].axvspan(2.0, 2.5, color="0.9", label="paper's limit 2-2.5")
    axes[0].set_title("(a) launch speed vs receiver volume")
    axes[0].set_xlabel("receiver volume V_r, L")
    axes[0].set_ylabel("launch speed, m/s")
    axes[1].set_title("(b) peak piston acceleration vs attachment height")
    axes[1].set_xlabel("H / d (attachment height over pulley diameter), -")
    axes[1].set_ylabel("peak piston acceleration |a_p|, m/s²")
    _decorate(fig, axes, "Fig. 12 - design parameters at fixed charge pressure")
    return _finish(fig, path, dpi)


#: File name -> drawing function, in the paper's order.
FIGURES = {
    "fig06_speed.png": fig6,
    "fig07_acceleration.png": fig7,
    "fig08_travel.png": fig8,
    "fig09_leakage.png": fig9,
    "fig10_elevation.png": fig10,
    "fig11_power_pressure.png": fig11,
    "fig12_volume_height.png": fig12,
}


def write_figures(st: Study, out: Path, dpi: int = 100) -> list[Path]:
    """Draw every figure into ``out``; return the paths in order."""
    return [draw(st, out / name, dpi) for name, draw in FIGURES.items()]
