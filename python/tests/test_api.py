"""The Python API behaves as documented: Controller, Plant, simulate, compare,
Run."""

from __future__ import annotations

import math
import pickle
import warnings
from typing import Any, Callable

import numpy as np
import pytest

import bsmc
from conftest import sets


def test_scenarios() -> None:
    names = bsmc.scenarios()
    assert isinstance(names, list) and all(isinstance(n, str) for n in names)
    assert "paper-sim" in names and "paper-experiment-disturbed" in names
    for n in names:
        assert bsmc.describe(n)


def test_controller_defaults_and_properties() -> None:
    c = bsmc.Controller()
    assert c.preset == "bsdfc" and c.scenario == "paper-sim"
    assert c.dt_secs == pytest.approx(0.002) and c.v_max_volts > 0 and c.q0_rad == 0.0
    assert "Controller(" in repr(c)
    c2 = bsmc.Controller("bc", "paper-experiment", q0_rad=0.3)
    assert c2.preset == "bc" and c2.scenario == "paper-experiment" and c2.q0_rad == 0.3
    # q0_rad=None (the default) is the scenario's own operating point, as for Plant
    c3 = bsmc.Controller("bsdfc", scenario="paper-experiment-vertical")
    assert c3.q0_rad == bsmc.Plant("paper-experiment-vertical").q0_rad == math.pi / 2
    assert bsmc.Controller(scenario="paper-sim-vertical", q0_rad=None).q0_rad == math.pi / 2
    # overrides come after q0_rad, as for Plant
    c4 = bsmc.Controller(q0_rad=0.3, overrides={"q0_rad": 0.2})
    assert c4.q0_rad == 0.2 == bsmc.Plant(q0_rad=0.3, overrides={"q0_rad": 0.2}).q0_rad
    assert bsmc.Plant("paper-sim-vertical", q0_rad=0.1).q0_rad == 0.1


def test_step_keywords_are_the_run_columns() -> None:
    a, b = bsmc.Controller(), bsmc.Controller()
    kw = a.step(0.001, y_d=0.0005, y_d_dot=0.002, y_d_ddot=-0.01)
    assert kw.to_dict() == b.step(0.001, 0.0005, 0.002, -0.01).to_dict()
    many = bsmc.Controller().step_many(y=[0.001], y_d=[0.0005], y_d_dot=[0.002],
                                       y_d_ddot=[-0.01])
    assert float(many["voltage"][0]) == kw.voltage
    assert "y_d" in bsmc.COLUMNS


def test_deprecated_names_warn_and_still_work() -> None:
    with pytest.warns(DeprecationWarning, match="gains=.*scenario=") as w:
        c = bsmc.Controller("bc", gains="paper-sim-vertical")
    assert w[0].filename == __file__  # attributed to the caller's line
    assert c.scenario == "paper-sim-vertical" and c.q0_rad == math.pi / 2
    with pytest.warns(DeprecationWarning, match="q0=.*q0_rad="):
        c = bsmc.Controller("bc", "paper-sim-vertical", q0=0.3)
    assert c.q0_rad == 0.3
    p = bsmc.Plant("paper-sim-disturbed")
    p.step(0.5)
    for obj, old, new in [(c, "dt", "dt_secs"), (c, "v_max", "v_max_volts"), (c, "q0", "q0_rad"),
                          (p, "time", "time_secs"), (p, "mass", "mass_kg"),
                          (p, "friction", "friction_torque_nm"), (p, "dt", "dt_secs"),
                          (p, "q0", "q0_rad")]:
        with pytest.warns(DeprecationWarning, match=f"`{old}` is deprecated.*`{new}`"):
            assert getattr(obj, old) == getattr(obj, new)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DeprecationWarning):
            c.dt  # noqa: B018
        with pytest.raises(DeprecationWarning):
            bsmc.Controller(gains="paper-sim")
    with pytest.warns(DeprecationWarning), pytest.raises(TypeError, match="both"):
        bsmc.Controller(scenario="paper-sim-vertical", gains="paper-sim")
    with pytest.warns(DeprecationWarning), pytest.raises(TypeError, match="both"):
        bsmc.Controller(q0_rad=0.1, q0=0.2)
    with pytest.raises(TypeError, match="unexpected keyword argument 'q'"):
        bsmc.Controller(q=0.1)


