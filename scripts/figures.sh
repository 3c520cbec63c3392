#!/usr/bin/env bash
# Regenerates everything committed under docs/ from a run of the code:
# docs/REPORT.md and docs/figures/*.svg (`bsmc reproduce`, without its MCAP
# logs, into a temporary directory, then copied) and the two stability maps
# (`bsmc analyze --grid`), and the commissioning fit (`bsmc excite`, `bsmc
# identify --figure`). The README shows some of these figures; one more,
# docs/figures/foxglove-layout.svg, is drawn by python/examples/foxglove_layout.py
# (the README says how) and kept here.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin bsmc
bsmc="${CARGO_TARGET_DIR:-target}/release/bsmc"
mkdir -p docs/figures
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$bsmc" reproduce --no-logs --out "$tmp"
# the figures of the previous report go, so that a renamed one does not linger
find docs/figures -name '*.svg' ! -name 'stability-map-*.svg' ! -name 'foxglove-layout.svg' -delete
cp "$tmp"/figures/*.svg docs/figures/
cp "$tmp"/REPORT.md docs/REPORT.md
"$bsmc" analyze --scenario paper-experiment --grid gains.c1=10:100:46 --grid controller.damping_scale=0.01:1:34 \
  --out docs/figures/stability-map-experiment.svg
"$bsmc" analyze --scenario paper-sim --grid gains.c1=5:60:45 --grid adaptation.eta_theta=100:8000:40 \
  --out docs/figures/stability-map-fwnn-rate.svg
# commissioning: excite both operating points, identify, measured vs fitted
root=$PWD
bsmc_abs="$(cd "$(dirname "$bsmc")" && pwd)/bsmc"
( cd "$tmp" \
  && "$bsmc_abs" excite --q0 1.5708 --v-limit 12 --out vertical.csv --run-csv vertical-run.csv >/dev/null \
  && "$bsmc_abs" excite --q0 0 --v-limit 12 --out horizontal.csv --run-csv horizontal-run.csv >/dev/null \
  && "$bsmc_abs" identify vertical-run.csv horizontal-run.csv --scenario paper-sim-vertical \
       --figure "$root/docs/figures/identify-fit.svg" >/dev/null )
du -sh docs/figures
python3 scripts/readme_from_report.py
