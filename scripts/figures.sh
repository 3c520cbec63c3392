#!/usr/bin/env bash
# Regenerates the figures committed under docs/figures/ (shown in the README).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin bsmc
bsmc="${CARGO_TARGET_DIR:-target}/release/bsmc"
mkdir -p docs/figures
"$bsmc" analyze --scenario paper-experiment --grid gains.c1=10:100:46 --grid controller.damping_scale=0.01:1:34 \
  --out docs/figures/stability-map-experiment.svg
"$bsmc" analyze --scenario paper-sim --grid gains.c1=5:60:45 --grid adaptation.eta_theta=100:8000:40 \
  --out docs/figures/stability-map-fwnn-rate.svg
