"""Bad input raises the documented exceptions (ConfigError naming
the key, TypeError for wrong types, ValueError for wrong shapes) and never a
PanicException or a crash. PanicException derives from BaseException, so the
`except Exception`-free assertions below would let one through as a failure."""

from __future__ import annotations

import math
import pickle
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bsmc

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

anything = st.one_of(
    st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=20),
    st.binary(max_size=8), st.lists(st.floats(), max_size=3), st.tuples(st.integers()),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2), st.just(object()),
    st.just(np.float64(1.5)), st.just(np.arange(3.0)), st.complex_numbers(),
)
DOCUMENTED = (TypeError, ValueError, OverflowError, bsmc.BsmcError)


def test_hierarchy() -> None:
    assert issubclass(bsmc.ConfigError, bsmc.BsmcError)
    assert issubclass(bsmc.ConfigError, ValueError)
    assert issubclass(bsmc.BsmcError, Exception)
    e = bsmc.ConfigError("bad", "gains.c1")
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is bsmc.ConfigError and back.key == "gains.c1" and str(back) == "bad"


@pytest.mark.parametrize("make,key", [
    (lambda: bsmc.Controller("bsdfcx"), "preset"),
    (lambda: bsmc.Controller(scenario="no-such-scenario"), "scenario"),
    (lambda: bsmc.Controller(scenario="/nonexistent/x.toml"), "scenario"),
    (lambda: bsmc.Controller(overrides={"gains.c9": 1.0}), "gains.c9"),
    (lambda: bsmc.Controller(overrides={"gains.c1": -1.0}), "gains.c1"),
    (lambda: bsmc.Controller(overrides={"gains.c1": "fast"}), "gains.c1"),
    (lambda: bsmc.Controller(overrides={"gains": 1.0}), "gains"),
    (lambda: bsmc.Controller(overrides={"plant.v_s": math.nan}), "plant.v_s"),
    (lambda: bsmc.Controller(overrides={"gains.c1": 2**70}), "gains.c1"),
    (lambda: bsmc.Controller(q0_rad=math.inf), "q0_rad"),
    (lambda: bsmc.Controller(q0_rad=math.nan), "q0_rad"),
    (lambda: bsmc.Controller(overrides={"q0_rad": math.inf}), "q0_rad"),
    (lambda: bsmc.Plant("nope"), "scenario"),
    (lambda: bsmc.Plant(q0_rad=-math.inf), "q0_rad"),
    (lambda: bsmc.Plant(overrides={"plant.m": 0.0}), "plant.m"),
    (lambda: bsmc.simulate("paper-sim", "zz"), "preset"),
    (lambda: bsmc.simulate("paper-sim", t_end=-1.0), "t_end"),
    (lambda: bsmc.simulate("paper-sim", t_end=math.nan), "t_end"),
    (lambda: bsmc.simulate("paper-sim", t_end=1e9), "t_end"),
    (lambda: bsmc.simulate("paper-sim", overrides={"duration_secs": 1e9}), "duration_secs"),
    (lambda: bsmc.compare("paper-sim", ["bc", "x"]), "presets"),
    (lambda: bsmc.sweep([{"preset": "bc"}, {"overrides": {"nope": 1}}]), "nope"),
])
def test_config_errors_name_the_key(make: Any, key: str) -> None:
    with pytest.raises(bsmc.ConfigError) as info:
        make()
    assert info.value.key == key
    if key not in ("scenario",):
        assert key in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("parallel", [False, True])
def test_a_rust_panic_is_a_bsmc_error(parallel: bool) -> None:
    from bsmc import _bsmc

    with pytest.raises(bsmc.BsmcError, match="internal error.*deliberate test panic"):
        _bsmc._test_panic(parallel)


def test_sweep_error_names_the_run() -> None:
    with pytest.raises(bsmc.ConfigError, match=r"runs\[1\]"):
        bsmc.sweep([{"preset": "bc", "t_end": 0.1}, {"overrides": {"nope": 1}}])


