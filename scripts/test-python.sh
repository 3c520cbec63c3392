#!/usr/bin/env bash
# The Python package's tests, against the installed wheel (not the sources):
#   1. a fresh virtual environment under target/py-venv;
#   2. build the wheel from ./python (pip fetches maturin through the
#      build-system table) and install it with its `test` extra (the test
#      dependencies, declared once in python/pyproject.toml); check its file
#      list;
#   3. stubtest (the hand-written _bsmc.pyi against the extension), mypy
#      --strict on the examples;
#   4. pytest from a directory where the sources are not importable, with
#      the `bsmc` CLI for the parity tests;
#   5. a quick run of the timing script.
# Needs only Python >= 3.9 with pip and venv, a Rust toolchain, and the
# package registries. Set PYTHON to choose the interpreter (default python3).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

step() { printf '\n== %s ==\n' "$*"; }

py=${PYTHON:-python3}
venv=$root/target/py-venv
wheels=$root/target/py-wheel
run_dir=$root/target/py-test-run

step "fresh virtual environment ($venv)"
rm -rf "$venv" "$wheels" "$run_dir"
mkdir -p "$run_dir"
"$py" -m venv "$venv"
vpy=$venv/bin/python
"$vpy" --version

step "build the wheel (maturin, release) and install it with its test extra"
"$vpy" -m pip wheel --no-deps --wheel-dir "$wheels" ./python
wheel=$(ls "$wheels"/bsmc-*.whl)
echo "built $wheel"
# The test dependencies are the wheel's `test` extra (python/pyproject.toml).
"$vpy" -m pip install "${wheel}[test]"

step "wheel contents"
"$vpy" - "$wheel" <<'EOF'
import sys, zipfile
names = set(zipfile.ZipFile(sys.argv[1]).namelist())
need = ["bsmc/__init__.py", "bsmc/_bsmc.pyi", "bsmc/py.typed"]
missing = [n for n in need if n not in names]
ext = [n for n in names if n.startswith("bsmc/_bsmc") and n.endswith((".so", ".pyd"))]
print("\n".join(sorted(n for n in names if n.startswith("bsmc/"))))
if missing or not ext:
    sys.exit(f"wheel is missing {missing or 'the extension module'}")
EOF

step "the bsmc CLI (for the parity tests)"
# the command scripts/test-mcap.sh runs (the same features: no rebuild)
cargo build --release --bin bsmc
bsmc_bin=${CARGO_TARGET_DIR:-$root/target}/release/bsmc

step "stubtest: bsmc/_bsmc.pyi against the installed extension"
(cd "$run_dir" && "$vpy" -m mypy.stubtest bsmc)

step "mypy --strict on the examples and the timing script"
(cd "$run_dir" && "$vpy" -m mypy --strict --no-incremental \
  "$root/python/examples" "$root/python/benches")

step "pytest (from $run_dir, outside the sources)"
(
  cd "$run_dir"
  BSMC_BIN=$bsmc_bin BSMC_WHEEL=$wheel BSMC_EXAMPLES=$root/python/examples \
    BSMC_SOURCES=$root/python \
    "$vpy" -m pytest -p no:cacheprovider -q "$root/python/tests"
)

step "timing (quick)"
(cd "$run_dir" && "$vpy" "$root/python/benches/timing.py" --quick)
