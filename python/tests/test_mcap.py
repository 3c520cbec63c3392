"""Run.to_mcap writes the bsmc-log format, readable with the `mcap` package."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path
from typing import Any, Dict, List, Tuple

import numpy as np
import pytest

import bsmc

TOPICS = {"/bsmc/reference", "/bsmc/measurement", "/bsmc/control", "/bsmc/estimates",
          "/bsmc/plant"}


def test_to_mcap_round_trip(tmp_path: Path) -> None:
    reader_mod = pytest.importorskip("mcap.reader")
    run = bsmc.simulate("paper-sim-disturbed", "bsdfc", t_end=6.0,
                        overrides={"gains.c1": 30.0})
    path = tmp_path / "run.mcap"
    run.to_mcap(path)
    with open(path, "rb") as f:
        reader = reader_mod.make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic for c in summary.channels.values()}
        assert topics == TOPICS
        for c in summary.channels.values():
            assert c.message_encoding == "json"
            assert summary.schemas[c.schema_id].encoding == "jsonschema"
        n = run.metrics["steps"]
        assert summary.statistics.message_count == 5 * n
        control, reference, plant = [], [], []
        for _schema, channel, message in reader.iter_messages():
            if channel.topic == "/bsmc/control":
                control.append((message.log_time, json.loads(message.data)))
            elif channel.topic == "/bsmc/reference":
                reference.append(json.loads(message.data))
            elif channel.topic == "/bsmc/plant":
                plant.append(json.loads(message.data))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        start = int(meta["bsmc.run"]["log_start_ns"])
        # the log's clock starts at the wall-clock time of the write
        assert abs(start / 1e9 - time.time()) < 600
        assert [t - start for t, _ in control] == [round(t * 1e9) for t in run.t]
        assert reader.get_header().profile == "bsmc.v1"
        assert np.array_equal([m["voltage"] for _, m in control], run.voltage)
        assert np.array_equal([m["terms"]["fwnn"] for _, m in control], run.term_fwnn)
        assert np.array_equal([m["v_dist"] for m in plant], run.v_dist)
        p = bsmc.Plant("paper-sim-disturbed")
        assert [m["y_d_dot"] for m in reference[:50]] == [p.reference_at(t)[1] for t in run.t[:50]]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert {"bsmc.run", "bsmc.config", "bsmc.summary"} <= set(meta)
        assert meta["bsmc.run"]["scenario"] == "paper-sim-disturbed"
        assert meta["bsmc.run"]["preset"] == "bsdfc"
        assert json.loads(meta["bsmc.summary"]["metrics"]) == run.metrics


def test_to_mcap_needs_a_recording(tmp_path: Path) -> None:
    (run,) = bsmc.sweep([bsmc.RunSpec(t_end=0.1)])
    with pytest.raises(bsmc.BsmcError, match="record"):
        run.to_mcap(tmp_path / "x.mcap")
    with pytest.raises(bsmc.BsmcError, match="spec"):
        bsmc.Run(run.metrics, bsmc.simulate("paper-sim", t_end=0.1).to_dict()).to_mcap(
            tmp_path / "y.mcap")


def test_to_mcap_start_secs(tmp_path: Path) -> None:
    reader_mod = pytest.importorskip("mcap.reader")
    run = bsmc.simulate("paper-sim", t_end=0.1)
    run.to_mcap(tmp_path / "zero.mcap", start_secs=0)
    msgs, meta = read_all(tmp_path / "zero.mcap")
    assert meta["bsmc.run"]["log_start_ns"] == "0"
    assert sorted({t for _topic, t, _seq, _data in msgs}) == [round(t * 1e9) for t in run.t]
    with open(tmp_path / "zero.mcap", "rb") as f:
        assert reader_mod.make_reader(f).get_header().profile == "bsmc.v1"
    for bad in (-1.0, float("nan"), 2e10):
        with pytest.raises(ValueError, match="start_secs"):
            run.to_mcap(tmp_path / "bad.mcap", start_secs=bad)


def test_to_mcap_bad_path(tmp_path: Path) -> None:
    run = bsmc.simulate("paper-sim", t_end=0.1)
    with pytest.raises(bsmc.BsmcError):
        run.to_mcap(tmp_path / "no" / "such" / "dir" / "x.mcap")


def read_all(path: Path) -> Tuple[List[Tuple[str, int, int, bytes]], Dict[str, Dict[str, str]]]:
    reader_mod = pytest.importorskip("mcap.reader")
    with open(path, "rb") as f:
        reader = reader_mod.make_reader(f)
        msgs = [(c.topic, m.log_time, m.sequence, m.data)
                for _s, c, m in reader.iter_messages(log_time_order=False)]
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return msgs, meta


@pytest.mark.parametrize("scenario,preset,t_end", [
    ("paper-sim-disturbed", "bsdfc", 6.0),
    ("paper-experiment", "bc", 1.0),
    ("flexible-joint-disturbed", "bsdfc", 1.0),
    ("motor-link-vertical", "bdfc", 1.0),
])
def test_to_mcap_writes_what_the_cli_writes(tmp_path: Path, scenario: str, preset: str,
                                            t_end: float) -> None:
    exe = os.environ.get("BSMC_BIN")
    if not exe:
        pytest.skip("BSMC_BIN is not set")
    cli_file = tmp_path / "cli.mcap"
    # a fixed log start on both sides: then the files hold the same messages
    subprocess.run([exe, "run", "--scenario", scenario, "--preset", preset, "--t-end",
                    repr(t_end), "--mcap", str(cli_file), "--log-start", "1700000000"],
                   check=True, capture_output=True)
    py_file = tmp_path / "py.mcap"
    bsmc.simulate(scenario, preset, t_end=t_end).to_mcap(py_file, start_secs=1700000000)
    cli_msgs, cli_meta = read_all(cli_file)
    py_msgs, py_meta = read_all(py_file)
    assert len(py_msgs) == len(cli_msgs)
    assert py_msgs == cli_msgs
    assert py_meta == cli_meta


def test_a_to_mcap_failing_midway_leaves_the_old_file_intact(tmp_path: Path) -> None:
    """A write that fails part-way through (a NaN instant 50 steps in: not a
    valid log time) raises, and the logger dropped unfinished publishes
    nothing: the old file stays, and no temporary is left."""
    run = bsmc.simulate("paper-sim", "bsdfc", t_end=0.2)
    path = tmp_path / "run.mcap"
    run.to_mcap(path, start_secs=0)
    old = path.read_bytes()
    cols = run.to_dict()
    cols["t"] = cols["t"].copy()
    cols["t"][50] = float("nan")
    broken = bsmc.Run(run.metrics, cols, run.spec)
    with pytest.raises(bsmc.BsmcError, match="not a valid log time"):
        broken.to_mcap(path, start_secs=0)
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_a_failed_to_mcap_leaves_the_old_file_intact(tmp_path: Path) -> None:
    """The file is written to .NAME.partial and renamed into place when
    complete: a write that cannot proceed (here: another writer holds the
    temporary) raises and leaves the old file as it was; a successful one
    replaces it and leaves no temporary."""
    run = bsmc.simulate("paper-sim", "bsdfc", t_end=0.2)
    path = tmp_path / "run.mcap"
    run.to_mcap(path, start_secs=0)
    old = path.read_bytes()
    busy = tmp_path / ".run.mcap.partial"
    busy.write_bytes(b"another writer's data")
    longer = bsmc.simulate("paper-sim", "bsdfc", t_end=0.4)
    with pytest.raises(bsmc.BsmcError, match=r"\.run\.mcap\.partial exists"):
        longer.to_mcap(path, start_secs=0)
    assert path.read_bytes() == old
    assert busy.read_bytes() == b"another writer's data"
    busy.unlink()
    longer.to_mcap(path, start_secs=0)
    assert path.read_bytes() != old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]
