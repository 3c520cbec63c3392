"""The order-n plants (`motor-link`, n = 3; `flexible-joint`, n = 4) from
Python: analysis, runs, the derivative mode as an override, and stepping
Controller and Plant by hand."""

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
    # stable; BSC on the flexible joint "marginal" (a mode of 0.9998: the slow
    # drift the README names for the presets without friction compensation)
    assert a["verdict"] in ("stable", "marginal") and a["spectral_radius"] < 1.0
    assert (a["verdict"] == "stable") == (scenario == "motor-link")
    assert len(a["damping_scales"]) == order and a["damping_scales"][0] == 0.0
    assert a["damping_scales"][1] == pytest.approx(1.0)
    # beyond step 2 the rule (times the scenario's damping_beyond_step2) makes
    # the damping tiny (MODEL.md 9.9, section 10)
    assert all(0.0 <= d < 1e-4 for d in a["damping_scales"][2:])
    assert {m["knob"] for m in a["margins"]} == {"sample_period_secs", "observer_pole_rad_s"}


def test_the_derivative_mode_is_an_override() -> None:
    f = bsmc.analyze("flexible-joint", "bsc",
                     overrides={"order_n.derivatives": "command-filtered"})
    assert f["derivatives"] == "command-filtered"
    # below 1 (0.9998: "marginal"), the radius checked by a second method (the
    # growth of ||J^k||); the literal form's Jacobian is the badly scaled one
    assert f["spectral_radius"] < 1.0
    assert abs(f["spectral_radius"] - f["radius_by_powers"]) < 1e-4
    assert f["spectral_radius"] != bsmc.analyze("flexible-joint", "bsc")["spectral_radius"]
    lit = bsmc.analyze("flexible-joint", "bsc",
                       overrides={"order_n.derivatives": "command-filtered",
                                  "order_n.form": "literal"})
    assert lit["jacobian_norm"] > 1e8 > f["jacobian_norm"]
    assert abs(lit["spectral_radius"] - lit["radius_by_powers"]) < 1e-4
    m = bsmc.analyze("motor-link", "bsdfc",
                     overrides={"order_n.derivatives": "command-filtered"})
    assert m["verdict"] == "stable"
    exact = bsmc.simulate("motor-link-vertical", "bsdc", t_end=3.0)
    filtered = bsmc.simulate("motor-link-vertical", "bsdc", t_end=3.0,
                             overrides={"order_n.derivatives": "command-filtered",
                                        "order_n.form": "literal"})
    # both track the 5 mrad sine far inside half its RMS (1.77 mrad) with the
    # shipped 20-bit encoder (measured over 3 s: 0.087 mrad exact, 0.16
    # filtered with the literal form; the robust form filtered loses it, 67 mrad:
    # README, "Real sensors")
    for run in (exact, filtered):
        assert not run.metrics["diverged"] and not run.metrics["lost_tracking"]
        assert run.metrics["rms_error_rad"] < 3e-4
    assert exact.metrics["rms_error_rad"] != filtered.metrics["rms_error_rad"]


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


def test_controller_and_plant_step_the_order_n_plants_by_hand() -> None:
    """The stepping API at order n (the bit-for-bit equality with simulate is
    in test_parity.py): the order, the reference's derivatives, the plant's
    whole state, the estimates of every channel, and clear errors."""
    plant = bsmc.Plant("flexible-joint-vertical")
    ctl = bsmc.Controller("bsdfc", "flexible-joint-vertical")
    assert plant.order == ctl.order == 4
    assert bsmc.Controller().order == bsmc.Plant().order == 2
    # after the 1 s fade-in (reference.fade_in_secs): y_d^(k) = a w^k
    # sin(w t + k pi/2) about q0 = pi/2 (5 mrad, 0.2 Hz); at rest at t = 0
    ref = plant.reference_at(1.3)
    assert len(ref) == 5
    w = 1.2566
    for k, d in enumerate(ref):
        want = (np.pi / 2 if k == 0 else 0.0) + 0.005 * w**k * np.sin(w * 1.3 + k * np.pi / 2)
        assert d == pytest.approx(want, abs=1e-15)
    assert plant.reference_at(0.0) == (np.pi / 2, 0.0, 0.0, 0.0, 0.0)
    assert list(plant.full_state) == ["q1", "v1", "q2", "v2", "z"]
    full = plant.full_state
    assert plant.state == (full["q1"], full["v1"], full["z"])
    # at rest in the static equilibrium: the spring holds the link, q2 ~ q1
    assert full["v1"] == full["v2"] == 0.0 and abs(full["q2"] - full["q1"]) < 1e-3
    for key in ("stiffness_nm_per_rad", "drive_inertia_kg_m2", "elastic_mode_rad_s"):
        assert plant.params[key] > 0.0
    assert list(bsmc.Plant("motor-link").full_state) == ["q", "v", "i", "z"]
    assert bsmc.Plant("motor-link").params["inductance_h"] == pytest.approx(2e-3)
    est = ctl.estimates
    assert [k for k in est if k.endswith("_hat")][:4] == ["x1_hat", "x2_hat", "x3_hat",
                                                         "x4_hat"]
    assert "theta4_norm" in est
    for _ in range(200):
        out = ctl.step(plant.measure(), *plant.reference_at(plant.time_secs))
        plant.step(out.voltage)
    assert abs(out.w1) < 1e-3 and not out.saturated
    assert ctl.estimates["theta4_norm"] > 0.0  # the drive channel's FWNN learns
    # step_many takes the higher derivatives as a sequence of arrays
    ts = np.arange(50) * ctl.dt_secs
    refs = np.array([plant.reference_at(t) for t in ts])
    many = bsmc.Controller("bsdfc", "flexible-joint-vertical").step_many(
        refs[:, 0], refs[:, 0], refs[:, 1], refs[:, 2], [refs[:, 3], refs[:, 4]])
    one = bsmc.Controller("bsdfc", "flexible-joint-vertical")
    assert np.array_equal(many["voltage"], [one.step(r[0], *r).voltage for r in refs])
    # more derivatives than the order: a clear ValueError, the state untouched
    with pytest.raises(ValueError, match="order-2 plant takes y_d with none of its derivatives"):
        bsmc.Controller().step(0.0, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="order-3 plant takes y_d with none"):
        bsmc.Controller("bsc", "motor-link").step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="order-4 plant"):
        one.step_many([0.0], [0.0], [0.0], [0.0], y_d_higher=[[0.0], [0.0], [0.0]])
    with pytest.raises(ValueError, match="length"):
        one.step_many([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], y_d_higher=[[0.0], [0.0, 0.0]])


