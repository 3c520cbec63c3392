"""Per-call cost of the Python bindings against the Rust code they wrap.

* ``Controller.step`` from Python (the measurements and references of a
  recorded closed-loop run replayed through a fresh controller, one Python
  call per sample) against the same replay inside Rust (``_rust_step_ns``);
* ``simulate`` (a whole closed loop in Rust; the call, the run and building
  the numpy columns) per call and per control step.

Prints medians over repeats. Target: Controller.step under 1 us per call.

    python python/benches/timing.py [--scenario paper-sim] [--preset bsdfc] [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable, List

import bsmc
from bsmc import _bsmc


def median_of(repeats: int, f: Callable[[], float]) -> float:
    return statistics.median(f() for _ in range(repeats))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper-sim")
    ap.add_argument("--preset", default="bsdfc")
    ap.add_argument("--quick", action="store_true", help="fewer repeats (for CI)")
    a = ap.parse_args()
    repeats = 3 if a.quick else 15

    run = bsmc.simulate(a.scenario, a.preset)
    plant = bsmc.Plant(a.scenario)
    inputs = [(y, *plant.reference_at(t)) for t, y in zip(run.t.tolist(), run.y.tolist())]
    n = len(inputs)

    def python_step() -> float:
        ctl = bsmc.Controller(a.preset, a.scenario)
        step = ctl.step
        t0 = time.perf_counter()
        for y, y_d, y_d_dot, y_d_ddot in inputs:
            step(y, y_d, y_d_dot, y_d_ddot)
        return (time.perf_counter() - t0) / n * 1e9

    def python_loop_only() -> float:
        def nothing(y: float, y_d: float, y_d_dot: float, y_d_ddot: float) -> None:
            pass

        t0 = time.perf_counter()
        for y, y_d, y_d_dot, y_d_ddot in inputs:
            nothing(y, y_d, y_d_dot, y_d_ddot)
        return (time.perf_counter() - t0) / n * 1e9

    def simulate_call() -> float:
        t0 = time.perf_counter()
        bsmc.simulate(a.scenario, a.preset)
        return time.perf_counter() - t0

    py_ns = median_of(repeats, python_step)
    loop_ns = median_of(repeats, python_loop_only)
    rust: List[float] = _bsmc._rust_step_ns(a.scenario, a.preset, repeats)
    rust_ns = statistics.median(rust)
    sim_s = median_of(max(3, repeats // 3), simulate_call)
    steps = run.metrics["steps"]

    print(f"scenario {a.scenario}, preset {a.preset}, {n} steps per replay, "
          f"median of {repeats} repeats")
    print(f"Controller.step from Python : {py_ns:8.1f} ns/call"
          f"  ({'under' if py_ns < 1000 else 'OVER'} the 1 us target)")
    print(f"  same loop, no-op function : {loop_ns:8.1f} ns/call (Python's own call cost)")
    print(f"Rust BacksteppingSmc::step  : {rust_ns:8.1f} ns/step")
    print(f"  binding overhead          : {py_ns - rust_ns:8.1f} ns/call")
    print(f"simulate (whole run)        : {sim_s * 1e3:8.2f} ms/call, "
          f"{sim_s / steps * 1e9:8.1f} ns per control step ({steps} steps)")


if __name__ == "__main__":
    main()
