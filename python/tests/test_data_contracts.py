"""Data contracts of the Python API: a run that is not scored says so (no
RMS of 0), a failing sweep names the run and cancels the rest, identical
`to_mcap` calls write identical files."""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
import threading
from typing import Any, List

import pytest

import bsmc

WINDOW_METRICS = (
    "rms_error_rad",
    "max_error_rad",
    "voltage_chatter_volts",
    "rms_voltage_volts",
    "deadzone_error_rms_volts",
    "saturation_fraction",
)


def test_a_run_diverging_before_the_window_has_no_rms() -> None:
    run = bsmc.simulate("paper-sim", "bsdfc", overrides={"divergence_rad": 1e-9})
    m = run.metrics
    assert m["diverged"] is True
    assert m["diverged_at_secs"] < 2.0
    assert m["window"] == "diverged-before"
    assert m["window_steps"] == 0
    for k in WINDOW_METRICS:
        assert m[k] is None, (k, m[k])
    assert "rms_error_rad=None" in repr(run)


def test_an_empty_window_is_not_scored() -> None:
    m = bsmc.simulate("paper-sim", "bsdfc", t_end=1.0).metrics
    assert m["window"] == "empty" and m["rms_error_rad"] is None
    m = bsmc.simulate("paper-sim", "bsdfc", t_end=3.0).metrics
    assert m["window"] == "full" and m["rms_error_rad"] > 0.0


def test_sweep_names_the_failing_run_with_its_scenario_and_preset() -> None:
    runs = [{"t_end": 0.1}, {"scenario": "paper-sim-vertical", "preset": "bc",
                             "overrides": {"gains.c1": -1.0}}]
    with pytest.raises(bsmc.ConfigError, match=r"runs\[1\].*paper-sim-vertical.*bc.*gains\.c1") as e:
        bsmc.sweep(runs)
    assert e.value.key == "gains.c1"


class KeepingExecutor(ThreadPoolExecutor):
    """A one-thread pool that keeps the futures it hands out."""

    def __init__(self) -> None:
        super().__init__(max_workers=1)
        self.futures: List[Future] = []

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future:
        f = super().submit(fn, *args, **kwargs)
        self.futures.append(f)
        return f


class GatedExecutor(KeepingExecutor):
    """A :class:`KeepingExecutor` whose tasks after the first wait at a gate
    until the test opens it: the worker cannot get past the second run
    however fast the runs are (they are a millisecond each), so what the
    test counts does not depend on timing."""

    def __init__(self) -> None:
        super().__init__()
        self.gate = threading.Event()

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future:
        first = not self.futures

        def gated() -> Any:
            if not first:
                self.gate.wait(30.0)
            return fn(*args, **kwargs)

        return super().submit(gated)


def test_sweep_on_an_executor_names_the_run_and_cancels_the_rest() -> None:
    runs = [{"overrides": {"gains.c1": float("nan")}}] + [{"t_end": 5.0}] * 8
    with GatedExecutor() as ex:
        try:
            with pytest.raises(bsmc.ConfigError, match=r"runs\[0\].*paper-sim.*gains\.c1") as e:
                bsmc.sweep(runs, executor=ex)
            assert e.value.key == "gains.c1"
            cancelled = sum(f.cancelled() for f in ex.futures)
        finally:
            ex.gate.set()
    # the second run may already have started on the worker (at the gate);
    # the rest never ran
    assert cancelled >= len(runs) - 2, cancelled


def test_identical_to_mcap_calls_write_identical_files(tmp_path: Path) -> None:
    run = bsmc.simulate("paper-sim-disturbed", "bsdfc", t_end=2.5)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    run.to_mcap(a, start_secs=1700000000)
    run.to_mcap(b, start_secs=1700000000)
    assert a.stat().st_size > 10_000
    assert a.read_bytes() == b.read_bytes()
