#!/usr/bin/env python3
"""The API docs: `cargo doc` of the library crates builds without warnings
(broken or private intra-doc links fail it), and every public item is
documented once: each crate's item list (`all.html`) names it once, and the
crate root has no "Re-exports" section (a type exported both from a public
module and from the root is listed in both places)."""
import collections
import os
import re
import subprocess
import sys

CRATES = ["bsmc-core", "bsmc-sim", "bsmc-log"]
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
env = dict(os.environ, RUSTDOCFLAGS="-D warnings")
# bsmc-log's optional `live` feature documented too (as docs.rs does: all-features)
cmd = (["cargo", "doc", "--no-deps", "--quiet", "--features", "bsmc-log/live"]
       + [a for c in CRATES for a in ("-p", c)])
if subprocess.run(cmd, cwd=root, env=env).returncode != 0:
    sys.exit("check-docs: FAILED: cargo doc reported warnings (see above)")
bad = []
for crate in CRATES:
    name = crate.replace("-", "_")
    html = open(os.path.join(root, "target", "doc", name, "all.html"), encoding="utf-8").read()
    items = re.findall(r'<li><a href="([^"]+\.html)">', html)
    counts = collections.Counter(os.path.basename(i) for i in items)
    twice = sorted(k for k, n in counts.items() if n > 1)
    if twice:
        bad.append(f"{crate}: listed more than once: {', '.join(twice)}")
    index = open(os.path.join(root, "target", "doc", name, "index.html"), encoding="utf-8").read()
    # the one re-export allowed: a dependency whose types the public API uses
    # (bsmc_core::nalgebra), which has no module of ours to be documented at
    reexports = re.findall(r'id="reexport\.([\w:]+)"', index)
    if 'id="reexports"' in index and set(reexports) - {"nalgebra"}:
        bad.append(f"{crate}: the crate root lists re-exports (each is also documented at its module)")
        twice = ["re-exports"]
    if not twice:
        print(f"check-docs: {crate}: {len(items)} public items, each listed once")
if bad:
    sys.exit("check-docs: FAILED:\n  " + "\n  ".join(bad))
