#!/usr/bin/env python3
"""Checks that the workspace's declared rust-version is true: no package in the
resolved dependency graph (normal, build and dev-dependencies, every target
platform, as in Cargo.lock) declares a newer rust-version than the workspace
members do. Fails naming every offending package and the version the workspace
would have to declare.

    python3 scripts/check-msrv.py      # from anywhere in the repository

Standard library only; runs `cargo metadata --format-version 1 --locked`, so a
Cargo.lock that is out of date fails too. Packages that declare no
rust-version are not checked (there is nothing to compare).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Dict, List, Tuple

Version = Tuple[int, int, int]


def parse(v: str) -> Version:
    """'1.88' or '1.87.0' -> (1, 88, 0)."""
    parts = [int(p) for p in v.strip().split(".")]
    if not 1 <= len(parts) <= 3:
        raise ValueError(f"not a rust-version: {v!r}")
    parts += [0] * (3 - len(parts))
    return (parts[0], parts[1], parts[2])


def show(v: Version) -> str:
    return f"{v[0]}.{v[1]}" if v[2] == 0 else f"{v[0]}.{v[1]}.{v[2]}"


def main() -> int:
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    cmd = ["cargo", "metadata", "--format-version", "1", "--locked"]
    proc = subprocess.run(cmd, cwd=root, stdout=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        print(f"check-msrv: `{' '.join(cmd)}` failed (exit {proc.returncode})", file=sys.stderr)
        return 1
    meta = json.loads(proc.stdout)

    packages = {p["id"]: p for p in meta["packages"]}
    members = set(meta["workspace_members"])
    resolved = {n["id"] for n in meta["resolve"]["nodes"]} if meta.get("resolve") else set(packages)

    declared: Dict[str, Version] = {}
    for pid in sorted(members):
        p = packages[pid]
        if not p.get("rust_version"):
            print(f"check-msrv: workspace member {p['name']} declares no rust-version", file=sys.stderr)
            return 1
        declared[p["name"]] = parse(p["rust_version"])
    msrv = min(declared.values())
    if len(set(declared.values())) > 1:
        names = ", ".join(f"{n} {show(v)}" for n, v in sorted(declared.items()))
        print(f"check-msrv: workspace members declare different rust-versions ({names});"
              f" checking against the lowest, {show(msrv)}")

    deps: List[Tuple[Version, str, str]] = []
    unchecked = 0
    for pid in resolved - members:
        p = packages[pid]
        if p.get("rust_version"):
            deps.append((parse(p["rust_version"]), p["name"], p["version"]))
        else:
            unchecked += 1
    deps.sort(key=lambda d: (d[0], d[1]), reverse=True)
    if not deps:
        print(f"check-msrv: no dependency declares a rust-version; workspace declares {show(msrv)}")
        return 0

    too_new = [d for d in deps if d[0] > msrv]
    if too_new:
        print(f"check-msrv: FAILED: the workspace declares rust-version = \"{show(msrv)}\","
              f" but {len(too_new)} package(s) in the resolved graph need a newer compiler:",
              file=sys.stderr)
        for v, name, version in too_new:
            print(f"  {name} {version} declares rust-version {show(v)}", file=sys.stderr)
        print(f"Declare rust-version = \"{show(too_new[0][0])}\" in [workspace.package] of"
              " Cargo.toml (the true minimum), or hold those dependencies back.", file=sys.stderr)
        return 1

    top = deps[0][0]
    setters = ", ".join(f"{n} {ver}" for v, n, ver in deps if v == top)
    print(f"check-msrv: ok: workspace declares rust-version {show(msrv)}; the highest any of"
          f" {len(deps)} dependencies declares is {show(top)} ({setters});"
          f" {unchecked} declare none")
    if top < msrv:
        print(f"check-msrv: note: the dependencies would allow {show(top)}; {show(msrv)} is"
              " stricter than they need (fine if the workspace's own code needs it)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
