#!/usr/bin/env bash
# Every benchmark, from fresh runs, and BENCHMARKS.md from them:
#   1. criterion benches (benches/*.rs, short runs: 1 s warm-up, 3 s measurement),
#   2. instructions per controller step on the host (scripts/callgrind-count.sh),
#   3. instructions per step, memory and code size on an emulated Cortex-M4F,
#      and the no-soft-double check (scripts/m4-count.sh),
#   4. the size of a 20 s log, and how small a lossless one gets at best (scripts/log_size_bound.py),
#   5. `bsmc tune` of BSDFC on paper-sim, 300 evaluations, 5 runs (the CLI's wall time),
#   6. through the CLI: a 20 s paper-sim run with and without --mcap (scripts/cli_logging_cost.py, 5
#      sets of 9 pairs) and against a plain Python loop of the same physics (python/benches/plain_loop.py, 5
#      pairs; the extension built into target/bench-venv with maturin).
# Takes about 4 minutes on 2 cores once the release build is cached (a cold build adds 2-3).
#
#   scripts/bench.sh               # everything, writes BENCHMARKS.md
#   BENCH_ONLY=m4 scripts/bench.sh # one part (criterion | logging | callgrind | m4 | logsize | tune | cli), still writes BENCHMARKS.md
#                                  # (logging: benches/logging.rs alone, also part of criterion)
#
# Results (criterion's JSON, callgrind outputs, QEMU logs) go to target/bench-results/.
# The MCAP logging bench (benches/logging.rs) runs as a second `cargo bench`, its output in logging.log.
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/bench-results
only="${BENCH_ONLY:-all}"
load=$(cut -d' ' -f1-3 /proc/loadavg)
[ "$only" = all ] && rm -rf "$out"
mkdir -p "$out"

CRITERION_ARGS=(--warm-up-time 1 --measurement-time 3)
BENCHES=(controller_step order_n_step fwnn_regressor friction_observer plant_period closed_loop)

if [ "$only" = all ] || [ "$only" = criterion ]; then
  echo "== criterion benches =="
  rm -rf "$out/criterion"
  bench_flags=()
  for b in "${BENCHES[@]}"; do bench_flags+=(--bench "$b"); done
  CRITERION_HOME="$PWD/$out/criterion" cargo bench "${bench_flags[@]}" -- "${CRITERION_ARGS[@]}" 2>&1 |
    tee "$out/criterion.log" | grep -E '^[a-z_]+/|time:' || true
  [ "${PIPESTATUS[0]}" -eq 0 ] || { echo "cargo bench failed, see $out/criterion.log" >&2; exit 1; }
fi
if [ "$only" = all ] || [ "$only" = criterion ] || [ "$only" = logging ]; then
  echo "== what MCAP logging adds to a 20 s closed loop (benches/logging.rs) =="
  CRITERION_HOME="$PWD/$out/criterion" cargo bench --bench logging -- "${CRITERION_ARGS[@]}" 2>&1 |
    tee "$out/logging.log" | grep -E '^[a-z_0-9]+/|time:' || true
  [ "${PIPESTATUS[0]}" -eq 0 ] || { echo "logging bench failed, see $out/logging.log" >&2; exit 1; }
fi
if [ "$only" = all ] || [ "$only" = criterion ]; then
  cargo build --release --bin bsmc
  echo "== bsmc reproduce: wall clock against CPU time =="
  rm -rf "$out/reproduce"
  /usr/bin/time -f '{"wall_secs": %e, "user_secs": %U, "sys_secs": %S}' -o "$out/reproduce-time.json" \
    "${CARGO_TARGET_DIR:-target}/release/bsmc" reproduce --out "$out/reproduce" >/dev/null
  cat "$out/reproduce-time.json"
fi
if [ "$only" = all ] || [ "$only" = logsize ]; then
  cargo build --release --bin bsmc
  echo "== log size: a 20 s paper-sim run, protobuf and JSON, zstd =="
  for enc in protobuf json; do
    for codec in zstd none; do
      "${CARGO_TARGET_DIR:-target}/release/bsmc" run -s paper-sim --log-start 0 --log-encoding "$enc" \
        --mcap-compression "$codec" --mcap "$out/log-$enc-$codec.mcap" >/dev/null
    done
  done
  # a lossless coding of the same bytes: the whole uncompressed file through zstd -19
  z19=None
  command -v zstd >/dev/null && z19=$(zstd -q -19 -c "$out/log-protobuf-none.mcap" | wc -c)
  python3 -c "import json, os; s = {e + '-' + c: os.path.getsize('$out/log-' + e + '-' + c + '.mcap') for e in ('protobuf', 'json') for c in ('zstd', 'none')}; s['protobuf-none-zstd19'] = $z19; json.dump(s, open('$out/log-size.json', 'w'))"
  cat "$out/log-size.json"; echo
  echo "== how small a lossless log of the same run gets at best (scripts/log_size_bound.py) =="
  py=$(scripts/mcap-venv.sh)
  "$py" scripts/log_size_bound.py --log "$out/log-protobuf-zstd.mcap" \
    --uncompressed "$out/log-protobuf-none.mcap" --json-log "$out/log-json-zstd.mcap" --out "$out/log-size-bound.json"
