#!/usr/bin/env python3
"""Helpers of the benchmark scripts; standard library only.

  bench_tools.py cg-total FILE                      total Ir of a callgrind output file
  bench_tools.py cg-profile OUT1 N1 OUT2 N2 [TOP]   self Ir per step by function (difference of two runs), TSV
  bench_tools.py cg-loop FILE [STDOUT]              closed-loop run: total, plant, controller, libm Ir, plant libm calls -> JSON
  bench_tools.py m4-parse QEMU_OUTPUT               the harness's key=value lines -> JSON
  bench_tools.py elf ELF OBJDUMP NM ROOT            soft-double symbols and callers, code reachable from ROOT -> JSON
  bench_tools.py report RESULTS_DIR                 BENCHMARKS.md on stdout, from RESULTS_DIR/*.json and criterion/
"""

import json
import os
import re
import subprocess
import sys
from collections import defaultdict

from bench_report import is_libm, report

# --- callgrind ---------------------------------------------------------------


def cg_total(path):
    with open(path) as f:
        for line in f:
            if line.startswith("totals:") or line.startswith("summary:"):
                return int(line.split()[1])
    raise SystemExit(f"{path}: no totals line")


def annotate(path, mode):
    """callgrind_annotate's text for one view (`--inclusive=no|yes`, `--tree=caller`)."""
    return subprocess.run(
        ["callgrind_annotate", mode, "--threshold=100", "--auto=no", path],
        check=True,
        capture_output=True,
        text=True,
    ).stdout


def cg_self_by_function(path):
    """Self Ir by `file: function` (callgrind_annotate's function table; code
    inlined into a function is listed under the file it came from)."""
    out = annotate(path, "--inclusive=no")
    costs = defaultdict(int)
    pat = re.compile(r"^\s*([\d,]+)\s+\([\s\d.]+%\)\s+(.*)$")
    in_table = False
    for line in out.splitlines():
        if re.match(r"^Ir\s+file:function", line):
            in_table = True
            continue
        m = pat.match(line)
        if not in_table or not m:
            continue
        rest = re.sub(r"\s+\[[^\]]*\]$", "", m.group(2))
        # "file:function"; the file part has no ':' (Rust paths in the name do).
        file, fn = rest.split(":", 1) if ":" in rest else ("???", rest)
        costs[f"{os.path.basename(file)}: {fn}"] += int(m.group(1).replace(",", ""))
    return costs


def cg_inclusive(path, pattern):
    """Largest inclusive Ir among the functions whose name matches `pattern`
    (the real, non-inlined symbol carries the whole cost)."""
    out = annotate(path, "--inclusive=yes")
    best = 0
    pat = re.compile(r"^\s*([\d,]+)\s+\([\s\d.]+%\)\s+(.*)$")
    for line in out.splitlines():
        m = pat.match(line)
        if m and re.search(pattern, m.group(2)):
            best = max(best, int(m.group(1).replace(",", "")))
    return best


def cg_calls_from(path, caller_pattern):
    """{libm function: number of calls from callers matching `caller_pattern`}
    (callgrind_annotate's caller tree)."""
    out = annotate(path, "--tree=caller")
    calls = defaultdict(int)
    callers = []
    caller_pat = re.compile(r"^\s*[\d,]+\s+\([\s\d.]+%\)\s+<\s+(.*)\s+\(([\d,]+)x\)")
    callee_pat = re.compile(r"^\s*[\d,]+\s+\([\s\d.]+%\)\s+\*\s+(.*?)(\s+\[[^\]]*\])?$")
    for line in out.splitlines():
        m = caller_pat.match(line)
        if m:
            callers.append((m.group(1), int(m.group(2).replace(",", ""))))
            continue
        m = callee_pat.match(line)
        if m:
            fn = m.group(1).split(":", 1)[-1]
            if is_libm(fn):
                name = re.sub(r"^(__)?(ieee754_)?|(_fma)?(@.*)?$", "", fn)
                calls[name] += sum(n for c, n in callers if re.search(caller_pattern, c))
        callers = []
    return dict(calls)


