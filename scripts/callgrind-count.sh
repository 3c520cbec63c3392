#!/usr/bin/env bash
# Instructions per controller step on the host, exact and repeatable:
# valgrind/callgrind counts the instructions retired inside `run_steps` of
# examples/step_count.rs (`--toggle-collect`) for N1 and N2 steps from a
# fresh controller; per step = (I(N2) - I(N1)) / (N2 - N1), so process
# start-up, set-up and the first N1 steps cancel. Every preset, f64 and f32,
# and the order-n cases (n = 2, 3, 4, exact and command-filtered);
# a second N1 run checks that the count repeats to the instruction; a
# per-function profile of BSDFC (difference of the two runs' self costs);
# and where the instructions of one 20 s paper-sim closed loop go
# (examples/closed_loop_run.rs: plant, controller, libm).
#
#   scripts/callgrind-count.sh [RESULTS_DIR]     (default target/bench-results)
#
# Writes RESULTS_DIR/callgrind.json and prints a table. Needs valgrind
# (installed with apt-get if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-target/bench-results}"
mkdir -p "$out/callgrind"
N1=500
N2=2500

if ! command -v valgrind >/dev/null || ! command -v callgrind_annotate >/dev/null; then
  echo "installing valgrind" >&2
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null
fi

cargo build --release --example step_count --example closed_loop_run
bin="${CARGO_TARGET_DIR:-target}/release/examples/step_count"

count() { # preset scalar n -> total Ir (and keeps the profile file)
  local f="$out/callgrind/$1-$2-$3.out"
  valgrind --tool=callgrind --toggle-collect='*run_steps*' --callgrind-out-file="$f" \
    "$bin" "$1" "$2" "$3" >/dev/null 2>"$f.log"
  python3 scripts/bench_tools.py cg-total "$f"
}

runs=()
printf '%-6s %-4s %12s %12s %10s\n' preset type "I(N1=$N1)" "I(N2=$N2)" "per step"
for scalar in f64 f32; do
  for preset in bc bsc bsdc bdfc bsdfc; do
    i1=$(count "$preset" "$scalar" "$N1")
    i2=$(count "$preset" "$scalar" "$N2")
    per=$(python3 -c "print(($i2 - $i1) / ($N2 - $N1))")
    printf '%-6s %-4s %12d %12d %10.1f\n' "$preset" "$scalar" "$i1" "$i2" "$per"
    runs+=("\"$preset/$scalar\": {\"i1\": $i1, \"i2\": $i2, \"per_step\": $per}")
  done
done

# the order-n controller (StrictSmc) on benches/common/order_n_configs.rs
order_n=()
for scalar in f64 f32; do
  for case in n2-exact n2-filtered n3-exact n3-filtered n4-exact n4-filtered; do
    i1=$(count "$case" "$scalar" "$N1")
    i2=$(count "$case" "$scalar" "$N2")
    per=$(python3 -c "print(($i2 - $i1) / ($N2 - $N1))")
    printf '%-12s %-4s %12d %12d %10.1f\n' "$case" "$scalar" "$i1" "$i2" "$per"
    order_n+=("\"$case/$scalar\": {\"i1\": $i1, \"i2\": $i2, \"per_step\": $per}")
  done
done

# determinism: the same run again
again=$(count bsdfc f64 "$N1")
first=$(python3 scripts/bench_tools.py cg-total "$out/callgrind/bsdfc-f64-$N1.out")
[ "$again" = "$first" ] && det=true || det=false
echo "repeat of bsdfc/f64 N1: $again vs $first (deterministic: $det)"

profile() { # scalar -> JSON list of [cost, function]
  python3 scripts/bench_tools.py cg-profile \
    "$out/callgrind/bsdfc-$1-$N1.out" "$N1" "$out/callgrind/bsdfc-$1-$N2.out" "$N2" 14 |
    python3 -c 'import json,sys; print(json.dumps([[float(c), f] for c, f in (l.rstrip("\n").split("\t", 1) for l in sys.stdin)]))'
}
prof64=$(profile f64)
prof32=$(profile f32)
echo "BSDFC f64 profile (instructions per step by function):"
python3 -c 'import json,sys; [print(f"  {c:8.1f}  {f}") for c, f in json.loads(sys.argv[1])]' "$prof64"

# the 20 s paper-sim closed loop: where its instructions go
valgrind --tool=callgrind --callgrind-out-file="$out/callgrind/closed-loop.out" \
  "${CARGO_TARGET_DIR:-target}/release/examples/closed_loop_run" >"$out/callgrind/closed-loop.stdout" 2>"$out/callgrind/closed-loop.log"
loop=$(python3 scripts/bench_tools.py cg-loop "$out/callgrind/closed-loop.out" "$out/callgrind/closed-loop.stdout")
echo "closed loop (one 20 s paper-sim run, whole program): $loop"

{
  echo "{"
  echo "  \"command\": \"valgrind --tool=callgrind --toggle-collect='*run_steps*' target/release/examples/step_count PRESET SCALAR N\","
  echo "  \"n1\": $N1, \"n2\": $N2, \"deterministic\": $det,"
  echo "  \"runs\": {"
  (IFS=,; echo "    ${runs[*]}")
  echo "  },"
  echo "  \"order_n\": {"
  (IFS=,; echo "    ${order_n[*]}")
  echo "  },"
  echo "  \"profiles\": {\"bsdfc/f64\": $prof64, \"bsdfc/f32\": $prof32},"
  echo "  \"closed_loop\": $loop"
  echo "}"
} >"$out/callgrind.json"
python3 -c "import json; json.load(open('$out/callgrind.json'))"
echo "wrote $out/callgrind.json"
