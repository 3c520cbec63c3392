#!/usr/bin/env python3
"""Modules of a crate that import each other in a circle (issue 30,
acceptance 7): each source file is a module (`a/b.rs` and `a/b/mod.rs` are
`a::b`; a test module `tests.rs` or `tests/` is left out); a `use` of
`crate::x::y::Item`, `super::...` or `self::...` (inline `crate::x::y::f(..)`
paths too) is an edge to the longest module path it names. Submodules are
folded into their top-level module of the crate (`strict::law::state` is
`strict`), except inside a folder whose own modules are compared with each
other (`--depth 2`). Prints every cycle (a strongly connected component of
two or more modules) and exits 1 if there is one.

    python3 scripts/module_cycles.py [--depth N] [CRATE_SRC_DIR ...]
"""
import argparse
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CRATES = ["src", "crates/bsmc-core/src", "crates/bsmc-sim/src", "crates/bsmc-log/src",
          "crates/bsmc-py/src"]


def modules(src):
    """module path (tuple) -> file"""
    out = {}
    for d, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            rel = os.path.relpath(os.path.join(d, f), src)[:-3].split(os.sep)
            if rel[-1] in ("mod",):
                rel = rel[:-1]
            if rel in (["lib"], ["main"]):
                rel = []
            if "tests" in rel:
                continue
            out[tuple(rel)] = os.path.join(d, f)
    return out


PATH = re.compile(r"\b(crate|super|self)((?:::\w+)+)")
USE_GROUP = re.compile(r"\buse\s+(crate|super|self)((?:::\w+)*)::\{([^;]*)\};", re.S)


def strip(text):
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    # test modules inside a file
    i = text.find("#[cfg(test)]")
    return text if i < 0 else text[:i]


def targets(mod, text, known):
    found = set()
    def resolve(head, rest):
        base = {"crate": (), "self": mod}.get(head)
        if base is None:  # super
            base = mod[:-1]
        parts = [p for p in rest.split("::") if p]
        while parts and parts[0] == "super":
            base = base[:-1]
            parts = parts[1:]
        path = base + tuple(parts)
        while path and path not in known:
            path = path[:-1]
        return path
    for m in USE_GROUP.finditer(text):
        head, prefix, body = m.group(1), m.group(2), m.group(3)
        for item in re.split(r",", body):
            item = item.strip().split(" as ")[0].strip()
            item = re.sub(r"::\{.*", "", item)
            if item:
                found.add(resolve(head, prefix + "::" + item))
    for m in PATH.finditer(text):
        found.add(resolve(m.group(1), m.group(2)))
    return found


def fold(path, depth):
    return path[:depth] if len(path) > depth else path


def scc(graph):
    index, low, stack, on, out, n = {}, {}, [], set(), [], [0]
    def visit(v):
        index[v] = low[v] = n[0]; n[0] += 1
        stack.append(v); on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w); low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop(); on.discard(w); comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))
    sys.setrecursionlimit(10000)
    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def cycles(src, depth):
    known = modules(src)
    found = []
    # compare modules at each folder level up to `depth`
    for level in range(1, depth + 1):
        groups = {}
        for mod, f in known.items():
            if len(mod) < level:
                continue
            parent = mod[:level - 1]
            a = fold(mod, level)
            for t in targets(mod, strip(open(f, encoding="utf-8").read()), known):
                if len(t) < level or t[:level - 1] != parent:
                    continue
                b = fold(t, level)
                if a != b:
                    groups.setdefault(parent, {}).setdefault(a, set()).add(b)
        for parent, graph in groups.items():
            for comp in scc(graph):
                found.append(" <-> ".join("::".join(c) for c in comp))
    return found


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--depth", type=int, default=2)
    ap.add_argument("dirs", nargs="*")
    args = ap.parse_args()
    bad = 0
    for d in args.dirs or CRATES:
        src = os.path.join(ROOT, d)
        c = cycles(src, args.depth)
        print(f"module_cycles: {d}: {len(c)} cycle(s)" + "".join(f"\n  {x}" for x in c))
        bad += len(c)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
