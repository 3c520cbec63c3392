//! The order-`n` observer is discretised with separation (MODEL.md section
//! 9, "observer discretization with separation"; issue 28, acceptance 3): on
//! the nominal linear model, under the exact zero-order hold of the plant,
//! the sampled estimation error `x~ = x - x_hat` obeys
//! `x~+ = (Phi - Gamma K e1^T) x~` to rounding, whatever the state and the
//! voltage, in `f64` and in `f32`, on the test chains and on the
//! flexible joint's own (badly scaled) nominal model.
#![allow(clippy::indexing_slicing, clippy::expect_used, clippy::unwrap_used)]

#[path = "common/order_n.rs"]
mod order_n;

use bsmc_core::{
    observer_gains_for, paper, zoh, Derivatives, Order, Preset, Real, ReferenceN, StrictConfig,
    StrictSmc, SupportedOrder,
};
use nalgebra::{SMatrix, SVector};

fn c<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// `cfg` reduced to its nominal linear model: no gravity, no FWNN, the
/// preset without friction or deadzone compensation (BC), no innovation gate.
fn linear_only<T: Real, const N: usize>(mut cfg: StrictConfig<T, N, 7>) -> StrictConfig<T, N, 7> {
    cfg.switches = Preset::Bc.switches();
    cfg.nominal.gravity = SVector::zeros();
    for f in cfg.fwnn.iter_mut() {
        f.enabled = false;
    }
    cfg.gate.innovation_limit_rad = T::zero();
    cfg
}

/// The flexible joint's nominal model (docs/MODEL.md 9.13) at the scenario's
/// 2 kHz with observer poles at `-pole`: `x = (q1, q1', (k/J) q2, (k/J) q2')`.
fn flexible_joint<T: Real>(pole: f64) -> StrictConfig<T, 4, 7> {
    let j = paper::MASS_KG * paper::LENGTH_M * paper::LENGTH_M / 3.0;
    let k_u = paper::GEAR_RATIO * paper::TORQUE_CONSTANT_NM_PER_A / paper::RESISTANCE_OHM;
    let (k, jm) = (100.0, 0.02);
    let mut linear = SMatrix::<f64, 4, 4>::zeros();
    linear[(1, 0)] = -k / j;
    linear[(3, 0)] = k * k / (j * jm);
    linear[(3, 2)] = -k / jm;
    let mut cfg = order_n::closed_loop::<T, 4>(Derivatives::Exact, Preset::Bc);
    cfg.dt_secs = c(5e-4);
    cfg.nominal.linear = linear.map(c);
    cfg.nominal.b_u_hat = c(k * k_u / (j * jm));
    cfg.observer_gains = observer_gains_for(&linear, pole).unwrap().map(c);
    cfg.v_max_volts = c(24.0);
    cfg
}

