//! Unit tests of the plant: the physics, and the kernel against the
//! reference right-hand side and a plain RK4 on it.

use super::kernel::*;
use super::*;
use proptest::prelude::*;

/// The plant with gravity/LuGre as chosen, at state `s`, mass `m`.
fn plant(gravity: bool, lugre: bool, s: PlantState, mass_kg: f64) -> Plant {
    plant_with(gravity, lugre, s, mass_kg, ElastoPlastic::paper())
}

/// [`plant`] with another friction model.
fn plant_with(
    gravity: bool,
    lugre: bool,
    s: PlantState,
    mass_kg: f64,
    friction: ElastoPlastic<f64>,
) -> Plant {
    let mut params = LinkParams {
        gravity_enabled: gravity,
        friction,
        ..LinkParams::default()
    };
    if lugre {
        params = params.lugre();
    }
    let mut p = Plant::new(params, 0.0, 1e-4);
    p.set_state(s);
    p.set_mass_kg(mass_kg);
    p
}

/// Fixed RK4 on [`Plant::derivatives`] (the model's reference
/// functions, nothing folded) with the same split rule: the oracle for
/// [`Plant::advance`].
fn reference_advance(p: &mut Plant, voltage: f64, period_secs: f64) {
    let u = p.params.deadzone.output(voltage);
    let n = (period_secs / p.substep_secs).round().max(1.0) as u64;
    let h = period_secs / n as f64;
    let rk4 = |p: &Plant, s: &PlantState, h: f64| {
        let add = |a: &PlantState, k: &PlantState, f: f64| PlantState {
            q: a.q + f * k.q,
            v: a.v + f * k.v,
            z: a.z + f * k.z,
        };
        let k1 = p.derivatives(s, u);
        let k2 = p.derivatives(&add(s, &k1, 0.5 * h), u);
        let k3 = p.derivatives(&add(s, &k2, 0.5 * h), u);
        let k4 = p.derivatives(&add(s, &k3, h), u);
        PlantState {
            q: s.q + h / 6.0 * (k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q),
            v: s.v + h / 6.0 * (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v),
            z: s.z + h / 6.0 * (k1.z + 2.0 * k2.z + 2.0 * k3.z + k4.z),
        }
    };
    let mut s = p.state;
    for _ in 0..n {
        let stiffness = p.params.friction.bristle_rate(s.v) * h;
        if stiffness > 1.5 && stiffness.is_finite() {
            let pieces = ((stiffness / 1.5).ceil() as u32).clamp(2, MAX_SPLIT);
            for _ in 0..pieces {
                s = rk4(p, &s, h / pieces as f64);
            }
            p.splits += 1;
        } else {
            s = rk4(p, &s, h);
        }
    }
    p.state = s;
    p.time_secs += period_secs;
}

/// Friction models around the paper's: `F_s` above, equal to and below
/// `F_c`, `z_ba` from 0 to near its bound, `sigma1 = 0`, another `v_s`.
fn friction() -> impl Strategy<Value = ElastoPlastic<f64>> {
    (
        prop_oneof![Just(0.06), Just(0.054), Just(0.045), Just(0.2)],
        prop_oneof![Just(0.5), Just(0.0), Just(0.95)],
        prop_oneof![Just(5.4), Just(0.0)],
        prop_oneof![Just(1e-3), Just(1e-2)],
    )
        .prop_map(|(f_s, zba, sigma1, v_s)| {
            let mut f = ElastoPlastic::<f64>::paper();
            f.stribeck.f_s = f_s;
            f.stribeck.v_s = v_s;
            f.sigma1 = sigma1;
            f.z_ba = zba * f.stribeck.f_c.min(f_s) / f.sigma0;
            f
        })
}

