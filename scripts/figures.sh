#!/usr/bin/env bash
# Regenerates everything committed under docs/ from a run of the code:
# docs/REPORT.md and docs/figures/*.svg (`bsmc reproduce`, without its MCAP
# logs, into a temporary directory, then copied) and the two stability maps
# (`bsmc analyze --grid`). The README shows some of these figures; one more,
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
du -sh docs/figures
