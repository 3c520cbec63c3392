//! The linearised sampled closed loop (MODEL.md section 8).
//!
//! Around the reference `y_d = 0` with a double-integrator plant of gain
//! `b_u_hat` (optionally with viscous friction), exact deadzone compensation
//! and the friction observer left out, one control period maps the state
//! `X = [q, v, x1_hat, x2_hat, vartheta]` linearly to the next: `X+ = A X`.
//! `vartheta = xi0^T theta2` is the FWNN output at the operating point: the
//! weight update `theta+ = theta + T eta xi0 s` moves theta only along `xi0`,
//! so the `M + 1` directions orthogonal to it are invariant (eigenvalue 1,
//! never excited, never observed) and the reachable dynamics are 5-dimensional.
//!
//! The plant is discretised exactly under the zero-order hold; the observer
//! with forward Euler, as in [`crate::BacksteppingSmc::step`]. `tanh` and
//! `sat` enter with their slopes at 0 (`rho^2/kappa`, `K2/phi`); with
//! `phi = 0` the `sgn` term is not linearisable and is left out.

use nalgebra::{Complex, SMatrix, SVector, Vector2};

use crate::config::ControllerConfig;
use crate::scalar::{c, Real};

/// Dimension of the linearised loop.
pub const LOOP_DIM: usize = 5;

/// Options of the linearisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearizationOptions<T> {
    /// Viscous friction of the plant (Nm s/rad); 0 for the frictionless double integrator.
    pub viscous_nm_s_per_rad: T,
    /// Include the adaptive FWNN output as a state (otherwise `eta_theta = 0`).
    pub include_fwnn: bool,
    /// The plant's acceleration per unit of the acceleration the law asks
    /// for (`q'' = plant_gain a_d - ..`): 1 when the controller's model of
    /// the input gain and of the deadzone is exact. A joint whose true
    /// `b_u D'` differs from the controller's `b_u_hat` (an inertia or
    /// torque constant off, an uncompensated deadzone's slope, 0 inside an
    /// uncompensated deadzone) has another loop gain.
    pub plant_gain: T,
}

impl<T: Real> Default for LinearizationOptions<T> {
    fn default() -> Self {
        Self {
            viscous_nm_s_per_rad: T::zero(),
            include_fwnn: true,
            plant_gain: T::one(),
        }
    }
}

/// The matrix `A` of `X+ = A X`, `X = [q, v, x1_hat, x2_hat, vartheta]`.
pub fn linearize<T: Real, const M: usize>(
    cfg: &ControllerConfig<T, M>,
    opts: &LinearizationOptions<T>,
) -> SMatrix<T, LOOP_DIM, LOOP_DIM> {
    let dt = cfg.dt_secs;
    let g = &cfg.gains;
    let cb = cfg.c1_bar();
    let d2 = cfg.damping_scale();
    let r2 = g.rho2 * g.rho2 / g.kappa2;
    let row = |q: T, v: T, x1: T, x2: T, th: T| SVector::<T, LOOP_DIM>::new(q, v, x1, x2, th);
    let z = T::zero();
    let one = T::one();
    let w1 = row(one, z, z, z, z);
    let x1t = row(one, z, -one, z, z);
    let w2 = row(cb, z, z, one, z);
    let theta_out = row(z, z, z, z, one);
    let omega2 = x1t * cfg.observer.k2 + theta_out + row(z, z, z, cb, z);
    let (a_d, driver) = if cfg.switches.sliding_mode {
        let s = w1 * g.gamma1 + w2;
        let phi = cfg.phi();
        let k2phi = if phi > z { g.big_k2 / phi } else { z };
        let a = -omega2
            - (w2 - w1 * cb) * g.gamma1
            - w1
            - w2 * (d2 * cb * cb)
            - s * (r2 + g.big_k1 + k2phi);
        (a, s)
    } else {
        (-omega2 - w1 - w2 * (d2 * cb * cb + g.c2 + r2), w2)
    };
    // Plant: q'' = plant_gain a - beta q', exact ZOH.
    let beta = cfg.nominal.b_hat * opts.viscous_nm_s_per_rad;
    let (e, f, h) = if beta * dt > c(1e-9) {
        let e = (-beta * dt).exp();
        let f = (one - e) / beta;
        (e, f, (dt - f) / beta)
    } else {
        (one, dt, dt * dt * c(0.5))
    };
    let a_plant = a_d * opts.plant_gain;
    let q_next = row(one, f, z, z, z) + a_plant * h;
    let v_next = row(z, e, z, z, z) + a_plant * f;
    let x1_next = row(z, z, one, z, z) + (row(z, z, z, one, z) + x1t * cfg.observer.k1) * dt;
    let x2_next = row(z, z, z, one, z) + (a_d + x1t * cfg.observer.k2 + theta_out) * dt;
    let xi0 = cfg
        .fwnn2
        .network
        .regressor(&Vector2::zeros())
        .norm_squared();
    let rate = if opts.include_fwnn && cfg.fwnn2.enabled {
        cfg.fwnn2.rate
    } else {
        z
    };
    let th_next = theta_out + driver * (dt * rate * xi0);
    SMatrix::<T, LOOP_DIM, LOOP_DIM>::from_rows(&[
        q_next.transpose(),
        v_next.transpose(),
        x1_next.transpose(),
        x2_next.transpose(),
        th_next.transpose(),
    ])
}