def test_step_output_fields() -> None:
    c = bsmc.Controller()
    out = c.step(0.001, 0.0, 0.005, 0.0)
    assert isinstance(out, bsmc.StepOutput)
    d = out.to_dict()
    assert tuple(d) == bsmc.STEP_FIELDS
    for name in bsmc.STEP_FIELDS:
        assert getattr(out, name) == d[name]
    assert not out.rejected and math.isfinite(out.voltage)
    total = (out.term_backstepping + out.term_sliding_mode + out.term_fwnn
             + out.term_friction + out.term_deadzone)
    assert total == pytest.approx(out.v_unsaturated, rel=1e-12, abs=1e-12)
    assert out.w1 == pytest.approx(0.001)
    with pytest.raises(AttributeError):
        out.voltage = 1.0  # type: ignore[misc]
    assert "StepOutput(" in repr(out)


def test_estimates_and_reset_reproduce() -> None:
    c = bsmc.Controller()
    e0 = c.estimates
    assert set(e0) == {"x1_hat", "x2_hat", "theta1_norm", "theta2_norm", "mr", "ml", "dmr",
                       "dml", "sigma0", "sigma3", "sigma4", "alpha", "z_hat"}
    ys = [0.001 * math.sin(0.1 * k) for k in range(200)]
    first = [c.step(y, 0.0, 0.0, 0.0).voltage for y in ys]
    assert c.estimates != e0
    c.reset()
    assert c.estimates == e0
    assert [c.step(y, 0.0, 0.0, 0.0).voltage for y in ys] == first


def test_a_known_feed_forward_is_cancelled_by_the_law() -> None:
    """`step(..., known_accel=a)` adds `-a / b_u_hat` volts to the desired
    voltage; `known_accel=0` is the plain step to the bit."""
    plain, ff, zero = (bsmc.Controller(preset="bc") for _ in range(3))
    a = 3.0
    p = plain.step(0.001, 0.0)
    f = ff.step(0.001, 0.0, known_accel=a)
    assert zero.step(0.001, 0.0, known_accel=0.0).voltage == p.voltage
    params = bsmc.Plant().params
    b_u = params["torque_gain_nm_per_v"] / params["inertia_kg_m2"]
    assert f.v_desired - p.v_desired == pytest.approx(-a / b_u, rel=1e-9)
    assert ff.step(0.001, 0.0, known_accel=math.nan).non_finite_input


def test_step_many_equals_step() -> None:
    t = np.arange(500) * 0.002
    y_d = 0.005 * np.sin(1.2566 * t)
    y = y_d + 1e-4 * np.cos(7 * t)
    a = bsmc.Controller()
    many = a.step_many(y, y_d, 0.005 * 1.2566 * np.cos(1.2566 * t), None)
    b = bsmc.Controller()
    one = [b.step(float(y[i]), float(y_d[i]), float(0.005 * 1.2566 * np.cos(1.2566 * t[i])))
           for i in range(len(t))]
    assert set(many) == set(bsmc.STEP_FIELDS)
    for name in bsmc.STEP_FIELDS:
        assert many[name].shape == (500,)
        assert list(many[name]) == [getattr(o, name) for o in one], name
    assert many["saturated"].dtype == np.bool_
    # lists work too
    c = bsmc.Controller()
    assert list(c.step_many(list(y[:5]), list(y_d[:5]))["w1"]) == pytest.approx(list(y[:5] - y_d[:5]))


def test_overrides_change_the_controller() -> None:
    ys = [0.002] * 50
    base = bsmc.Controller()
    fast = bsmc.Controller(overrides={"gains.c1": 60.0})
    assert [base.step(y, 0.0).voltage for y in ys] != [fast.step(y, 0.0).voltage for y in ys]
    # the same overrides as str (CLI syntax) and as int give the same controller
    as_str = bsmc.Controller(overrides={"gains.c1": "60"})
    as_int = bsmc.Controller(overrides={"gains.c1": 60})
    fast.reset()
    ref = [fast.step(y, 0.0).voltage for y in ys]
    assert [as_str.step(y, 0.0).voltage for y in ys] == ref
    assert [as_int.step(y, 0.0).voltage for y in ys] == ref


