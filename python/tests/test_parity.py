"""`simulate` equals the CLI, and stepping Controller and Plant by
hand from Python reproduces `simulate` exactly."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np
import pytest

import bsmc
from conftest import sets

CASES = [
    ("paper-sim", "bsdfc", None, {}),
    ("paper-sim", "bc", 5.0, {}),
    ("paper-sim-disturbed", "bsdfc", 12.0, {}),
    ("paper-sim-vertical", "bdfc", 6.0, {}),
    ("paper-experiment", "bsc", 4.0, {}),
    ("paper-experiment-vertical-disturbed", "bsdc", 7.0, {}),
    ("paper-sim", "bsdfc", 4.0, {"gains.c1": 30.0, "plant.friction_model": "lugre",
                                 "controller.damping_scale": 1}),
    ("paper-sim-vertical-disturbed", "bsdfc", 16.0, {"plant.encoder_resolution_rad": 1e-5}),
    # the order-n plants, in both derivative modes
    ("motor-link-disturbed", "bsdfc", 5.5, {}),
    ("flexible-joint-vertical", "bsdc", 2.0, {"order_n.derivatives": "command-filtered"}),
]


def assert_close(a: Any, b: Any, path: str = "") -> None:
    """Equal structure, numbers equal to 1e-12 (relative, or absolute near 0)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, set(a) ^ set(b))
        for k in a:
            assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(a, bool):
        assert isinstance(b, (int, float)), path
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12), (path, a, b)
    else:
        assert a == b, (path, a, b)


@pytest.mark.parametrize("scenario,preset,t_end,overrides", CASES)
def test_metrics_equal_cli(bsmc_cli: Callable[..., Any], scenario: str, preset: str,
                           t_end: Optional[float], overrides: dict) -> None:
    run = bsmc.simulate(scenario, preset, t_end=t_end, overrides=overrides or None)
    args = ["run", "--scenario", scenario, "--preset", preset, *sets(overrides)]
    if t_end is not None:
        args += ["--t-end", repr(t_end)]
    cli = bsmc_cli(*args)
    assert_close(run.metrics, cli)
    # the same serializer on both sides: in fact bit-identical
    assert run.metrics == cli


def hand_loop(scenario: str, preset: str, t_end: float,
              q0_rad: Optional[float] = None,
              columns: Sequence[str] = bsmc.COLUMNS,
              overrides: Optional[dict] = None) -> dict:
    """The closed loop of `simulate`, written in Python with Controller and Plant
    built from the same scenario (at its own operating point unless `q0_rad`),
    for a plant of any order: the reference carries as many derivatives as
    the controller takes. Records the estimates and plant states that are
    among `columns` by their column names."""
    plant = bsmc.Plant(scenario, q0_rad=q0_rad, overrides=overrides)
    ctl = bsmc.Controller(preset, scenario, q0_rad=q0_rad, overrides=overrides)
    assert ctl.q0_rad == plant.q0_rad and ctl.dt_secs == plant.dt_secs
    assert ctl.order == plant.order == len(plant.reference_at(0.0)) - 1
    estimates = [k for k in ctl.estimates if k in columns]
    # the plant's own states by their column names (the link's are q, v, z)
    state_columns = {"i": "current", "q2": "q_drive", "v2": "v_drive"}
    states = [k for k in plant.full_state if state_columns.get(k) in columns]
    rows: dict = {k: [] for k in ("t", "y", "y_d", "voltage", "q", "v", "z", "friction",
                                 "friction_hat", "s", "w2", "v_dist",
                                 *estimates, *(state_columns[k] for k in states))}
    for _ in range(round(t_end / plant.dt_secs)):
        t = plant.time_secs
        y = plant.measure()
        ref = plant.reference_at(t)
        out = ctl.step(y, *ref)
        q, v, z = plant.state
        est = ctl.estimates
        full = plant.full_state
        for k, x in (("t", t), ("y", y), ("y_d", ref[0]), ("voltage", out.voltage), ("q", q),
                     ("v", v), ("z", z), ("friction", plant.friction_torque_nm),
                     ("friction_hat", out.friction_hat), ("s", out.s), ("w2", out.w2),
                     ("v_dist", plant.disturbance_at(t)),
                     *((k, est[k]) for k in estimates),
                     *((state_columns[k], full[k]) for k in states)):
            rows[k].append(x)
        plant.step(out.voltage)
    return rows


