#!/usr/bin/env python3
"""What `--mcap` adds to a 20 s `paper-sim` BSDFC run through the CLI
(issue 34, acceptance 3): wall clock of `bsmc run -s paper-sim -p bsdfc`
against the same with `--mcap FILE` (protobuf, zstd: the defaults), in
pairs run alternately, the medians and their ratio (the issue asks at most
1.5x on the 2-core machine), and the spread of the pairs' own ratios (the
shared host's load moves them). Then what the machine gives two busy threads:
two unlogged runs started at once against one (the logged run's encoding
and its compression run on two threads). Standard library only.

    python3 scripts/cli_logging_cost.py [--bsmc target/release/bsmc] [--pairs 9] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bsmc", default="target/release/bsmc")
    ap.add_argument("--pairs", type=int, default=9)
    ap.add_argument("--json", help="write the medians here")
    a = ap.parse_args()
    plain_cmd = [a.bsmc, "run", "-s", "paper-sim", "-p", "bsdfc"]
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "run.mcap")
        logged_cmd = plain_cmd + ["--mcap", log]

        def wall(cmd: list) -> float:
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            return time.perf_counter() - t0

        # one of each first (page cache, the log's directory)
        wall(plain_cmd)
        wall(logged_cmd)
        plain, logged = [], []
        for _ in range(a.pairs):
            plain.append(wall(plain_cmd))
            logged.append(wall(logged_cmd))
        size = os.path.getsize(log)
        # how much two busy threads get from the machine: two unlogged runs
        # at once against one (1.0x on two free cores, 2.0x on one)
        def two_at_once() -> float:
            t0 = time.perf_counter()
            ps = [subprocess.Popen(plain_cmd, stdout=subprocess.DEVNULL) for _ in range(2)]
            for p in ps:
                if p.wait() != 0:
                    raise SystemExit("bsmc run failed")
            return time.perf_counter() - t0

        one, two = [], []
        for _ in range(a.pairs):
            one.append(wall(plain_cmd))
            two.append(two_at_once())
    r = {
        "pairs": a.pairs,
        "plain_ms": statistics.median(plain) * 1e3,
        "mcap_ms": statistics.median(logged) * 1e3,
        "log_bytes": size,
    }
    r["ratio"] = r["mcap_ms"] / r["plain_ms"]
    # each pair's own ratio: how far the shared host's load moves the figure
    pair = sorted(lg / pl for pl, lg in zip(plain, logged))
    r["pair_ratio_min"], r["pair_ratio_max"] = pair[0], pair[-1]
    r["two_at_once_ratio"] = statistics.median(two) / statistics.median(one)
    print(f"`bsmc run -s paper-sim -p bsdfc`: median {r['plain_ms']:.1f} ms; with --mcap: "
          f"{r['mcap_ms']:.1f} ms ({r['ratio']:.2f}x, {a.pairs} pairs, alternately; log {size / 1e6:.2f} MB)")
    print(f"the pairs' own ratios: {r['pair_ratio_min']:.2f}x to {r['pair_ratio_max']:.2f}x")
    print(f"two unlogged runs at once: {r['two_at_once_ratio']:.2f}x one run's wall time "
          f"(1.0x when two cores are free for them; the logged run's second thread gets what they get)")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(r, fh, indent=1)


if __name__ == "__main__":
    main()
