#!/usr/bin/env python3
"""Physics core benchmark: accuracy and CPU per launch, side by side, on the same equations.

Methods, all on ``dynamics.rates`` (the one derivative):
- the offline kernel (``adaptive``: Dormand-Prince 5(4), events inside the step), compiled by
  numba and interpreted; ``simulate(params, series=False)``;
- the real-time stepper (fixed RK4 at 1 ms, the node's);
- the paper's improved Euler (Heun) at 0.01 s;
- scipy's solve_ivp LSODA and DOP853 at rtol 1e-8 (two phases, separation as a terminal event;
  to settling they are given the reference's end time, which they cannot find themselves).

Errors against the reference (fixed RK4 at 1/16 ms): launch speed, separation time, braking
distance, settle time (relative), energy balance (absolute). CPU: process time per launch,
best of ``--repeat``. Then the inverse design (``design --target-speed``) and the node's
arm-time prediction (``arm.predict``, interpreted). Figures are printed, never asserted.

Run: .venv/bin/python bench/bench_physics.py [--repeat 5]

Notes on what was tried for the offline kernel (docs/model.md §12), measured with this script and bench_batch on this 2-core VM:
- numpy-vectorised fixed-step batch (the previous batch API): 152 launches/s to separation,
  19/s to settling on the wide set: every member stepped at 1 ms until the slowest settled.
- the adaptive kernel interpreted: ~100 ms to settling for the 50 kg case, 3x under LSODA,
  not the 5x asked; compiled by numba the same code runs in ~1-3 ms (cold compile ~20-30 s,
  cached on disk afterwards; numba's import ~1 s, so one-shot CLI runs stay interpreted).
- strings in the coefficient tuple (geometry, separation): 2.3x slower compiled
  evaluations (reference counting on every call): replaced by flags.
- rtol 1e-9 to separation gave launch speeds within 1.1e-7 of the reference on the wide set,
  3e-10 within 2.3e-8 (chosen), 1e-10 within 6.9e-9 at 15 % more evaluations.
- after separation rtol 1e-7 (chosen): braking within ~2e-7, settle time ~1e-5; 1e-6 and 1e-5
  save 20-45 % of the evaluations but the energy balance drifts towards 1e-6.
- a PI step controller (Hairer's beta = 0.04) cut rejected steps by 40 % at friction reversals,
  where tanh(v / 0.01 m/s) switches the friction within ~0.1 ms.
- peaks: samples at step ends missed |a_p| by 0.7 %; a parabola through three samples
  overshot at friction kinks (0.5 %); a golden-section search on the dense state of the two
  steps around a running maximum is within ~1e-6 of the reference; then (session 5) the
  parabola only guesses where the extreme lies, and a search from the guess on that one step
  (three points, Brent's parabolic / golden rule, the other step too when the largest value
  lies at the shared sample) finds the same values (within 4e-7 on 61 wide-set runs to
  settling) in 4-8 evaluations instead of 36: the prediction 249 -> 219 evaluations.
- step control tried for the arm-time prediction (41 wide-set runs to separation, rtol 1e-8):
  PI beta 0 / 0.04 / 0.08 / 0.12 with safety 0.9 or 0.8 gave 199-1143 mean evaluations, the
  chosen beta 0.04 / 0.9 among the fewest (214); Gustafsson's predictive controller as a cap
  on the PI step (min of the two) gave 194 (rejections 254 -> 110; the 50 kg prediction 219 ->
  195) and halved the launch speed error at RTOL; full runs +1 %: chosen. Applied only where
  the error grows, 200.
- design: brentq on v - v_target over [1 kPa, rating] took ~12 runs (36 ms interpreted);
  secant steps on v^2 - v_target^2 (near-linear in the charge) at rtol 1e-8, then one run at
  RTOL to correct, take 5-7 runs (the root within 0.15 Pa of brentq's to 1e-4 Pa).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catapult_twin.model import LaunchStepper, reference, simulate
from catapult_twin.model.arm import predict
from catapult_twin.model.coefficients import coefficients
from catapult_twin.model.config import build, load
from catapult_twin.model.design import design_pressure
from catapult_twin.model.dynamics import derive, rates
from catapult_twin.model.stepper import initial_state


def cpu(fn, repeat: int) -> tuple[float, object]:
    """Best process time of ``repeat`` calls, s, and the last value."""
    best, value = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        value = fn()
        best = min(best, time.process_time() - t0)
    return best, value


def scipy_launch(p, method: str, rtol: float, t_end: float | None):
    """(launch speed, separation time, braking distance) with solve_ivp on the same derivative."""
    c = coefficients(p)

    def attached(t, y):
        return rates(y, c, 1.0)

    def free(t, y):
        return rates(y, c, 0.0)

    def separation(t, y):
        return derive(y, c, 1.0)[1].separation_margin

    separation.terminal, separation.direction = True, -1

    def peak(t, y):
        return y[1]

    peak.direction = -1
    atol = np.array([1e-9, 1e-9, 1e-3, 1e-6, 1e-12, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6])
    one = solve_ivp(attached, (0, p.solver.t_max), initial_state(p), method=method, rtol=rtol, atol=atol, events=separation)
    t_sep, y_sep = one.t_events[0][0], one.y_events[0][0]
    if t_end is None:
        return y_sep[1], t_sep, float("nan")
    two = solve_ivp(free, (t_sep, t_end), y_sep, method=method, rtol=rtol, atol=atol, events=peak)
    return y_sep[1], t_sep, two.y_events[0][0][0] - y_sep[0]


def heun_paper(p):
    return build({"solver.method": "heun", "solver.dt": 0.01}, p)


def bench_case(name: str, repeat: int) -> None:
    """Print the comparison table of one preset."""
    p = load(Path(__file__).resolve().parents[1] / "config" / f"{name}.yaml")
    c_ref, ref = cpu(lambda: reference(p), 1)
    r = ref.result
    t_end = r.separation_time + r.settle_time
    rows = []

    def add(label, res, c_sep, c_full):
        err = (
            abs(res.launch_speed / r.launch_speed - 1),
            abs(res.separation_time / r.separation_time - 1),
            abs(res.braking_distance / r.braking_distance - 1),
            abs(res.settle_time / r.settle_time - 1),
            abs(res.energy_balance_rel - r.energy_balance_rel),
        )
        rows.append((label, *err, c_sep, c_full))

    simulate(p, series=False, compiled=True)  # the compiled kernel loaded (or compiled once) before timing
    for label, comp in (("offline kernel, compiled (numba)", True), ("offline kernel, interpreted", False)):
        c_full, run = cpu(lambda comp=comp: simulate(p, series=False, compiled=comp), repeat)
        c_sep, _ = cpu(lambda comp=comp: simulate(p, series=False, until="separation", compiled=comp), repeat)
        add(label, run.result, c_sep, c_full)
    stats = simulate(p, series=False).stats
    c_full, run = cpu(lambda: simulate(p, dt=p.solver.dt, series=False), repeat)
    c_sep, _ = cpu(lambda: simulate(p, dt=p.solver.dt, series=False, until="separation"), repeat)
    add("stepper RK4 1 ms (real-time)", run.result, c_sep, c_full)
    hp = heun_paper(p)
    c_full, run = cpu(lambda: simulate(hp, series=False), repeat)
    c_sep, _ = cpu(lambda: simulate(hp, series=False, until="separation"), repeat)
    add("paper: Heun 10 ms", run.result, c_sep, c_full)
    scipy_cpu = {}
    for method in ("LSODA", "DOP853"):
        c_full, (speed, t_sep, brake) = cpu(lambda m=method: scipy_launch(p, m, 1e-8, t_end), repeat)
        c_sep, _ = cpu(lambda m=method: scipy_launch(p, m, 1e-8, None), repeat)
        scipy_cpu[method] = (c_sep, c_full)
        rows.append((f"solve_ivp {method} rtol 1e-8", abs(speed / r.launch_speed - 1), abs(t_sep / r.separation_time - 1),
                     abs(brake / r.braking_distance - 1), float("nan"), float("nan"), c_sep, c_full))  # fmt: skip

    st = LaunchStepper(p)
    t0 = time.process_time()
    for _ in range(2000):
        st.step()
    per_step = (time.process_time() - t0) / 2000

    print(f"\n## {name}: launch {r.launch_speed:.4f} m/s, braking {r.braking_distance:.4f} m, "
          f"separation {r.separation_time:.3f} s, settled {r.settle_time:.2f} s later "
          f"(reference RK4 1/16 ms: {c_ref:.2f} s CPU)")  # fmt: skip
    print(f"{'method':<34} {'speed':>8} {'t_sep':>8} {'brake':>8} {'settle':>8} {'energy':>8} {'CPU to sep':>11} {'CPU to settle':>14}")
    for label, e_v, e_t, e_b, e_s, e_e, c1, c2 in rows:
        print(f"{label:<34} {e_v:>8.1e} {e_t:>8.1e} {e_b:>8.1e} {e_s:>8.1e} {e_e:>8.1e} {c1 * 1e3:>8.2f} ms {c2 * 1e3:>11.2f} ms")
    lsoda_sep, lsoda_full = scipy_cpu["LSODA"]
    for label, *_, c1, c2 in rows[:2]:
        print(f"{label}: {lsoda_sep / c1:.1f}x faster than LSODA to separation, {lsoda_full / c2:.1f}x to settling (goal >= 5x)")
    print(f"offline kernel: {stats['steps']:.0f} steps, {stats['rejected']:.0f} rejected, {stats['evaluations']:.0f} derivative evaluations")
    print(f"stepper cost per 1 ms step: {per_step * 1e6:.1f} us CPU ({per_step / 1e-3 * 100:.1f} % of one core at 1 kHz)")

    design_pressure(p, 17.5)  # compiled loaded
    c_design, d = cpu(lambda: design_pressure(p, 17.5), repeat)
    c_design_i, _ = cpu(lambda: design_pressure(p, 17.5, compiled=False), repeat)
    c_pred, (run, why) = cpu(lambda: predict(p), max(repeat, 5))
    print(f"design --target-speed 17.5: {d.charge_pressure_gauge / 1e6:.4f} MPa in {c_design * 1e3:.1f} ms compiled, "
          f"{c_design_i * 1e3:.1f} ms interpreted (goal <= 20 ms)")  # fmt: skip
    print(f"arm-time prediction (arm.predict, interpreted, to separation): {c_pred * 1e3:.2f} ms (goal <= 2 ms), "
          f"launch speed {run.result.launch_speed:.4f} m/s, {'accepted' if why is None else 'refused: ' + why}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    for name in ("paper_50kg", "paper_250kg"):
        bench_case(name, args.repeat)


if __name__ == "__main__":
    main()