def test_plant_basics() -> None:
    p = bsmc.Plant("paper-sim-vertical")
    assert p.q0_rad == math.pi / 2
    assert p.state == (p.q0_rad, 0.0, 0.0) and p.time_secs == 0.0 and p.steps == 0
    assert p.measure() == p.q0_rad
    y = p.step(1.0)
    assert isinstance(y, float) and p.steps == 1 and p.time_secs == p.dt_secs
    q, v, z = p.state
    assert y == q and v != 0.0
    assert math.isfinite(p.friction_torque_nm)
    assert p.mass_kg == pytest.approx(3.59)
    params = p.params
    assert params["mass_kg"] == pytest.approx(3.59) and params["gravity_enabled"] is True
    y_d, y_d_dot, y_d_ddot = p.reference_at(0.0)
    assert y_d == pytest.approx(p.q0_rad) and y_d_dot > 0 and y_d_ddot == 0.0
    p.reset()
    assert p.state == (p.q0_rad, 0.0, 0.0) and p.time_secs == 0.0
    assert "Plant(" in repr(p)


def test_plant_disturbances_by_time() -> None:
    p = bsmc.Plant("paper-sim-disturbed")
    assert p.disturbance_at(4.9) == 0.0 and p.disturbance_at(5.2) == 0.5
    m0 = p.mass_kg
    n = round(10.0 / p.dt_secs)
    for _ in range(n - 1):
        p.step(0.0)
    assert p.time_secs < 10.0 and p.mass_kg == m0
    p.step(0.0)  # now at t = 10 s: the payload is on
    assert p.time_secs == 10.0 and p.mass_kg == pytest.approx(m0 + 1.795)


def test_simulate_run_columns() -> None:
    run = bsmc.simulate("paper-sim", "bsdfc", t_end=2.0)
    assert isinstance(run, bsmc.Run) and run.recorded
    assert run.columns == bsmc.COLUMNS
    n = run.metrics["steps"]
    assert n == 1000 and len(run) == n
    for name in bsmc.COLUMNS:
        col = getattr(run, name)
        assert isinstance(col, np.ndarray) and col.dtype == np.float64 and col.shape == (n,)
        assert run.column(name) is col
    assert np.array_equal(run.t, np.arange(n) * 0.002)
    assert np.array_equal(run.e, run.y - run.y_d)
    assert set(run.to_dict()) == set(bsmc.COLUMNS)
    assert "Run(" in repr(run)
    # every column is declared on the class (so it is typed)
    assert set(bsmc.COLUMNS) <= set(bsmc.Run.__annotations__)


def test_run_pickles() -> None:
    run = bsmc.simulate("paper-sim", "bc", t_end=0.5)
    back = pickle.loads(pickle.dumps(run))
    assert back.metrics == run.metrics
    for name in bsmc.COLUMNS:
        assert np.array_equal(getattr(back, name), getattr(run, name))
    spec = bsmc.RunSpec("paper-sim", "bc", 0.5, {"gains.c1": 30.0})
    assert pickle.loads(pickle.dumps(spec)) == spec


def test_simulate_accepts_paths(tmp_path: Any) -> None:
    import pathlib

    f = tmp_path / "mine.toml"
    f.write_text('duration_secs = 1.0\n[gains]\nc1 = 20.0\n')
    run = bsmc.simulate(pathlib.Path(f), "bsc")
    assert run.metrics["scenario"] == "mine" and run.metrics["steps"] == 500
    assert bsmc.simulate(str(f), "bsc").metrics == run.metrics


def test_compare_matches_cli(bsmc_cli: Callable[..., Any]) -> None:
    got = bsmc.compare("paper-sim", t_end=3.0)
    assert got == bsmc_cli("compare", "--scenario", "paper-sim", "--t-end", "3")
    assert [r["preset"] for r in got["results"]] == ["bc", "bsc", "bsdc", "bdfc", "bsdfc"]
    over = {"gains.c1": 30.0}
    got = bsmc.compare("paper-sim-disturbed", ["bsdfc", "bc"], t_end=6.0, overrides=over)
    assert got == bsmc_cli("compare", "--scenario", "paper-sim-disturbed",
                           "--presets", "bsdfc,bc", "--t-end", "6", *sets(over))


