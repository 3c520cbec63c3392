#!/usr/bin/env bash
# MCAP logs read by the official Python reader (with mcap-protobuf-support's
# decoder), protobuf and JSON: topics, schemas, one message per control step
# per channel (every JSON message of a dropout run validated by the
# `jsonschema` package) and values against `bsmc run --csv`; then `bsmc run --realtime --mcap` killed
# with SIGKILL must keep every message up to at most 0.5 s before the kill
# (read after `bsmc recover`), and one stopped with SIGINT is a complete file
# whose bsmc.summary is marked interrupted.
# Needs only python3 (with venv) and pip: the reader is installed into a venv
# under target/ by scripts/mcap-venv.sh.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=$(scripts/mcap-venv.sh)

cargo build --release --bin bsmc --example order_n_from_constants
"$PY" scripts/mcap_reader.py --bsmc "${CARGO_TARGET_DIR:-target}/release/bsmc" --work target/mcap-test \
  --order4-example "${CARGO_TARGET_DIR:-target}/release/examples/order_n_from_constants" "$@"