def cg_loop(path, stdout_path=None):
    """The closed-loop run's split: total, plant, controller, libm; top self
    costs; the maths-library calls the plant makes; the split sub-steps
    (from the run's own output, if given)."""
    total = cg_total(path)
    splits = None
    if stdout_path:
        m = re.search(r"\((\d+) rejected or split\)", open(stdout_path).read())
        splits = int(m.group(1)) if m else None
    plant = cg_inclusive(path, r"Plant::advance")
    ctl = cg_inclusive(path, r"BacksteppingSmc<T,_>::step")
    self_costs = cg_self_by_function(path)
    libm = sum(c for f, c in self_costs.items() if is_libm(f))
    by_fn = defaultdict(int)
    for f, c in self_costs.items():
        by_fn[f.split(": ", 1)[-1]] += c
    top = sorted(((c, short_name(f)) for f, c in by_fn.items()), reverse=True)[:8]
    json.dump(
        {
            "total": total,
            "plant": plant,
            "controller": ctl,
            "libm": libm,
            "top": top,
            "splits": splits,
            "plant_calls": {k: n for k, n in cg_calls_from(path, r"Plant::advance").items() if n},
        },
        sys.stdout,
    )
    print()


def short_name(fn):
    fn = re.sub(r"\{\{closure\}\}", "closure", fn)
    fn = fn.replace("bsmc_core::controller::BacksteppingSmc<T,_>::step", "BacksteppingSmc::step")
    return fn


def cg_profile(out1, n1, out2, n2, top=14):
    a, b = cg_self_by_function(out1), cg_self_by_function(out2)
    dn = n2 - n1
    rows = []
    for fn in set(a) | set(b):
        d = (b.get(fn, 0) - a.get(fn, 0)) / dn
        if abs(d) >= 0.5:
            rows.append((d, fn))
    loop = sum(d for d, fn in rows if "run_steps" in fn)
    rows = sorted((r for r in rows if "run_steps" not in r[1]), reverse=True)
    for d, fn in rows[:top]:
        print(f"{d:.1f}\t{short_name(fn)}")
    rest = sum(d for d, _ in rows[top:])
    if rest:
        print(f"{rest:.1f}\t(all other functions)")
    print(f"{loop:.1f}\trun_steps (bench loop and input)")


# --- Cortex-M4F harness output ----------------------------------------------


def m4_parse(path):
    result = {"steps": {}, "lines": []}
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            result["lines"].append(line)
            head, *pairs = line.split()
            kv = dict(p.split("=", 1) for p in pairs if "=" in p)
            if head == "harness":
                result["scalar"] = kv["scalar"]
            elif head == "size_of":
                result["size_of"] = {k: int(v) for k, v in kv.items()}
            elif head == "calibration":
                c = {k: int(v) for k, v in kv.items()}
                instr = 2 * (c["spin_b"] - c["spin_a"])
                result["calibration"] = c
                result["instr_per_tick"] = instr / (c["ticks_b"] - c["ticks_a"])
            elif head == "steps":
                p = kv.pop("preset")
                s = {k: int(v) for k, v in kv.items()}
                ipt = result["instr_per_tick"]
                s["instr_per_step"] = (s["ticks2"] - s["ticks1"]) * ipt / (s["n2"] - s["n1"])
                # one tick of uncertainty at each of the four timer reads
                s["resolution"] = 2 * ipt / (s["n2"] - s["n1"])
                result["steps"][p] = s
            elif head == "extremes":
                p = kv.pop("preset")
                e = {k: int(v) for k, v in kv.items()}
                ipt = result["instr_per_tick"]
                e["min_instr"] = e["min_ticks"] * ipt
                e["max_instr"] = e["max_ticks"] * ipt
                result.setdefault("extremes", {})[p] = e
            elif head == "stack":
                if kv.get("preset", "bsdfc") == "bsdfc":
                    result["stack_bytes"] = int(kv["bytes"])
                else:
                    result.setdefault("stack_by_case", {})[kv["preset"]] = int(kv["bytes"])
            elif head == "done":
                result["done"] = True
            elif head.startswith("error") or head.startswith("panic"):
                raise SystemExit(f"harness failed: {line}")
    if not result.get("done"):
        raise SystemExit(f"{path}: the harness did not finish")
    json.dump(result, sys.stdout, indent=1)
    print()