fi
if [ "$only" = all ] || [ "$only" = cli ]; then
  cargo build --release --bin bsmc
  echo "== through the CLI: what --mcap adds (scripts/cli_logging_cost.py) =="
  python3 scripts/cli_logging_cost.py --bsmc "${CARGO_TARGET_DIR:-target}/release/bsmc" --pairs 9 --sets 5 \
    --json "$out/cli-logging.json"
  echo "== through the CLI against a plain Python loop (python/benches/plain_loop.py) =="
  venv=$PWD/target/bench-venv
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.9,<2"
  (cd python && VIRTUAL_ENV=$venv "$venv/bin/maturin" develop --release --quiet >/dev/null)
  "$venv/bin/python" python/benches/plain_loop.py --bsmc "${CARGO_TARGET_DIR:-target}/release/bsmc" \
    --pairs 5 --json "$out/plain-loop.json"
fi
if [ "$only" = all ] || [ "$only" = tune ]; then
  cargo build --release --bin bsmc
  echo "== bsmc tune: BSDFC on paper-sim, 300 evaluations, 5 runs =="
  python3 - "$out" "${CARGO_TARGET_DIR:-target}/release/bsmc" "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)" <<'PY'
import json, os, statistics, subprocess, sys, tempfile, time
out, exe, rev = sys.argv[1:4]
walls, summary = [], None
with tempfile.TemporaryDirectory() as d:
    for i in range(5):
        t0 = time.perf_counter()
        r = subprocess.run([exe, "tune", "-s", "paper-sim", "-p", "bsdfc", "--evaluations", "300",
                            "--json", "--out", os.path.join(d, "t.toml")],
                           check=True, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        summary = json.loads(r.stdout)
res = {"walls_secs": walls, "median_secs": statistics.median(walls), "evaluations": summary["evaluations"],
       "threads": os.cpu_count(), "git": rev, "shipped_rms": summary["shipped"]["rms_error_rad"],
       "tuned_rms": summary["tuned"]["rms_error_rad"]}
json.dump(res, open(os.path.join(out, "tune-time.json"), "w"), indent=1)
print(json.dumps(res))
PY
fi
if [ "$only" = all ] || [ "$only" = callgrind ]; then
  echo "== callgrind: instructions per step on the host =="
  scripts/callgrind-count.sh "$out"
fi
if [ "$only" = all ] || [ "$only" = m4 ]; then
  echo "== Cortex-M4F under QEMU =="
  scripts/m4-count.sh "$out"
fi

# the machine and the tree
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')
mem=$(awk '/MemTotal/ {printf "%.0f GiB RAM", $2 / 1048576}' /proc/meminfo)
os="$(. /etc/os-release 2>/dev/null && echo "${PRETTY_NAME:-linux}"), kernel $(uname -r)"
rev=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
dirty=$(git status --porcelain 2>/dev/null | grep -q . && echo " with uncommitted changes" || true)
det=$(python3 -c "import json; print(json.load(open('$out/m4-size.json'))['deterministic'])" 2>/dev/null || echo False)
python3 - "$out" <<PY
import json, subprocess, sys
def ver(cmd):
    try:
        return subprocess.run(cmd, capture_output=True, text=True).stdout.splitlines()[0]
    except Exception:
        return "?"
size = None
try:
    size = json.load(open("$out/m4-size.json"))
except FileNotFoundError:
    pass
now = subprocess.run(["date", "-u", "+%Y-%m-%d %H:%M UTC"], capture_output=True, text=True).stdout.strip()
if "$only" != "all":
    # one part re-run: the rest of the file keeps its own tree and date;
    # the part's are recorded beside them (BENCHMARKS.md names both)
    try:
        meta = json.load(open(sys.argv[1] + "/meta.json"))
    except FileNotFoundError:
        meta = None
    if meta is not None:
        meta["$only" + "_git"] = "$rev$dirty"
        meta["$only" + "_date"] = now
        json.dump(meta, open(sys.argv[1] + "/meta.json", "w"), indent=1)
        sys.exit(0)
json.dump({
    "date": now,
    "cpu": """$cpu""",
    "cores": "$(nproc)",
    "load": "$load",
    "mem": "$mem",
    "os": """$os""",
    "rustc": ver(["rustc", "-V"]),
    "valgrind": ver(["valgrind", "--version"]).replace("valgrind-", ""),
    "qemu": ver(["qemu-system-arm", "--version"]),
    "git": "$rev$dirty",
    "command": "scripts/bench.sh",
    "criterion_command": "cargo bench $(printf -- '--bench %s ' "${BENCHES[@]}")-- ${CRITERION_ARGS[*]}",
    "m4_command": "scripts/m4-count.sh",
    "qemu_cmd": "qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -icount shift=0 -semihosting-config enable=on,target=native -kernel m4-harness",
    "m4_deterministic": "$det" == "True",
    "m4_size": size,
}, open(sys.argv[1] + "/meta.json", "w"), indent=1)
PY
python3 scripts/bench_tools.py report "$out" >BENCHMARKS.md
echo "wrote BENCHMARKS.md"
