"""Launch reports: a figure and a markdown summary of one launch log, a table of a directory.

The figure (matplotlib, Agg) is built from the full-rate physics channel: trolley and
piston position and speed, gas pressure and temperature, trolley / UAV / piston
acceleration, cable angle, with separation and settling marked on every panel and the
braking distance on the position panel; below them the stroke (release to separation +
0.1 s) on its own time axis, which the full record would squeeze into a few per cent.
The summary and the table come from the ``catapult_twin`` metadata record (parameters,
LaunchResult); a file without the closing record (salvaged after a crash, or still a
``.part``) takes the launch speed and LaunchResult from its logged ``launch_speed`` and
``launch_report`` messages. A directory's table lists unfinished ``.part`` files too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..log import files as log_files
from ..log import logged, physics_channel
from ..log.reader import BadLogFileError, LaunchLogFile, read, read_unfinished
from ..model.results import RESULT_FIELDS, UNITS

#: Figure size (inches) and resolution (dots per inch): 1800 x 1950 px.
FIGSIZE = (12.0, 13.0)
DPI = 150
#: The stroke panel runs from release to separation + this, s.
STROKE_AFTER_SEPARATION = 0.1
#: tqdm shows a bar only for work that takes longer than this, s.
PROGRESS_DELAY = 1.0


@dataclass
class Launch:
    """One launch log, decoded for the report."""

    path: Path
    meta: dict[str, str]  #: the last ``catapult_twin`` record (or the ``catapult_twin/arm`` one)
    series: dict[str, np.ndarray] = field(default_factory=dict)  #: physics fields (+ "phase") by name, SI
    #: ``result.<field>`` from a logged launch_report, ``separation.v`` from a logged launch_speed:
    #: for a file without the closing record (salvaged, unfinished)
    logged: dict[str, str] = field(default_factory=dict)
    unfinished: bool = False  #: read from a ``.part`` (no summary): what it held up to its end

    def value(self, key: str) -> float:
        """A numeric value from the metadata, else from the logged messages (NaN if neither has it)."""
        for source in (self.meta, self.logged):
            try:
                return float(source[key])
            except (KeyError, ValueError):
                continue
        return math.nan

    @property
    def settle_time(self) -> float:
        """Settling instant after release, s (LaunchResult, else the first settled sample; NaN if none)."""
        t = self.value("result.separation_time") + self.value("result.settle_time")
        if math.isnan(t) and self.series:
            settled = np.nonzero(self.series["phase"] == physics_channel.PHASES["settled"])[0]
            if settled.size:
                t = float(self.series["t"][settled[0]])
        return t

    @property
    def separation_time(self) -> float:
        """Separation instant after release, s (metadata, else the first free sample; NaN if none)."""
        t = self.value("separation.t")
        if math.isnan(t) and self.series:
            free = np.nonzero(self.series["phase"] != physics_channel.PHASES["attached"])[0]
            if free.size:
                t = float(self.series["t"][free[0]])
        return t


def load(path: str | Path, with_series: bool = True, progress: bool = True) -> Launch:
    """Read a launch file (BadLogFileError for a bad one)."""
    log = read(path, with_messages=with_series)
    meta = log.latest_metadata("catapult_twin") or log.latest_metadata("catapult_twin/arm")
    # a record the salvage wrote (the recording wrote none) takes its end from the logged messages:
    # the report names them as the source
    salvage_written = meta.get("end_reason") == "salvaged" and "end_reason_recorded" not in meta
    logged = {}
    if salvage_written or ("result.launch_speed" not in meta and "separation.v" not in meta):  # no closing record
        if not with_series:
            log = read(path)  # the messages hold what the metadata lacks
        logged = logged_values(log)
        meta = {k: v for k, v in meta.items() if k not in logged}
    launch = Launch(Path(path), meta)
    launch.logged = logged
    if with_series:
        launch.series = _physics(log, progress)
    return launch


def load_unfinished(path: str | Path) -> Launch:
    """What a ``.part`` holds (its arm record and logged values; no physics series)."""
    log = read_unfinished(path)
    launch = Launch(Path(path), log.latest_metadata("catapult_twin/arm"), unfinished=True)
    launch.logged = logged_values(log)
    return launch


def logged_values(log: LaunchLogFile) -> dict[str, str]:
    """``separation.v`` from the last logged ``~/launch_speed`` and ``result.<field>`` from the last
    ``~/launch_report`` (the node's topics; msg_docs/topics.md), for files without a closing record."""
    return logged.logged_values(log.channels, log.messages)


def _physics(log: LaunchLogFile, progress: bool) -> dict[str, np.ndarray]:
    ids = {c.id for c in log.channels.values() if c.type_name == physics_channel.TYPE_NAME}
    if not ids:
        raise BadLogFileError(f"{log.path}: no {physics_channel.TYPE_NAME} channel (not a catapult_twin launch log)")
    messages = [m for m in log.messages if m[2] in ids]
    rows, phases = [], []
    for _log_time, _pub, _cid, data in _progress(messages, "decoding", progress):
        _stamp, _frame, values, phase = physics_channel.decode(data)
        rows.append(values)
        phases.append(phase)
    table = np.array(rows, dtype=float).reshape(-1, len(physics_channel.FIELDS))
    series = {name: table[:, i] for i, (name, _u, _d) in enumerate(physics_channel.FIELDS)}
    series["phase"] = np.array(phases, dtype=int)
    return series


def _progress(items, what: str, enabled: bool):
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=what, unit="msg" if what == "decoding" else "file", delay=PROGRESS_DELAY, leave=False)


