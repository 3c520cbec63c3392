"""The flexible joint (n = 4, MODEL.md section 9) driven from numpy: the
link angle q1 and the drive angle q2 of BSDFC at q0 = pi/2 with the payload
change, in both derivative modes, and what the spring carries.

    python flexible_joint.py [--scenario flexible-joint-vertical-disturbed] [--t-end 20] [--out figures/]

Writes flexible_joint.png into --out and prints, per mode, the RMS tracking
error and the largest spring deflection q2 - q1.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Dict, Optional

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import bsmc  # noqa: E402

MODES = ["exact", "command-filtered"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="flexible-joint-vertical-disturbed")
    ap.add_argument("--preset", default="bsdfc")
    ap.add_argument("--t-end", type=float, default=None, help="seconds (default: the scenario's)")
    ap.add_argument("--out", default="figures")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t_end: Optional[float] = a.t_end

    runs: Dict[str, bsmc.Run] = {
        m: bsmc.simulate(a.scenario, a.preset, t_end=t_end,
                         overrides={"order_n.derivatives": m})
        for m in MODES
    }
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    exact = runs["exact"]
    q0 = float(exact.y_d[0])
    axes[0].plot(exact.t, (exact.y_d - q0) * 1e3, "k--", lw=1, label="reference y_d")
    for m, run in runs.items():
        deflection = run.q_drive - run.q
        rms = run.metrics["rms_error_rad"]
        rms_text = "-" if rms is None else f"{rms * 1e3:.3f} mrad"
        print(f"{m:>16}: RMS error {rms_text}, "
              f"largest spring deflection {np.max(np.abs(deflection)) * 1e3:.2f} mrad, "
              f"diverged {run.metrics['diverged']}")
        axes[0].plot(run.t, (run.q - q0) * 1e3, lw=1, label=f"link q1, {m}")
        axes[1].plot(run.t, (run.q_drive - q0) * 1e3, lw=1, label=f"drive q2, {m}")
        axes[2].plot(run.t, deflection * 1e3, lw=1, label=f"q2 - q1, {m}")
    axes[0].set_ylabel("link angle - q0 (mrad)")
    axes[1].set_ylabel("drive angle - q0 (mrad)")
    axes[2].set_ylabel("spring deflection (mrad)")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{a.scenario}, {a.preset.upper()}: link and drive angle")
    fig.tight_layout()
    fig.savefig(out / "flexible_joint.png", dpi=100)
    print(f"wrote {out / 'flexible_joint.png'}")


if __name__ == "__main__":
    main()