# --- ELF analysis --------------------------------------------------------------

SOFT_DOUBLE = re.compile(
    r"^(__aeabi_(d[a-z0-9]+|f2d|i2d|ui2d|l2d|ul2d)|__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord)df[23]|__extendsfdf2|__truncdfsf2|__float(un)?(si|di)df|__fix(uns)?df(si|di))$"
)


def elf(path, objdump, nm, root):
    syms = {}  # address -> (name, size)
    names = {}
    for line in subprocess.run(
        [nm, "-S", "--defined-only", path], check=True, capture_output=True, text=True
    ).stdout.splitlines():
        parts = line.split()
        if len(parts) == 4:
            addr, size, kind, name = parts
            a = int(addr, 16) & ~1
            syms[a] = (name, int(size, 16), kind)
            names[name] = a
    demangled = {}
    for line in subprocess.run(
        [nm, "-S", "-C", "--defined-only", path], check=True, capture_output=True, text=True
    ).stdout.splitlines():
        parts = line.split(maxsplit=3)
        if len(parts) == 4:
            demangled[int(parts[0], 16) & ~1] = parts[3]
    soft = sorted(n for n in names if SOFT_DOUBLE.match(n))

    # call graph from the disassembly: bl / b.w / b to a symbol
    calls = defaultdict(set)
    current = None
    head = re.compile(r"^([0-9a-f]+) <(.+)>:$")
    call = re.compile(r"\t(bl|blx|b|b\.w)\t(?:0x)?([0-9a-f]+) <([^>+]+)>")
    dis = subprocess.run(
        [objdump, "-d", "--no-show-raw-insn", path], check=True, capture_output=True, text=True
    ).stdout
    for line in dis.splitlines():
        m = head.match(line)
        if m:
            a = int(m.group(1), 16)
            if a in syms:
                current = a
            continue
        m = call.search(line)
        if m and current is not None:
            t = int(m.group(2), 16) & ~1
            if t in syms and t != current:
                calls[current].add(t)
    callers_of_soft = defaultdict(int)
    for src, dsts in calls.items():
        for d in dsts:
            if SOFT_DOUBLE.match(syms[d][0]) and not SOFT_DOUBLE.match(syms[src][0]):
                callers_of_soft[demangled.get(src, syms[src][0])] += 1

    roots = [a for a, n in demangled.items() if re.search(root, n)]
    seen, todo = set(), list(roots)
    while todo:
        a = todo.pop()
        if a in seen:
            continue
        seen.add(a)
        todo.extend(calls.get(a, ()))
    reach = sorted(((syms[a][1], demangled.get(a, syms[a][0])) for a in seen), reverse=True)
    json.dump(
        {
            "soft_double_symbols": soft,
            "soft_double_callers": dict(callers_of_soft),
            "step_code_bytes": sum(s for s, _ in reach),
            "step_code": [[s, re.sub(r"::h[0-9a-f]{16}$", "", n)] for s, n in reach],
        },
        sys.stdout,
        indent=1,
    )
    print()


# --- BENCHMARKS.md -----------------------------------------------------------


def main():
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "cg-total":
        print(cg_total(args[0]))
    elif cmd == "cg-loop":
        cg_loop(args[0], args[1] if len(args) > 1 else None)
    elif cmd == "cg-profile":
        cg_profile(args[0], int(args[1]), args[2], int(args[3]), *(int(a) for a in args[4:5]))
    elif cmd == "m4-parse":
        m4_parse(args[0])
    elif cmd == "elf":
        elf(*args)
    elif cmd == "report":
        report(args[0])
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main()
