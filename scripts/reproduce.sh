#!/usr/bin/env bash
# The main job: build the CLI (release) and run the paper's five-controller
# comparison on every paper scenario, plus the checks the paper does not make.
# Writes results/REPORT.md, results/results.json, results/figures/*.svg and
# results/logs/*.mcap. Usage: scripts/reproduce.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-results}"
echo "building bsmc (release; the first build takes minutes, see the README's times)" >&2
cargo build --release --bin bsmc
echo "running bsmc reproduce --out $out (680 closed-loop runs)" >&2
./target/release/bsmc reproduce --out "$out"
echo "report: $out/REPORT.md"
