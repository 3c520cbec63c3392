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

- names a variant of the enums over the orders (`AnyPlant::Link`,
  `AnyController::N2`, `AnyOrder::O1`, ...: matching them is deciding the
  order again).

Comments, strings and inline `#[cfg(test)] mod .. { }` blocks are left out. Not checked:
the rest of `bsmc-sim`, where a scenario is built for its plant kind
(`scenario/`), and the parts whose content differs per order rather than
dispatching on it (the gain search's parameter sets, `tune/params.rs`; the
excitation, n = 2 only, `excite.rs`; identification's order-n note,
`identify/fit.rs`). Prints every branch found and exits 1 if there is one;
`--self-test` plants one branch of each kind in a copy of a checked file
and fails unless each is found (and the clean file passes).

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
    (re.compile(r"\b(AnyPlant|AnyController|AnyOrder)::[A-Z]"), "names an order's variant"),
]

# one line of each kind, for --self-test
PLANTED = [
    "let link = s.plant.kind == PlantKind::Link;",
    "let deep = s.order() > 2;",
    "if order == 2 { return; }",
    "if N < 3 { return; }",
    "match s.order() {",
    "let c = s.strict_config::<3>(preset);",
    "let p = s.motor_link();",
    "let two = matches!(c, AnyController::N2(_));",
]


def blank(m):
    """A match blanked, its line breaks kept."""
    return re.sub(r"[^\n]", " ", m.group(0))


def strip(text):
    """The code of a file: comments and string literals blanked (lines
    kept, multi-line strings too), its inline test module (`#[cfg(test)] mod
    tests { .. }`, the file's last item by convention) cut."""
    text = re.sub(r"/\*.*?\*/", blank, text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r'r(#*)".*?"\1', blank, text, flags=re.S)
    text = re.sub(r'"(?:\\.|[^"\\])*"', blank, text, flags=re.S)
    m = re.search(r"#\[cfg\(test\)\]\s*mod\s+\w+\s*\{", text)
    return text if m is None else text[: m.start()]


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
        if branches(path, text):
            print("order_dispatch: self-test FAILED: the clean file is flagged")
            return 1
        for line in PLANTED:
            planted = text.replace("pub fn run_info(", "fn planted() {\n    " + line
                                   + "\n}\n\npub fn run_info(", 1)
            if len(branches(path, planted)) != 1:
                print(f"order_dispatch: self-test FAILED: {line!r} not found")
                return 1
        print(f"order_dispatch: self-test ok ({len(PLANTED)} planted kinds found)")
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