def test_bad_scenario_file_names_line(tmp_path: Any) -> None:
    f = tmp_path / "bad.toml"
    f.write_text("duration_secs = 1.0\n[gains]\nc3 = 2.0\n")
    with pytest.raises(bsmc.ConfigError, match="line 3"):
        bsmc.simulate(str(f))


@pytest.mark.parametrize("make", [
    lambda: bsmc.Controller(3),
    lambda: bsmc.Controller(scenario=3),
    lambda: bsmc.Controller(q0_rad="0"),
    lambda: bsmc.Controller(y_d=0.0),
    lambda: bsmc.Controller(overrides=[("gains.c1", 1.0)]),
    lambda: bsmc.Controller(overrides={1: 1.0}),
    lambda: bsmc.Controller(overrides={"gains.c1": [1.0]}),
    lambda: bsmc.Controller(overrides={"gains.c1": None}),
    lambda: bsmc.Controller("bsdfc", "paper-sim", 0.0),  # q0_rad is keyword-only
    lambda: bsmc.Controller().step("0.1", 0.0),
    lambda: bsmc.Controller().step(None, 0.0),
    lambda: bsmc.Controller().step(0.0),
    lambda: bsmc.Controller().step_many(["a"], [0.0]),
    lambda: bsmc.Controller().step_many("abc", [0.0]),
    lambda: bsmc.Controller().step_many(object(), [0.0]),
    lambda: bsmc.Plant(3),
    lambda: bsmc.Plant(q0_rad="0"),
    lambda: bsmc.Plant().step("1"),
    lambda: bsmc.Plant().step([1.0]),
    lambda: bsmc.simulate(None),
    lambda: bsmc.simulate("paper-sim", 5),
    lambda: bsmc.simulate("paper-sim", t_end="1"),
    lambda: bsmc.compare("paper-sim", "bc"),
    lambda: bsmc.compare("paper-sim", [1]),
    lambda: bsmc.sweep([3]),
    lambda: bsmc.sweep([{"scenario": "paper-sim", "gains": 1}]),
])
def test_wrong_types_raise_type_error(make: Any) -> None:
    with pytest.raises(TypeError):
        make()


@pytest.mark.parametrize("args", [
    (np.zeros((2, 2)), np.zeros((2, 2))),
    (np.zeros(3), np.zeros(4)),
    (np.zeros(3), np.zeros(3), np.zeros(2)),
    (1.0, 1.0),
])
def test_wrong_shapes_raise_value_error(args: Any) -> None:
    with pytest.raises(ValueError):
        bsmc.Controller().step_many(*args)


@FAST
@given(preset=anything, scenario=anything, q0_rad=anything, overrides=anything)
def test_controller_constructor_any_input(preset: Any, scenario: Any, q0_rad: Any,
                                          overrides: Any) -> None:
    try:
        bsmc.Controller(preset, scenario, q0_rad=q0_rad, overrides=overrides)
    except DOCUMENTED:
        pass


@FAST
@given(scenario=anything, q0_rad=anything, overrides=anything)
def test_plant_constructor_any_input(scenario: Any, q0_rad: Any, overrides: Any) -> None:
    try:
        bsmc.Plant(scenario, q0_rad=q0_rad, overrides=overrides)
    except DOCUMENTED:
        pass


@FAST
@given(key=st.text(max_size=30), value=st.one_of(st.floats(), st.integers(), st.booleans(),
                                                  st.text(max_size=10)))
def test_any_override_key(key: str, value: Any) -> None:
    try:
        c = bsmc.Controller(overrides={key: value})
    except bsmc.ConfigError as e:
        assert e.key is not None and key in str(e) or e.key == key
    else:
        assert math.isfinite(c.step(0.001, 0.0).voltage)


KNOWN_KEYS = ["gains.c1", "gains.K2", "gains.k1", "plant.v_s", "plant.m", "plant.d_l",
              "controller.dt_secs", "controller.damping_scale", "controller.boundary_layer",
              "controller.fwnn", "controller.observer_drive", "adaptation.eta_0",
              "initial.alpha", "initial.mr_offset", "q0_rad", "duration_secs",
              "plant.friction_model", "controller.fwnn1_enabled", "plant.gravity"]


