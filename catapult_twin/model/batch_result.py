"""The results of a batch: ``BatchResult`` (one array per LaunchResult field) and its assembly
from the raw per-configuration values the runs leave behind (``assemble``: what
``stepper.launch_result`` computes for one run, elementwise over arrays). A single offline run
is not a batch of one: ``simulate`` assembles it with ``stepper.launch_result`` itself."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .adaptive import EVENT_FIELDS
from .constants import GRAVITY
from .geometry import vectorised
from .params import CatapultParams
from .results import FLYOUT_FIELDS, OUTCOMES, RESULT_FIELDS, LaunchResult


@dataclass(frozen=True)
class BatchResult:
    """LaunchResults of a batch: one array per LaunchResult field (docs/model.md §10), SI, index = config.

    NaN where the scalar LaunchResult has NaN (never separated, never settled); ``outcome`` is
    an array of strings (``results.OUTCOMES``), ``slack_cable_intervals`` of integers.
    """

    launch_speed: np.ndarray  #: m/s
    separation_time: np.ndarray  #: s
    separation_travel: np.ndarray  #: m
    braking_distance: np.ndarray  #: m
    settle_time: np.ndarray  #: s
    peak_launch_accel_g: np.ndarray  #: -
    peak_trolley_decel: np.ndarray  #: m/s^2
    peak_piston_accel: np.ndarray  #: m/s^2
    peak_cable_tension: np.ndarray  #: N
    pressure_at_separation: np.ndarray  #: Pa absolute
    min_temperature: np.ndarray  #: K
    leaked_air_mass: np.ndarray  #: kg
    gas_work: np.ndarray  #: J
    energy_balance_rel: np.ndarray  #: -
    propeller_diameter: np.ndarray  #: m
    engine_power: np.ndarray  #: W
    lift_off_speed: np.ndarray  #: m/s (inf: Cy = 0)
    speed_margin: np.ndarray  #: -
    slack_cable_time: np.ndarray  #: s
    slack_cable_intervals: np.ndarray  #: - (int)
    outcome: np.ndarray  #: str, one of results.OUTCOMES
    settled: np.ndarray  #: bool: the trolley settled (docs/model.md §9) before solver.t_max
    separated: np.ndarray  #: bool: the UAV left the trolley
    end_stop_time: np.ndarray  #: s, first time the piston passed the front of its stroke (NaN: never)
    rear_stop_time: np.ndarray  #: s, when the trolley came back onto its start buffer (NaN: never)
    # the climb-out after separation (results.FLYOUT_FIELDS; NaN where it did not run): m, m, m/s, m/s, -, s, s
    flyout_min_height: np.ndarray
    flyout_check_height: np.ndarray
    flyout_check_climb_rate: np.ndarray
    flyout_check_speed: np.ndarray
    flyout_stalled: np.ndarray
    flyout_stall_time: np.ndarray
    flyout_ground_time: np.ndarray

    def __len__(self) -> int:
        return len(self.launch_speed)

    def result(self, i: int) -> LaunchResult:
        """The LaunchResult of configuration ``i``."""
        values = {name: getattr(self, name)[i] for name in RESULT_FIELDS}
        return LaunchResult(**{
            name: str(x) if name == "outcome" else int(x) if name == "slack_cable_intervals" else float(x)
            for name, x in values.items()
        })  # fmt: skip

    def results(self) -> list[LaunchResult]:
        """Every configuration's LaunchResult, in order."""
        return [self.result(i) for i in range(len(self))]

    def columns(self) -> dict[str, np.ndarray]:
        """The LaunchResult fields as a dict of arrays (for tables and CSV)."""
        return {name: getattr(self, name) for name in RESULT_FIELDS}


class Outputs:
    """Raw per-configuration values of finished runs: the events, the extrema, the final state."""

    #: The raw values, by the names of ``adaptive.EVENT_FIELDS`` where they come from there.
    NAMES = (
        "sep_t", "sep_s", "sep_v", "sep_p", "end_stop", "rear_stop", "settle_start", "slack_time", "slack_intervals",
        "launch_accel", "trolley_decel", "piston_accel", "tension", "min_temperature", "max_s_after",
    )  # fmt: skip
    _FROM_EVENTS: ClassVar[dict[str, str]] = {"end_stop": "end_stop_t", "rear_stop": "rear_t"}

    def __init__(self, n: int):
        nan = np.full(n, np.nan)
        self.values = {name: nan.copy() for name in self.NAMES}
        self.y = [nan.copy() for _ in range(10)]
        self.values["slack_intervals"] = np.zeros(n, dtype=np.int64)
        self.settled = np.zeros(n, dtype=bool)

    def put_events(self, idx, events: np.ndarray, y_end: np.ndarray) -> None:
        """Rows ``idx`` from the kernel's ``events`` (n x EVENT_FIELDS) and ``y_end`` (n x 10)."""
        col = {name: j for j, name in enumerate(EVENT_FIELDS)}
        for name in self.NAMES:
            self.values[name][idx] = events[:, col[self._FROM_EVENTS.get(name, name)]]
        for j, a in enumerate(self.y):
            a[idx] = y_end[:, j]
        self.settled[idx] = ~np.isnan(events[:, col["settle_start"]])

    def put_stepper(self, i: int, st) -> None:
        """Row ``i`` from a finished ``LaunchStepper`` (the fixed-step path)."""
        v, pk, sep = self.values, st._peaks, st.separation
        if sep is not None:
            v["sep_t"][i], v["sep_s"][i], v["sep_v"][i], v["sep_p"][i] = sep.t, sep.s, sep.v, sep.p
        v["end_stop"][i] = st.end_stop.t if st.end_stop is not None else np.nan
        v["rear_stop"][i] = st.rear_stop.t if st.rear_stop is not None else np.nan
        v["settle_start"][i] = st.settle_start if st.settle_start is not None else np.nan
        v["slack_time"][i], v["slack_intervals"][i] = st.slack_time, st.slack_intervals
        for name in ("launch_accel", "trolley_decel", "piston_accel", "tension", "min_temperature", "max_s_after"):
            v[name][i] = getattr(pk, name)
        for a, b in zip(self.y, st._final or st.y, strict=True):
            a[i] = b
        self.settled[i] = st.settle_start is not None


