"""The panels of the shipped Foxglove layout, drawn from an MCAP log: what
Foxglove shows when it opens the log with `docs/foxglove/bsmc-layout.json`
(a figure instead of a screenshot: every panel of the layout is a Plot, and
this draws each one's message paths, labels and title from the layout file,
read with the official `mcap` reader and its protobuf decoder).

    python foxglove_layout.py [--mcap run.mcap] [--layout docs/foxglove/bsmc-layout.json] [--out foxglove-layout.svg]

Without --mcap, simulates `paper-sim-disturbed` with BSDFC (--t-end seconds,
default 12: its first voltage pulse at 5 s and the payload change at 10 s)
and logs it with `Run.to_mcap` first.
"""

from __future__ import annotations

import argparse
import importlib
import json
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Tuple

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402

import bsmc  # noqa: E402

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "bsmc-layout.json"


def panel_order(node: Any) -> List[str]:
    """The layout tree's panel ids, left to right, top to bottom."""
    if isinstance(node, str):
        return [node]
    return panel_order(node["first"]) + panel_order(node["second"])


def read_log(path: Path) -> Dict[str, List[Tuple[float, Any]]]:
    """Every decoded message by topic as (t, message), t = log time - the
    log's start (s)."""
    reader_mod = importlib.import_module("mcap.reader")
    decoder_mod = importlib.import_module("mcap_protobuf.decoder")
    by_topic: Dict[str, List[Tuple[float, Any]]] = {}
    with open(path, "rb") as f:
        reader = reader_mod.make_reader(f, decoder_factories=[decoder_mod.DecoderFactory()])
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        start = int(meta["bsmc.run"]["log_start_ns"])
        for _s, channel, message, decoded in reader.iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(
                ((message.log_time - start) / 1e9, decoded))
    return by_topic


def value(message: Any, field: str) -> float:
    for name in field.split("."):
        message = getattr(message, name)
    return float(message)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mcap", default=None, help="a bsmc log (protobuf)")
    ap.add_argument("--layout", default=str(LAYOUT))
    ap.add_argument("--t-end", type=float, default=12.0)
    ap.add_argument("--out", default="foxglove-layout.svg")
    a = ap.parse_args()
    layout = json.loads(Path(a.layout).read_text())
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(a.mcap) if a.mcap else Path(tmp) / "run.mcap"
        if not a.mcap:
            bsmc.simulate("paper-sim-disturbed", "bsdfc", t_end=a.t_end).to_mcap(log)
        by_topic = read_log(log)
    ids = panel_order(layout["layout"])
    rows = (len(ids) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(13, 2.6 * rows), sharex=True, squeeze=False)
    # the layout's two columns of panels, each read top to bottom
    cells = [axes[i % rows][i // rows] for i in range(len(ids))]
    for ax, pid in zip(cells, ids):
        panel = layout["configById"][pid]
        for p in panel["paths"]:
            topic, field = p["value"].split(".", 1)
            msgs = by_topic[topic]
            ax.plot([t for t, _ in msgs], [value(m, field) for _, m in msgs], lw=0.8,
                    label=p.get("label") or p["value"])
        ax.set_title(panel["title"], fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"docs/foxglove/bsmc-layout.json on {Path(a.mcap).name if a.mcap else 'paper-sim-disturbed, BSDFC'}")
    fig.tight_layout()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    print(f"wrote {out}: {len(ids)} panels, "
          f"{sum(len(layout['configById'][i]['paths']) for i in ids)} series")


if __name__ == "__main__":
    main()
