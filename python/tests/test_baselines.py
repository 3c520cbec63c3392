"""The baselines `bsmc.Pid` and `bsmc.Ladrc` (issue #31) from Python: a
closed loop on the paper's link with `bsmc.Plant`, their errors, and the
order-n reference they take."""

from __future__ import annotations

import math
from typing import List, Tuple, Union

import numpy as np
import pytest

import bsmc


def closed_loop(ctl: Union[bsmc.Pid, bsmc.Ladrc], plant: bsmc.Plant,
                t_end: float = 10.0) -> Tuple[float, float, float]:
    """RMS and max tracking error over the second half, and the peak |V|."""
    n = int(round(t_end / plant.dt_secs))
    err: List[float] = []
    peak = 0.0
    y = plant.measure()
    for _ in range(n):
        ref = plant.reference_at(plant.time_secs)
        out = ctl.step(y, ref[0], *ref[1:1 + ctl.order])
        assert math.isfinite(out.voltage)
        peak = max(peak, abs(out.voltage))
        plant.step(out.voltage)
        y = plant.measure()
        err.append(y - plant.reference_at(plant.time_secs)[0])
    e = np.asarray(err[n // 2:])
    return float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e))), peak


def link_b0(plant: bsmc.Plant) -> float:
    """The nominal input gain of the paper's link, K_u / J ((rad/s^2)/V)."""
    return plant.params["torque_gain_nm_per_v"] / plant.params["inertia_kg_m2"]


@pytest.mark.parametrize("kind", ["pid", "ladrc"])
def test_a_baseline_tracks_the_papers_link(kind: str) -> None:
    plant = bsmc.Plant("paper-sim")
    b0, w = link_b0(plant), 20.0
    ctl: Union[bsmc.Pid, bsmc.Ladrc]
    if kind == "pid":
        # every closed-loop pole of the nominal double integrator at -w
        ctl = bsmc.Pid(plant.dt_secs, 12.0, 3 * w * w / b0, w ** 3 / b0, 3 * w / b0, 0.002, b0)
    else:
        ctl = bsmc.Ladrc(plant.dt_secs, 12.0, w, 5 * w, b0)
    rms, worst, peak = closed_loop(ctl, plant)
    amplitude = 0.005
    assert peak <= 12.0
    # measured 6.7e-5 (LADRC) and 7.6e-5 rad (PID) RMS: under 2 % of the amplitude
    assert rms < 0.02 * amplitude, (kind, rms, worst)
    assert ctl.order == 2


def test_errors_name_the_parameter() -> None:
    with pytest.raises(bsmc.ConfigError) as e:
        bsmc.Pid(0.002, 12.0, -1.0, 0.0, 0.0)
    assert e.value.key == "kp"
    with pytest.raises(bsmc.ConfigError) as e:
        bsmc.Ladrc(0.002, 12.0, 20.0, 0.0, 7.0)
    assert e.value.key == "omega_o"
    with pytest.raises(bsmc.ConfigError) as e:
        bsmc.Ladrc(0.002, 12.0, 20.0, 100.0, 7.0, order=9)
    assert e.value.key == "order"
    with pytest.raises(bsmc.ConfigError) as e:
        bsmc.Pid(0.002, 12.0, 1.0, 0.0, 0.0, fault_output="explode")
    assert e.value.key == "fault_output"
    ctl = bsmc.Pid(0.002, 12.0, 1.0, 0.0, 0.0)
    with pytest.raises(bsmc.ConfigError, match="none or all 2"):
        ctl.step(0.0, 0.1, 0.0)


def test_rejected_inputs_and_an_order_4_reference() -> None:
    ctl = bsmc.Ladrc(5e-4, 24.0, 20.0, 100.0, 50.0, order=4)
    for k in range(100):
        ctl.step(1e-4 * k, 0.01, 0.0, 0.0, 0.0, 0.0)
    held = ctl.step(0.01, 0.01).voltage
    out = ctl.step(float("nan"), 0.01)
    assert out.non_finite_input and out.voltage == held
    assert len(ctl.estimates) == 5 and all(math.isfinite(z) for z in ctl.estimates)
    ctl.reset()
    assert ctl.estimates == [0.0] * 5
    pid = bsmc.Pid(0.002, 12.0, 50.0, 100.0, 1.0, fault_output="zero")
    pid.step(0.0, 0.1)
    assert pid.step(float("inf"), 0.1).voltage == 0.0
    assert pid.integral > 0.0