FAULTS_TOML = """
name = "faulty"
duration_secs = 3.0
[[reference.schedule]]
start_secs = 1.5
amplitude_rad = 0.01
frequency_rad_s = 2.0
[[disturbances.voltage_pulses]]
start_secs = 0.5
end_secs = 0.7
volts = 0.4
[[disturbances.mass_changes]]
time_secs = 1.0
added_kg = 1.0
[[faults]]
kind = "encoder-stuck"
start_secs = 0.8
end_secs = 0.9
[[faults]]
kind = "encoder-spike"
start_secs = 1.2
end_secs = 1.6
value = 0.002
period_secs = 0.1
[[faults]]
kind = "encoder-dropout"
start_secs = 1.9
end_secs = 1.95
[[faults]]
kind = "actuator-limit"
start_secs = 2.0
end_secs = 2.3
value = 13.0   # bites: the loop needs about 13.1 V here
[[faults]]
kind = "friction-increase"
start_secs = 2.5
value = 2.0
"""


@pytest.fixture(scope="module")
def faulty(tmp_path_factory: pytest.TempPathFactory) -> str:
    f = tmp_path_factory.mktemp("scenarios") / "faulty.toml"
    f.write_text(FAULTS_TOML)
    return str(f)


def test_hand_stepping_with_faults_reproduces_simulate(faulty: str,
                                                       bsmc_cli: Callable[..., Any]) -> None:
    """Every fault kind, a reference schedule, pulses and a payload change."""
    run = bsmc.simulate(faulty, "bsdfc")
    assert run.metrics["fault_steps"] > 0  # the dropout was rejected
    assert run.metrics == bsmc_cli("run", "--scenario", faulty, "--preset", "bsdfc")
    rows = hand_loop(faulty, "bsdfc", len(run.t) * 0.002)
    for name, values in rows.items():
        assert np.array_equal(np.asarray(values), getattr(run, name), equal_nan=True), name


@pytest.mark.parametrize("scenario,preset,t_end,q0_rad", [
    ("paper-sim-disturbed", "bsdfc", 11.0, None),  # both pulses' start and the payload change
    ("paper-sim-vertical", "bdfc", 3.0, None),     # q0_rad = pi/2, from the scenario
    ("paper-experiment", "bc", 2.0, None),
    ("paper-sim", "bsdfc", 3.0, 0.4),              # q0_rad given to both, = overrides
    # the order-n plants: a pulse (at 5 s), the payload change (at 10 s), pi/2
    ("motor-link-disturbed", "bsdfc", 10.2, None),
    ("flexible-joint-disturbed", "bsdc", 5.2, None),
    ("flexible-joint-vertical", "bsdfc", 2.0, None),
])
def test_hand_stepping_reproduces_simulate(scenario: str, preset: str, t_end: float,
                                           q0_rad: Optional[float]) -> None:
    """Controller(preset, scenario) and Plant(scenario) stepped by hand are
    `simulate`, bit for bit, the operating point included."""
    overrides = None if q0_rad is None else {"q0_rad": q0_rad}
    run = bsmc.simulate(scenario, preset, t_end=t_end, overrides=overrides)
    assert not run.metrics["diverged"]
    rows = hand_loop(scenario, preset, t_end, q0_rad, run.columns)
    for name, values in rows.items():
        col = getattr(run, name)
        assert len(values) == len(col), name
        # exactly: the same Rust code, called in the same order
        assert np.array_equal(np.asarray(values), col), (
            name, int(np.argmax(np.asarray(values) != col)))


