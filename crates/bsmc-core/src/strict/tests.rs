//! The order-`n` law: its derivatives against finite differences, and its
//! closed loop on test plants of orders 3 and 4.
#![allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::needless_range_loop
)]

use super::*;
use super::{analyze_strict, observer_gains_for};
use crate::{Deadzone, Preset};

use super::chain::{channel_terms, Ctx, Ext, Level};
use nalgebra::SVector;

#[path = "../../tests/common/order_n.rs"]
mod order_n;

/// A small deterministic generator (xorshift64*), uniform in `[lo, hi)`.
pub(crate) struct Rng(u64);
impl Rng {
    pub(crate) fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

fn random_ext<const N: usize>(rng: &mut Rng) -> Ext<f64, N> {
    let mut u = |lo, hi| rng.uniform(lo, hi);
    Ext {
        y: u(-0.3, 0.5),
        xh: core::array::from_fn(|_| u(-0.5, 0.5)),
        yd: u(-0.3, 0.5),
        ydd: core::array::from_fn(|_| u(-1.0, 1.0)),
        z: core::array::from_fn(|_| u(-1e-4, 1e-4)),
    }
}

/// The estimates of [`Ctx`] and their rates, random.
#[derive(Clone, Copy)]
struct Estimates<const N: usize> {
    theta: [crate::FwnnWeights<f64, 2, 7>; N],
    theta_rate: [crate::FwnnWeights<f64, 2, 7>; N],
    friction: [crate::FrictionEstimate<f64>; N],
    friction_rate: [crate::FrictionEstimate<f64>; N],
    damping: [f64; N],
}

impl<const N: usize> Estimates<N> {
    fn random(rng: &mut Rng) -> Self {
        let mut weights = |scale: f64| -> [crate::FwnnWeights<f64, 2, 7>; N] {
            core::array::from_fn(|_| {
                let mut t = crate::FwnnWeights::<f64, 2, 7>::zeros();
                t.phi
                    .iter_mut()
                    .for_each(|p| *p = rng.uniform(-scale, scale));
                t.wf.iter_mut()
                    .for_each(|p| *p = rng.uniform(-scale, scale));
                t
            })
        };
        let theta = weights(1.0);
        let theta_rate = weights(5.0);
        let friction = core::array::from_fn(|_| crate::FrictionEstimate {
            sigma0: rng.uniform(2e3, 4e3),
            sigma3: rng.uniform(50.0, 100.0),
            sigma4: rng.uniform(0.5, 1.5),
            alpha: rng.uniform(0.3, 1.0),
            z: 0.0,
        });
        let friction_rate = core::array::from_fn(|_| crate::FrictionEstimate {
            sigma0: rng.uniform(-1e4, 1e4),
            sigma3: rng.uniform(-1e3, 1e3),
            sigma4: rng.uniform(-1.0, 1.0),
            alpha: rng.uniform(-1.0, 1.0),
            z: 0.0,
        });
        let damping = core::array::from_fn(|i| if i == 0 { 0.0 } else { rng.uniform(0.0, 1.0) });
        Self {
            theta,
            theta_rate,
            friction,
            friction_rate,
            damping,
        }
    }

    /// The estimates moved by `h` along their rates.
    fn moved(&self, h: f64) -> Self {
        let mut o = Self { ..*self };
        for (t, r) in o.theta.iter_mut().zip(self.theta_rate.iter()) {
            t.phi += r.phi * h;
            t.wf += r.wf * h;
        }
        for (f, r) in o.friction.iter_mut().zip(self.friction_rate.iter()) {
            f.sigma0 += h * r.sigma0;
            f.sigma3 += h * r.sigma3;
            f.sigma4 += h * r.sigma4;
            f.alpha += h * r.alpha;
        }
        o
    }

