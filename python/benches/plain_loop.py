"""A 20 s `paper-sim` BSDFC run through the CLI against a plain Python loop
of the same physics (issue 34, acceptance 2).

The plain loop is what a researcher writes without bsmc's simulator: the
link of MODEL.md section 1 (gravity, the actuator deadzone, elasto-plastic
friction with the Stribeck curve) integrated in pure Python by fixed RK4
sub-steps of 0.1 ms (the step the simulator used before its adaptive
integrator), a sub-step split where the bristle state is stiff as the
simulator's RK4 does, and the controller stepped every 2 ms through the
bindings (`bsmc.Controller`, Rust: a small part of the loop's time). Two
ways of writing it, both timed:

- `numpy`: the state a numpy array, the right-hand side returning one, RK4
  in array arithmetic: the way such a loop is usually written (and as fast
  as the loop the issue timed at 2,083 ms when it was filed);
- `scalar`: the state as three floats and the stages as tuples, every
  name bound locally: a loop hand-tuned for CPython, about 5x faster.

The script checks that both are the same physics: each loop's angle must
follow `bsmc.simulate`'s (RK4 at the same sub-step) to 1e-9 rad.

Timing: wall clock of `bsmc run -s paper-sim -p bsdfc` (a subprocess: start,
scenario, run, metrics) against the plain loop's wall clock, in pairs run
alternately; prints the medians and their ratio (the issue asks >= 100x),
and with --json writes them for `scripts/bench.sh`.

    python python/benches/plain_loop.py [--bsmc target/release/bsmc] [--pairs 5] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import subprocess
import sys
import time
from typing import Dict, List, Tuple

import bsmc
import numpy as np

SCENARIO = "paper-sim"
PRESET = "bsdfc"
SUBSTEP = 1e-4  # the simulator's RK4 sub-step (plant.substep_secs)
STYLES = ("numpy", "scalar")


def plain_run(duration: float = 20.0, style: str = "scalar") -> List[float]:
    """The closed loop with the plant in pure Python; the angle every period.
    `style`: "scalar" (floats and tuples) or "numpy" (the state an array)."""
    p = bsmc.Plant(SCENARIO).params
    j = p["inertia_kg_m2"]
    ku = p["torque_gain_nm_per_v"]
    mlg = p["gravity_torque_nm"]  # tau_g, 0 with gravity off
    m_r, m_l = p["deadzone_m_r"], p["deadzone_m_l"]
    d_r, d_l = p["deadzone_d_r_volts"], p["deadzone_d_l_volts"]
    s0, s1, s2 = p["friction_sigma0"], p["friction_sigma1"], p["friction_sigma2"]
    f_c, f_s, v_s = p["friction_f_c"], p["friction_f_s"], p["friction_v_s"]
    z_ba = 0.5 * f_c / s0  # plant.z_ba_fraction = 0.5, the scenario's default
    cos, exp, sin, pi = math.cos, math.exp, math.sin, math.pi

    def deadzone(v: float) -> float:
        if v >= d_r:
            return m_r * (v - d_r)
        if v <= d_l:
            return m_l * (v - d_l)
        return 0.0

    def g(v: float) -> float:
        r = v / v_s
        return f_c + (f_s - f_c) * exp(-r * r)

    def f(q: float, v: float, z: float, u: float) -> Tuple[float, float, float]:
        # alpha(z, v): elastic inside z_ba or against the motion, then a
        # sine transition up to z_ss = g / sigma0, then sliding
        sv = (v > 0) - (v < 0)
        sz = (z > 0) - (z < 0)
        az = abs(z)
        gv = g(v)
        if sv != sz or az <= z_ba:
            alpha = 0.0
        else:
            z_ss = gv / s0
            if az >= z_ss:
                alpha = 1.0
            else:
                alpha = 0.5 * sin(pi * (az - 0.5 * (z_ss + z_ba)) / (z_ss - z_ba)) + 0.5
        zd = v - alpha * s0 * abs(v) / gv * z
        friction = s0 * z + s1 * zd + s2 * v
        return v, (ku * u - mlg * cos(q) - friction) / j, zd

    def f_array(x: np.ndarray, u: float) -> np.ndarray:
        # the same right-hand side in numpy's functions, the state an array
        q, v, z = x
        gv = f_c + (f_s - f_c) * np.exp(-((v / v_s) ** 2))
        if np.sign(v) != np.sign(z) or abs(z) <= z_ba:
            alpha = 0.0
        else:
            z_ss = gv / s0
            if abs(z) >= z_ss:
                alpha = 1.0
            else:
                alpha = 0.5 * np.sin(np.pi * (abs(z) - 0.5 * (z_ss + z_ba)) / (z_ss - z_ba)) + 0.5
        zd = v - alpha * s0 * abs(v) / gv * z
        friction = s0 * z + s1 * zd + s2 * v
        return np.array([v, (ku * u - mlg * np.cos(q) - friction) / j, zd])

    ctl = bsmc.Controller(PRESET, SCENARIO)
    ref = bsmc.Plant(SCENARIO)  # its reference only
    dt = ref.dt_secs
    n = round(dt / SUBSTEP)
    h = dt / n
    q = v = z = 0.0
    out: List[float] = []
    if style == "numpy":
        x = np.zeros(3)
        for k in range(round(duration / dt)):
            t = k * dt
            out.append(float(x[0]))
            u = deadzone(ctl.step(float(x[0]), *ref.reference_at(t)).voltage)
            for _ in range(n):
                stiff = s0 * abs(x[1]) / g(x[1]) * h
                pieces = min(max(math.ceil(stiff / 1.5), 2), 4096) if stiff > 1.5 else 1
                hp = h / pieces
                for _ in range(pieces):
                    k1 = f_array(x, u)
                    k2 = f_array(x + 0.5 * hp * k1, u)
                    k3 = f_array(x + 0.5 * hp * k2, u)
                    k4 = f_array(x + hp * k3, u)
                    x = x + hp / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return out
    for k in range(round(duration / dt)):
        t = k * dt
        out.append(q)
        u = deadzone(ctl.step(q, *ref.reference_at(t)).voltage)
        for _ in range(n):
            # the simulator's split rule: a sub-step longer than 1.5 bristle
            # time constants is cut into ceil(rate h / 1.5) pieces
            stiff = s0 * abs(v) / g(v) * h
            pieces = min(max(math.ceil(stiff / 1.5), 2), 4096) if stiff > 1.5 else 1
            hp = h / pieces
            for _ in range(pieces):
                a = f(q, v, z, u)
                b = f(q + 0.5 * hp * a[0], v + 0.5 * hp * a[1], z + 0.5 * hp * a[2], u)
                c = f(q + 0.5 * hp * b[0], v + 0.5 * hp * b[1], z + 0.5 * hp * b[2], u)
                d = f(q + hp * c[0], v + hp * c[1], z + hp * c[2], u)
                q += hp / 6.0 * (a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0])
                v += hp / 6.0 * (a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1])
                z += hp / 6.0 * (a[2] + 2.0 * b[2] + 2.0 * c[2] + d[2])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bsmc", default=shutil.which("bsmc") or "target/release/bsmc",
                    help="the bsmc binary to time (default: bsmc on the PATH)")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--json", help="write the medians here")
    a = ap.parse_args()

    # the same physics: each plain loop follows simulate's RK4 run
    sim = bsmc.simulate(SCENARIO, PRESET, overrides={"plant.integrator": "rk4"})
    worst = 0.0
    for style in STYLES:
        mine = plain_run(style=style)
        d = max(abs(x - y) for x, y in zip(mine, sim.q.tolist()))
        print(f"plain loop ({style}) vs bsmc.simulate (RK4, 0.1 ms): max |dq| = {d:.2e} rad "
              f"over {len(mine)} periods")
        if not d < 1e-9:
            sys.exit(f"the {style} loop is not the simulator's physics ({d:e} rad apart)")
        worst = max(worst, d)

    cmd = [a.bsmc, "run", "-s", SCENARIO, "-p", PRESET]
    cli: List[float] = []
    plain: Dict[str, List[float]] = {style: [] for style in STYLES}
    for _ in range(a.pairs):
        for style in STYLES:
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            cli.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            plain_run(style=style)
            plain[style].append(time.perf_counter() - t0)
    r: Dict[str, float] = {
        "cli_ms": statistics.median(cli) * 1e3,
        "pairs": a.pairs,
        "max_abs_dq_rad": worst,
    }
    for style in STYLES:
        ms = statistics.median(plain[style]) * 1e3
        r[f"plain_{style}_ms"] = ms
        r[f"ratio_{style}"] = ms / r["cli_ms"]
        print(f"`{' '.join(cmd)}`: median {r['cli_ms']:.1f} ms; plain Python loop ({style}): "
              f"median {ms:.0f} ms ({a.pairs} pairs, alternately): {ms / r['cli_ms']:.0f}x")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(r, fh, indent=1)


if __name__ == "__main__":
    main()