def test_missing_derivatives_are_refused_not_zero() -> None:
    """Some but not all of an order-n reference's derivatives is a refusal
    naming what the controller takes; none is a set point (all zero), and
    passing the zeros explicitly gives the same step, to the bit. The link's
    (order 2) y_d_dot and y_d_ddot keep their defaults of 0."""
    link = bsmc.Controller("bsdfc", "paper-sim")
    assert link.step(0.001, 0.0, 0.1).to_dict() == \
        bsmc.Controller("bsdfc", "paper-sim").step(0.001, 0.0, 0.1, 0.0).to_dict()
    for scenario, order in [("motor-link", 3), ("flexible-joint", 4)]:
        ctl = bsmc.Controller("bsdfc", scenario)
        before = ctl.export_state()
        for given in range(1, order):
            with pytest.raises(ValueError, match=f"order-{order} plant takes y_d with none of "
                                                 f"its derivatives .* or all {order}"):
                ctl.step(0.001, 0.0, *([0.1] * given))
            with pytest.raises(ValueError, match=f"or all {order}"):
                cols = [[0.1]] * given
                ctl.step_many([0.001], [0.0], *cols[:2], y_d_higher=cols[2:] or None)
        with pytest.raises(ValueError, match="with a gap"):
            ctl.step(0.001, 0.0, y_d_ddot=0.1)
        assert np.array_equal(ctl.export_state(), before), "a refused step changes nothing"
        set_point = ctl.step(0.001, 0.0).to_dict()
        zeros = bsmc.Controller("bsdfc", scenario).step(0.001, 0.0, *([0.0] * order)).to_dict()
        assert set_point == zeros
        many = bsmc.Controller("bsdfc", scenario).step_many([0.001], [0.0])
        assert many["voltage"][0] == set_point["voltage"]


@pytest.mark.parametrize("scenario", ["paper-sim", "flexible-joint"])
def test_a_controller_stepped_off_its_period_says_so(scenario: str) -> None:
    """`step(..., timestamp=)` checks the period: at 4x the period every
    step after the first is flagged `timing` (the flexible joint's 0.5 ms
    controller stepped every 2 ms), at the period with 10 % jitter none is,
    and the voltages are those of untimed steps."""
    rng = np.random.default_rng(3)
    for factor, jitter, flagged in [(4.0, 0.0, True), (1.0, 0.1, False)]:
        timed = bsmc.Controller("bsdfc", scenario)
        plain = bsmc.Controller("bsdfc", scenario)
        plant = bsmc.Plant(scenario)
        dt = timed.dt_secs
        t = 5.0
        for k in range(400):
            t += dt * factor * (1.0 + jitter * rng.uniform(-1.0, 1.0))
            ref = plant.reference_at(plant.time_secs)
            y = plant.measure()
            out = timed.step(y, *ref, timestamp=t)
            assert out.timing == (flagged and k > 0), (factor, k)
            assert out.voltage == plain.step(y, *ref).voltage
            plant.step(out.voltage)
    assert bsmc.PERIOD_TOLERANCE == 0.25


def test_lost_tracking_is_in_every_result() -> None:
    """MODEL.md section 10: what `diverged` misses, in the metrics."""
    ok = bsmc.simulate("paper-sim-vertical", "bsdfc", t_end=4.0)
    assert ok.metrics["lost_tracking"] is False and not ok.metrics["diverged"]
    # a drive limited inside the deadzone: the link never moves
    stuck = bsmc.simulate("paper-sim-vertical", "bc", t_end=4.0,
                          overrides={"controller.v_max_volts": 0.25})
    assert stuck.metrics["lost_tracking"] is True and not stuck.metrics["diverged"]