    fn ctx<'a>(&'a self, cfg: &'a StrictConfig<f64, N, 7>) -> Ctx<'a, f64, N, 7> {
        Ctx {
            innovation: cfg.innovation_in_derivatives(),
            cfg,
            damping: self.damping,
            theta: &self.theta,
            theta_rate: &self.theta_rate,
            friction: &self.friction,
            friction_rate: &self.friction_rate,
            friction_on: true,
            active: [true; N],
        }
    }
}

/// The estimated dynamics of the state-dependent part of the extended
/// state, written out here from MODEL.md section 9 independently of the
/// law's own `lift` (the estimates move at their rates: [`Estimates::moved`]);
/// the robust form (MODEL.md section 10) without the output corrections.
fn field<const N: usize>(ctx: &Ctx<'_, f64, N, 7>, x: &Ext<f64, N>) -> Ext<f64, N> {
    let cfg = ctx.cfg;
    let t = channel_terms(ctx, x, N);
    let x1t = if cfg.form == LawForm::Literal {
        x.y - x.xh[0]
    } else {
        0.0
    };
    let mut r = *x;
    r.y = x.xh[1] + t[0].nominal + t[0].fwnn - t[0].friction;
    for k in 0..N {
        let next = if k + 1 < N { x.xh[k + 1] } else { 0.0 };
        r.xh[k] = next + cfg.observer_gains[k] * x1t + t[k].nominal + t[k].fwnn - t[k].friction;
    }
    r.yd = x.ydd[0];
    for k in 0..N {
        r.ydd[k] = if k + 1 < N { x.ydd[k + 1] } else { 0.0 };
    }
    for k in 0..N {
        r.z[k] = 0.0;
        if let Some(f) = &cfg.friction[k] {
            let v = f.velocity_scale * x.xh[k];
            let st = &f.observer.stribeck;
            let g = st.f_c + (st.f_s - st.f_c) * (-(v / st.v_s).powi(2)).exp();
            let e = &ctx.friction[k];
            r.z[k] = v - e.alpha * e.sigma0 * v.abs() / g * x.z[k] + f.innovation_gain * x1t;
        }
    }
    r
}

fn axpy<const N: usize>(x: &Ext<f64, N>, h: f64, d: &Ext<f64, N>) -> Ext<f64, N> {
    let mut o = *x;
    o.y += h * d.y;
    o.yd += h * d.yd;
    for k in 0..N {
        o.xh[k] += h * d.xh[k];
        o.ydd[k] += h * d.ydd[k];
        o.z[k] += h * d.z[k];
    }
    o
}

/// Every `lam_k'` along the estimated dynamics and every `dlam_k/dy` from
/// the nested duals equal central differences of the recursion's values,
/// at `cases` random states; returns the worst relative error.
fn derivatives_match_finite_differences<L: Level, const N: usize>(
    cases: usize,
    form: LawForm,
) -> f64 {
    let mut cfg = order_n::all_parts::<f64, N>(Derivatives::Exact);
    cfg.form = form;
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ N as u64);
    let mut worst: f64 = 0.0;
    for _ in 0..cases {
        let est = Estimates::<N>::random(&mut rng);
        let ctx = est.ctx(&cfg);
        let x = random_ext::<N>(&mut rng);
        let f = field(&ctx, &x);
        let mut xd: Ext<Dual2<f64>, N> = Ext {
            y: Dual2::new(x.y, f.y, 1.0),
            xh: [Dual2::new(0.0, 0.0, 0.0); N],
            yd: Dual2::new(x.yd, f.yd, 0.0),
            ydd: [Dual2::new(0.0, 0.0, 0.0); N],
            z: [Dual2::new(0.0, 0.0, 0.0); N],
        };
        for k in 0..N {
            xd.xh[k] = Dual2::new(x.xh[k], f.xh[k], 0.0);
            xd.ydd[k] = Dual2::new(x.ydd[k], f.ydd[k], 0.0);
            xd.z[k] = Dual2::new(x.z[k], f.z[k], 0.0);
        }
        let ad = L::eval(&ctx, &xd);
        // fourth-order central differences (f(-2h) - 8 f(-h) + 8 f(h) - f(2h)) / 12h
        let h = 1e-6;
        let d4 = |g: &dyn Fn(f64) -> [f64; N]| {
            let (a, b, c, d) = (g(-2.0 * h), g(-h), g(h), g(2.0 * h));
            core::array::from_fn::<f64, N, _>(|k| {
                (a[k] - 8.0 * b[k] + 8.0 * c[k] - d[k]) / (12.0 * h)
            })
        };
        // along F: the state part and the estimates, moved together
        let fd_rates = d4(&|t| {
            let moved = est.moved(t);
            L::eval(&moved.ctx(&cfg), &axpy(&x, t, &f)).lam
        });
        let fd_ys = d4(&|t| {
            let mut e = x;
            e.y += t;
            L::eval(&ctx, &e).lam
        });
        for k in 0..=L::J {
            let (fd_rate, fd_y) = (fd_rates[k], fd_ys[k]);
            let scale = |a: f64| a.abs().max(1.0);
            let e_rate = (ad.lam[k].a - fd_rate).abs() / scale(fd_rate);
            let e_y = (ad.lam[k].b - fd_y).abs() / scale(fd_y);
            assert!(
                e_rate < 1e-6 && e_y < 1e-6,
                "N={N} lam[{k}]: rate {} vs FD {fd_rate}, d/dy {} vs FD {fd_y}",
                ad.lam[k].a,
                ad.lam[k].b
            );
            worst = worst.max(e_rate).max(e_y);
        }
    }
    worst
}

