"""Commission a joint that is not the Scorbot's from Python: excite it,
identify it, configure the controller from what was identified, track, and
carry the learned estimates across a restart.

The "rig" is bsmc.Plant with constants the script pretends not to know
(``--mass-factor`` times the Scorbot's mass, ``--gain-factor`` times its
torque constant, another deadzone, a 1e-4 rad encoder) at the vertical
operating point. On hardware the same loop reads the encoder and writes the
drive.

1. Excite: steps, slow ramps and a chirp in angle, tracked by a cautious BC
   controller (no deadzone inverse, so the voltage sweeps slowly through the
   deadzone) with its output clipped at 12 V; record t, volts, y.
2. Identify: ``bsmc.identify((t, volts, y), scenario=...)``: estimates with
   standard errors; ``to_toml`` writes a scenario whose ``[nominal]`` is the
   identified model (``[plant]`` stays the rig's truth, so the script can
   compare).
3. Control: BSDFC configured from that TOML against BSDFC configured with
   the true constants, on the joint's own 0.1 rad sine.
4. Restart: the controller is pickled, then ``export_state`` /
   ``import_state`` into a new one, which continues bit for bit.

    python own_joint.py [--mass-factor 2] [--gain-factor 0.75] [--out DIR]
"""

from __future__ import annotations

import argparse
import math
import pickle
import tempfile
from pathlib import Path
from typing import Dict, Tuple

import numpy as np
from numpy.typing import NDArray

import bsmc

Q0 = math.pi / 2
DT = 0.002


def rig_overrides(mass_factor: float, gain_factor: float) -> Dict[str, float]:
    """The rig's truth: the Scorbot's keys changed."""
    return {
        "q0_rad": Q0,
        "plant.m": 3.59 * mass_factor,
        "plant.k_t": 0.0182 * gain_factor,
        "plant.d_r": 0.45,
        "plant.d_l": -0.35,
        "plant.F_c": 0.08,
        "plant.F_s": 0.09,
        "plant.encoder_resolution_rad": 1e-4,
    }


def excitation(t: NDArray[np.float64], amplitude: float) -> NDArray[np.float64]:
    """y_d - q0: smoothed steps, slow triangle ramps, then a chirp."""
    y = np.zeros_like(t)
    steps = [(1.0, amplitude), (3.0, 0.0), (5.0, -amplitude), (7.0, 0.0)]
    for start, level in steps:
        y = np.where(t >= start, level, y)
    # a slow ramp 0 -> +A -> -A -> 0 at A / 5 s^-1 from 9 s
    ramp_t = t - 9.0
    tri = amplitude * np.clip(np.minimum(ramp_t, 10.0 - ramp_t) / 5.0, -1.0, 1.0)
    y = np.where((ramp_t >= 0) & (ramp_t < 20.0),
                 np.where(ramp_t < 10.0, tri, -amplitude * np.clip(
                     np.minimum(ramp_t - 10.0, 20.0 - ramp_t) / 5.0, -1.0, 1.0)), y)
    # a chirp 1 -> 8 rad/s over 10 s from 29 s, half the amplitude
    chirp_t = np.clip(t - 29.0, 0.0, 10.0)
    phase = 1.0 * chirp_t + 0.35 * chirp_t ** 2
    y = np.where((t >= 29.0) & (t < 39.0), 0.5 * amplitude * np.sin(phase), y)
    # a critically damped second-order smoothing (tau 50 ms) of the whole path
    out = np.empty_like(y)
    x, v, tau = 0.0, 0.0, 0.05
    for k, target in enumerate(y):
        a = (target - x) / tau ** 2 - 2.0 * v / tau
        v += DT * a
        x += DT * v
        out[k] = x
    return out


def derivatives(y: NDArray[np.float64]) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
    dy = np.gradient(y, DT)
    return dy, np.gradient(dy, DT)