@FAST
@given(key=st.sampled_from(KNOWN_KEYS),
       value=st.one_of(st.floats(), st.integers(min_value=-10**30, max_value=10**30),
                       st.booleans(), st.text(max_size=8),
                       st.sampled_from(["rule", "lugre", "matched", "desired", "1e-3"])))
def test_known_keys_any_value(key: str, value: Any) -> None:
    try:
        c = bsmc.Controller(overrides={key: value})
        p = bsmc.Plant(overrides={key: value})
    except bsmc.ConfigError as e:
        assert e.key is not None
    else:
        for _ in range(20):
            out = c.step(p.measure(), *p.reference_at(p.time_secs))
            assert math.isfinite(out.voltage) and abs(out.voltage) <= c.v_max_volts
            try:
                p.step(out.voltage)
            except bsmc.BsmcError:
                break


@FAST
@given(st.lists(st.tuples(st.floats(), st.floats(), st.floats(), st.floats()),
                min_size=1, max_size=30))
def test_step_any_floats_gives_finite_bounded_voltage(inputs: list) -> None:
    c = bsmc.Controller()
    for y, y_d, v, a in inputs:
        out = c.step(y, y_d, v, a)
        assert math.isfinite(out.voltage) and abs(out.voltage) <= c.v_max_volts
        if not all(math.isfinite(x) for x in (y, y_d, v, a)):
            assert out.non_finite_input and out.rejected
    for value in c.estimates.values():
        assert math.isfinite(value)


@FAST
@given(y=anything, y_d=anything)
def test_step_any_types(y: Any, y_d: Any) -> None:
    try:
        out = bsmc.Controller().step(y, y_d)
    except DOCUMENTED:
        return
    assert math.isfinite(out.voltage)


@FAST
@given(st.lists(st.floats(), min_size=1, max_size=20))
def test_plant_any_voltage(volts: list) -> None:
    p = bsmc.Plant()
    for u in volts:
        before = p.state
        try:
            y = p.step(u)
        except ValueError:
            assert not math.isfinite(u)
            assert p.state == before
        except bsmc.BsmcError:
            assert p.state == before  # the step was undone
        else:
            assert math.isfinite(y)
        assert all(math.isfinite(x) for x in p.state)


@FAST
@given(shape=st.lists(st.integers(0, 4), max_size=3), n2=st.integers(0, 5),
       dtype=st.sampled_from(["float64", "float32", "int64", "bool", "U2", "complex128", "O"]))
def test_step_many_any_shape(shape: list, n2: int, dtype: str) -> None:
    y = np.zeros(shape, dtype=dtype)
    y_d = np.zeros(n2)
    try:
        out = bsmc.Controller().step_many(y, y_d)
    except TypeError:
        assert dtype in ("U2", "complex128", "O")
    except ValueError:
        assert len(shape) != 1 or shape[0] != n2 or dtype == "O"
    else:
        assert len(shape) == 1 and shape[0] == n2
        assert out["voltage"].shape == (n2,)


@FAST
@given(t_end=anything, preset=anything)
def test_simulate_any_input(t_end: Any, preset: Any) -> None:
    try:
        if isinstance(t_end, float) and math.isfinite(t_end) and t_end > 0.2:
            t_end = 0.2  # keep it quick
        bsmc.simulate("paper-sim", preset, t_end=t_end)
    except DOCUMENTED:
        pass


def test_huge_values_do_not_crash() -> None:
    c = bsmc.Controller()
    for y in (1e308, -1e308, 1e300, 5e-324, 1e30):
        out = c.step(y, 0.0, 1e308, -1e308)
        assert math.isfinite(out.voltage) and abs(out.voltage) <= c.v_max_volts
    p = bsmc.Plant()
    for u in (1e308, 1e30, 1e12):
        try:
            p.step(u)
        except bsmc.BsmcError:
            pass
        assert all(math.isfinite(x) for x in p.state)