@pytest.mark.parametrize("scenario,preset,t_end", [
    ("paper-sim-vertical", "bsdfc", 3.0),
    ("motor-link-vertical", "bsdfc", 1.0),
    ("flexible-joint", "bdfc", 1.0),
])
def test_hand_stepping_with_a_noisy_late_encoder_reproduces_simulate(
        scenario: str, preset: str, t_end: float) -> None:
    """The sensor model (MODEL.md section 10: resolution, seeded noise,
    latency) reads the same in a hand loop as in `simulate`, bit for bit,
    on every plant; `Plant.measure()` may be called more than once an instant."""
    sensor = {"sensor.resolution_rad": 6e-6, "sensor.noise_rad": 2e-6,
              "sensor.latency_samples": 2, "sensor.seed": 11}
    run = bsmc.simulate(scenario, preset, t_end=t_end, overrides=sensor)
    rows = hand_loop(scenario, preset, t_end, None, run.columns, sensor)
    for name, values in rows.items():
        assert np.array_equal(np.asarray(values), getattr(run, name)), name
    # the readings are the sensor's: quantised, and not the true angle
    y, q = np.asarray(rows["y"]), np.asarray(rows["q"])
    assert np.allclose(y / 6e-6, np.round(y / 6e-6), rtol=0, atol=1e-6)
    assert not np.array_equal(y, q)
    plant = bsmc.Plant(scenario, overrides=sensor)
    assert plant.measure() == plant.measure()


def test_vertical_controller_takes_the_scenarios_operating_point() -> None:
    """The vertical scenarios start at q0_rad = pi/2, and so does a Controller
    built from one without a q0_rad. Stepped by hand with its Plant over the
    whole scenario it equals simulate bit for bit (every column the hand loop
    records: voltage, angles, estimates); at q0_rad = 0 (what the constructor
    used to default to) it tracks several times worse."""
    ctl = bsmc.Controller("bsdfc", scenario="paper-sim-vertical")
    assert ctl.q0_rad == math.pi / 2
    run = bsmc.simulate("paper-sim-vertical", "bsdfc")
    assert run.metrics["steps"] == round(20.0 / 0.002)  # the whole scenario
    rows = hand_loop("paper-sim-vertical", "bsdfc", 20.0)
    for name, values in rows.items():
        assert np.array_equal(np.asarray(values), getattr(run, name)), name

    # the old default: the controller at 0 while the link and reference sit at pi/2
    plant = bsmc.Plant("paper-sim-vertical")
    wrong = bsmc.Controller("bsdfc", "paper-sim-vertical", q0_rad=0.0)
    err = []
    for _ in range(len(run.t)):
        t = plant.time_secs
        y = plant.measure()
        y_d, y_d_dot, y_d_ddot = plant.reference_at(t)
        err.append(y - y_d)
        plant.step(wrong.step(y, y_d, y_d_dot, y_d_ddot).voltage)
    late = run.t >= 2.0
    rms_wrong = float(np.sqrt(np.mean(np.asarray(err)[late] ** 2)))
    rms_right = float(np.sqrt(np.mean(run.e[late] ** 2)))
    assert rms_wrong > 3.0 * rms_right, (rms_wrong, rms_right)  # 4.6x when written


@pytest.mark.parametrize(
    "scenario, preset, overrides",
    [
        ("paper-sim", "bsdfc", {}),
        ("paper-experiment", "bsdfc", {"controller.damping_scale": 1.0}),
        ("paper-experiment-vertical", "bsc", {"gains.c1": 40.0, "adaptation.eta_theta": 900.0}),
        ("flexible-joint", "bsc", {}),
        ("motor-link", "bsdfc", {"order_n.derivatives": "command-filtered"}),
    ],
)
def test_analyze_equals_cli(bsmc_cli: Any, scenario: str, preset: str, overrides: dict) -> None:
    """bsmc.analyze returns exactly what `bsmc analyze --json` prints."""
    py = bsmc.analyze(scenario, preset, overrides=overrides or None)
    cli = bsmc_cli("analyze", "--scenario", scenario, "--preset", preset, *sets(overrides))
    assert py == cli
    assert py["verdict"] in ("stable", "marginal", "unstable")


