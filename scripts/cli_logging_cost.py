#!/usr/bin/env python3
"""What `--mcap` adds to a 20 s `paper-sim` BSDFC run through the CLI
(issue 34, acceptance 3): wall clock of `bsmc run -s paper-sim -p bsdfc`
against the same with `--mcap FILE` (protobuf, zstd: the defaults), in
pairs run alternately, the medians and their ratio (the issue asks at most
1.5x on the 2-core machine, median of 9 pairs), and the spread of the
pairs' own ratios. Then what the machine gives two busy threads: two
unlogged runs started at once against one (the logged run's encoding and
its compression run on two threads; 1.0x when two cores are free for them).

The shared host moves both figures from minute to minute (the unlogged
run between about 12 and 20 ms), so the measurement is made `--sets`
times, one after the other: each set its pairs and its two-at-once
figure. The headline is the set with the median ratio; every set is
reported, and how many met the bound. Standard library only.

    python3 scripts/cli_logging_cost.py [--bsmc target/release/bsmc] [--pairs 9] [--sets 5] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time

BOUND = 1.5


def wall(cmd: list) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def two_at_once(cmd: list) -> float:
    t0 = time.perf_counter()
    ps = [subprocess.Popen(cmd, stdout=subprocess.DEVNULL) for _ in range(2)]
    codes = [p.wait() for p in ps]
    dt = time.perf_counter() - t0
    if any(codes):
        raise SystemExit("bsmc run failed")
    return dt


def one_set(plain_cmd: list, logged_cmd: list, pairs: int) -> dict:
    """`pairs` alternating pairs (each other one logged first), then as
    many of one run against two at once."""
    plain, logged = [], []
    for k in range(pairs):
        if k % 2:
            logged.append(wall(logged_cmd))
            plain.append(wall(plain_cmd))
        else:
            plain.append(wall(plain_cmd))
            logged.append(wall(logged_cmd))
    one, two = [], []
    for _ in range(pairs):
        one.append(wall(plain_cmd))
        two.append(two_at_once(plain_cmd))
    r = {
        "plain_ms": statistics.median(plain) * 1e3,
        "mcap_ms": statistics.median(logged) * 1e3,
    }
    r["ratio"] = r["mcap_ms"] / r["plain_ms"]
    # each pair's own ratio: how far the shared host's load moves the figure
    pair = sorted(lg / pl for pl, lg in zip(plain, logged))
    r["pair_ratio_min"], r["pair_ratio_max"] = pair[0], pair[-1]
    r["two_at_once_ratio"] = statistics.median(two) / statistics.median(one)
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bsmc", default="target/release/bsmc")
    ap.add_argument("--pairs", type=int, default=9)
    ap.add_argument("--sets", type=int, default=5)
    ap.add_argument("--json", help="write the medians here")
    a = ap.parse_args()
    if a.pairs < 1 or a.sets < 1:
        raise SystemExit("--pairs and --sets must be at least 1")
    plain_cmd = [a.bsmc, "run", "-s", "paper-sim", "-p", "bsdfc"]
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "run.mcap")
        logged_cmd = plain_cmd + ["--mcap", log]
        # one of each first (page cache, the log's directory)
        wall(plain_cmd)
        wall(logged_cmd)
        sets = [one_set(plain_cmd, logged_cmd, a.pairs) for _ in range(a.sets)]
        size = os.path.getsize(log)
    for i, s in enumerate(sets, 1):
        print(f"set {i}: {s['plain_ms']:.1f} ms unlogged, {s['mcap_ms']:.1f} ms with --mcap: "
              f"{s['ratio']:.2f}x (pairs {s['pair_ratio_min']:.2f}x to {s['pair_ratio_max']:.2f}x); "
              f"two unlogged runs at once {s['two_at_once_ratio']:.2f}x one")
    # the headline: the set with the median ratio (of an even count, the
    # upper middle one: the less flattering)
    by_ratio = sorted(sets, key=lambda s: s["ratio"])
    r = dict(by_ratio[len(sets) // 2])
    r.update({"pairs": a.pairs, "log_bytes": size, "sets": sets})
    within = sum(s["ratio"] <= BOUND for s in sets)
    of_sets = f"the median of {a.sets} sets of {a.pairs} pairs" if a.sets > 1 else f"{a.pairs} pairs"
    print(f"`bsmc run -s paper-sim -p bsdfc`: median {r['plain_ms']:.1f} ms; with --mcap: "
          f"{r['mcap_ms']:.1f} ms ({r['ratio']:.2f}x, {of_sets}, "
          f"alternately; log {size / 1e6:.2f} MB)")
    print(f"that set's pairs: {r['pair_ratio_min']:.2f}x to {r['pair_ratio_max']:.2f}x; "
          f"two unlogged runs at once: {r['two_at_once_ratio']:.2f}x one run's wall time "
          f"(1.0x when two cores are free for them; the logged run's second thread gets what they get)")
    print(f"sets within {BOUND}x: {within} of {a.sets}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(r, fh, indent=1)


if __name__ == "__main__":
    main()
