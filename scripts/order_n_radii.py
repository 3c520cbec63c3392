#!/usr/bin/env python3
"""Rewrite the `# radius MODE: preset=r ..` lines of the shipped order-n
scenarios from `bsmc analyze` (crates/bsmc-sim/tests/order_n_scenarios.rs
checks them to 1e-4): run after changing a default or the analysis.

    cargo build --release && python3 scripts/order_n_radii.py [--bsmc PATH]
"""
import argparse
import json
import pathlib
import re
import subprocess

ROOT = pathlib.Path(__file__).resolve().parent.parent
PRESETS = ["bc", "bsc", "bsdc", "bdfc", "bsdfc"]
MODES = ["exact", "command-filtered"]


def radius(bsmc: str, path: pathlib.Path, preset: str, mode: str) -> float:
    out = subprocess.run(
        [bsmc, "analyze", "-s", str(path), "-p", preset,
         "--set", f'order_n.derivatives="{mode}"', "--json"],
        capture_output=True, text=True, check=True).stdout
    return json.loads(out)["spectral_radius"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bsmc", default=str(ROOT / "target/release/bsmc"))
    args = ap.parse_args()
    files = sorted(ROOT.glob("scenarios/motor-link*.toml")) + sorted(
        ROOT.glob("scenarios/flexible-joint*.toml"))
    for path in files:
        text = path.read_text()
        for mode in MODES:
            values = " ".join(f"{p}={radius(args.bsmc, path, p, mode):.4f}" for p in PRESETS)
            line = f"# radius {mode}: {values}"
            text, n = re.subn(rf"^# radius {re.escape(mode)}: .*$", line, text, flags=re.M)
            if n != 1:
                raise SystemExit(f"{path.name}: expected one `# radius {mode}:` line, found {n}")
            print(f"{path.name}: {line}")
        path.write_text(text)


if __name__ == "__main__":
    main()