/// Runs `f` on a thread with a large stack: unoptimised builds keep many
/// copies of the nested dual numbers (81 reals each at depth 4) on the stack.
pub(crate) fn with_big_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(512 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn exact_derivatives_match_finite_differences_for_n_3_4_5() {
    with_big_stack(exact_derivatives_match_finite_differences);
}

fn exact_derivatives_match_finite_differences() {
    for form in [LawForm::Literal, LawForm::Robust] {
        let w2 = derivatives_match_finite_differences::<<Order<3> as SupportedOrder>::Chain, 3>(
            300, form,
        );
        let w3 = derivatives_match_finite_differences::<<Order<4> as SupportedOrder>::Chain, 4>(
            300, form,
        );
        let w4 = derivatives_match_finite_differences::<<Order<5> as SupportedOrder>::Chain, 5>(
            200, form,
        );
        // The chain of order n holds lam_1 .. lam_(n-1): their rates along the
        // estimated dynamics are Omega_2 .. Omega_n less the channel terms.
        // Measured (fourth-order differences, h = 1e-6), literal form:
        // 7e-10, 3e-9, 1e-7.
        eprintln!("worst relative FD errors ({form:?}), n = 3, 4, 5: {w2:e} {w3:e} {w4:e}");
    }
}

/// The closed-loop test configuration of order `N` (`tests/common/order_n.rs`).
fn loop_config<const N: usize>(d: Derivatives<f64>, preset: Preset) -> StrictConfig<f64, N, 7> {
    order_n::closed_loop::<f64, N>(d, preset)
}

/// [`loop_config`] without friction channels: the loop of [`TestPlant`],
/// which has no friction (the analysis puts a configured channel's
/// presliding friction into the plant).
fn frictionless<const N: usize>(mut c: StrictConfig<f64, N, 7>) -> StrictConfig<f64, N, 7> {
    c.friction = [None; N];
    c
}

#[test]
fn the_loop_is_stable_by_the_analysis_on_test_plants_of_orders_3_and_4() {
    // command filters at omega_n T = 2, as the analysis chooses for the
    // shipped plants (at 1 the n = 4 chain with sliding mode is marginal:
    // radius 1.0001)
    let cf = Derivatives::CommandFiltered {
        omega_n: 2.0 / order_n::DT,
        zeta: 1.0,
    };
    for preset in [Preset::Bsc, Preset::Bc] {
        for (n, a) in [
            (
                3,
                analyze_strict(&frictionless(loop_config::<3>(Derivatives::Exact, preset)))
                    .unwrap(),
            ),
            (
                4,
                analyze_strict(&frictionless(loop_config::<4>(Derivatives::Exact, preset)))
                    .unwrap(),
            ),
            (
                3,
                analyze_strict(&frictionless(loop_config::<3>(cf, preset))).unwrap(),
            ),
            (
                4,
                analyze_strict(&frictionless(loop_config::<4>(cf, preset))).unwrap(),
            ),
        ] {
            assert!(a.spectral_radius < 1.0, "{preset} n = {n}: {a:?}");
            // the per-step damping rule switches the term off beyond step 2
            assert!(a.damping_scales[1] > 0.1, "{a:?}");
            for d in &a.damping_scales[2..] {
                assert!(*d < 1e-4, "{a:?}");
            }
        }
    }
    // the same plant with a fast observer (poles at -150) and command
    // filters at omega_n T = 1 at 1 kHz was unstable with the damping on the
    // uncompensated errors; with Farrell's structure it is stable (measured
    // 0.9964), and the two methods agree
    let mut c = frictionless(loop_config::<4>(
        Derivatives::command_filtered_default(order_n::DT),
        Preset::Bsc,
    ));
    c.observer_gains = observer_gains_for(&c.nominal.linear, 150.0).unwrap();
    let a = analyze_strict(&c).unwrap();
    assert!(a.spectral_radius < 1.0, "{a:?}");
    assert!(a.radius_discrepancy() < 1e-9, "{a:?}");
    // and an unstable loop is called so by both: the exact mode with the
    // literal damping d_i = 1 (the command-filtered mode damps step 2 only)
    c.derivatives = Derivatives::Exact;
    c.damping_scale = crate::DampingScale::Fixed(1.0);
    let a = analyze_strict(&c).unwrap();
    assert!(a.spectral_radius > 1.0, "{a:?}");
    assert!(a.radius_discrepancy() < 1e-6 * a.spectral_radius, "{a:?}");
}

/// `y_d = q0 + A sin(w t)` and its first `N` derivatives.
fn sine<const N: usize>(t: f64) -> ReferenceN<f64, N> {
    let (a, w) = (0.05, 2.0);
    ReferenceN {
        y_d: 0.1 + a * (w * t).sin(),
        derivatives: core::array::from_fn(|k| {
            let k = k as f64 + 1.0;
            a * w.powf(k) * (w * t + k * core::f64::consts::FRAC_PI_2).sin()
        }),
    }
}

/// The exactly known test plant: the controller's nominal model with the
/// paper's deadzone at the input and an unknown constant `bias` on the
/// last channel, RK4 with 10 sub-steps per period.
struct TestPlant<const N: usize> {
    x: SVector<f64, N>,
    cfg: StrictConfig<f64, N, 7>,
    bias: f64,
}

impl<const N: usize> TestPlant<N> {
    /// At rest at `x1 = 0.1` (every `x_i' = 0` but the last), where the
    /// controller's observer starts too (`rest_state`).
    fn new(cfg: StrictConfig<f64, N, 7>, bias: f64) -> Self {
        let mut x = SVector::<f64, N>::zeros();
        x[0] = 0.1;
        let n = &cfg.nominal;
        for i in 0..N - 1 {
            x[i + 1] = -((n.linear.row(i) * x)[0] + n.gravity[i] * x[0].cos());
        }
        Self { x, cfg, bias }
    }
    fn f(&self, x: &SVector<f64, N>, d: f64) -> SVector<f64, N> {
        let n = &self.cfg.nominal;
        let mut dx = n.linear * x + n.gravity * x[0].cos();
        for i in 0..N - 1 {
            dx[i] += x[i + 1];
        }
        dx[N - 1] += n.b_u_hat * d + self.bias;
        dx
    }
    fn advance(&mut self, v: f64) {
        let d = Deadzone::<f64>::paper().output(v);
        let h = self.cfg.dt_secs / 10.0;
        for _ in 0..10 {
            let x = self.x;
            let k1 = self.f(&x, d);
            let k2 = self.f(&(x + k1 * (h / 2.0)), d);
            let k3 = self.f(&(x + k2 * (h / 2.0)), d);
            let k4 = self.f(&(x + k3 * h), d);
            self.x = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
    }
}

/// Runs `steps` periods; returns the measurements, the voltages and the controller.
fn closed_loop<const N: usize>(
    cfg: StrictConfig<f64, N, 7>,
    bias: f64,
    steps: usize,
) -> (Vec<f64>, Vec<f64>, StrictSmc<f64, N, 7>)
where
    Order<N>: SupportedOrder,
{
    let mut ctl = StrictSmc::new(cfg).unwrap();
    let mut plant = TestPlant::new(cfg, bias);
    let (mut ys, mut vs) = (Vec::new(), Vec::new());
    for k in 0..steps {
        let y = plant.x[0];
        let out = ctl.step(y, sine::<N>(k as f64 * cfg.dt_secs));
        assert!(!out.faults.rejected(), "step {k}: {out:?}");
        ys.push(y);
        vs.push(out.voltage);
        plant.advance(out.voltage);
    }
    (ys, vs, ctl)
}

fn rms_error<const N: usize>(ys: &[f64], dt: f64, from: usize) -> f64 {
    let e: Vec<f64> = ys
        .iter()
        .enumerate()
        .skip(from)
        .map(|(k, y)| y - sine::<N>(k as f64 * dt).y_d)
        .collect();
    (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
}

#[test]
fn both_modes_track_on_test_plants_of_orders_3_and_4() {
    let cf = Derivatives::command_filtered_default(1e-3);
    let mut report = Vec::new();
    for (name, d) in [("exact", Derivatives::Exact), ("filtered", cf)] {
        let (y3, _, _) = closed_loop(loop_config::<3>(d, Preset::Bsdc), 0.0, 5000);
        let (y4, _, _) = closed_loop(loop_config::<4>(d, Preset::Bsdc), 0.0, 5000);
        let (e3, e4) = (
            rms_error::<3>(&y3, 1e-3, 2000),
            rms_error::<4>(&y4, 1e-3, 2000),
        );
        report.push(format!("{name}: n = 3 {e3:.3e} rad, n = 4 {e4:.3e} rad"));
        // a 50 mrad sine with slow test gains (c_i = 4)
        // measured: exact 1.7 / 3.8 mrad, filtered 6.8 / 23.8 mrad (n = 3 / 4)
        let (b3, b4) = if name == "exact" {
            (2.5e-3, 5e-3)
        } else {
            (1e-2, 3.5e-2)
        };
        assert!(e3 < b3 && e4 < b4, "{report:?}");
    }
    eprintln!("{report:?}");
}

#[test]
fn adaptive_estimates_move_toward_the_truth_at_order_3() {
    // deadzone: one estimate at a time starts off the truth
    let truth = Deadzone::<f64>::paper().as_estimate();
    for which in ["mr", "dmr", "ml", "dml"] {
        let mut cfg = loop_config::<3>(Derivatives::Exact, Preset::Bsdc);
        cfg.deadzone.rates.eta_mr = 10.0;
        cfg.deadzone.rates.eta_ml = 10.0;
        cfg.deadzone.rates.eta_dr = 30.0;
        cfg.deadzone.rates.eta_dl = 30.0;
        let init = &mut cfg.deadzone.initial;
        let (get, off): (fn(&crate::DeadzoneEstimate<f64>) -> f64, f64) = match which {
            "mr" => (|d| d.mr, 0.2),
            "ml" => (|d| d.ml, 0.2),
            "dmr" => (|d| d.dmr, 0.2),
            _ => (|d| d.dml, -0.2),
        };
        match which {
            "mr" => init.mr += off,
            "ml" => init.ml += off,
            "dmr" => init.dmr += off,
            _ => init.dml += off,
        }
        // the sign of the law: over the first 3 s the estimate moves from
        // its start toward the truth (and ends closer to it)
        let (_, _, ctl) = closed_loop(cfg, 0.0, 3000);
        let (est, tr) = (get(&ctl.state().deadzone), get(&truth));
        let start = tr + off;
        eprintln!("{which}: {est} (truth {tr}, start {start})");
        assert!(
            (est - start) * (tr - start) > 0.0 && (est - tr).abs() < 0.95 * off.abs(),
            "{which}: {est} (truth {tr}, start {start})"
        );
    }
    // FWNN: an unknown constant acceleration on the last channel is learnt
    // by channel 3's network (its output moves from 0 toward the bias)
    let bias = 20.0;
    let cfg = loop_config::<3>(Derivatives::Exact, Preset::Bsc);
    let (_, _, ctl) = closed_loop(cfg, bias, 10_000);
    let st = ctl.state();
    let x = nalgebra::Vector2::new(st.x_hat[0] - cfg.nominal.q0_rad, st.x_hat[1]);
    let learnt = st.theta[2].output(&cfg.fwnn[2].network.regressor(&x));
    eprintln!("FWNN learnt {learnt} of {bias}");
    // moved from 0 toward the bias, and closer to it than the start
    assert!(
        learnt > 0.0 && (learnt - bias).abs() < bias,
        "learnt {learnt} of {bias}"
    );
}

/// On the measurement sequence recorded from the exact mode's closed loop,
/// the command-filtered controller's voltage against the exact one's, for
/// filter frequencies `omega_n T` in `wts`: relative RMS difference after
/// the first second. The filtered controller runs open loop on the
/// recording: its observer integrates its own voltage, corrected by the
/// recorded `y`, so the difference is the two laws' whole disagreement
/// (the filters' lag and what it does to the observer), not the lag alone.
fn filtered_vs_exact<const N: usize>(wts: &[f64]) -> Vec<f64>
where
    Order<N>: SupportedOrder,
{
    let (ys, v_exact, _) =
        closed_loop(loop_config::<N>(Derivatives::Exact, Preset::Bsc), 0.0, 5000);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    wts.iter()
        .map(|wt| {
            let cf = Derivatives::CommandFiltered {
                omega_n: wt / order_n::DT,
                zeta: 1.0,
            };
            let mut ctl = StrictSmc::new(loop_config::<N>(cf, Preset::Bsc)).unwrap();
            let diff: Vec<f64> = ys
                .iter()
                .zip(&v_exact)
                .enumerate()
                .map(|(k, (y, ve))| ctl.step(*y, sine::<N>(k as f64 * order_n::DT)).voltage - ve)
                .skip(1000)
                .collect();
            rms(&diff) / rms(&v_exact[1000..])
        })
        .collect()
}

/// As [`filtered_vs_exact`], with the filtered controller's observer and
/// estimates set to the exact controller's at every step (its command
/// filters and compensation keep their own): the difference is then the
/// derivative approximation alone.
fn filtered_vs_exact_synchronised<const N: usize>(wts: &[f64]) -> Vec<f64>
where
    Order<N>: SupportedOrder,
{
    let cfg = loop_config::<N>(Derivatives::Exact, Preset::Bsc);
    let mut exact = StrictSmc::new(cfg).unwrap();
    let mut plant = TestPlant::new(cfg, 0.0);
    let mut ys = Vec::new();
    let mut states = Vec::new();
    let mut v_exact = Vec::new();
    for k in 0..5000 {
        let y = plant.x[0];
        states.push(*exact.state());
        let out = exact.step(y, sine::<N>(k as f64 * order_n::DT));
        ys.push(y);
        v_exact.push(out.voltage);
        plant.advance(out.voltage);
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    wts.iter()
        .map(|wt| {
            let cf = Derivatives::CommandFiltered {
                omega_n: wt / order_n::DT,
                zeta: 1.0,
            };
            let mut ctl = StrictSmc::new(loop_config::<N>(cf, Preset::Bsc)).unwrap();
            let diff: Vec<f64> = ys
                .iter()
                .zip(&v_exact)
                .zip(&states)
                .enumerate()
                .map(|(k, ((y, ve), st))| {
                    let mut own = *ctl.state();
                    own.x_hat = st.x_hat;
                    own.theta = st.theta;
                    own.deadzone = st.deadzone;
                    own.friction = st.friction;
                    own.initialized = st.initialized;
                    own.observer_age = st.observer_age;
                    ctl.set_state(own).unwrap();
                    ctl.step(*y, sine::<N>(k as f64 * order_n::DT)).voltage - ve
                })
                .skip(1000)
                .collect();
            rms(&diff) / rms(&v_exact[1000..])
        })
        .collect()
}

#[test]
fn command_filtered_output_against_exact_over_filter_frequencies() {
    let wts_sync = [0.0625, 0.125, 0.25, 0.5, 1.0];
    let s3 = filtered_vs_exact_synchronised::<3>(&wts_sync);
    let s4 = filtered_vs_exact_synchronised::<4>(&wts_sync);
    eprintln!("synchronised, omega_n T {wts_sync:?}\n  n = 3: {s3:.4?}\n  n = 4: {s4:.4?}");
    let wts = [0.0625, 0.125, 0.25, 0.5, 1.0];
    let d3 = filtered_vs_exact::<3>(&wts);
    let d4 = filtered_vs_exact::<4>(&wts);
    eprintln!("omega_n T {wts:?}\n  n = 3: {d3:.4?}\n  n = 4: {d4:.4?}");
    // Synchronised (the derivative approximation alone), measured: n = 3
    // 0.104, 0.086, 0.078, 0.076, 0.076 and n = 4 0.167, 0.090, 0.053,
    // 0.034, 0.033 of the exact voltage's RMS: the filtered law approaches
    // the exact one as the filters get faster, as Farrell's structure says.
    // (Before issue 28, with step 2's damping on the uncompensated error,
    // it was flat in omega_n at 0.34 and 9.3: the laws differed by more
    // than the filters' lag.)
    for d in [&s3, &s4] {
        assert!(
            d.windows(2).all(|w| w[1] <= w[0] * 1.01),
            "falls with omega_n: {d:?}"
        );
        assert!(d[4] < 0.1, "close to the exact law at omega_n T = 1: {d:?}");
    }
    assert!(
        s4[0] > 4.0 * s4[4],
        "n = 4 gains from faster filters: {s4:?}"
    );
    // On a recording (each controller's observer integrates its own
    // voltage), measured: n = 3 0.63, 0.56, 0.54, 0.53, 0.51; n = 4 3.2,
    // 0.95, 1.2, 1.8, 1.9 (before issue 28: 1.7-1.8 and 114-211).
    assert!(d3.iter().all(|d| (0.3..0.8).contains(d)), "{d3:?}");
    assert!(d3.windows(2).all(|w| w[1] <= w[0]), "{d3:?}");
    assert!(d4.iter().all(|d| (0.5..5.0).contains(d)), "{d4:?}");
}

#[test]
fn validate_refuses_an_observer_that_is_not_schur_at_the_sample_period() {
    // With separation the discrete error matrix is Phi - Gamma K e1^T (the
    // innovation held over the period), not e^((A - K C) T): it is Schur for
    // poles up to about -500 at T = 1 ms (p T ~ 0.5) and not for -5000,
    // however it is integrated; forward Euler of -5000 (1 - 5 = -4 per
    // sample) is not Schur either
    let mut cfg = loop_config::<3>(Derivatives::Exact, Preset::Bsc);
    assert_eq!(cfg.validate(), Ok(()));
    cfg.observer_gains = observer_gains_for(&cfg.nominal.linear, 500.0).unwrap();
    assert_eq!(cfg.validate(), Ok(()), "p T = 0.5 with separation is Schur");
    cfg.observer_gains = observer_gains_for(&cfg.nominal.linear, 5000.0).unwrap();
    assert_eq!(
        cfg.validate(),
        Err(crate::ConfigError::ObserverUnstableAtSamplePeriod)
    );
    cfg.observer_discretization = ObserverDiscretization::ForwardEuler;
    assert_eq!(
        cfg.validate(),
        Err(crate::ConfigError::ObserverUnstableAtSamplePeriod)
    );
    assert!(StrictSmc::new(cfg).is_err());
    // and gains that make the continuous observer unstable (Routh: k1 k2 < k3)
    let mut cfg = loop_config::<3>(Derivatives::Exact, Preset::Bsc);
    cfg.observer_gains[1] = 1.0;
    cfg.observer_gains[2] = 1e9;
    assert_eq!(
        cfg.validate(),
        Err(crate::ConfigError::ObserverUnstableAtSamplePeriod)
    );
}

/// Orders 5 and 6 (nothing in the design stops at 4): both modes run on the
/// test chain, every output finite and within `V_max`, and the analysis of
/// the exact mode is finite. (A large stack: unoptimised builds keep the
/// nested duals, 3^(n-1) reals each, on it.)
#[test]
fn orders_5_and_6_step_safely_in_both_modes() {
    with_big_stack(|| {
        fn run<const N: usize>()
        where
            Order<N>: SupportedOrder,
        {
            for d in [
                Derivatives::Exact,
                Derivatives::command_filtered_default(order_n::DT),
            ] {
                let cfg = loop_config::<N>(d, Preset::Bsdfc);
                let mut ctl = StrictSmc::new(cfg).unwrap();
                for k in 0..500 {
                    let out = ctl.step(
                        0.1 + 1e-3 * (k as f64 * 0.01).sin(),
                        sine::<N>(k as f64 * order_n::DT),
                    );
                    assert!(
                        out.voltage.is_finite() && out.voltage.abs() <= cfg.v_max_volts,
                        "n = {N} step {k}: {out:?}"
                    );
                }
                assert!(analyze_strict(&cfg).unwrap().spectral_radius.is_finite());
            }
        }
        run::<5>();
        run::<6>();
    });
}

#[test]
fn set_state_refuses_non_finite_rates() {
    let mut ctl = StrictSmc::new(loop_config::<3>(Derivatives::Exact, Preset::Bsdfc)).unwrap();
    let mut st = *ctl.state();
    st.theta_rate[2].phi[0] = f64::NAN;
    assert_eq!(
        ctl.set_state(st),
        Err(crate::ConfigError::NonFinite { field: "state" })
    );
    let mut st = *ctl.state();
    st.friction_rate[1].sigma0 = f64::INFINITY;
    assert!(ctl.set_state(st).is_err());
}

#[test]
fn the_robust_form_takes_the_innovation_out_of_the_command() {
    // MODEL.md section 10: with the observer placed at -300 rad/s on the
    // order-3 and order-4 test plants, the literal law's voltage responds
    // to white noise on y through the innovation terms inside every
    // Omega_i; the robust form leaves them out. Same configuration, same
    // analysis: the robust noise gain is smaller, both loops are stable,
    // and the derivatives of the robust chain along its own field match
    // finite differences (exact_derivatives_match_finite_differences).
    fn gains<const N: usize>() -> (f64, f64)
    where
        Order<N>: SupportedOrder,
    {
        let mut c = frictionless(loop_config::<N>(Derivatives::Exact, Preset::Bsc));
        c.observer_gains = observer_gains_for(&c.nominal.linear, 300.0).unwrap();
        // section 8's rule at every step, as the shipped plants (the test
        // configuration's fixed 0.4 makes the damping family dominate)
        c.damping_scale = crate::DampingScale::Rule;
        // the damping family scaled down as the shipped plants have it: the
        // rule keeps `d_i (dlam/dy)^2` near 0.8/T in either form, so the
        // forms differ by the innovation family
        c.damping_beyond_step2 = 0.05;
        let mut g = [0.0; 2];
        for (o, form) in g.iter_mut().zip([LawForm::Literal, LawForm::Robust]) {
            c.form = form;
            let a = super::analyze_strict_with(&c, 0).unwrap();
            assert!(a.spectral_radius < 1.0, "n = {N} {form:?}: {a:?}");
            *o = a.noise.unwrap().volts_per_rad;
        }
        (g[0], g[1])
    }
    let (l3, r3) = gains::<3>();
    let (l4, r4) = gains::<4>();
    eprintln!(
        "noise gain V/rad literal / robust: n = 3 {l3:.3e} / {r3:.3e}, n = 4 {l4:.3e} / {r4:.3e}"
    );
    // measured: 4.65e6 / 2.83e5 V/rad (16x) at n = 3, 2.04e10 / 1.65e8 (124x) at n = 4
    assert!(r3 * 10.0 < l3, "n = 3: {r3} against {l3}");
    assert!(r4 * 10.0 < l4, "n = 4: {r4} against {l4}");
}

#[test]
fn the_form_and_the_high_order_damping_factor_do_not_touch_the_n_2_law() {
    // at n = 2 the law is section 5's whatever the form says: the innovation
    // stays in Omega_2, and there is no step beyond 2 to damp
    let mut a = loop_config::<2>(Derivatives::Exact, Preset::Bsdfc);
    a.form = LawForm::Literal;
    let mut b = a;
    b.form = LawForm::Robust;
    b.damping_beyond_step2 = 0.0;
    let (mut ca, mut cb) = (StrictSmc::new(a).unwrap(), StrictSmc::new(b).unwrap());
    for k in 0..2000 {
        let t = k as f64 * order_n::DT;
        let y = 0.1 + 0.01 * (3.0 * t).sin() + 1e-4 * (k % 7) as f64;
        let r = sine::<2>(t);
        assert_eq!(
            ca.step(y, r).voltage.to_bits(),
            cb.step(y, r).voltage.to_bits(),
            "k = {k}"
        );
    }
    // and a factor outside [0, 1] is refused
    let mut c = loop_config::<3>(Derivatives::Exact, Preset::Bsc);
    c.damping_beyond_step2 = 1.5;
    assert_eq!(
        c.validate(),
        Err(crate::ConfigError::OutOfRange {
            field: "damping_beyond_step2"
        })
    );
}

#[test]
fn kalman_gains_solve_the_riccati_equation_and_give_a_schur_observer() {
    // the steady-state gains against the plain Riccati recursion run to
    // convergence from P = 0 (independent of the doubling), on the order-3
    // and order-4 test plants at 1 kHz; the observer with them is Schur
    // (validate() passes), and more process noise makes it faster
    fn check<const N: usize>()
    where
        Order<N>: SupportedOrder,
    {
        let c = loop_config::<N>(Derivatives::Exact, Preset::Bsc);
        let (r, qv) = (1e-10, 1e2);
        let k = super::kalman_gains_for(&c.nominal.linear, c.dt_secs, r, qv).unwrap();
        let mut a = c.nominal.linear;
        for i in 0..N - 1 {
            a[(i, i + 1)] += 1.0;
        }
        let (phi, gamma) = crate::zoh(&a, c.dt_secs).unwrap();
        let g = gamma.column(N - 1).into_owned();
        let q = g * g.transpose() * qv;
        let mut p = nalgebra::SMatrix::<f64, N, N>::zeros();
        for _ in 0..200_000 {
            let s = p[(0, 0)] + r;
            let pc = p.column(0).into_owned();
            p = phi * (p - pc * pc.transpose() / s) * phi.transpose() + q;
        }
        let l_iter = phi * p.column(0) / (p[(0, 0)] + r);
        let l = gamma * k;
        for i in 0..N {
            let rel = (l[i] - l_iter[i]).abs() / l_iter[i].abs().max(1e-300);
            assert!(rel < 1e-6, "N = {N} L[{i}]: {} against {}", l[i], l_iter[i]);
        }
        let mut cfg = c;
        cfg.observer_gains = k;
        cfg.validate().unwrap();
        let radius = |k: &SVector<f64, N>| {
            crate::schur(&super::law::observer_error_matrix(&phi, &gamma, k)).0
        };
        let faster = super::kalman_gains_for(&c.nominal.linear, c.dt_secs, r, qv * 1e4).unwrap();
        assert!(radius(&faster) < radius(&k), "N = {N}");
        // refused: a zero measurement variance (an ideal sensor), non-finite input
        assert!(super::kalman_gains_for(&c.nominal.linear, c.dt_secs, 0.0, qv).is_none());
        assert!(super::kalman_gains_for(&c.nominal.linear, f64::NAN, r, qv).is_none());
    }
    check::<3>();
    check::<4>();
}