def excite(overrides: Dict[str, float]) -> Tuple[NDArray[np.float64], ...]:
    t = np.arange(0.0, 41.0, DT)
    y_d = Q0 + excitation(t, 0.2)
    y_d_dot, y_d_ddot = derivatives(y_d)
    plant = bsmc.Plant("paper-sim", overrides=overrides)
    # the cautious controller: what the data sheet says (the Scorbot's
    # constants), BC, clipped at 12 V
    ctl = bsmc.Controller("bc", "paper-sim", q0_rad=Q0,
                          overrides={"controller.v_max_volts": 12.0})
    volts = np.empty_like(t)
    ys = np.empty_like(t)
    y = plant.measure()
    for k in range(len(t)):
        ys[k] = y
        volts[k] = ctl.step(y, y_d[k], y_d_dot[k], y_d_ddot[k]).voltage
        y = plant.step(volts[k])
    return t, volts, ys


def track(ctl: bsmc.Controller, plant: bsmc.Plant, seconds: float) -> float:
    """RMS error over the last `seconds - 2` s of `seconds`."""
    errors = []
    y = plant.measure()
    for k in range(round(seconds / ctl.dt_secs)):
        y_d, y_d_dot, y_d_ddot = plant.reference_at(plant.time_secs)
        out = ctl.step(y, y_d, y_d_dot, y_d_ddot)
        if plant.time_secs >= 2.0:
            errors.append(y - y_d)
        y = plant.step(out.voltage)
    return float(np.sqrt(np.mean(np.square(errors))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mass-factor", type=float, default=2.0)
    ap.add_argument("--gain-factor", type=float, default=0.75)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--out", type=Path, default=None, help="directory for identified.toml")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bsmc-own-joint-"))
    out.mkdir(parents=True, exist_ok=True)
    rig = rig_overrides(args.mass_factor, args.gain_factor)

    # 1. excite
    t, volts, y = excite(rig)
    print(f"1. excited {t[-1]:.0f} s, |V| <= {np.abs(volts).max():.1f} V, "
          f"|y - q0| <= {np.abs(y - Q0).max():.3f} rad")

    # 2. identify, against the rig's truth scenario for the comparison
    truth = out / "rig.toml"
    plant_keys = [f"{k.split('.', 1)[1]} = {v}" for k, v in rig.items() if k.startswith("plant.")]
    truth.write_text("\n".join([f"q0_rad = {Q0}", "[plant]", *plant_keys]) + "\n")
    fit = bsmc.identify((t, volts, y), scenario=truth)
    print("2. identified:")
    for name in fit.parameters:
        print(f"   {name:>4} = {fit.estimates[name]:10.4f} +- {fit.std_errors[name]:.4f}")
    toml = out / "identified.toml"
    fit.to_toml(toml)
    print(f"   wrote {toml}")

    # 3. control: configured from the identified model vs from the truth
    sine = {"reference.amplitude_rad": 0.1}
    ident = track(bsmc.Controller("bsdfc", toml, overrides=sine),
                  bsmc.Plant(toml, overrides=sine), args.seconds)
    exact = track(bsmc.Controller("bsdfc", truth, overrides=sine),
                  bsmc.Plant(truth, overrides=sine), args.seconds)
    print(f"3. BSDFC on a 0.1 rad sine: RMS {ident * 1e3:.3f} mrad from the identified model, "
          f"{exact * 1e3:.3f} mrad from the true constants (ratio {ident / exact:.2f})")

    # 4. restart: pickle, and export/import into a new controller
    ctl = bsmc.Controller("bsdfc", toml, overrides=sine)
    plant = bsmc.Plant(toml, overrides=sine)
    track(ctl, plant, 3.0)
    clone = pickle.loads(pickle.dumps(ctl))
    fresh = bsmc.Controller("bsdfc", toml, overrides=sine)
    fresh.import_state(ctl.export_state())
    yk = plant.measure()
    same = True
    for _ in range(500):
        r = plant.reference_at(plant.time_secs)
        a, b, c = (x.step(yk, *r).voltage for x in (ctl, clone, fresh))
        same &= a == b == c
        yk = plant.step(a)
    print(f"4. pickled and exported controllers continue bit-identically: {same}")
    if not same or ident > 1.5 * exact:
        raise SystemExit("own_joint: a step missed its mark")


if __name__ == "__main__":
    main()
