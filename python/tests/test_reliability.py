"""Memory budgets, interrupts and thread safety (issue #18).

Each check that could take the interpreter down (an abort, a run that never
ends) runs in a child interpreter with a timeout, so that today's failure is
a failed test, not a hung or crashed suite."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from typing import Any, Dict, List

import numpy as np
import pytest

import bsmc


def child(code: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """Runs `code` in a fresh interpreter (the same bsmc), returns the result."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def last_line(p: subprocess.CompletedProcess[str]) -> str:
    lines = p.stdout.strip().splitlines()
    assert lines, f"no output; rc={p.returncode} stderr={p.stderr[-2000:]}"
    return lines[-1]


# --- memory budgets -------------------------------------------------------

TOO_MANY_STEPS = {"controller.dt_secs": 1e-7, "plant.substep_secs": 1e-8}


def test_step_budget_is_a_config_error_before_any_work() -> None:
    # 20 s / 1e-7 s = 2e8 control steps (and 2e9 sub-steps): today this
    # validates, then records for ever (and runs out of memory)
    p = child(
        f"""
        import time, bsmc
        t0 = time.monotonic()
        for call in (
            lambda: bsmc.simulate("paper-sim", overrides={TOO_MANY_STEPS!r}),
            lambda: bsmc.sweep([{{"overrides": {TOO_MANY_STEPS!r}}}], record=True),
            lambda: bsmc.compare("paper-sim", overrides={TOO_MANY_STEPS!r}),
            lambda: bsmc.Controller(overrides={TOO_MANY_STEPS!r}),
        ):
            try:
                call()
                print("no error")
            except bsmc.ConfigError as e:
                print(repr(e.key), "|", e)
        print("elapsed", time.monotonic() - t0)
        """,
        timeout=20,
    )
    out = p.stdout.strip().splitlines()
    assert p.returncode == 0, p.stderr[-2000:]
    assert len(out) == 5, out
    for line in out[:4]:
        key, msg = line.split(" | ", 1)
        assert key == "'controller.dt_secs'", line
        assert "200000000 control steps" in msg and "10000000" in msg, line
        assert "\n" not in msg
    assert "runs[0]" in out[1]
    assert float(out[4].split()[1]) < 5.0, out


def test_substep_budget_names_the_substep_key() -> None:
    # 3600 s at 2 ms is 1.8e6 steps (allowed) of 10000 sub-steps each: 1.8e10
    with pytest.raises(bsmc.ConfigError) as e:
        bsmc.simulate(
            "paper-sim", t_end=3600, overrides={"plant.substep_secs": 2e-7}
        )
    assert e.value.key == "plant.substep_secs"
    assert "plant sub-steps" in str(e.value) and "400000000" in str(e.value)


def test_recording_budget_is_checked_when_recording() -> None:
    # 8e6 steps are within the step budget, but 8e6 x 35 columns is over the
    # 2^28 values (2 GiB) a recording may hold: refused before the run starts
    over = {"controller.dt_secs": 1e-4, "plant.substep_secs": 1e-4}
    t0 = time.monotonic()
    with pytest.raises(bsmc.ConfigError) as e:
        bsmc.simulate("paper-sim", t_end=800, overrides=over)
    assert time.monotonic() - t0 < 2.0
    assert e.value.key == "controller.dt_secs"
    assert "columns" in str(e.value) and "GiB" in str(e.value)
    with pytest.raises(bsmc.ConfigError, match=r"runs\[1\]"):
        bsmc.sweep([{"t_end": 0.1}, {"t_end": 800, "overrides": over}], record=True)


