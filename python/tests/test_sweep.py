"""`sweep` gives the same results serially, with its Rust
parallelism (GIL released), and on executors, including a real
dask.distributed LocalCluster."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import List

import numpy as np
import pytest

import bsmc

SPECS = [
    bsmc.RunSpec("paper-sim", "bsdfc", 3.0, {"gains.c1": c1}) for c1 in (15.0, 25.0, 40.0)
] + [
    bsmc.RunSpec("paper-sim-disturbed", "bc", 6.0),
    bsmc.RunSpec("paper-experiment", "bdfc", 2.0, {"plant.friction_model": "lugre"}),
]


def serial(specs: List[bsmc.RunSpec]) -> List[bsmc.Run]:
    return [bsmc.simulate(s.scenario, s.preset, t_end=s.t_end, overrides=s.overrides)
            for s in specs]


@pytest.fixture(scope="module")
def reference() -> List[bsmc.Run]:
    return serial(SPECS)


def same(a: List[bsmc.Run], b: List[bsmc.Run], columns: bool) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.metrics == y.metrics
        if columns:
            for name in bsmc.COLUMNS:
                assert np.array_equal(getattr(x, name), getattr(y, name)), name


def test_rust_parallel_equals_serial(reference: List[bsmc.Run]) -> None:
    got = bsmc.sweep(SPECS)
    same(reference, got, columns=False)
    assert not got[0].recorded
    with pytest.raises(AttributeError, match="record"):
        got[0].t
    same(reference, bsmc.sweep(SPECS, record=True), columns=True)


def test_mappings_are_accepted(reference: List[bsmc.Run]) -> None:
    dicts = [{"scenario": s.scenario, "preset": s.preset, "t_end": s.t_end,
              "overrides": s.overrides} for s in SPECS]
    same(reference, bsmc.sweep(dicts), columns=False)
    assert bsmc.sweep([]) == []


def test_thread_pool_executor(reference: List[bsmc.Run]) -> None:
    with ThreadPoolExecutor(max_workers=2) as ex:
        same(reference, bsmc.sweep(SPECS, executor=ex, record=True), columns=True)


def test_gil_is_released_during_runs() -> None:
    """A Python thread keeps running while the Rust runs are in progress."""
    counter = [0]
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            counter[0] += 1

    th = threading.Thread(target=spin)
    th.start()
    try:
        time.sleep(0.05)
        # whole 20 s runs (~20 ms each on a desktop core) so that every call
        # lasts several GIL switch intervals (5 ms) however fast the simulator
        for call in (lambda: bsmc.sweep([bsmc.RunSpec()] * 4),
                     lambda: [bsmc.simulate("paper-sim") for _ in range(2)],
                     lambda: bsmc.compare("paper-sim", ["bc", "bsdfc"])):
            before = counter[0]
            t0 = time.perf_counter()
            call()
            elapsed = time.perf_counter() - t0
            progressed = counter[0] - before
            # holding the GIL for the whole call would leave the spinner at ~0
            assert progressed > 10_000, (elapsed, progressed)
    finally:
        stop.set()
        th.join()


def test_dask_local_cluster(reference: List[bsmc.Run]) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            got = bsmc.sweep(SPECS, executor=client.get_executor(), record=True)
            same(reference, got, columns=True)
            # errors come back as the same exception type, with the key
            with pytest.raises(bsmc.ConfigError) as info:
                bsmc.sweep([bsmc.RunSpec(overrides={"gains.nope": 1.0})],
                           executor=client.get_executor())
            assert info.value.key == "gains.nope"