/// At most this many QR sweeps of the Schur decomposition (nalgebra's
/// default is unbounded, and a matrix of huge or non-finite entries never
/// converges: `bsmc analyze` hung on `gains.c1 = 1e300`). A well-scaled
/// 5 x 5 matrix takes a few dozen.
pub(crate) const MAX_SCHUR_SWEEPS: usize = 1000;

/// The eigenvalues of `A` (a real Schur decomposition; no allocation),
/// bounded in time: a matrix with a non-finite entry, or one whose
/// decomposition does not converge in 1000 QR sweeps, gives
/// eigenvalues of infinite modulus (a loop that cannot be shown stable).
pub fn eigenvalues<T: Real>(a: &SMatrix<T, LOOP_DIM, LOOP_DIM>) -> [Complex<T>; LOOP_DIM] {
    let inf: T = c(f64::INFINITY);
    let mut out = [Complex::new(inf, T::zero()); LOOP_DIM];
    if a.iter().all(|x| x.is_finite()) {
        if let Some(s) =
            nalgebra::linalg::Schur::try_new(*a, T::default_epsilon(), MAX_SCHUR_SWEEPS)
        {
            for (o, e) in out.iter_mut().zip(s.complex_eigenvalues().iter()) {
                *o = *e;
            }
        }
    }
    out
}

/// [`eigenvalues`] of the 4 x 4 loop without the FWNN state.
fn eigenvalues4<T: Real>(a: &SMatrix<T, 4, 4>) -> [Complex<T>; 4] {
    let inf: T = c(f64::INFINITY);
    let mut out = [Complex::new(inf, T::zero()); 4];
    if a.iter().all(|x| x.is_finite()) {
        if let Some(s) =
            nalgebra::linalg::Schur::try_new(*a, T::default_epsilon(), MAX_SCHUR_SWEEPS)
        {
            for (o, e) in out.iter_mut().zip(s.complex_eigenvalues().iter()) {
                *o = *e;
            }
        }
    }
    out
}

/// The modulus `|lambda|`, infinite for a non-finite eigenvalue (so that a
/// `max` over them, which skips NaN, cannot call such a loop stable).
fn modulus<T: Real>(e: &Complex<T>) -> T {
    let m = e.norm_sqr().sqrt();
    if m.is_finite() {
        m
    } else {
        c(f64::INFINITY)
    }
}

/// The spectral radius `max |lambda_i|`: the sampled loop is locally stable
/// iff `< 1`; infinite when the eigenvalues cannot be computed (see
/// [`eigenvalues`]).
pub fn spectral_radius<T: Real>(a: &SMatrix<T, LOOP_DIM, LOOP_DIM>) -> T {
    eigenvalues(a)
        .iter()
        .fold(T::zero(), |m, e| m.max(modulus(e)))
}

