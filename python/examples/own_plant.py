"""Drive bsmc's controller with a plant written in numpy, and compare it with
the simulated Scorbot link of bsmc.Plant.

The numpy plant has the same link, gear and deadzone as the scenario's, but a
*static* friction model (Stribeck curve plus viscous term, smoothed around
v = 0) instead of the elasto-plastic one, so the controller's friction
observer meets a model it was not designed for. Each plant gets its own
controller with the same gains; the script prints the tracking error of both.

    python own_plant.py --scenario paper-sim --preset bsdfc --t-end 10 [--plot out.png]
"""

from __future__ import annotations

import argparse
import math
from typing import Dict, List, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

import bsmc


class NumpyLink:
    """q'' = (K_u D(V) - tau_g cos q - F(v)) / J, RK4 under a zero-order hold."""

    def __init__(self, params: Dict[str, float], q0: float, substeps: int = 20) -> None:
        self.p = params
        self.x: NDArray[np.float64] = np.array([q0, 0.0])  # q (rad), v (rad/s)
        self.substeps = substeps

    def deadzone(self, u: float) -> float:
        p = self.p
        if u >= p["deadzone_d_r_volts"]:
            return p["deadzone_m_r"] * (u - p["deadzone_d_r_volts"])
        if u <= p["deadzone_d_l_volts"]:
            return p["deadzone_m_l"] * (u - p["deadzone_d_l_volts"])
        return 0.0

    def friction(self, v: float) -> float:
        p = self.p
        stribeck = p["friction_f_c"] + (p["friction_f_s"] - p["friction_f_c"]) * math.exp(
            -((v / p["friction_v_s"]) ** 2)
        )
        viscous = (p["friction_sigma1"] + p["friction_sigma2"]) * v
        return stribeck * math.tanh(v / 1e-4) + viscous

    def f(self, x: NDArray[np.float64], u: float) -> NDArray[np.float64]:
        p = self.p
        q, v = float(x[0]), float(x[1])
        gravity = p["gravity_torque_nm"] * math.cos(q)  # tau_g, 0 with gravity off
        torque = p["torque_gain_nm_per_v"] * u - gravity - self.friction(v)
        return np.array([v, torque / p["inertia_kg_m2"]])

    def step(self, voltage: float, dt: float) -> float:
        u = self.deadzone(voltage)
        h = dt / self.substeps
        x = self.x
        for _ in range(self.substeps):
            k1 = self.f(x, u)
            k2 = self.f(x + 0.5 * h * k1, u)
            k3 = self.f(x + 0.5 * h * k2, u)
            k4 = self.f(x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.x = x
        return float(x[0])


def run_loop(
    scenario: str, preset: str, t_end: float, own: bool
) -> Tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Returns (t, tracking error, voltage) of one closed loop."""
    sim = bsmc.Plant(scenario)  # also the reference trajectory and the parameters
    ctl = bsmc.Controller(preset, scenario)  # at the scenario's q0_rad, as sim
    link: Optional[NumpyLink] = NumpyLink(sim.params, sim.q0_rad) if own else None
    dt = ctl.dt_secs
    n = round(t_end / dt)
    t: NDArray[np.float64] = np.arange(n, dtype=np.float64) * dt
    err: List[float] = []
    volts: List[float] = []
    y = sim.measure()
    for k in range(n):
        y_d, y_d_dot, y_d_ddot = sim.reference_at(t[k])
        out = ctl.step(y, y_d, y_d_dot, y_d_ddot)
        err.append(y - y_d)
        volts.append(out.voltage)
        y = link.step(out.voltage, dt) if link is not None else sim.step(out.voltage)
    return t, np.asarray(err, dtype=np.float64), np.asarray(volts, dtype=np.float64)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper-sim")
    ap.add_argument("--preset", default="bsdfc")
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--plot", help="write a figure of both tracking errors (needs matplotlib)")
    a = ap.parse_args()

    results = {}
    for label, own in (("numpy plant", True), ("bsmc.Plant", False)):
        t, e, v = run_loop(a.scenario, a.preset, a.t_end, own)
        window = t >= min(2.0, a.t_end / 2)
        rms = float(np.sqrt(np.mean(e[window] ** 2)))
        results[label] = (t, e)
        print(f"{label:12s}  rms error {rms:.3e} rad   max |e| {np.abs(e[window]).max():.3e} rad"
              f"   rms voltage {np.sqrt(np.mean(v ** 2)):.3f} V")

    if a.plot:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 3.5))
        for label, (t, e) in results.items():
            ax.plot(t, e, label=label, linewidth=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("tracking error (rad)")
        ax.set_title(f"{a.preset} on {a.scenario}: own numpy plant vs bsmc.Plant")
        ax.legend()
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)
        print(f"wrote {a.plot}")


if __name__ == "__main__":
    main()