@pytest.mark.parametrize("scenario,preset,key", [
    ("paper-sim-disturbed", "bsdfc", "gains.c1"),
    # an order-n law reads its own gains (gains.c1 is refused there)
    ("motor-link", "bsdc", "order_n.observer_pole_rad_s"),
])
def test_a_pickled_or_exported_controller_continues_bit_identically(scenario: str,
                                                                     preset: str,
                                                                     key: str) -> None:
    """Warm start: the estimator state carried across a "restart" (pickle, or
    export_state/import_state into a Controller built the same way)."""
    plant = bsmc.Plant(scenario)
    over = {key: 300.0 if key.startswith("order_n") else 30.0}
    ctl = bsmc.Controller(preset, scenario, overrides=over)
    for _ in range(1500):
        out = ctl.step(plant.measure(), *plant.reference_at(plant.time_secs))
        plant.step(out.voltage)
    copy = pickle.loads(pickle.dumps(ctl))
    assert isinstance(copy, bsmc.Controller) and copy.order == ctl.order
    fresh = bsmc.Controller(preset, scenario, overrides=over)
    fresh.import_state(ctl.export_state())
    assert np.array_equal(copy.export_state(), ctl.export_state())
    for _ in range(1500):
        ref = plant.reference_at(plant.time_secs)
        y = plant.measure()
        a, b, c = ctl.step(y, *ref), copy.step(y, *ref), fresh.step(y, *ref)
        assert a.to_dict() == b.to_dict() == c.to_dict()
        plant.step(a.voltage)
    assert ctl.estimates == copy.estimates == fresh.estimates
    # a cold controller is not the same: the state is what carried it
    cold = bsmc.Controller(preset, scenario, overrides=over)
    assert cold.step(plant.measure(), *plant.reference_at(plant.time_secs)).voltage != \
        ctl.step(plant.measure(), *plant.reference_at(plant.time_secs)).voltage
    with pytest.raises(ValueError, match="values"):
        fresh.import_state(ctl.export_state()[:-1])
    bad = ctl.export_state()
    bad[0] = float("nan")
    with pytest.raises(ValueError, match="state"):
        fresh.import_state(bad)


@pytest.mark.parametrize("scenario", ["paper-sim", "motor-link"])
def test_a_warm_start_keeps_the_learned_estimates_with_a_fresh_observer(scenario: str) -> None:
    """`warm_start(export_state())`: the learned estimates carry over, the
    observer starts afresh at the next measurement (the link moved while the
    controller was off)."""
    plant = bsmc.Plant(scenario)
    ctl = bsmc.Controller("bsdfc", scenario)
    for _ in range(2000):
        plant.step(ctl.step(plant.measure(), *plant.reference_at(plant.time_secs)).voltage)
    learned = ctl.estimates
    warm = bsmc.Controller("bsdfc", scenario)
    warm.warm_start(ctl.export_state())
    e = warm.estimates
    thetas = [k for k in learned if k.startswith("theta")]
    for key in [*thetas, "mr", "ml", "dmr", "dml", "sigma0", "alpha"]:
        if key in learned:
            assert e[key] == learned[key], key
    assert any(learned[k] > 0.0 for k in thetas), learned
    assert e["x1_hat"] == 0.0 and e["z_hat"] == 0.0   # fresh: synced at the next step
    moved = plant.measure() + 0.01
    out = warm.step(moved, *plant.reference_at(plant.time_secs))
    assert math.isfinite(out.voltage) and not out.rejected
    assert warm.estimates["x1_hat"] == pytest.approx(moved, abs=1e-6)
    with pytest.raises(ValueError, match="values"):
        warm.warm_start(ctl.export_state()[:-1])


def test_controller_takes_scenario_and_preset_in_either_order() -> None:
    """`Controller(scenario, preset)`, the order of `simulate`, `Plant` and
    the CLI, is the same controller as `Controller(preset, scenario)`; a
    lone scenario takes BSDFC; a name that is neither is refused."""
    a = bsmc.Controller("motor-link", "bsc")
    b = bsmc.Controller("bsc", "motor-link")
    c = bsmc.Controller(preset="bsc", scenario="motor-link")
    assert a.preset == b.preset == c.preset == "bsc"
    assert a.order == b.order == c.order == 3
    ref = (0.0, 0.001, 0.0, 0.0)
    assert a.step(0.0, *ref).to_dict() == b.step(0.0, *ref).to_dict()
    lone = bsmc.Controller("flexible-joint")
    assert lone.preset == "bsdfc" and lone.order == 4
    with pytest.raises(bsmc.ConfigError):
        bsmc.Controller("no-such-thing", "neither")
    # a lone typo is named as neither, with the shipped scenarios listed
    with pytest.raises(bsmc.ConfigError, match=r'"paper-sm" is neither a preset .* nor a '
                       r"scenario: unknown scenario `paper-sm` \(shipped: paper-sim"):
        bsmc.Controller("paper-sm")
    with pytest.raises(bsmc.ConfigError, match="neither a preset"):
        bsmc.Controller("bsdf")
