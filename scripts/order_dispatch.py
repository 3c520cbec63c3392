#!/usr/bin/env python3
"""One place decides the order (issue 30, acceptance 3): outside
`bsmc-sim`'s dispatch (`dispatch.rs`: `Scenario::at_order`, the one match
from plant kind to order and plant type; `sim_plant.rs`, `any_controller.rs`,
`any_baseline.rs`: the enums over the orders, each matching its own
variants) no source file of the CLI, the reports, the MCAP export, the
loop, the analysis or the Python bindings branches on the plant kind or
the order. A line counts as a branch when it

- names a plant kind variant (`PlantKind::Link`, ...),
- compares an order (`.order() == 3`, `order > 2`, `N == 2`, ...),
- matches on one (`match s.order()`, `match order`, `match ...kind`),
- picks an order by a literal (`strict_config::<3>`, `reference_n::<4>`,
  `analyze_order_n::<3>`, ...), or
- builds one kind's plant (`link_plant()`, `motor_link()`,
  `flexible_joint()`).

Comments, strings and `#[cfg(test)]` modules are left out. Prints every
branch found and exits 1 if there is one; `--self-test` plants one in a copy
of a checked file and fails unless it is found.

    python3 scripts/order_dispatch.py [--self-test]
"""
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# the CLI and its reports, the bindings: every file
TREES = ["src", "crates/bsmc-py/src"]
# bsmc-sim: the MCAP export, the loop, the analysis
FILES = [
    "crates/bsmc-sim/src/mcap_export.rs",
    "crates/bsmc-sim/src/closed_loop.rs",
    "crates/bsmc-sim/src/runner.rs",
    "crates/bsmc-sim/src/runner_baseline.rs",
    "crates/bsmc-sim/src/analysis.rs",
    "crates/bsmc-sim/src/analysis/order_n.rs",
    "crates/bsmc-sim/src/analysis/render.rs",
    "crates/bsmc-sim/src/analysis_baseline.rs",
]

PATTERNS = [
    (re.compile(r"\bPlantKind::"), "names a plant kind"),
    (re.compile(r"\border\(\)\s*(==|!=|<=|>=|<|>)"), "compares the order"),
    (re.compile(r"\b(order|N)\s*(==|!=|<=|>=)\s*\d"), "compares an order"),
    (re.compile(r"\b(order|N)\s*[<>]\s*\d"), "compares an order"),
    (re.compile(r"\bmatch\b[^{;]*\b(order\b|order\(\)|kind\b)"), "matches on the order or kind"),
    (re.compile(r"::<\s*[2-8]\s*[,>]"), "picks an order by a literal"),
    (re.compile(r"\b(link_plant|motor_link|flexible_joint)\(\)"), "builds one kind's plant"),
]


def strip(text):
    """The code of a file: comments and strings blanked (lines kept), its
    test module cut."""
    i = text.find("#[cfg(test)]")
    if i >= 0:
        text = text[:i]
    text = re.sub(r"/\*.*?\*/", lambda m: re.sub(r"[^\n]", " ", m.group(0)), text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    return re.sub(r'"(?:\\.|[^"\\\n])*"', '""', text)


def files():
    out = [os.path.join(ROOT, f) for f in FILES]
    for tree in TREES:
        for d, _, names in os.walk(os.path.join(ROOT, tree)):
            out += [os.path.join(d, n) for n in sorted(names) if n.endswith(".rs")]
    return out


def branches(path, text):
    found = []
    for no, line in enumerate(strip(text).split("\n"), 1):
        for pat, what in PATTERNS:
            if pat.search(line):
                found.append(f"{os.path.relpath(path, ROOT)}:{no}: {what}: {line.strip()}")
                break
    return found


def main():
    if "--self-test" in sys.argv:
        path = os.path.join(ROOT, "crates/bsmc-sim/src/mcap_export.rs")
        with open(path) as f:
            text = f.read()
        planted = text.replace("pub fn run_info(", "fn planted(s: &Scenario) -> bool {\n"
                               "    s.order() > 2 // a branch\n}\n\npub fn run_info(", 1)
        if not branches(path, planted) or branches(path, text):
            print("order_dispatch: self-test FAILED (a planted branch not found, or a clean file flagged)")
            return 1
        print("order_dispatch: self-test ok")
        return 0
    found = []
    for path in files():
        with open(path) as f:
            found += branches(path, f.read())
    for line in found:
        print(line)
    print(f"order_dispatch: {len(found)} branch(es) on the order outside the dispatch")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