def uav_acceleration(series: dict[str, np.ndarray]) -> np.ndarray:
    """The UAV's acceleration, m/s^2: the trolley's while attached, its own (thrust - drag) after."""
    attached = series["phase"] == physics_channel.PHASES["attached"]
    return np.where(attached, series["a"], series["uav_accel"])


def braking(launch: Launch) -> tuple[float, float]:
    """(travel at separation, braking distance), m: the LaunchResult's, else from the physics series."""
    s_sep, dist = launch.value("result.separation_travel"), launch.value("result.braking_distance")
    series, t_sep = launch.series, launch.separation_time
    if (math.isnan(s_sep) or math.isnan(dist)) and series and not math.isnan(t_sep):
        after = series["t"] >= t_sep
        if after.any():
            s_sep = float(np.interp(t_sep, series["t"], series["s"]))
            dist = float(series["s"][after].max()) - s_sep
    return s_sep, dist


def stroke_window(launch: Launch) -> tuple[float, float]:
    """Time range of the stroke panel, s after release: release to separation + STROKE_AFTER_SEPARATION
    (the whole record when the UAV never separated)."""
    t = launch.series["t"]
    t_sep = launch.separation_time
    if math.isnan(t_sep):
        return float(t[0]), float(t[-1])
    return 0.0, t_sep + STROKE_AFTER_SEPARATION


