#!/usr/bin/env bash
# MCAP logs read by the official Python reader (with mcap-protobuf-support's
# decoder), protobuf and JSON: topics, schemas, one message per control step
# per channel (every JSON message of a dropout run validated by the
# `jsonschema` package) and values against `bsmc run --csv`; then `bsmc run --realtime --mcap` killed
# with SIGKILL must keep every message up to at most 0.5 s before the kill
# (read after `bsmc recover`), and one stopped with SIGINT is a complete file
# whose bsmc.summary is marked interrupted.
# Needs only python3 (with venv) and pip: the reader is installed into a venv
# under target/.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=target/mcap-venv
MCAP_VERSION=1.6.0
JSONSCHEMA_VERSION=4.26.0
MCAP_PROTOBUF_VERSION=0.6.0

if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "mcap==$MCAP_VERSION" "jsonschema==$JSONSCHEMA_VERSION" "mcap-protobuf-support==$MCAP_PROTOBUF_VERSION"

cargo build --release --bin bsmc
"$VENV/bin/python" scripts/mcap_reader.py --bsmc "${CARGO_TARGET_DIR:-target}/release/bsmc" --work target/mcap-test "$@"