/// A friction model and states in each of its regimes: `z` in units of
/// `min(F_c, F_s)/sigma0` (below `z_ba`: elastic; up to `g/sigma0`:
/// transition; beyond: sliding), `v` in units of `v_s` (beyond ~6:
/// `g = F_c`), either sign, and `q` near and far from a period's start.
fn friction_and_state() -> impl Strategy<Value = (ElastoPlastic<f64>, PlantState)> {
    (
        friction(),
        -3.0..3.0f64,
        prop_oneof![-10.0..10.0f64, -1e3..1e3f64],
        -5.0..5.0f64,
    )
        .prop_map(|(f, q, v, z)| {
            let s = PlantState {
                q,
                v: v * f.stribeck.v_s,
                z: z * f.stribeck.f_c.min(f.stribeck.f_s) / f.sigma0,
            };
            (f, s)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]

    /// The kernel's derivatives equal the reference ones to 1e-14 of the
    /// magnitude of their terms (a few tens of ulp of the largest term;
    /// 4e-15 was exceeded once, at 4.7e-15, by a case proptest kept in
    /// `proptest-regressions/`): every
    /// regime, gravity on/off, LuGre, payload masses, the small-angle
    /// `cos` near and far from the anchor.
    #[test]
    fn kernel_matches_reference_derivatives(
        (fr, s) in friction_and_state(),
        anchor_offset in prop_oneof![-0.05..0.05f64, -2.0..2.0f64],
        volts in -24.0..24.0f64,
        gravity in any::<bool>(),
        lugre in any::<bool>(),
        mass_kg in 0.5..3.0f64,
    ) {
        let anchor = PlantState { q: s.q + anchor_offset, ..s };
        let p = plant_with(gravity, lugre, anchor, mass_kg, fr);
        let u = p.params.deadzone.output(volts);
        let st = fr.stribeck;
        let kernel = Kernel::new(&p, u, stribeck_y_cut(st.f_c, st.f_s));
        let k = kernel.derivatives(&StageInput { s, r: s.v * kernel.r_scale });
        let want = p.derivatives(&s, u);
        prop_assert_eq!(k.d.q, want.q);
        let f = &p.params.friction;
        let w = f.sigma0 * s.v.abs() * s.z.abs() / f.stribeck.g(s.v);
        let z_scale = s.v.abs() + w;
        prop_assert!(
            (k.d.z - want.z).abs() <= 1e-14 * z_scale,
            "z': kernel {} reference {} (scale {z_scale})", k.d.z, want.z
        );
        let j = p.params.inertia_kg_m2(mass_kg);
        let v_scale = (p.params.torque_gain() * u.abs()
            + mass_kg * p.params.length_m * p.params.gravity_m_s2
            + f.sigma0 * s.z.abs()
            + f.sigma1 * z_scale
            + f.sigma2 * s.v.abs())
            / j;
        prop_assert!(
            (k.d.v - want.v).abs() <= 1e-14 * v_scale,
            "v': kernel {} reference {} (scale {v_scale})", k.d.v, want.v
        );
    }

    /// The next stage's input: `v` and the carried `r = v r_scale`
    /// formed from `p + q t` agree with `x0 + c k` and with `v r_scale`
    /// to a few ulp of their terms.
    #[test]
    fn stage_input_matches_plain_update(
        (fr, s) in friction_and_state(),
        lugre in any::<bool>(),
        c in prop_oneof![Just(5e-5), Just(1e-4), 1e-7..1e-3f64],
    ) {
        let p = plant_with(true, lugre, s, 1.0, fr);
        let st = fr.stribeck;
        let kernel = Kernel::new(&p, 3.0, stribeck_y_cut(st.f_c, st.f_s));
        let x0 = StageInput { s, r: s.v * kernel.r_scale };
        let k = kernel.derivatives(&x0);
        let x = kernel.stage_input(&x0, &k, c);
        let scale = s.v.abs() + c * (k.p.abs() + (k.q * k.t).abs());
        prop_assert!((x.s.v - (s.v + c * k.d.v)).abs() <= 8.0 * f64::EPSILON * scale);
        prop_assert!(
            (x.r - x.s.v * kernel.r_scale).abs() <= 8.0 * f64::EPSILON * scale * kernel.r_scale
        );
        prop_assert_eq!(x.s.q, s.q + c * k.d.q);
        prop_assert_eq!(x.s.z, s.z + c * k.d.z);
    }

    /// The split test: `split_stiffness` says "split" exactly when the
    /// reference `bristle_rate(v) h > 1.5` (up to rounding at 1.5), with
    /// the same stiffness.
    #[test]
    fn split_stiffness_matches_bristle_rate(
        (fr, s) in friction_and_state(),
        h in prop_oneof![Just(1e-4), Just(1e-5), Just(1e-3)],
    ) {
        let p = plant_with(true, false, s, 1.0, fr);
        let st = fr.stribeck;
        let kernel = Kernel::new(&p, 0.0, stribeck_y_cut(st.f_c, st.f_s));
        let want = fr.bristle_rate(s.v) * h;
        match kernel.split_stiffness(s.v, h) {
            Some(got) => {
                prop_assert!(want > 1.5 * (1.0 - 1e-14), "{got} vs {want}");
                prop_assert!((got - want).abs() <= 1e-14 * want, "{got} vs {want}");
            }
            None => prop_assert!(want <= 1.5 * (1.0 + 1e-14), "missed a split: {want}"),
        }
    }
}

/// The inline `sin` against the C library's over its range and a little beyond.
#[test]
fn sin_half_pi_matches_std() {
    let half_pi = core::f64::consts::FRAC_PI_2;
    let mut worst_ulp: f64 = 0.0;
    let mut worst_abs: f64 = 0.0;
    let n = 200_000;
    for k in 0..=n {
        let x = -half_pi * 1.001 + 2.002 * half_pi * k as f64 / n as f64;
        for x in [x, x * 1e-3, x * 1e-9] {
            let (got, want) = (sin_half_pi(x), x.sin());
            let err = (got - want).abs();
            worst_abs = worst_abs.max(err);
            if want != 0.0 {
                worst_ulp = worst_ulp.max(err / (f64::EPSILON * want.abs()));
            }
        }
    }
    assert_eq!(sin_half_pi(0.0), 0.0);
    assert!(
        worst_ulp <= 4.0 && worst_abs <= 4.5e-16,
        "{worst_ulp} ulp, {worst_abs:e}"
    );
}

/// The inline `2^(-y/64)` against the C library's `exp2` over the
/// whole range the kernel uses (`y = x 64/ln 2` for `exp(-x)`,
/// `0 <= x <= 700`; `y/64` is exact, so both see the same argument).
#[test]
fn exp2_neg_64ths_matches_std() {
    let mut worst: f64 = 0.0;
    let n = 1_000_000;
    let y_max = 700.0 * R_SCALE * R_SCALE;
    for k in 0..=n {
        // dense near 0 (the top of the Stribeck curve), uniform to the end
        let t = k as f64 / n as f64;
        for y in [36.0 * R_SCALE * R_SCALE * t * t, y_max * t, 3.0 * t] {
            let want = (-(y / 64.0)).exp2();
            let got = exp2_neg_64ths(y);
            worst = worst.max((got - want).abs() / (f64::EPSILON * want));
        }
    }
    assert_eq!(exp2_neg_64ths(0.0), 1.0);
    assert_eq!(exp2_neg_64ths(64.0), 0.5);
    assert!(worst <= 3.0, "{worst} eps");
}

/// `g = F_c` beyond the cut-off exactly as the reference computes it.
#[test]
fn stribeck_cutoff_does_not_change_g() {
    let p = plant(true, false, PlantState::default(), 1.0);
    let st = p.params.friction.stribeck;
    let kernel = Kernel::new(&p, 0.0, stribeck_y_cut(st.f_c, st.f_s));
    let st = p.params.friction.stribeck;
    let r2_cut = kernel.y_cut / (R_SCALE * R_SCALE);
    assert!(r2_cut > 30.0 && r2_cut < 40.0, "{r2_cut}");
    let r_cut = r2_cut.sqrt();
    for k in 0..1000 {
        let r = r_cut * (1.0 + k as f64 * 1e-3);
        assert_eq!(st.g(r * st.v_s), st.f_c, "r = {r}");
        assert_eq!(kernel.g(r * st.v_s), st.f_c);
    }
}

/// `advance` (on x86 with FMA: the copy with inline FMA instructions)
/// and the portable copy (each `mul_add` a call to the C library's
/// `fma`) give the same bits. On such a CPU this compares the inline
/// instructions with glibc's `fma`, which uses the same instruction: it
/// checks that no `mul_add` is lowered differently in the two copies and
/// that dispatching changes nothing. On a CPU without FMA both are the
/// portable copy and the test checks determinism only; that glibc's
/// software `fma` is correctly rounded is glibc's guarantee.
#[test]
fn fma_and_portable_paths_are_bit_identical() {
    for (gravity, lugre) in [(true, false), (false, false), (true, true)] {
        let start = PlantState {
            q: 0.3,
            v: 0.0,
            z: 0.0,
        };
        let mut a = plant(gravity, lugre, start, 1.0);
        let mut b = a.clone();
        for k in 0..2000 {
            let t = k as f64 * 0.002;
            let volts = 6.0 * (2.0 * t).sin() + 1.5 * (37.0 * t).sin();
            a.advance(volts, 0.002);
            b.advance_portable(volts, 0.002);
            assert_eq!(a.state, b.state, "period {k}");
        }
        assert_eq!(a.splits, b.splits);
    }
}

/// The voltage of period `k` of the two test drives: a gravity-compensated
/// torque of +-1.3 F_c through the deadzone inverse (`stick_slip`: stick,
/// presliding, breakaway, slow sliding) or a sweep through the deadzone
/// into fast sliding.
fn drive(p: &Plant, stick_slip: bool, k: usize) -> f64 {
    let t = k as f64 * 0.002;
    if stick_slip {
        let torque = p.gravity_torque(p.state.q)
            + 1.3 * p.params.friction.stribeck.f_c * (std::f64::consts::PI * t).sin();
        p.params
            .deadzone
            .as_estimate()
            .inverse(torque / p.params.torque_gain())
    } else {
        6.0 * (2.0 * t).sin() + 1.5 * (37.0 * t).sin()
    }
}

/// Whole periods: `advance` follows the reference RK4 to 1e-12 rad (and
/// 1e-9 rad/s, 1e-12 rad of bristle deflection) over 4 s, with and
/// without gravity, elasto-plastic and LuGre, for two drives: a voltage
/// sweeping through the deadzone into fast sliding (split sub-steps),
/// and a gravity-compensated torque of +-1.3 F_c (stick, presliding,
/// breakaway, slow sliding: the Stribeck region); a payload change at
/// 2 s. Together the elasto-plastic runs visit every friction regime
/// (checked at the period starts).
#[test]
fn advance_follows_reference_rk4() {
    for (gravity, lugre) in [(true, false), (false, false), (true, true)] {
        // elastic, transition, sliding, g = F_c (|v| beyond the cut-off)
        let mut seen = [0u32; 4];
        for stick_slip in [false, true] {
            let start = PlantState {
                q: 0.3,
                v: 0.0,
                z: 0.0,
            };
            let mut fast = plant(gravity, lugre, start, 1.0);
            let mut slow = fast.clone();
            let (mut max_dq, mut max_dv, mut max_dz): (f64, f64, f64) = (0.0, 0.0, 0.0);
            let mut max_q: f64 = 0.0;
            let f = fast.params.friction;
            for k in 0..2000 {
                if k == 1000 {
                    fast.set_mass_kg(1.6);
                    slow.set_mass_kg(1.6);
                }
                let volts = drive(&fast, stick_slip, k);
                fast.advance(volts, 0.002);
                reference_advance(&mut slow, volts, 0.002);
                let (a, b) = (fast.state, slow.state);
                max_dq = max_dq.max((a.q - b.q).abs());
                max_dv = max_dv.max((a.v - b.v).abs());
                max_dz = max_dz.max((a.z - b.z).abs());
                max_q = max_q.max((a.q - start.q).abs());
                let az = b.z.abs();
                let regime = if sgn(b.v) != sgn(b.z) || az <= f.z_ba {
                    0
                } else if az < f.z_ss(b.v) {
                    1
                } else {
                    2
                };
                seen[regime] += 1;
                if (b.v / f.stribeck.v_s).abs() > 6.5 {
                    seen[3] += 1;
                }
            }
            assert!(max_q > 1e-3, "the link hardly moved: {max_q}");
            assert!(fast.splits == slow.splits);
            if !stick_slip {
                assert!(fast.splits > 0);
            }
            assert!(
                max_dq < 1e-12 && max_dv < 1e-9 && max_dz < 1e-12,
                "gravity {gravity} lugre {lugre} stick-slip {stick_slip}: \
                 {max_dq:e} rad, {max_dv:e} rad/s, {max_dz:e} rad"
            );
        }
        if !lugre {
            assert!(seen.iter().all(|&n| n > 50), "regimes visited: {seen:?}");
        }
    }
}

/// The adaptive integrator (the scenarios' default) follows the fixed RK4
/// kernel at a 1e-6 s sub-step (a reference 100 times finer than the
/// default 1e-4 s) to 1e-10 rad over 4 s of the two drives of
/// [`advance_follows_reference_rk4`] (fast sliding with stiff bristles,
/// and stick-slip through every friction regime; measured 3e-13 to 1.4e-11
/// rad), with less work than the 1e-4 s RK4 sub-steps: under a third of
/// their evaluations in stick-slip, about 0.7 of them in fast sliding.
#[test]
fn adaptive_follows_a_fine_rk4_reference() {
    for (gravity, lugre) in [(true, false), (false, false), (true, true)] {
        for stick_slip in [false, true] {
            let start = PlantState {
                q: 0.3,
                v: 0.0,
                z: 0.0,
            };
            let base = plant(gravity, lugre, start, 1.0);
            let mut fine = base.clone();
            fine.substep_secs = 1e-6;
            let mut adaptive = base.clone().with_integrator(Integrator::default());
            let mut rk4 = base;
            let (mut max_dq, mut max_rk4_dq): (f64, f64) = (0.0, 0.0);
            for k in 0..2000 {
                let volts = drive(&fine, stick_slip, k);
                fine.advance(volts, 0.002);
                adaptive.advance(volts, 0.002);
                rk4.advance(volts, 0.002);
                max_dq = max_dq.max((adaptive.state.q - fine.state.q).abs());
                max_rk4_dq = max_rk4_dq.max((rk4.state.q - fine.state.q).abs());
            }
            let what = format!("gravity {gravity} lugre {lugre} stick-slip {stick_slip}");
            assert!(
                max_dq < 1e-10,
                "{what}: adaptive {max_dq:e} rad (RK4 at 1e-4 s: {max_rk4_dq:e})"
            );
            // 6 evaluations an accepted step, 7 a rejected one, one a period
            let work = 6 * adaptive.steps() + 7 * adaptive.splits() + 2000;
            let rk4_work = 4 * rk4.steps();
            // measured: 0.29x in stick-slip; 0.72x in the fast sliding, where
            // the stiff bristle holds an explicit step at its stability bound
            let bound = if stick_slip { 0.35 } else { 0.8 };
            assert!(
                (work as f64) < bound * rk4_work as f64,
                "{what}: {work} evaluations against RK4's {rk4_work}"
            );
        }
    }
}

/// The FMA copy and the portable copy of the adaptive integrator give the
/// same bits (as [`fma_and_portable_paths_are_bit_identical`] for RK4).
#[test]
fn adaptive_fma_and_portable_paths_are_bit_identical() {
    for (gravity, lugre) in [(true, false), (false, false), (true, true)] {
        let start = PlantState {
            q: 0.3,
            v: 0.0,
            z: 0.0,
        };
        let mut a = plant(gravity, lugre, start, 1.0).with_integrator(Integrator::default());
        let mut b = a.clone();
        for k in 0..2000 {
            let t = k as f64 * 0.002;
            let volts = 6.0 * (2.0 * t).sin() + 1.5 * (37.0 * t).sin();
            a.advance(volts, 0.002);
            b.advance_portable(volts, 0.002);
            assert_eq!(a.state, b.state, "period {k}");
        }
        assert_eq!(a.steps(), b.steps());
        assert!(a.steps() > 0);
    }
}

/// A voltage far beyond the link's (1e14 V: the bristle state too stiff
/// for any step above the floor) finishes its period in bounded work,
/// as with RK4, whatever state it leaves (a test plant's step must not
/// hang: a shortened last step once exceeded the floor by a rounding
/// error and was rejected for ever).
#[test]
fn a_huge_voltage_finishes_its_period() {
    for period in [0.0002, 0.002] {
        let mut p =
            Plant::new(LinkParams::default(), 0.0, 1e-4).with_integrator(Integrator::default());
        for _ in 0..3 {
            p.advance(1e14, period);
        }
        let floor = (3.0 * period / (1e-4 / 2048.0)) as u64;
        let attempts = p.steps() + p.splits();
        assert!(attempts <= 5 * floor, "{attempts} attempts");
    }
}
