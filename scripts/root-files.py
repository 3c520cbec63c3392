#!/usr/bin/env python3
"""The test suite must leave the files a user keeps in the repository
untouched: `snapshot OUT` records the SHA-256 of every file under the
repository (build products under target/, the Python extension, caches,
virtualenvs and .git excluded; a file over 64 MB by its size and
modification time), `check OUT` compares and fails on a file changed, removed or
created. scripts/test.sh brackets the whole suite with the two calls, so a test
that writes run.csv or identified.toml into the root (the names the README's
commands write) fails the suite instead of overwriting the user's copy.
"""
import hashlib
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# build products and caches the suite is allowed to write (all gitignored)
SKIP_DIRS = {".git", "target", "__pycache__", ".pytest_cache", ".mypy_cache"}
SKIP_FILES = {os.path.join("python", "bsmc", "_bsmc.abi3.so")}


def snapshot():
    files = {}
    for top, dirs, names in os.walk(ROOT):
        # a user's virtualenv in the checkout is theirs, and large: the
        # suite installs into target/py-venv only
        dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.endswith(".egg-info")
                         and not os.path.isfile(os.path.join(top, d, "pyvenv.cfg")))
        for name in names:
            path = os.path.join(top, name)
            rel = os.path.relpath(path, ROOT)
            if rel in SKIP_FILES or not os.path.isfile(path) or os.path.islink(path):
                continue
            files[rel] = fingerprint(path)
    return files


# a user's data file this large (a long log, a dataset) is compared by size
# and modification time instead of read whole twice per suite
HASH_LIMIT_BYTES = 64 << 20


def fingerprint(path):
    st = os.stat(path)
    if st.st_size > HASH_LIMIT_BYTES:
        return f"size {st.st_size} mtime_ns {st.st_mtime_ns}"
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def main():
    if len(sys.argv) != 3 or sys.argv[1] not in ("snapshot", "check"):
        sys.exit("usage: root-files.py snapshot|check FILE")
    mode, out = sys.argv[1:]
    now = snapshot()
    if mode == "snapshot":
        with open(out, "w", encoding="utf-8") as f:
            json.dump(now, f)
        print(f"recorded {len(now)} files under {ROOT}")
        return
    with open(out, encoding="utf-8") as f:
        before = json.load(f)
    changed = sorted(p for p in before.keys() & now.keys() if before[p] != now[p])
    removed = sorted(before.keys() - now.keys())
    created = sorted(now.keys() - before.keys())
    if changed or removed or created:
        lines = [f"  changed {p}" for p in changed] + [f"  removed {p}" for p in removed] \
            + [f"  created {p}" for p in created]
        sys.exit("the test suite wrote into the repository (tests must write to temporary "
                 "directories only):\n" + "\n".join(lines))
    print(f"repository files untouched by the suite ({len(now)} files, SHA-256 before and after)")


if __name__ == "__main__":
    main()
