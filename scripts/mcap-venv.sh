#!/usr/bin/env bash
# The official Python MCAP reader (`mcap`, with `mcap-protobuf-support`'s
# decoder, and `jsonschema`) in a venv under target/, pinned; used by
# scripts/test-mcap.sh and scripts/bench.sh. Needs only python3 (with venv)
# and pip. Prints the venv's python.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=target/mcap-venv
MCAP_VERSION=1.6.0
JSONSCHEMA_VERSION=4.26.0
MCAP_PROTOBUF_VERSION=0.6.0

if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV" >&2
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "mcap==$MCAP_VERSION" "jsonschema==$JSONSCHEMA_VERSION" "mcap-protobuf-support==$MCAP_PROTOBUF_VERSION" >&2
echo "$VENV/bin/python"
