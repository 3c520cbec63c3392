#!/usr/bin/env bash
# Instructions per controller step on an emulated Cortex-M4F, the memory the
# controller takes and its code size, and a check that the f32 build links no
# software double precision.
#
# Builds embedded/m4-harness (its own workspace and target directory) for
# thumbv7em-none-eabihf and runs it under
#   qemu-system-arm -M mps2-an386 -cpu cortex-m4 -icount shift=0 -semihosting ...
# With -icount shift=0 the virtual clock advances 1 ns per executed
# instruction; the harness reads it through SysTick and calibrates the ticks
# with a spin loop of known length (see embedded/m4-harness/src/lib.rs), and
# takes every figure as the difference of two step counts.
#
#   scripts/m4-count.sh [RESULTS_DIR]     (default target/bench-results)
#
# Installs qemu-system-arm (apt-get) if it is missing, and the Rust target.
# Writes RESULTS_DIR/m4-f32.json, m4-f64.json, m4-f32-elf.json, m4-size.json.
# Fails if the f32 binary contains an `__aeabi_d*` (or other soft-double)
# routine, or if two runs of the emulator disagree.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
out="${1:-target/bench-results}"
mkdir -p "$out"
out=$(cd "$out" && pwd)

if ! command -v qemu-system-arm >/dev/null; then
  echo "installing qemu-system-arm" >&2
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq qemu-system-arm >/dev/null
fi
rustup target add thumbv7em-none-eabihf >/dev/null 2>&1 || true

# ELF tools: LLVM's (any version) or GNU arm-none-eabi binutils.
tool() { # name -> path
  local t sysroot
  sysroot=$(rustc --print sysroot)
  for t in "$sysroot"/lib/rustlib/*/bin/llvm-"$1" "$(command -v llvm-"$1" || true)" \
    $(compgen -c "llvm-$1-" 2>/dev/null | sort -V | tail -1) "$(command -v arm-none-eabi-"$1" || true)"; do
    if [ -n "$t" ] && command -v "$t" >/dev/null 2>&1; then
      command -v "$t"
      return
    fi
  done
  return 1
}
if ! tool objdump >/dev/null; then
  echo "installing binutils-arm-none-eabi" >&2
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq binutils-arm-none-eabi >/dev/null
fi
OBJDUMP=$(tool objdump)
NM=$(tool nm)
SIZE=$(tool size)

(cd embedded/m4-harness && cargo build --release --bins)
elf_dir="$root/embedded/m4-harness/target/thumbv7em-none-eabihf/release"
f32_elf="$elf_dir/m4-harness"
f64_elf="$elf_dir/m4-harness-f64"

QEMU=(qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none
  -icount shift=0 -semihosting-config enable=on,target=native)
run() { # elf output
  timeout 300 "${QEMU[@]}" -kernel "$1" >"$2"
}
run "$f32_elf" "$out/m4-f32.txt"
run "$f32_elf" "$out/m4-f32.again.txt"
if cmp -s "$out/m4-f32.txt" "$out/m4-f32.again.txt"; then det=true; else det=false; fi
run "$f64_elf" "$out/m4-f64.txt"
python3 scripts/bench_tools.py m4-parse "$out/m4-f32.txt" >"$out/m4-f32.json"
python3 scripts/bench_tools.py m4-parse "$out/m4-f64.txt" >"$out/m4-f64.json"
python3 scripts/bench_tools.py elf "$f32_elf" "$OBJDUMP" "$NM" 'run_steps(?!_n)' >"$out/m4-f32-elf.json"
read -r text data bss < <("$SIZE" -A -d "$f32_elf" 2>/dev/null | awk '
  $1 ~ /^\.(text|rodata|vector_table)$/ {t += $2} $1 == ".data" {d += $2} $1 == ".bss" {b += $2}
  END {print t + 0, d + 0, b + 0}')
printf '{"text": %d, "data": %d, "bss": %d, "deterministic": %s, "size_tool": "%s"}\n' \
  "$text" "$data" "$bss" "$det" "$SIZE" >"$out/m4-size.json"

cat "$out/m4-f32.txt"
python3 - "$out" <<'PY'
import json, sys
d = sys.argv[1]
m, md, e = (json.load(open(f"{d}/{n}.json")) for n in ("m4-f32", "m4-f64", "m4-f32-elf"))
print(f"instructions per tick: {m['instr_per_tick']:.4f}")
for p, s in m["steps"].items():
    print(f"{p:6s} f32 {s['instr_per_step']:9.1f} instructions/step   f64 {md['steps'][p]['instr_per_step']:9.1f}")
print(f"size_of BacksteppingSmc<f32,7> = {m['size_of']['controller']} B, stack per step = {m['stack_bytes']} B, step code = {e['step_code_bytes']} B")
print("soft-double symbols in the f32 binary:", e["soft_double_symbols"] or "none")
PY
[ "$det" = true ] || { echo "error: two QEMU runs of the f32 harness differ" >&2; exit 1; }
if python3 -c "import json,sys; sys.exit(1 if json.load(open('$out/m4-f32-elf.json'))['soft_double_symbols'] else 0)"; then
  echo "ok: the f32 harness links no software double-precision routine"
else
  echo "error: the f32 harness links software double precision (see $out/m4-f32-elf.json)" >&2
  exit 1
fi