# --- the baselines in the closed-loop runs: simulate, compare, sweep ---------

@pytest.mark.parametrize("scenario,law", [("paper-sim", "pid"), ("motor-link", "ladrc"),
                                          ("flexible-joint", "pid")])
def test_simulate_runs_a_baseline_as_the_cli_does(bsmc_cli, scenario: str, law: str) -> None:
    run = bsmc.simulate(scenario, law, t_end=0.5)
    cli = bsmc_cli("run", "-s", scenario, "-p", law, "--t-end", "0.5")
    assert run.metrics == cli
    assert run.metrics["preset"] == law and len(run) == run.metrics["steps"]
    assert np.isfinite(run.voltage).all() and np.isfinite(run.y).all()
    # a baseline estimates nothing
    assert (run.x1_hat == 0.0).all() and (run.theta2_norm == 0.0).all()


def test_compare_and_sweep_take_baselines(bsmc_cli) -> None:
    laws = ["pid", "ladrc", "bsdfc"]
    got = bsmc.compare("paper-sim", laws, t_end=0.5)
    assert got == bsmc_cli("compare", "-s", "paper-sim", "--presets", ",".join(laws),
                           "--t-end", "0.5")
    assert [r["preset"] for r in got["results"]] == laws
    runs = bsmc.sweep([bsmc.RunSpec("motor-link", law, 0.2) for law in laws])
    assert [r.metrics["preset"] for r in runs] == laws
    for r, m in zip(runs, bsmc.compare("motor-link", laws, t_end=0.2)["results"]):
        assert r.metrics == m


def test_where_a_baseline_is_not_taken_the_error_says_where_it_is(tmp_path) -> None:
    with pytest.raises(bsmc.ConfigError, match="unknown controller \"pidd\".*pid, ladrc"):
        bsmc.simulate("paper-sim", "pidd")
    for args in (("ladrc",), ("paper-sim", "pid"), ("pid", "paper-sim")):
        with pytest.raises(bsmc.ConfigError, match="baseline.*bsmc.Pid or bsmc.Ladrc"):
            bsmc.Controller(*args)


def test_a_baseline_run_to_mcap_logs_its_own_configuration(tmp_path) -> None:
    """(test_mcap.py checks the file against the CLI's, message by message.)"""
    reader_mod = pytest.importorskip("mcap.reader")
    run = bsmc.simulate("motor-link", "ladrc", t_end=0.2)
    run.to_mcap(tmp_path / "run.mcap", start_secs=0)
    with open(tmp_path / "run.mcap", "rb") as fh:
        reader = reader_mod.make_reader(fh)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        n = sum(1 for _ in reader.iter_messages())
    assert n == 5 * len(run)
    assert meta["bsmc.run"]["preset"] == "ladrc"
    import json
    cfg = json.loads(meta["bsmc.config"]["controller"])
    assert cfg["law"] == "ladrc" and cfg["order"] == 3 and cfg["omega_c"] == 20.0


def test_analyze_takes_a_baseline_as_the_cli_does(bsmc_cli) -> None:
    for scenario, law in [("paper-sim", "pid"), ("flexible-joint", "ladrc")]:
        a = bsmc.analyze(scenario, law)
        assert a == bsmc_cli("analyze", "-s", scenario, "-p", law)
        assert a["preset"] == law and a["verdict"] == "stable"
        assert 0.0 < a["spectral_radius"] < 1.0
    # a late sensor and fast gains break the PID's loop
    a = bsmc.analyze("paper-sim", "pid", overrides={"baseline.pid_omega_rad_s": 400.0,
                                                    "sensor.latency_samples": 3})
    assert a["verdict"] == "unstable" and a["spectral_radius"] > 1.0