/// A knob of the configuration that [`largest_stable`] can search over.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Knob {
    /// The sample period `T` (s). Rules that depend on `T` (the damping
    /// scale and the boundary layer, when set to their rules) follow it.
    SamplePeriod,
    /// The channel-2 FWNN adaptation rate `eta_theta`.
    FwnnRate,
    /// A fixed damping scale `d2`.
    DampingScale,
}

/// The stability verdict of a linearised loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Spectral radius below `1 - MARGIN`.
    Stable,
    /// Within `MARGIN` of 1: the slowest mode neither decays nor grows noticeably.
    Marginal,
    /// Spectral radius above `1 + MARGIN`.
    Unstable,
}

/// Half-width of the [`Verdict::Marginal`] band around a spectral radius of 1.
/// At T = 2 ms a radius of 0.999 is a continuous-time pole at about -0.5 1/s.
pub const MARGIN: f64 = 1e-3;

impl Verdict {
    /// The verdict for a spectral radius (stable below `1 - MARGIN`,
    /// unstable above `1 + MARGIN`, marginal between; a NaN radius is
    /// marginal: neither comparison holds).
    pub fn of_radius<T: Real>(radius: T) -> Self {
        let m: T = c(MARGIN);
        if radius < T::one() - m {
            Verdict::Stable
        } else if radius > T::one() + m {
            Verdict::Unstable
        } else {
            Verdict::Marginal
        }
    }
}

/// The spectrum of the linearised loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopAnalysis<T> {
    /// Eigenvalues, sorted by decreasing modulus; only the first `dim` are meaningful.
    pub eigenvalues: [Complex<T>; LOOP_DIM],
    /// 5 with the adaptive FWNN, 4 without (its state is then constant and dropped).
    pub dim: usize,
    /// Spectral radius.
    pub radius: T,
}

impl<T: Real> LoopAnalysis<T> {
    /// The verdict for this radius.
    pub fn verdict(&self) -> Verdict {
        Verdict::of_radius(self.radius)
    }

    /// The eigenvalue with the most negative real part (the fast mode the
    /// damping term pushes toward -1).
    pub fn fastest(&self) -> Complex<T> {
        let mut best = self.eigenvalues[0];
        for e in self.eigenvalues.iter().take(self.dim) {
            if e.re < best.re {
                best = *e;
            }
        }
        best
    }
}

/// Linearises and analyses the sampled loop.
pub fn analyze<T: Real, const M: usize>(
    cfg: &ControllerConfig<T, M>,
    opts: &LinearizationOptions<T>,
) -> LoopAnalysis<T> {
    let a = linearize(cfg, opts);
    let with_fwnn = opts.include_fwnn && cfg.fwnn2.enabled && cfg.fwnn2.rate > T::zero();
    let mut ev = [Complex::new(T::zero(), T::zero()); LOOP_DIM];
    let dim = if with_fwnn {
        ev = eigenvalues(&a);
        LOOP_DIM
    } else {
        let sub: SMatrix<T, 4, 4> = a.fixed_view::<4, 4>(0, 0).into_owned();
        for (o, e) in ev.iter_mut().zip(eigenvalues4(&sub).iter()) {
            *o = *e;
        }
        4
    };
    // sort the meaningful ones by decreasing modulus (insertion sort, fixed size)
    for i in 1..dim {
        let mut j = i;
        while j > 0 {
            let smaller = match (ev.get(j - 1), ev.get(j)) {
                (Some(a), Some(b)) => a.norm_sqr() < b.norm_sqr(),
                _ => false,
            };
            if !smaller {
                break;
            }
            ev.swap(j - 1, j);
            j -= 1;
        }
    }
    let radius = ev
        .iter()
        .take(dim)
        .fold(T::zero(), |m, e| m.max(modulus(e)));
    LoopAnalysis {
        eigenvalues: ev,
        dim,
        radius,
    }
}

fn with_knob<T: Real, const M: usize>(
    cfg: &ControllerConfig<T, M>,
    knob: Knob,
    x: T,
) -> ControllerConfig<T, M> {
    let mut c = *cfg;
    match knob {
        Knob::SamplePeriod => c.dt_secs = x,
        Knob::FwnnRate => c.fwnn2.rate = x,
        Knob::DampingScale => c.damping_scale = crate::config::DampingScale::Fixed(x),
    }
    c
}

