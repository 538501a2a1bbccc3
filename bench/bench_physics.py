#!/usr/bin/env python3
"""Physics core benchmark: accuracy and CPU per launch, side by side, on the same equations.

Methods: this project's real-time stepper (RK4, 1 ms, event inside the step), the paper's
improved Euler (Heun) at 0.01 s, scipy's solve_ivp (LSODA and DOP853 at rtol 1e-8, with
events), all against the reference run (RK4 at 1/16 ms). Errors: launch speed and braking
path relative to the reference. CPU: process time per launch, best of N, to separation and
to settling. Figures are printed, never asserted (machines are noisy).

Run: .venv/bin/python bench/bench_physics.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catapult_twin.model import LaunchStepper, simulate
from catapult_twin.model.coefficients import coefficients
from catapult_twin.model.config import build, load
from catapult_twin.model.design import launch_speed
from catapult_twin.model.dynamics import evaluate
from catapult_twin.model.stepper import initial_state


def cpu(fn, repeat: int) -> tuple[float, object]:
    """Best process time of ``repeat`` calls, s, and the last value."""
    best, value = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        value = fn()
        best = min(best, time.process_time() - t0)
    return best, value


def scipy_launch(p, method: str, rtol: float, t_end: float):
    """Launch speed and braking path with solve_ivp on the same derivative (two phases, events)."""
    c = coefficients(p)

    def attached(t, y):
        return evaluate(y, c, 1.0)

    def free(t, y):
        return evaluate(y, c, 0.0)

    def separation(t, y):
        return evaluate(y, c, 1.0, full=True)[1].separation_margin

    separation.terminal, separation.direction = True, -1

    def peak(t, y):
        return y[1]

    peak.direction = -1
    atol = np.array([1e-9, 1e-9, 1e-3, 1e-6, 1e-12, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6])
    one = solve_ivp(attached, (0, p.solver.t_max), initial_state(p), method=method, rtol=rtol, atol=atol, events=separation)
    assert one.success, one.message
    t_sep, y_sep = one.t_events[0][0], one.y_events[0][0]
    two = solve_ivp(free, (t_sep, t_end), y_sep, method=method, rtol=rtol, atol=atol, events=peak)
    assert two.success, two.message
    return y_sep[1], two.y_events[0][0][0] - y_sep[0]


def heun_paper(p):
    return build({"solver.method": "heun", "solver.dt": 0.01}, p)


def bench_case(name: str, repeat: int) -> None:
    """Print the comparison table of one preset."""
    p = load(Path(__file__).resolve().parents[1] / "config" / f"{name}.yaml")
    ref = simulate(p, dt=p.solver.dt / 16, series=False)
    r = ref.result
    t_end = r.separation_time + (r.settle_time if r.settle_time == r.settle_time else p.solver.t_max)
    rows = []

    def add(label, speed, brake, cpu_sep, cpu_full, steps):
        rows.append((label, abs(speed / r.launch_speed - 1), abs(brake / r.braking_distance - 1), cpu_sep, cpu_full, steps))

    c_full, run = cpu(lambda p=p: simulate(p, series=False), repeat)
    c_sep, _ = cpu(lambda p=p: launch_speed(p), repeat)
    add("stepper RK4 1 ms (real-time)", run.result.launch_speed, run.result.braking_distance, c_sep, c_full, round(t_end / 1e-3))
    hp = heun_paper(p)
    c_full, run = cpu(lambda hp=hp: simulate(hp, series=False), repeat)
    c_sep, _ = cpu(lambda hp=hp: launch_speed(hp), repeat)
    add("paper: Heun 10 ms", run.result.launch_speed, run.result.braking_distance, c_sep, c_full, round(t_end / 1e-2))
    for method in ("LSODA", "DOP853"):
        c_full, (speed, brake) = cpu(lambda m=method, p=p: scipy_launch(p, m, 1e-8, t_end), repeat)
        c_sep, _ = cpu(lambda m=method, p=p: scipy_launch(p, m, 1e-8, r.separation_time + 0.2), repeat)
        add(f"solve_ivp {method} rtol 1e-8", speed, brake, c_sep, c_full, 0)
    c_ref, _ = cpu(lambda p=p: simulate(p, dt=p.solver.dt / 16, series=False), 1)

    # One stepper step, for the real-time budget.
    st = LaunchStepper(p)
    t0 = time.process_time()
    for _ in range(2000):
        st.step()
    per_step = (time.process_time() - t0) / 2000

    print(f"\n## {name}: launch {r.launch_speed:.4f} m/s, braking {r.braking_distance:.4f} m, "
          f"separation {r.separation_time:.3f} s, settled {r.settle_time:.2f} s later "
          f"(reference RK4 1/16 ms: {c_ref:.2f} s CPU)")
    print(f"{'method':<30} {'speed err':>10} {'brake err':>10} {'CPU to sep':>11} {'CPU to settle':>14}")
    for label, e_v, e_b, c1, c2, _ in rows:
        print(f"{label:<30} {e_v:>10.2e} {e_b:>10.2e} {c1 * 1e3:>8.1f} ms {c2 * 1e3:>11.1f} ms")
    ours = rows[0]
    for label, _, _, c1, c2, _ in rows[2:]:
        print(f"speed-up of the stepper over {label}: {c1 / ours[3]:.1f}x to separation, {c2 / ours[4]:.1f}x to settling")
    print(f"stepper cost per 1 ms step: {per_step * 1e6:.1f} us CPU ({per_step / 1e-3 * 100:.1f} % of one core at 1 kHz)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    for name in ("paper_50kg", "paper_250kg"):
        bench_case(name, args.repeat)

    try:
        from catapult_twin.model import simulate_batch  # issue 2 item 6 (batch API)
    except ImportError:
        return
    base = load(Path(__file__).resolve().parents[1] / "config" / "paper_250kg.yaml")
    rng = np.random.default_rng(1)
    n = 2000
    configs = [build({"receiver.charge_pressure_gauge": float(pg), "uav.mass": float(m), "uav.wing_area": 3.8 * float(m) / 50}, base)
               for pg, m in zip(rng.uniform(2.0e6, 3.0e6, n), rng.uniform(150.0, 250.0, n))]
    t0 = time.process_time()
    simulate_batch(configs)
    el = time.process_time() - t0
    print(f"\nbatch API: {n} configurations (150-250 kg, 2-3 MPa) to settling in {el:.2f} s CPU = {n / el:.0f} launches/s")


if __name__ == "__main__":
    main()
