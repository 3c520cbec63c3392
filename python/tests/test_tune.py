"""bsmc.tune (issue 31): the same search as `bsmc tune` for the same seed,
byte for byte, in-process, on a ThreadPoolExecutor and on a dask
LocalCluster; Ctrl-C keeps the best so far; bad inputs name the key."""

from __future__ import annotations

import os
import subprocess
import tempfile
from concurrent.futures import Executor, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import pytest

import bsmc

ARGS = dict(evaluations=40, seed=5)


@pytest.fixture(scope="module")
def cli_toml() -> str:
    exe = os.environ.get("BSMC_BIN")
    if not exe:
        pytest.skip("BSMC_BIN is not set (scripts/test-python.sh sets it)")
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "tuned.toml"
        subprocess.run(
            [exe, "tune", "-s", "paper-sim", "-p", "bsdfc", "--evaluations", "40",
             "--seed", "5", "--out", str(out)],
            check=True, capture_output=True,
        )
        return out.read_text(encoding="utf-8")


def test_in_process_matches_the_cli_and_beats_the_shipped_gains(cli_toml: str) -> None:
    r = bsmc.tune("paper-sim", "bsdfc", **ARGS)  # type: ignore[arg-type]
    assert r.toml == cli_toml
    assert not r.interrupted
    s = r.summary
    assert s["evaluations"] == 40
    assert s["best_index"] > 0
    assert s["tuned"]["rms_error_rad"] < s["shipped"]["rms_error_rad"]
    assert set(r.tuned) == {k["key"] for k in s["keys"]}
    # the file re-runs to the number reported
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "t.toml"
        r.write(p)
        run = bsmc.simulate(str(p), "bsdfc")
        assert run.metrics["rms_error_rad"] == s["tuned"]["rms_error_rad"]


def test_thread_pool_executor_matches_the_cli(cli_toml: str) -> None:
    with ThreadPoolExecutor(2) as ex:
        r = bsmc.tune("paper-sim", "bsdfc", executor=ex, **ARGS)  # type: ignore[arg-type]
    assert r.toml == cli_toml


def test_dask_local_cluster_matches_the_cli(cli_toml: str) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            r = bsmc.tune("paper-sim", "bsdfc", executor=client.get_executor(),
                          **ARGS)  # type: ignore[arg-type]
    assert r.toml == cli_toml


class _InterruptingExecutor(Executor):
    """Maps in the caller's thread; raises KeyboardInterrupt on call `at`."""

    def __init__(self, at: int) -> None:
        self.calls = 0
        self.at = at

    def map(self, fn: Callable[..., Any], *iterables: Iterable[Any],
            timeout: Any = None, chunksize: int = 1) -> Iterator[Any]:
        self.calls += 1
        if self.calls == self.at:
            raise KeyboardInterrupt
        return iter([fn(*a) for a in zip(*iterables)])


def test_ctrl_c_keeps_the_best_so_far() -> None:
    ex = _InterruptingExecutor(at=3)
    r = bsmc.tune("paper-sim", "bsdfc", executor=ex, **ARGS)  # type: ignore[arg-type]
    assert r.interrupted
    assert r.summary["interrupted"]
    # the shipped gains (1) and one generation were told before the stop
    assert 1 < r.summary["evaluations"] < 40
    assert "interrupted" in r.toml.splitlines()[0]
    # before any evaluation finished: nothing to keep, the interrupt propagates
    with pytest.raises(KeyboardInterrupt):
        bsmc.tune("paper-sim", "bsdfc", executor=_InterruptingExecutor(at=1), **ARGS)  # type: ignore[arg-type]


def test_bad_inputs_raise_config_error_with_the_key() -> None:
    with pytest.raises(bsmc.ConfigError) as info:
        bsmc.tune("paper-sim", params=[("gains.nope", 1.0, 2.0)], evaluations=4)
    assert info.value.key == "gains.nope"
    with pytest.raises(bsmc.ConfigError) as info:
        bsmc.tune("paper-sim", objective="fast", evaluations=4)
    assert info.value.key == "objective"
    with pytest.raises(bsmc.ConfigError):
        bsmc.tune("paper-sim", params=[("gains.c1", 9.0, 2.0)], evaluations=4)
    with pytest.raises(bsmc.ConfigError):
        bsmc.tune("no-such-scenario", evaluations=4)