/// Runs the plant (its angle and the reference about `q0`) `x+ = Phi x + Gamma e_n b_u V` (the zero-order hold of the
/// nominal model, the controller's own `Phi`, `Gamma`) against the
/// controller from a state off the observer's, and returns the largest
/// componentwise deviation of `x~+` from `E x~`, relative to the rounding
/// scale of the terms involved (`|Phi| |x| + |Gamma| |b_u V| + |E| |x~|`).
fn worst_deviation<T: Real, const N: usize>(
    cfg: StrictConfig<T, N, 7>,
    q0: f64,
    steps: usize,
) -> f64
where
    Order<N>: SupportedOrder,
{
    let cfg = linear_only(cfg);
    let mut a = cfg.nominal.linear;
    for i in 0..N - 1 {
        a[(i, i + 1)] += T::one();
    }
    let (phi, gamma) = zoh(&a, cfg.dt_secs).expect("discretisable");
    let mut err = phi;
    let gk = gamma * cfg.observer_gains;
    for i in 0..N {
        err[(i, 0)] -= gk[i];
    }
    let mut ctl = StrictSmc::new(cfg).expect("valid");
    // the plant starts off the observer's rest state in every coordinate
    let mut x = SVector::<T, N>::from_fn(|i, _| c::<T>(1e-3 * (i as f64 + 1.0)));
    x[0] += c::<T>(q0);
    let dt: f64 = cfg.dt_secs.to_subset().unwrap();
    let eps: f64 = T::default_epsilon().to_subset().unwrap();
    let f = |v: T| -> f64 { v.to_subset().unwrap() };
    let mut worst = 0.0f64;
    // x~ after the previous step's update (the first step sets x_hat itself)
    let mut prev: Option<SVector<T, N>> = None;
    for k in 0..steps {
        let t = k as f64 * dt;
        let (amp, w) = (0.01, 3.0);
        let mut r = ReferenceN::<T, N>::constant(c(q0 + amp * (w * t).sin()));
        let mut g = amp;
        for (i, d) in r.derivatives.iter_mut().enumerate() {
            g *= w;
            *d = c(g * (w * t + (i + 1) as f64 * core::f64::consts::FRAC_PI_2).sin());
        }
        let out = ctl.step(x[0], r);
        assert!(!out.faults.rejected(), "step {k}: {:?}", out.faults);
        let u = cfg.nominal.b_u_hat * out.voltage;
        let x_next = phi * x + gamma.column(N - 1) * u;
        let x_tilde_next = x_next - ctl.state().x_hat;
        if let Some(xt) = prev {
            let predicted = err * xt;
            for i in 0..N {
                let scale: f64 = (0..N)
                    .map(|j| {
                        f(phi[(i, j)].abs()) * f(x[j].abs()) + f(err[(i, j)].abs()) * f(xt[j].abs())
                    })
                    .sum::<f64>()
                    + f((gamma[(i, N - 1)] * u).abs());
                let d = f((x_tilde_next[i] - predicted[i]).abs());
                worst = worst.max(d / (eps * scale.max(f64::MIN_POSITIVE)));
            }
        }
        prev = Some(x_tilde_next);
        x = x_next;
    }
    worst
}

#[test]
fn the_estimation_error_follows_the_error_matrix_to_rounding() {
    use core::f64::consts::FRAC_PI_2;
    let chain3 = || order_n::closed_loop::<f64, 3>(Derivatives::Exact, Preset::Bc);
    let chain4 = || order_n::closed_loop::<f64, 4>(Derivatives::Exact, Preset::Bc);
    let chain3f = || order_n::closed_loop::<f32, 3>(Derivatives::Exact, Preset::Bc);
    let chain4f = || order_n::closed_loop::<f32, 4>(Derivatives::Exact, Preset::Bc);
    let cases = [
        ("test chain n = 3, f64", worst_deviation(chain3(), 0.0, 400)),
        ("test chain n = 4, f64", worst_deviation(chain4(), 0.0, 400)),
        (
            "flexible joint, f64",
            worst_deviation(flexible_joint::<f64>(300.0), 0.0, 400),
        ),
        (
            "flexible joint at pi/2, f64",
            worst_deviation(flexible_joint::<f64>(300.0), FRAC_PI_2, 400),
        ),
        (
            "test chain n = 3, f32",
            worst_deviation(chain3f(), 0.0, 400),
        ),
        (
            "test chain n = 4, f32",
            worst_deviation(chain4f(), 0.0, 400),
        ),
        (
            "flexible joint, f32",
            worst_deviation(flexible_joint::<f32>(300.0), 0.0, 400),
        ),
        (
            "flexible joint at pi/2, f32",
            worst_deviation(flexible_joint::<f32>(300.0), FRAC_PI_2, 400),
        ),
    ];
    // in units of eps times the rounding scale of the terms: a few units is
    // rounding; an error driven by the state would be orders of magnitude more
    for (what, worst) in cases {
        eprintln!("{what}: worst deviation {worst:.2} eps");
        assert!(
            worst < 64.0,
            "{what}: x~+ deviates from (Phi - Gamma K C) x~ by {worst:.3e} eps"
        );
    }
}
