"""The order-n plants (`motor-link`, n = 3; `flexible-joint`, n = 4) from
Python: analysis, runs, the derivative mode as an override, and clear errors
where the n = 2 stepping API does not apply."""

from __future__ import annotations

import numpy as np
import pytest

import bsmc

ORDER_N = [f"{p}{v}{d}" for p in ("motor-link", "flexible-joint")
           for v in ("", "-vertical") for d in ("", "-disturbed")]


def test_the_order_n_scenarios_are_shipped() -> None:
    names = bsmc.scenarios()
    for n in ORDER_N:
        assert n in names
        assert "n = " in bsmc.describe(n)


@pytest.mark.parametrize("scenario,order", [("motor-link", 3), ("flexible-joint", 4)])
def test_analyze_reports_the_order_n_loop(scenario: str, order: int) -> None:
    a = bsmc.analyze(scenario, "bsc")
    assert a["order"] == order and a["derivatives"] == "exact"
    assert a["verdict"] == "stable" and a["spectral_radius"] < 1.0
    assert len(a["damping_scales"]) == order and a["damping_scales"][0] == 0.0
    assert a["damping_scales"][1] == pytest.approx(1.0)
    # beyond step 2 the rule makes the damping tiny (MODEL.md 9.9)
    assert all(0.0 <= d < 1e-6 for d in a["damping_scales"][2:])
    assert {m["knob"] for m in a["margins"]} == {"sample_period_secs", "observer_pole_rad_s"}


def test_the_derivative_mode_is_an_override() -> None:
    f = bsmc.analyze("flexible-joint", "bsc",
                     overrides={"order_n.derivatives": "command-filtered"})
    assert f["derivatives"] == "command-filtered"
    # the scenario says so: command-filtered is unstable on the flexible joint
    assert f["verdict"] == "unstable" and f["spectral_radius"] > 3.0
    m = bsmc.analyze("motor-link", "bsdfc",
                     overrides={"order_n.derivatives": "command-filtered"})
    assert m["verdict"] == "stable"
    exact = bsmc.simulate("motor-link-vertical", "bsdc", t_end=3.0)
    filtered = bsmc.simulate("motor-link-vertical", "bsdc", t_end=3.0,
                             overrides={"order_n.derivatives": "command-filtered"})
    for run in (exact, filtered):
        assert not run.metrics["diverged"]
    # exact tracks better (measured over 20 s: 71 urad against 978 urad RMS)
    assert exact.metrics["rms_error_rad"] * 3 < filtered.metrics["rms_error_rad"]


def test_a_flexible_joint_run_from_numpy() -> None:
    run = bsmc.simulate("flexible-joint-vertical", "bsdfc", t_end=2.5)
    assert not run.metrics["diverged"] and run.metrics["saturation_fraction"] == 0.0
    late = run.t >= 2.0
    assert np.sqrt(np.mean(run.e[late] ** 2)) < 1e-4
    # the link angle follows the 5 mrad sine around pi/2
    assert np.all(np.abs(run.q - np.pi / 2) < 0.006)
    # the run carries the plant's own columns: the drive angle, the observer's
    # higher states, the error surfaces; the spring holds the link (gravity ~0)
    assert run.columns[-7:] == ("x3_hat", "x4_hat", "w3", "w4", "q_drive", "v_drive",
                                "theta4_norm")
    assert run.theta4_norm[-1] > 0.0  # the drive channel's FWNN has learnt
    assert np.all(np.abs(run.q_drive - run.q)[late] < 1e-3)
    # x3 = (k/J) q2 in the controller's coordinates (docs/MODEL.md 9.13)
    k_over_j = 100.0 / (3.59 * 0.41 ** 2 / 3.0)
    assert np.max(np.abs(run.x3_hat / k_over_j - run.q_drive)[late]) < 1e-3
    m = bsmc.simulate("motor-link", "bsc", t_end=0.5)
    assert m.columns[-4:] == ("x3_hat", "w3", "current", "theta3_norm")
    # the current holds the link against gravity: G / (n k_t) ~ 12.1 A
    assert abs(float(np.mean(m.current)) - 14.43 / (65.5 * 0.0182)) < 0.5
    with pytest.raises(AttributeError, match="only the order-n plants"):
        bsmc.simulate("paper-sim", "bsc", t_end=0.1).q_drive


def test_the_n2_stepping_api_refuses_an_order_n_plant() -> None:
    with pytest.raises(bsmc.ConfigError) as e:
        bsmc.Plant("flexible-joint")
    assert e.value.key == "plant.kind"
    with pytest.raises(bsmc.ConfigError) as e:
        bsmc.Controller("bsdfc", "motor-link")
    assert e.value.key == "plant.kind"