def test_refused_allocation_is_memory_error_not_abort() -> None:
    # 5e6 steps x 35 columns x 8 B = 1.4 GB, within the budget; with the
    # address space capped below that, today's growing recording aborts the
    # interpreter (SIGABRT); the recording is now reserved up front
    p = child(
        """
        import resource, bsmc
        bsmc.simulate("paper-sim", t_end=0.01)  # threads and numpy loaded
        vm = int(open("/proc/self/status").read().split("VmSize:")[1].split()[0]) * 1024
        limit = vm + 600 * 2**20
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        try:
            bsmc.simulate("paper-sim", t_end=1000,
                          overrides={"controller.dt_secs": 2e-4, "plant.substep_secs": 2e-4})
            print("no error")
        except MemoryError as e:
            print("MemoryError", e)
        """,
        timeout=60,
    )
    assert p.returncode == 0, f"rc={p.returncode} stderr={p.stderr[-2000:]}"
    line = last_line(p)
    assert line.startswith("MemoryError") and "recording of 5000000 control steps" in line, line


def test_recording_sweep_holds_one_copy_of_the_columns() -> None:
    # peak resident memory over the sweep vs the bytes of the arrays returned
    p = child(
        """
        import resource, bsmc
        fast = {"plant.substep_secs": 2e-3}
        bsmc.sweep([{"t_end": 1.0, "overrides": fast}] * 2, record=True)
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        runs = bsmc.sweep([{"t_end": 300.0, "overrides": fast}] * 8, record=True)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        data = sum(r.column(c).nbytes for r in runs for c in r.columns)
        print(data, peak - base, (peak - base) / data)
        """,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    data, grown, ratio = last_line(p).split()
    print(f"sweep data {int(data) / 2**20:.0f} MiB, peak growth {int(grown) / 2**20:.0f} MiB, ratio {ratio}")
    assert int(data) == 8 * 150_000 * 35 * 8
    assert float(ratio) < 1.15, ratio


# --- interrupts -----------------------------------------------------------

INTERRUPT = """
import os, signal, threading, time, bsmc
sent = []
def fire():
    time.sleep(1.0)
    sent.append(time.monotonic())
    os.kill(os.getpid(), signal.SIGINT)
threading.Thread(target=fire, daemon=True).start()
t0 = time.monotonic()
try:
    CALL
    print("finished", time.monotonic() - t0)
except KeyboardInterrupt:
    caught = time.monotonic()
    cpu = time.process_time()
    time.sleep(0.5)
    # the cancelled runs no longer use the CPU
    print("interrupted", caught - sent[0], time.process_time() - cpu)
"""

LONG = {"t_end": 3600.0}


@pytest.mark.parametrize(
    "call",
    [
        f"bsmc.sweep([{LONG!r}] * 4)",
        f"bsmc.sweep([{LONG!r}] * 4, record=True)",
        "bsmc.compare('paper-sim', t_end=3600.0)",
        "bsmc.simulate('paper-sim', t_end=3600.0)",
        # a fit of 10 min of samples (several seconds): stopped between its steps
        "bsmc.identify((lambda np, t: (t, 3 * np.sin(1.3 * t) + 2 * np.sin(7.1 * t), "
        "0.3 * np.sin(0.9 * t) + 0.05 * np.sin(5.3 * t)))(__import__('numpy'), "
        "__import__('numpy').arange(0, 600, 0.002)))",
    ],
)
def test_ctrl_c_interrupts_long_runs_within_0_2_s(call: str) -> None:
    p = child(INTERRUPT.replace("CALL", call), timeout=60)
    assert p.returncode == 0, p.stderr[-2000:]
    words = last_line(p).split()
    assert words[0] == "interrupted", words
    latency, cpu_after = float(words[1]), float(words[2])
    print(f"{call}: KeyboardInterrupt {latency * 1e3:.0f} ms after SIGINT, CPU after {cpu_after:.3f} s")
    assert latency < 0.2, latency
    assert cpu_after < 0.1, cpu_after


def test_interrupt_during_the_first_numpy_conversion_is_kept() -> None:
    # numpy's C API is loaded at the first conversion, running
    # numpy.lib.NumpyVersion; a Ctrl-C landing then used to become a Rust
    # panic, reported as BsmcError("internal error ...") and the interrupt lost
    p = child(
        """
        import os, signal, time
        import numpy.lib, bsmc
        real = numpy.lib.NumpyVersion
        class Interrupted(real):
            def __init__(self, v):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
                super().__init__(v)
        numpy.lib.NumpyVersion = Interrupted
        try:
            bsmc.simulate("paper-sim", t_end=0.01)
            for _ in range(1000):
                pass
            print("no interrupt")
        except KeyboardInterrupt:
            print("KeyboardInterrupt")
        except bsmc.BsmcError as e:
            print("BsmcError", e)
        run = bsmc.simulate("paper-sim", t_end=0.01)
        print("usable", len(run.t))
        """,
        timeout=30,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    out = p.stdout.split("\n")
    assert out[0] == "KeyboardInterrupt", p.stdout
    assert out[1].startswith("usable"), p.stdout


class Raises:
    """A number whose conversions raise `exc`."""

    def __init__(self, exc: BaseException) -> None:
        self.exc = exc

    def __index__(self) -> int:
        raise self.exc

    def __float__(self) -> float:
        raise self.exc


class FloatRaises:
    def __init__(self, exc: BaseException) -> None:
        self.exc = exc

    def __float__(self) -> float:
        raise self.exc


class BadMapping(dict):  # type: ignore[type-arg]
    def __getitem__(self, key: Any) -> Any:
        raise KeyboardInterrupt

    def items(self) -> Any:
        raise KeyboardInterrupt


class BadArray:
    def __array__(self, *a: Any, **k: Any) -> Any:
        raise MemoryError("from __array__")


@pytest.mark.parametrize("exc", [KeyboardInterrupt, MemoryError, ZeroDivisionError])
@pytest.mark.parametrize("cls", [Raises, FloatRaises])
def test_exceptions_of_user_objects_propagate_unchanged(cls: Any, exc: Any) -> None:
    value = cls(exc("from the user's object"))
    for call in (
        lambda: bsmc.simulate("paper-sim", t_end=0.01, overrides={"gains.c1": value}),
        lambda: bsmc.Controller(overrides={"gains.c1": value}),
        lambda: bsmc.Plant(overrides={"plant.m": value}),
        lambda: bsmc.sweep([{"t_end": 0.01, "overrides": {"gains.c1": value}}]),
    ):
        with pytest.raises(exc, match="from the user's object"):
            call()


def test_exceptions_of_mappings_and_arrays_propagate_unchanged() -> None:
    with pytest.raises(KeyboardInterrupt):
        bsmc.simulate("paper-sim", t_end=0.01, overrides=BadMapping(a=1))
    ctl = bsmc.Controller()
    with pytest.raises(MemoryError, match="from __array__"):
        ctl.step_many(BadArray(), np.zeros(3))
    # and "not a number" is still the documented TypeError
    with pytest.raises(TypeError):
        bsmc.simulate("paper-sim", t_end=0.01, overrides={"gains.c1": object()})


# --- thread safety --------------------------------------------------------


class SlowArray:
    """An array-like whose conversion lets other threads run."""

    def __init__(self, a: Any) -> None:
        self.a = np.asarray(a, dtype=float)

    def __array__(self, *args: Any, **kwargs: Any) -> Any:
        time.sleep(0.0005)
        return self.a


def hammer(target: Any, threads: int = 8) -> List[BaseException]:
    errors: List[BaseException] = []

    def body() -> None:
        try:
            target()
        except BaseException as e:  # noqa: BLE001 - collected and asserted
            errors.append(e)

    ts = [threading.Thread(target=body) for _ in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    return errors


def test_one_controller_shared_by_threads() -> None:
    ctl = bsmc.Controller()
    y = np.linspace(0.0, 0.01, 50)
    zeros = np.zeros(50)

    def work() -> None:
        for _ in range(20):
            ctl.step_many(SlowArray(y), SlowArray(zeros))
            ctl.estimates
            repr(ctl)

    errors = hammer(work)
    assert not errors, errors[:3]
    # identical calls: whatever the interleaving, the state after them is the
    # state after the same calls made serially
    serial = bsmc.Controller()
    for _ in range(8 * 20):
        serial.step_many(y, zeros)
    assert ctl.estimates == serial.estimates


def test_one_plant_shared_by_threads() -> None:
    plant = bsmc.Plant()

    def work() -> None:
        for _ in range(100):
            plant.step(FloatSlow(0.5))
            plant.measure()
            plant.state
            repr(plant)

    errors = hammer(work)
    assert not errors, errors[:3]
    serial = bsmc.Plant()
    for _ in range(8 * 100):
        serial.step(0.5)
    assert plant.state == serial.state and plant.steps == 800


class FloatSlow:
    def __init__(self, x: float) -> None:
        self.x = x

    def __float__(self) -> float:
        time.sleep(0.0002)
        return self.x


def test_separate_controllers_in_parallel_match_serial() -> None:
    y = np.sin(np.linspace(0.0, 3.0, 2000)) * 0.1
    yd = np.sin(np.linspace(0.0, 3.0, 2000)) * 0.1 + 0.001
    serial = bsmc.Controller().step_many(y, yd)
    results: Dict[int, Any] = {}

    def work(i: int) -> None:
        results[i] = bsmc.Controller().step_many(SlowArray(y), SlowArray(yd))

    ts = [threading.Thread(target=work, args=(i,)) for i in range(6)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert len(results) == 6
    for r in results.values():
        for k, v in serial.items():
            np.testing.assert_array_equal(r[k], v)


def test_analyze_answers_absurd_gains_at_once() -> None:
    """`bsmc.analyze` of gains a run refuses (1e300) answers, unstable,
    instead of spinning in the eigenvalue solver (issue 32, class 2)."""
    import time
    for key in ("gains.c1", "gains.rho2"):
        t0 = time.monotonic()
        a = bsmc.analyze("paper-sim", "bsdfc", overrides={key: 1e300})
        took = time.monotonic() - t0
        print(f"{key} = 1e300: {a['verdict']} in {took * 1e3:.0f} ms")
        assert a["verdict"] == "unstable"
        assert took < 5.0


def test_a_pickled_controller_depends_on_no_file(tmp_path: Any, monkeypatch: Any) -> None:
    """#32 class 10: a pickle carries the resolved scenario, not its path.
    On bf61382 unpickling after the TOML's gains were edited rebuilt the
    controller with the new gains and the old state (a different voltage),
    and a relative path failed to unpickle from another directory."""
    import pickle
    import shutil

    src = os.path.join(os.environ.get("BSMC_SOURCES", "python"), "..", "scenarios",
                       "paper-sim.toml")
    work = tmp_path / "work"
    work.mkdir()
    shutil.copy(src, work / "joint.toml")
    monkeypatch.chdir(work)
    plant = bsmc.Plant("paper-sim")
    ctl = bsmc.Controller("bsdfc", "joint.toml", overrides={"gains.K2": 0.4})
    for _ in range(500):
        out = ctl.step(plant.measure(), *plant.reference_at(plant.time_secs))
        plant.step(out.voltage)
    blob = pickle.dumps(ctl)
    ref = plant.reference_at(plant.time_secs)
    y = plant.measure()
    expected = pickle.loads(blob).step(y, *ref).voltage
    # the file edited (its gains), then removed, and another directory
    text = (work / "joint.toml").read_text()
    assert "c1 = 25.0" in text
    (work / "joint.toml").write_text(text.replace("c1 = 25.0", "c1 = 55.0", 1))
    edited = bsmc.Controller("bsdfc", "joint.toml", overrides={"gains.K2": 0.4})
    edited.import_state(ctl.export_state())
    assert edited.step(y, *ref).voltage != expected, "the edit changes the law"
    assert pickle.loads(blob).step(y, *ref).voltage == expected, "not the pickled law"
    (work / "joint.toml").unlink()
    other = tmp_path / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)
    back = pickle.loads(blob)
    assert back.step(y, *ref).voltage == expected
    assert back.scenario == ctl.scenario and back.preset == "bsdfc"
    assert np.array_equal(pickle.loads(blob).export_state(), ctl.export_state())
