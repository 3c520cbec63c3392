#!/usr/bin/env bash
# Fast Python development loop (CI does not use it: scripts/test-python.sh
# tests a freshly built release wheel in a fresh venv):
#   1. a virtual environment kept between runs under target/py-dev-venv, with
#      maturin from PyPI in it;
#   2. `maturin develop --release --extras test`: an incremental release build
#      of the extension, installed in editable form (the Python sources are
#      imported from python/bsmc, so edits there need no rebuild) together
#      with the package's `test` extra;
#   3. the bsmc CLI (release, for the parity tests);
#   4. pytest on python/tests; arguments go to pytest, e.g.
#        scripts/dev-python.sh -k sweep -x
# The two checks that only a wheel install can pass (bsmc imported from
# site-packages, the installed file list) are deselected here;
# scripts/test-python.sh runs them. Set PYTHON to choose the interpreter
# (default python3); `rm -rf target/py-dev-venv` starts over.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

step() { printf '\n== %s ==\n' "$*"; }

py=${PYTHON:-python3}
venv=$root/target/py-dev-venv
vpy=$venv/bin/python

if [ ! -x "$vpy" ]; then
  step "virtual environment ($venv)"
  "$py" -m venv "$venv"
fi
# Same range as the build-system table of python/pyproject.toml.
"$vpy" -m pip install --quiet --disable-pip-version-check "maturin>=1.9,<2"

step "maturin develop --release (extension + test extra into $venv)"
(cd python && VIRTUAL_ENV=$venv "$venv/bin/maturin" develop --release --extras test)

step "the bsmc CLI (for the parity tests)"
cargo build --release -p bsmc --bin bsmc
bsmc_bin=${CARGO_TARGET_DIR:-$root/target}/release/bsmc

step "pytest python/tests"
# Run from target/ so that hypothesis' database and the like stay out of the sources.
mkdir -p "$root/target/py-dev-run"
cd "$root/target/py-dev-run"
BSMC_BIN=$bsmc_bin BSMC_EXAMPLES=$root/python/examples \
  "$vpy" -m pytest -p no:cacheprovider -q --rootdir "$root/python" \
  --deselect tests/test_installed.py::test_imported_from_site_packages_not_sources \
  --deselect tests/test_installed.py::test_installed_files \
  "$root/python/tests" "$@"
