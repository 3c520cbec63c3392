"""The paper's figures from bsmc.simulate: the tracking error of the five
controllers, and the true against the estimated friction of the proposed one
(Han & Lee 2013, section 4.1).

    python reproduce_figures.py [--scenario paper-sim] [--t-end 20] [--out figures/]

Writes tracking_error.png and friction.png into --out.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Dict, Optional, Tuple

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

import bsmc  # noqa: E402

PRESETS = ["bc", "bsc", "bsdc", "bdfc", "bsdfc"]
LABELS = {
    "bc": "BC (backstepping)",
    "bsc": "BSC (+ sliding mode)",
    "bsdc": "BSDC (+ deadzone comp.)",
    "bdfc": "BDFC (deadzone + friction comp.)",
    "bsdfc": "BSDFC (proposed)",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper-sim")
    ap.add_argument("--t-end", type=float, default=None, help="seconds (default: the scenario's)")
    ap.add_argument("--out", default="figures")
    ap.add_argument("--zoom-from", type=float, default=2.0,
                    help="scale the y axes to t >= this (s), past the start-up transient")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t_end: Optional[float] = a.t_end

    runs: Dict[str, bsmc.Run] = {
        p: bsmc.simulate(a.scenario, p, t_end=t_end) for p in PRESETS
    }

    def zoom(t: NDArray[np.float64], *ys: NDArray[np.float64]) -> Tuple[float, float]:
        """y limits covering the curves for t >= --zoom-from (the steady state)."""
        w = t >= min(a.zoom_from, float(t[-1]) / 2)
        lo = min(float(y[w].min()) for y in ys)
        hi = max(float(y[w].max()) for y in ys)
        pad = 0.1 * (hi - lo) or 1e-9
        return lo - pad, hi + pad

    e_lim = zoom(runs["bc"].t, *(runs[p].e * 1e6 for p in PRESETS))
    fig, axes = plt.subplots(len(PRESETS), 1, figsize=(8, 9), sharex=True, sharey=True)
    for ax, p in zip(axes, PRESETS):
        r = runs[p]
        ax.plot(r.t, r.e * 1e6, linewidth=0.7)
        ax.set_ylim(*e_lim)
        ax.set_ylabel("e (urad)")
        ax.set_title(f"{LABELS[p]}: rms {r.metrics['rms_error_rad']:.2e} rad", fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"Tracking error, {a.scenario} (start-up transient off scale)")
    fig.tight_layout()
    fig.savefig(out / "tracking_error.png", dpi=120)
    plt.close(fig)

    r = runs["bsdfc"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    ax1.plot(r.t, r.friction, label="true F_f", linewidth=0.8)
    ax1.plot(r.t, r.friction_hat, "--", label="estimated F_f_hat", linewidth=0.8)
    ax1.set_ylim(*zoom(r.t, r.friction, r.friction_hat))
    ax1.set_ylabel("friction torque (Nm)")
    corr = r.metrics["friction_correlation"]
    ax1.set_title(f"Friction estimate (BSDFC): correlation {corr:.3f}" if corr is not None
                  else "Friction estimate (BSDFC)")
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.plot(r.t, r.friction_hat - r.friction, linewidth=0.8)
    ax2.set_ylim(*zoom(r.t, r.friction_hat - r.friction))
    ax2.set_ylabel("estimation error (Nm)")
    ax2.set_xlabel("t (s)")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "friction.png", dpi=120)
    plt.close(fig)

    for p in PRESETS:
        m = runs[p].metrics
        print(f"{p:6s} rms {m['rms_error_rad']:.3e} rad  max {m['max_error_rad']:.3e} rad")
    print(f"wrote {out / 'tracking_error.png'} and {out / 'friction.png'}")


if __name__ == "__main__":
    main()