def test_analyze_literal_experiment_is_unstable() -> None:
    a = bsmc.analyze("paper-experiment", overrides={"controller.damping_scale": 1.0})
    assert a["verdict"] == "unstable"
    assert abs(a["fastest_eigenvalue"]["re"] + 7.0) < 0.5
    with pytest.raises(bsmc.ConfigError):
        bsmc.analyze("paper-sim", overrides={"gains.c9": 1.0})


CLIPPING_TOML = """
name = "clipping-drive"
duration_secs = 6.0
[controller]
report_applied = true
[[faults]]
kind = "actuator-limit"
start_secs = 5.0
end_secs = 5.1
value = 9.0
"""


def test_reporting_the_applied_voltage_by_hand_is_what_simulate_does(tmp_path: Path) -> None:
    """`Controller.step(..., applied_volts=)` with the drive's clipped voltage
    (the scenario's 9 V limit from 5 s to 5.1 s) is the runner's
    `controller.report_applied`, to the bit; the laws hold while it clips."""
    scenario = tmp_path / "clipping.toml"
    scenario.write_text(CLIPPING_TOML)
    run = bsmc.simulate(str(scenario), "bsdfc")
    plant = bsmc.Plant(str(scenario))
    ctl = bsmc.Controller("bsdfc", str(scenario))
    applied: Optional[float] = None
    voltages, alphas, mismatches = [], [], 0
    for _ in range(len(run.t)):
        t = plant.time_secs
        out = ctl.step(plant.measure(), *plant.reference_at(t), applied_volts=applied)
        mismatches += out.drive_mismatch
        voltages.append(out.voltage)
        alphas.append(ctl.estimates["alpha"])
        # what this drive applies over the period: the command through its limit
        applied = min(max(out.voltage, -9.0), 9.0) if 5.0 <= t < 5.1 else out.voltage
        plant.step(out.voltage)
    assert np.array_equal(voltages, run.voltage)
    assert np.array_equal(alphas, run.alpha)
    assert mismatches > 40  # every clipped period but the first is reported
    during = (run.t > 5.003) & (run.t < 5.1)
    assert np.all(run.alpha[during] == run.alpha[during][0]), "held while clipping"
    # unreported, the same fault moves alpha while the drive clips
    blind = bsmc.simulate(str(scenario), "bsdfc",
                          overrides={"controller.report_applied": False})
    assert np.any(blind.alpha[during] != blind.alpha[during][0])


ORDER_N_FAULTS = (
    '[{kind = "encoder-stuck", start_secs = 0.3, end_secs = 0.35},'
    ' {kind = "encoder-spike", start_secs = 0.4, end_secs = 0.6, value = 0.5, period_secs = 0.1},'
    ' {kind = "encoder-dropout", start_secs = 0.7, end_secs = 0.75},'
    ' {kind = "actuator-limit", start_secs = 0.8, end_secs = 0.9, value = 9.0},'
    ' {kind = "friction-increase", start_secs = 1.0, value = 2.0}]'
)


@pytest.mark.parametrize("scenario", ["motor-link", "flexible-joint"])
def test_hand_stepping_with_faults_on_the_order_n_plants(scenario: str) -> None:
    """Every fault kind on the order-n plants: Controller and Plant stepped
    by hand are `simulate`, to the bit (the Plant injects the faults on its
    reading, its drive and its friction as the runner does)."""
    overrides = {"faults": ORDER_N_FAULTS}
    run = bsmc.simulate(scenario, "bsdfc", t_end=1.2, overrides=overrides)
    assert run.metrics["fault_steps"] > 0  # the spikes and the dropout were rejected
    clean = bsmc.simulate(scenario, "bsdfc", t_end=1.2)
    assert not np.array_equal(clean.voltage, run.voltage)
    rows = hand_loop(scenario, "bsdfc", 1.2, overrides=overrides)
    for name, values in rows.items():
        assert np.array_equal(np.asarray(values), getattr(run, name), equal_nan=True), name