/// The largest value of `knob` in `[lo, hi]` for which the loop is stable
/// (radius < 1), everything else as in `cfg`: a log-spaced scan of `steps`
/// points from `lo` finds the first unstable value, then 50 bisection steps
/// refine the boundary. `None` if already unstable at `lo`; `hi` if stable
/// everywhere scanned. Bounded work, no allocation (a few hundred
/// eigenvalue problems of size 5).
pub fn largest_stable<T: Real, const M: usize>(
    cfg: &ControllerConfig<T, M>,
    opts: &LinearizationOptions<T>,
    knob: Knob,
    lo: T,
    hi: T,
    steps: u32,
) -> Option<T> {
    let stable = |x: T| analyze(&with_knob(cfg, knob, x), opts).radius < T::one();
    if !(lo > T::zero() && hi > lo && stable(lo)) {
        return None;
    }
    let n = steps.max(2);
    let ratio = (hi / lo).ln() / c::<T>(f64::from(n - 1));
    let mut last_ok = lo;
    let mut first_bad = None;
    for k in 1..n {
        let x = lo * (ratio * c::<T>(f64::from(k))).exp();
        if stable(x) {
            last_ok = x;
        } else {
            first_bad = Some(x);
            break;
        }
    }
    let Some(mut bad) = first_bad else {
        return Some(hi);
    };
    let mut ok = last_ok;
    for _ in 0..50 {
        let mid = (ok + bad) * c::<T>(0.5);
        if stable(mid) {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    Some(ok)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::{BacksteppingSmc, DampingScale, Preset, Reference};

    fn radius(cfg: &ControllerConfig<f64, 7>) -> f64 {
        spectral_radius(&linearize(cfg, &LinearizationOptions::default()))
    }

    #[test]
    fn defaults_are_stable_and_literal_experiment_is_not() {
        for p in Preset::ALL {
            let sim = ControllerConfig::<f64, 7>::paper_simulation(p);
            let exp = ControllerConfig::<f64, 7>::paper_experiment(p);
            assert!(radius(&sim) < 1.0, "{p} sim: {}", radius(&sim));
            assert!(radius(&exp) < 1.0, "{p} exp: {}", radius(&exp));
        }
        let mut lit = ControllerConfig::<f64, 7>::paper_experiment(Preset::Bsdfc);
        lit.damping_scale = DampingScale::Fixed(1.0);
        let r = radius(&lit);
        assert!(r > 1.0, "literal experiment radius {r}");
        // the fast eigenvalue sits near 1 - T (d2 c1b^2 + K1 + rho2^2/kappa2 + K2/phi + gamma1) ~ -6.8
        let ev = eigenvalues(&linearize(&lit, &LinearizationOptions::default()));
        let fast = ev.iter().map(|e| e.re).fold(f64::INFINITY, f64::min);
        let predicted = 1.0 - lit.dt_secs * (lit.c1_bar().powi(2) + lit.other_fast_gains());
        assert!((fast - predicted).abs() < 0.6, "fast {fast} vs {predicted}");
        assert!((fast + 7.0).abs() < 0.5, "fast {fast}");
    }

    #[test]
    fn f32_linearization_agrees() {
        let a64 = radius(&ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc));
        let a32 = spectral_radius(&linearize(
            &ControllerConfig::<f32, 7>::paper_simulation(Preset::Bsdfc),
            &LinearizationOptions::default(),
        ));
        assert!((a64 - a32 as f64).abs() < 1e-3);
    }

    /// The analytic matrix equals a finite-difference Jacobian of the real
    /// controller step composed with the exact plant ZOH (BSC: no deadzone
    /// or friction path; tiny perturbations keep tanh and sat linear).
    #[test]
    fn matches_finite_difference_of_real_step() {
        for cfg in [
            ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsc),
            ControllerConfig::paper_experiment(Preset::Bc),
        ] {
            let a = linearize(&cfg, &LinearizationOptions::default());
            let xi0 = cfg.fwnn2.network.regressor(&Vector2::zeros());
            let b_u = cfg.nominal.b_u_hat;
            let dt = cfg.dt_secs;
            // Map X -> X+ through the real controller.
            let map = |x: [f64; 5]| -> [f64; 5] {
                let mut ctl = BacksteppingSmc::new(cfg).unwrap();
                let mut st = *ctl.state();
                st.initialized = true;
                st.x_hat[0] = x[2];
                st.x_hat[1] = x[3];
                // theta along xi0 with xi0^T theta = x[4]
                st.theta[1] = crate::fwnn::FwnnWeights::zeros();
                st.theta[1].add_scaled(&xi0, x[4] / xi0.norm_squared());
                ctl.set_state(st).unwrap();
                let out = ctl.step(x[0], Reference::default());
                let u = b_u * out.voltage;
                let q = x[0] + dt * x[1] + 0.5 * dt * dt * u;
                let v = x[1] + dt * u;
                let n = ctl.state();
                let th = n.theta[1].output(&xi0);
                [q, v, n.x_hat[0], n.x_hat[1], th]
            };
            for j in 0..5 {
                let h = 1e-9;
                let mut xp = [0.0; 5];
                let mut xm = [0.0; 5];
                xp[j] = h;
                xm[j] = -h;
                let (fp, fm) = (map(xp), map(xm));
                for i in 0..5 {
                    let fd = (fp[i] - fm[i]) / (2.0 * h);
                    let an = a[(i, j)];
                    assert!(
                        (fd - an).abs() <= 1e-5 * (1.0 + an.abs()),
                        "A[{i},{j}]: fd {fd} vs {an}"
                    );
                }
            }
        }
    }

    #[test]
    fn analysis_verdicts_and_searches() {
        let sim = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        let opts = LinearizationOptions::default();
        let a = analyze(&sim, &opts);
        assert_eq!(a.verdict(), Verdict::Stable);
        assert_eq!(a.dim, 5);
        assert!(
            (a.radius - a.eigenvalues[0].norm_sqr().sqrt()).abs() < 1e-12,
            "sorted"
        );
        let mut lit = ControllerConfig::<f64, 7>::paper_experiment(Preset::Bsdfc);
        lit.damping_scale = DampingScale::Fixed(1.0);
        let l = analyze(&lit, &opts);
        assert_eq!(l.verdict(), Verdict::Unstable);
        assert!(
            (l.fastest().re + 7.0).abs() < 0.5,
            "fast eigenvalue near -7: {}",
            l.fastest().re
        );
        // without the FWNN the constant state is dropped
        let mut off = sim;
        off.fwnn2.rate = 0.0;
        assert_eq!(analyze(&off, &opts).dim, 4);
        assert!(analyze(&off, &opts).radius < 0.99);
        // FWNN-rate ceiling: a few thousand with the simulation gains, a few hundred with the experiment gains
        let eta_sim = largest_stable(&sim, &opts, Knob::FwnnRate, 1.0, 1e6, 200).unwrap();
        let eta_exp = largest_stable(
            &ControllerConfig::<f64, 7>::paper_experiment(Preset::Bsdfc),
            &opts,
            Knob::FwnnRate,
            1.0,
            1e6,
            200,
        )
        .unwrap();
        assert!((1000.0..10_000.0).contains(&eta_sim), "{eta_sim}");
        assert!((200.0..1000.0).contains(&eta_exp), "{eta_exp}");
        // at the ceiling the radius is 1
        let mut at = sim;
        at.fwnn2.rate = eta_sim;
        assert!((analyze(&at, &opts).radius - 1.0).abs() < 1e-6);
        // the largest stable fixed damping scale lies between the rule and 1 for the experiment gains
        let exp = ControllerConfig::<f64, 7>::paper_experiment(Preset::Bsdfc);
        let d2 = largest_stable(&exp, &opts, Knob::DampingScale, 1e-3, 1.0, 100).unwrap();
        assert!(d2 > exp.damping_scale_rule() && d2 < 1.0, "{d2}");
        let t = largest_stable(&sim, &opts, Knob::SamplePeriod, 1e-5, 0.1, 200).unwrap();
        assert!(t > 0.002 && t < 0.1, "{t}");
    }
}
