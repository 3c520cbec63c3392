#!/usr/bin/env bash
# The whole test suite: the declared MSRV against the dependencies, formatting,
# lints, Rust tests (debug and the release-only closed-loop tests), the no_std
# cross build, (when present) the Python tests, and the README's shell blocks.
# Installs what it needs (the thumbv7em target) so it runs on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n== %s ==\n' "$*"; }

# the suite writes only to temporary directories and target/: every file in
# the repository (a user's run.csv or identified.toml included) is checked
# against its SHA-256 at the end
files_before=$(mktemp)
trap 'rm -f "$files_before"' EXIT
python3 scripts/root-files.py snapshot "$files_before"

step "MSRV: no dependency needs a newer Rust than the declared rust-version"
python3 scripts/check-msrv.py

step "toolchain: thumbv7em-none-eabihf target"
rustup target add thumbv7em-none-eabihf >/dev/null

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (default features, bsmc-core without std, the Python extension)"
cargo clippy --all-targets -- -D warnings
cargo clippy -p bsmc-core --no-default-features -- -D warnings
cargo clippy -p bsmc-core --no-default-features --features serde -- -D warnings
# bsmc-py is not a default member (maturin builds it); lint it here too
cargo clippy -p bsmc-py --all-targets -- -D warnings

step "API docs: no rustdoc warnings, every public item documented once"
python3 scripts/check-docs.py

step "no two modules of a crate import each other in a circle"
python3 scripts/module_cycles.py

step "one place decides the order: no branch on the plant kind or order outside the dispatch"
python3 scripts/order_dispatch.py --self-test
python3 scripts/order_dispatch.py

step "README: the blocks copied from docs/REPORT.md are current"
python3 scripts/readme_from_report.py --check

step "no_std cross build for Cortex-M4F"
cargo build -p bsmc-core --no-default-features --target thumbv7em-none-eabihf
cargo build -p bsmc-core --no-default-features --features serde --target thumbv7em-none-eabihf

step "cargo test (release: the closed-loop tests simulate tens of minutes in all)"
cargo test --release

step "examples run (each checks its own result and exits non-zero on failure)"
for ex in custom_joint two_joints; do
  cargo run --release -q --example "$ex"
done

step "benches compile"
# with the release profile's settings: the bench profile's own (debug info
# for profilers, Cargo.toml) would rebuild every crate (8.7 min of a 33 min
# run); with the same settings cargo reuses the release build's artifacts
CARGO_PROFILE_BENCH_DEBUG=false CARGO_PROFILE_BENCH_STRIP=debuginfo \
  cargo bench --no-run >/dev/null

step "MCAP logs: official Python reader, SIGKILL crash test"
scripts/test-mcap.sh

if [ -x scripts/test-python.sh ]; then
  step "Python package"
  scripts/test-python.sh
fi

step "README: every shell block runs as pasted (bsmc installed as the README says)"
python3 scripts/test-readme.py

step "the repository's files are untouched (a user's run.csv, identified.toml, ...)"
python3 scripts/root-files.py check "$files_before"

echo
echo "all tests passed"