def assemble(params: Sequence[CatapultParams], o: Outputs, to_separation: bool = False) -> BatchResult:
    """The BatchResult from the raw values: ``stepper.launch_result`` elementwise.

    ``to_separation``: the runs stopped at separation, so the braking fields are NaN.
    """
    v = o.values
    uav = np.array([p.uav.mass for p in params])
    m = np.array([p.trolley.mass for p in params])
    mp = np.array([p.cylinder.piston_mass for p in params])
    leaked, w_gas, w_thrust, w_fric, w_drag, w_grav = o.y[4:10]
    v_end = o.y[1]
    sep = ~np.isnan(v["sep_v"])
    ke = np.where(sep, 0.5 * uav * v["sep_v"] ** 2 + 0.5 * m * v_end**2, 0.5 * (uav + m) * v_end**2)
    if np.any(mp > 0.0):
        sin_b = np.empty(len(params))
        for geometry in {p.solver.geometry for p in params}:
            rows = np.array([p.solver.geometry == geometry for p in params])
            r = np.array([params[i].pulley_radius for i in np.nonzero(rows)[0]])
            h = np.array([params[i].trolley.attach_height for i in np.nonzero(rows)[0]])
            x = np.array([params[i].trolley.start_distance for i in np.nonzero(rows)[0]]) - o.y[0][rows]
            sin_b[rows] = vectorised().cable(x, r, h, geometry).sin_beta
        ke = np.where(mp > 0.0, ke + 0.5 * mp * (v_end * sin_b) ** 2, ke)
    residual = w_gas + w_thrust - ke - w_fric - w_drag - w_grav
    with np.errstate(invalid="ignore", divide="ignore"):
        balance = np.where(w_gas != 0.0, residual / np.where(w_gas != 0.0, w_gas, 1.0), np.nan)
    nan = np.nan
    lift_off = np.array([p.lift_off_speed for p in params])
    launch = np.where(sep, v["sep_v"], nan)
    # outcome: results.outcome elementwise, the last rule first so the first that holds wins
    ends = np.where(o.settled, OUTCOMES[0], OUTCOMES[3]).astype(object)
    ends[~np.isnan(v["rear_stop"])] = OUTCOMES[1]
    ends[~np.isnan(v["end_stop"])] = OUTCOMES[2]
    ends[~(launch > 0.0)] = OUTCOMES[4]
    return BatchResult(
        launch_speed=launch,
        separation_time=np.where(sep, v["sep_t"], nan),
        separation_travel=np.where(sep, v["sep_s"], nan),
        braking_distance=np.where(sep & (not to_separation), np.maximum(v["max_s_after"], v["sep_s"]) - v["sep_s"], nan),
        settle_time=np.where(sep & o.settled, v["settle_start"] - v["sep_t"], nan),
        peak_launch_accel_g=np.where(v["launch_accel"] > -np.inf, v["launch_accel"] / GRAVITY, nan),
        peak_trolley_decel=np.where(sep & (not to_separation), v["trolley_decel"], nan),
        peak_piston_accel=v["piston_accel"],
        peak_cable_tension=v["tension"],
        pressure_at_separation=np.where(sep, v["sep_p"], nan),
        min_temperature=v["min_temperature"],
        leaked_air_mass=leaked,
        gas_work=w_gas,
        energy_balance_rel=balance,
        propeller_diameter=np.array([p.propeller_diameter for p in params]),
        engine_power=np.array([p.engine_power for p in params]),
        lift_off_speed=lift_off,
        speed_margin=launch / lift_off,
        slack_cable_time=v["slack_time"],
        slack_cable_intervals=v["slack_intervals"],
        outcome=ends.astype(str),
        settled=o.settled.copy(),
        separated=sep,
        end_stop_time=v["end_stop"],
        rear_stop_time=v["rear_stop"],
        **{name: np.full(len(params), nan) for name in FLYOUT_FIELDS},  # filled by batch_run where flown
    )


__all__ = ["BatchResult", "Outputs", "assemble"]