def build_figure(launch: Launch):
    """The launch figure (a matplotlib Figure; the caller closes it)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    s = launch.series
    if not s or len(s["t"]) == 0:
        raise BadLogFileError(f"{launch.path}: the physics channel is empty")
    t = s["t"]
    t_sep, t_settle = launch.separation_time, launch.settle_time
    fig = plt.figure(figsize=FIGSIZE, constrained_layout=True)
    grid = fig.add_gridspec(4, 2, height_ratios=(1.0, 1.0, 1.0, 1.15))
    ax = [fig.add_subplot(grid[0, 0])]
    ax += [fig.add_subplot(grid[i // 2, i % 2], sharex=ax[0]) for i in range(1, 6)]
    stroke = fig.add_subplot(grid[3, :])

    ax[0].plot(t, s["s"], label="trolley travel s")
    ax[0].plot(t, s["x_p"], label="piston travel $x_p$")
    ax[0].set_ylabel("position, m")
    ax[0].set_title("Position")
    s_sep, dist = braking(launch)
    if not (math.isnan(s_sep) or math.isnan(dist)):
        # from the travel at separation to the farthest travel, drawn a little after the peak
        t_far = float(t[np.argmax(s["s"])])
        t_mark = min(t_far + 0.08 * (t[-1] - t[0]), float(t[-1]))
        ax[0].hlines([s_sep, s_sep + dist], t_sep, t_mark, colors="tab:purple", linestyles="--", linewidth=1.0)
        ax[0].annotate("", xy=(t_mark, s_sep + dist), xytext=(t_mark, s_sep), arrowprops={"arrowstyle": "<->", "color": "tab:purple", "lw": 1.5})
        ax[0].text(t_mark, s_sep + dist / 2, f"  {dist:.3f} m", color="tab:purple", va="center", fontsize=9)
        ax[0].plot([], [], color="tab:purple", linestyle="--", label=f"braking distance {dist:.3f} m")

    ax[1].plot(t, s["v"], label="trolley speed v")
    ax[1].plot(t, s["v_p"], label="piston speed $v_p$")
    ax[1].set_ylabel("speed, m/s")
    ax[1].set_title("Speed")

    ax[2].plot(t, s["p"] / 1e6, color="tab:red", label="gas pressure (absolute)")
    ax[2].set_ylabel("pressure, MPa (absolute)", color="tab:red")
    ax[2].set_title("Gas")
    temp_ax = ax[2].twinx()
    temp_ax.plot(t, s["temperature"], color="tab:blue", linestyle="--", label="gas temperature")
    temp_ax.set_ylabel("temperature, K", color="tab:blue")

    ax[3].plot(t, np.degrees(s["beta"]), color="tab:brown", label="cable angle β from vertical")
    ax[3].set_ylabel("cable angle, deg")
    ax[3].set_title("Cable angle")

    ax[4].plot(t, s["a"], label="trolley a")
    ax[4].plot(t, uav_acceleration(s), label="UAV", linestyle="--")
    ax[4].set_ylabel("acceleration, m/s²")
    ax[4].set_title("Trolley and UAV acceleration")

    ax[5].plot(t, s["a_p"], color="tab:green", label="piston $a_p$")
    ax[5].set_ylabel("acceleration, m/s²")
    ax[5].set_title("Piston acceleration")

    for a in ax:
        a.grid(True, alpha=0.3)
        if not math.isnan(t_sep):
            a.axvline(t_sep, color="black", linestyle=":", linewidth=1.2, label=f"separation, t = {t_sep:.3f} s")
        if not math.isnan(t_settle):
            a.axvline(t_settle, color="tab:gray", linestyle="-.", linewidth=1.2, label=f"settled, t = {t_settle:.3f} s")
        handles, labels = a.get_legend_handles_labels()
        if a is ax[2]:  # the temperature lives on the twin axis
            more = temp_ax.get_legend_handles_labels()
            handles, labels = handles + more[0], labels + more[1]
        a.legend(handles, labels, loc="best", fontsize=8)
    for a in ax[4:]:
        a.set_xlabel("time since release, s")

    # The stroke on its own axis: on the full record's it is a few per cent of the width.
    lo, hi = stroke_window(launch)
    window = (t >= lo) & (t <= hi)
    stroke.plot(t[window], s["v"][window], label="trolley speed v")
    stroke.plot(t[window], s["v_p"][window], label="piston speed $v_p$")
    stroke.set_ylabel("speed, m/s")
    g_ax = stroke.twinx()
    g_ax.plot(t[window], uav_acceleration(s)[window] / 9.80665, color="tab:red", linestyle="--", linewidth=1.0, label="UAV acceleration")
    g_ax.set_ylabel("UAV acceleration, g", color="tab:red")
    if not math.isnan(t_sep):
        stroke.axvline(t_sep, color="black", linestyle=":", linewidth=1.2, label=f"separation, t = {t_sep:.3f} s")
        speed = launch.value("result.launch_speed")
        speed = launch.value("separation.v") if math.isnan(speed) else speed
        if not math.isnan(speed):
            stroke.plot([t_sep], [speed], "o", color="black", label=f"launch speed {speed:.2f} m/s")
    stroke.set_xlim(lo, hi)
    stroke.grid(True, alpha=0.3)
    title = "Stroke: release to separation + 0.1 s" if not math.isnan(t_sep) else "Stroke (no separation: the whole record)"
    stroke.set_title(title)
    stroke.set_xlabel("time since release, s")
    handles, labels = stroke.get_legend_handles_labels()
    more = g_ax.get_legend_handles_labels()
    stroke.legend(handles + more[0], labels + more[1], loc="lower center", fontsize=8)  # "best" ignores the twin axis's curve

    speed = launch.value("result.launch_speed")
    if math.isnan(speed):
        speed = launch.value("separation.v")
    title = f"{launch.path.name}"
    if not math.isnan(speed):
        title += f" — launch speed {speed:.2f} m/s at t = {t_sep:.3f} s"
    mass = launch.value("param.uav.mass")
    charge = launch.value("param.receiver.charge_pressure_gauge")
    if not math.isnan(mass):
        title += f"\nUAV {mass:g} kg, charge {charge / 1e6:.3g} MPa gauge, end: {launch.meta.get('end_reason', '?')}"
    fig.suptitle(title)
    return fig


def figure(launch: Launch, out_png: Path) -> Path:
    """Write the launch figure as a PNG; returns its path."""
    from matplotlib import pyplot as plt

    fig = build_figure(launch)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=DPI)
    plt.close(fig)
    return out_png


def _num(value: float, unit: str) -> str:
    if math.isnan(value):
        return "—"
    if unit == "Pa":
        return f"{value:,.0f}"
    return f"{value:.6g}"


def summary(launch: Launch, png_name: str | None = None) -> str:
    """Markdown summary: what was launched, how it ended, the LaunchResult with units."""
    m = launch.meta
    lines = [f"# Launch {m.get('file_counter', '?')}: {launch.path.name}", ""]
    lines += [
        f"- node: `{m.get('node', '?')}`, armed {m.get('arm_utc', '?')}, catapult_twin {m.get('package_version', '?')}",
        f"- end: **{m.get('end_reason', 'unknown (file written by an interrupted node)')}**",
        f"- UAV mass {_num(launch.value('param.uav.mass'), 'kg')} kg, charge pressure "
        f"{_num(launch.value('param.receiver.charge_pressure_gauge'), 'Pa')} Pa gauge, "
        f"elevation {_num(launch.value('param.launcher.elevation_deg'), 'deg')} deg",
    ]
    if m.get("faults"):
        lines.append(f"- faults: {m['faults']}")
    speed, source = launch_speed(launch)
    if not math.isnan(speed):
        lines.append(f"- launch speed: **{speed:.6g} m/s** ({source})")
    outcome = m.get("result.outcome") or launch.logged.get("result.outcome")
    margin, lift_off = launch.value("result.speed_margin"), launch.value("result.lift_off_speed")
    if outcome or not math.isnan(margin):  # will it fly: how the run ended, and the margin over lift-off
        lines.append(
            f"- outcome: **{outcome or '—'}**, speed margin {_num(margin, '-')} "
            f"(launch speed over the lift-off speed {_num(lift_off, 'm/s')} m/s)"
        )
    if any(k.startswith("result.") for k in launch.logged):
        lines.append("- LaunchResult: from the logged `launch_report` message (the file has no closing record)")
    if launch.series:
        lines.append(f"- physics samples: {len(launch.series['t'])} over {launch.series['t'][-1]:.3f} s")
    lines += ["", "| LaunchResult | value | unit |", "|---|---:|---|"]
    for name in RESULT_FIELDS:
        unit = UNITS.get(name, "")
        if name == "outcome":  # text, not a number (absent from files written before it existed)
            lines.append(f"| {name} | {outcome or '—'} | |")
        else:
            lines.append(f"| {name} | {_num(launch.value(f'result.{name}'), unit)} | {unit} |")
    if png_name:
        lines += ["", f"![launch]({png_name})"]
    return "\n".join(lines) + "\n"


def report_file(path: str | Path, out_dir: str | Path, progress: bool = True) -> tuple[Path, Path, str]:
    """Figure and summary of one launch into ``out_dir``: (png, md, markdown text).

    A progress bar (stderr) over read, plot and save appears when it takes longer than a second.
    """
    from tqdm import tqdm

    out = Path(out_dir)
    stem = Path(path).name.removesuffix(".mcap")
    with tqdm(total=3, desc="report", unit="step", delay=PROGRESS_DELAY, leave=False, disable=not progress) as bar:
        bar.set_postfix_str("reading")
        launch = load(path, progress=False)
        bar.update()
        bar.set_postfix_str("plotting")
        png = figure(launch, out / f"{stem}.png")
        bar.update()
        text = summary(launch, png.name)
        md = out / f"{stem}.md"
        md.write_text(text, encoding="utf-8")
        bar.update()
    return png, md, text


def launch_speed(launch: Launch) -> tuple[float, str]:
    """(launch speed in m/s, where it comes from); NaN if the file does not have it."""
    for key, source in (
        ("result.launch_speed", "LaunchResult"),
        ("separation.v", "separation event"),
    ):
        if key in launch.meta and not math.isnan(launch.value(key)):
            return launch.value(key), source
    if "result.launch_speed" in launch.logged:
        return launch.value("result.launch_speed"), "logged launch_report message"
    if "separation.v" in launch.logged:
        return launch.value("separation.v"), "logged launch_speed message"
    return math.nan, ""


#: Columns of the directory table: (header, metadata key, unit for the number format).
TABLE_COLUMNS = (
    ("UAV mass, kg", "param.uav.mass", "kg"),
    ("charge, Pa gauge", "param.receiver.charge_pressure_gauge", "Pa"),
    ("launch speed, m/s", "result.launch_speed", "m/s"),
    ("separation, s", "result.separation_time", "s"),
    ("braking, m", "result.braking_distance", "m"),
    ("peak accel, g", "result.peak_launch_accel_g", "g"),
)


#: Where an aborted launch (no LaunchResult) still has the number: its separation event.
_FALLBACK = {"result.launch_speed": "separation.v", "result.separation_time": "separation.t"}


def _with_fallback(launch: Launch, key: str) -> float:
    value = launch.value(key)
    return launch.value(_FALLBACK[key]) if math.isnan(value) and key in _FALLBACK else value


def directory_table(directory: str | Path) -> str:
    """Markdown table of every launch file in ``directory`` (counter order; others by name),
    unfinished ``.mcap.part`` files included: what they hold so far and how to salvage them."""
    directory = Path(directory)
    paths = sorted(
        (p for p in directory.iterdir() if p.name.endswith((log_files.SUFFIX, log_files.PART_SUFFIX)) and p.is_file()),
        key=lambda p: ((log_files.parse_name(p.name) or ("", 10**12))[1], p.name),
    )
    head = ["file", "armed (UTC)", "end"] + [c[0] for c in TABLE_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * 3 + "---:|" * len(TABLE_COLUMNS)]
    for path in _progress(paths, "reading", True):
        part = path.name.endswith(log_files.PART_SUFFIX)
        try:
            launch = load_unfinished(path) if part else load(path, with_series=False, progress=False)
        except BadLogFileError as exc:
            reason = str(exc).split(": ", 1)[-1]
            lines.append(f"| {path.name} | — | unreadable: {reason} |" + " — |" * len(TABLE_COLUMNS))
            continue
        end = launch.meta.get("end_reason", "—")
        if part:
            end = (
                "unfinished: being recorded now"
                if log_files.being_written(path)
                else f"unfinished (the node stopped mid-launch): `catapult-twin salvage {path}`"
            )
        cells = [path.name, launch.meta.get("arm_utc", "—"), end]
        cells += [_num(_with_fallback(launch, key), unit) for _h, key, unit in TABLE_COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    if not paths:
        lines.append("| (no .mcap or .mcap.part files) |" + " |" * (2 + len(TABLE_COLUMNS)))
    return f"# Launches in {directory}\n\n" + "\n".join(lines) + "\n"
