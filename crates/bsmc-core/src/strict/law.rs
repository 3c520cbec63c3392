//! The order-`n` controller: state, `new()`, `step()`.
#![allow(clippy::indexing_slicing)]

use nalgebra::{SMatrix, SVector, Vector2};

use crate::config::{DampingScale, FaultOutput, ObserverDrive};
use crate::deadzone::DeadzoneEstimate;
use crate::error::ConfigError;
use crate::friction::FrictionEstimate;
use crate::fwnn::{FwnnWeights, Regressor};
use crate::output::{Faults, StepInput, StepOutput, Terms};
use crate::scalar::{c, clamp, sat, sgn, sin_cos, Real};

use super::ad::Univariate;
use super::chain::{self, ChannelTerms, Ctx, Ext, Order, SupportedOrder};
use super::config::{Derivatives, ObserverDiscretization, StrictConfig};
use super::zoh::{schur, zoh};

/// The reference for an order-`N` plant: `y_d` and its first `N` derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct ReferenceN<T, const N: usize> {
    /// `y_d` (rad).
    pub y_d: T,
    /// `y_d^(k+1)` at `[k]`.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub derivatives: [T; N],
}

impl<T: Real, const N: usize> ReferenceN<T, N> {
    /// A constant set point.
    pub fn constant(y_d: T) -> Self {
        Self {
            y_d,
            derivatives: [T::zero(); N],
        }
    }
}

/// The observer's first state: the nominal model at rest through the
/// first measurement, `x1 = y`, `x_(i+1) = -F_i(x_1 .. x_i)` for `i < n`
/// (every `x_i' = 0` but the last, which the input holds). A plant that
/// starts at rest starts with an observer error only where the nominal model
/// is wrong. With no nominal model (`F = 0`, the paper's `n = 2`) this is
/// `(y, 0, .., 0)`. The FWNNs and friction estimates are left out: they
/// start at their configured values, not at a rest they have not learned.
fn rest_state<T: Real, const N: usize, const M: usize>(
    cfg: &StrictConfig<T, N, M>,
    y: T,
) -> SVector<T, N> {
    let mut x = [T::zero(); N];
    x[0] = y;
    // the crate's own sin/cos: `f32::cos` is libm's `cosf`, which works in
    // f64 (software double on a Cortex-M4F)
    let cos_x1 = sin_cos(y).1;
    for i in 0..N - 1 {
        let f = chain::nominal_term(cfg, &x, i, cos_x1);
        x[i + 1] = -f;
    }
    SVector::from_fn(|i, _| x[i])
}

/// What [`StrictSmc::snapshot`] returns: the estimator state, the gate's
/// rejection count and the last step's errors (what a step carries outside
/// the state). `Copy`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct StrictSnapshot<T: Real, const N: usize, const M: usize> {
    /// The estimator state.
    pub state: StrictState<T, N, M>,
    /// Consecutive innovation-gate rejections so far.
    pub rejections: u32,
    /// The error surfaces of the last accepted step ([`StrictSmc::errors`]).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub last_w: [T; N],
}

/// The estimator state of the order-`N` controller. `Copy`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct StrictState<T: Real, const N: usize, const M: usize> {
    /// Observer state `x_hat` (the controller's coordinates).
    pub x_hat: SVector<T, N>,
    /// FWNN weights per channel (channel 1 uses `wf[0]` only).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub theta: [FwnnWeights<T, 2, M>; N],
    /// Deadzone estimates.
    pub deadzone: DeadzoneEstimate<T>,
    /// Friction estimates and `z_hat` per channel (used where a friction
    /// observer is configured).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub friction: [FrictionEstimate<T>; N],
    /// Command filters `(p, p')` of `lam_1 .. lam_(n-1)` (command-filtered mode).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub filter: [[T; 2]; N],
    /// Compensation states `xi_1 .. xi_(n-1)` of the filtered errors (`xi_n = 0`).
    pub compensation: SVector<T, N>,
    /// The FWNN updates applied in the previous sample, per second.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub theta_rate: [FwnnWeights<T, 2, M>; N],
    /// The friction-estimate updates applied in the previous sample, per
    /// second (`z` unused).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub friction_rate: [FrictionEstimate<T>; N],
    /// The last applied voltage (V).
    pub last_voltage: T,
    /// The input the state observer integrated over the last period
    /// (`b_u_hat D_hat(V)`, or `a_d` with
    /// [`ObserverDrive::DesiredAcceleration`]): what
    /// [`StrictSmc::step_with`] corrects when the drive reports that it
    /// applied another voltage.
    pub last_drive: T,
    /// `false` until the first accepted step sets `x1_hat = y(0)`.
    pub initialized: bool,
    /// Samples since the observer was last set to the measurement.
    pub observer_age: u32,
    /// The command filters have been set to their inputs (the first
    /// accepted step does it, so that they start without a transient).
    pub filters_set: bool,
}

impl<T: Real, const N: usize, const M: usize> StrictState<T, N, M> {
    /// Every estimate finite (the previous sample's rates are checked by
    /// [`StrictSmc::set_state`]; a step computes them as differences of two
    /// finite estimates inside their bounded sets, divided by `T`).
    pub fn is_finite(&self) -> bool {
        let fr = |f: &FrictionEstimate<T>| {
            [f.sigma0, f.sigma3, f.sigma4, f.alpha, f.z]
                .iter()
                .all(|x| x.is_finite())
        };
        let d = &self.deadzone;
        self.x_hat.iter().all(|x| x.is_finite())
            && self.theta.iter().all(FwnnWeights::is_finite)
            && self.friction.iter().all(fr)
            && self.filter.iter().flatten().all(|x| x.is_finite())
            && self.compensation.iter().all(|x| x.is_finite())
            && [d.mr, d.ml, d.dmr, d.dml, self.last_voltage, self.last_drive]
                .iter()
                .all(|x| x.is_finite())
    }

    /// [`Self::is_finite`] for what a step of `cfg` can change: the
    /// FWNNs that are on, the configured friction channels, the filters
    /// and compensation only in command-filtered mode (a state that
    /// [`StrictSmc::set_state`] accepted is finite everywhere else).
    fn is_finite_after_step(&self, cfg: &StrictConfig<T, N, M>) -> bool {
        let fr = |f: &FrictionEstimate<T>| {
            [f.sigma0, f.sigma3, f.sigma4, f.alpha, f.z]
                .iter()
                .all(|x| x.is_finite())
        };
        let d = &self.deadzone;
        let filtered = matches!(cfg.derivatives, Derivatives::CommandFiltered { .. });
        self.x_hat.iter().all(|x| x.is_finite())
            && self
                .theta
                .iter()
                .zip(cfg.fwnn.iter())
                .all(|(t, f)| !f.enabled || t.is_finite())
            && self
                .friction
                .iter()
                .zip(cfg.friction.iter())
                .all(|(e, c)| c.is_none() || fr(e))
            && (!filtered
                || (self.filter.iter().flatten().all(|x| x.is_finite())
                    && self.compensation.iter().all(|x| x.is_finite())))
            && [d.mr, d.ml, d.dmr, d.dml, self.last_voltage, self.last_drive]
                .iter()
                .all(|x| x.is_finite())
    }
}

/// Discrete matrices fixed at construction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Discrete<T: Real, const N: usize> {
    /// Observer `Phi`, `Gamma` (zero-order hold of its linear part).
    obs_phi: SMatrix<T, N, N>,
    obs_gamma: SMatrix<T, N, N>,
    /// Command filter `Phi_f` and `Gamma_f B` (a column).
    filt_phi: SMatrix<T, 2, 2>,
    filt_gamma: Vector2<T>,
    /// Compensation `Phi_xi`, `Gamma_xi`.
    comp_phi: SMatrix<T, N, N>,
    comp_gamma: SMatrix<T, N, N>,
}

/// The adaptive output-feedback backstepping sliding-mode controller for a
/// strict-feedback plant of order `N` (MODEL.md section 9) with `M` fuzzy
/// rules. `step()` does not allocate, has no panicking path and always
/// returns a finite voltage in `[-V_max, V_max]`.
#[derive(Clone, Debug)]
pub struct StrictSmc<T: Real, const N: usize, const M: usize> {
    cfg: StrictConfig<T, N, M>,
    damping: [T; N],
    phi: T,
    disc: Discrete<T, N>,
    state: StrictState<T, N, M>,
    rejections: u32,
    last_w: [T; N],
    /// Some `F_i` is not identically 0 (a linear coupling or gravity).
    nominal_active: bool,
    /// Channel `i` has known terms (`F_i`, an FWNN on, or friction with the
    /// friction switch on).
    active: [bool; N],
}

/// The law at one sample: output and what the updates need.
struct Law<T: Real, const N: usize, const M: usize> {
    finite: bool,
    out: StepOutput<T>,
    x1t: T,
    a_d: T,
    /// [`StepInput::known_accel`] (also inside `terms[N - 1].nominal`).
    known: T,
    terms: [ChannelTerms<T>; N],
    xi: [Regressor<T, 2, M>; N],
    /// `h(v_i)` and `v_i` per friction channel.
    h_v: [(T, T); N],
    /// Adaptation driver per channel.
    driver: [T; N],
    /// `lam_i^0` (command-filtered mode: the filters' inputs).
    lam0: [T; N],
    w: [T; N],
    /// Filter states used (set on the first step).
    filter: [[T; 2]; N],
}

/// The sampled estimation-error matrix `Phi - Gamma K e1^T` of the
/// observer on the nominal linear model (MODEL.md section 9): what
/// `validate()` checks to be Schur.
pub(crate) fn observer_error_matrix<T: Real, const N: usize>(
    phi: &SMatrix<T, N, N>,
    gamma: &SMatrix<T, N, N>,
    k: &SVector<T, N>,
) -> SMatrix<T, N, N> {
    let mut e = *phi;
    let gk = gamma * k;
    for i in 0..N {
        e[(i, 0)] -= gk[i];
    }
    e
}

/// The discrete matrices of a configuration: the observer's (zero-order
/// hold or forward Euler, checked Schur), the command filter's and the
/// compensation's.
pub(crate) fn discretize<T: Real, const N: usize, const M: usize>(
    cfg: &StrictConfig<T, N, M>,
) -> Result<Discrete<T, N>, ConfigError> {
    let dt = cfg.dt_secs;
    // observer: the nominal linear model A = chain + linear part of F, with
    // the innovation K (y - x1_hat) held over the period as an input
    // (MODEL.md section 9, "observer discretization with separation"): the
    // sampled estimation error of the nominal linear model then obeys
    // x~+ = (Phi - Gamma K e1^T) x~ exactly, whatever the state.
    let mut a = cfg.nominal.linear;
    for i in 0..N {
        if let Some(e) = a.get_mut((i, i + 1)) {
            *e += T::one();
        }
    }
    let unstable = Err(ConfigError::ObserverUnstableAtSamplePeriod);
    let (obs_phi, obs_gamma) = match cfg.observer_discretization {
        ObserverDiscretization::ZeroOrderHold => match zoh(&a, dt) {
            Some(p) => p,
            None => return unstable,
        },
        ObserverDiscretization::ForwardEuler => {
            (SMatrix::identity() + a * dt, SMatrix::identity() * dt)
        }
    };
    if !schur(&observer_error_matrix(
        &obs_phi,
        &obs_gamma,
        &cfg.observer_gains,
    ))
    .1
    {
        return unstable;
    }
    let (omega, zeta) = match cfg.derivatives {
        Derivatives::CommandFiltered { omega_n, zeta } => (omega_n, zeta),
        Derivatives::Exact => (T::one() / dt, T::one()),
    };
    let af = SMatrix::<T, 2, 2>::new(
        T::zero(),
        T::one(),
        -omega * omega,
        -c::<T>(2.0) * zeta * omega,
    );
    let bad = Err(ConfigError::OutOfRange {
        field: "derivatives.omega_n",
    });
    let (filt_phi, g) = match zoh(&af, dt) {
        Some(p) => p,
        None => return bad,
    };
    let filt_gamma = g * Vector2::new(T::zero(), omega * omega);
    // compensation: xi_i' = -c_i' xi_i + xi_(i+1) + (p_i - lam_i^0), i < n - 1
    let mut ac = SMatrix::<T, N, N>::zeros();
    for i in 0..N {
        let ci = if i == 0 {
            cfg.gains.c[0] + c(0.5)
        } else {
            cfg.gains.c[i]
        };
        if let Some(e) = ac.get_mut((i, i)) {
            *e = -ci;
        }
        if i + 2 < N {
            if let Some(e) = ac.get_mut((i, i + 1)) {
                *e = T::one();
            }
        }
    }
    let (comp_phi, comp_gamma) = match zoh(&ac, dt) {
        Some(p) => p,
        None => return Err(ConfigError::OutOfRange { field: "gains.c" }),
    };
    Ok(Discrete {
        obs_phi,
        obs_gamma,
        filt_phi,
        filt_gamma,
        comp_phi,
        comp_gamma,
    })
}

impl<T: Real, const N: usize, const M: usize> StrictSmc<T, N, M>
where
    Order<N>: SupportedOrder,
{
    /// Validates `cfg` (including the Schur test of the discretised
    /// observer) and creates the controller with the initial estimates.
    pub fn new(cfg: StrictConfig<T, N, M>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let disc = discretize(&cfg)?;
        let mut ctl = Self {
            damping: [T::zero(); N],
            phi: cfg.phi(),
            disc,
            state: Self::initial_state(&cfg),
            rejections: 0,
            last_w: [T::zero(); N],
            nominal_active: cfg.nominal.linear.iter().any(|a| *a != T::zero())
                || cfg.nominal.gravity.iter().any(|g| *g != T::zero()),
            active: core::array::from_fn(|i| {
                cfg.nominal.linear.row(i).iter().any(|a| *a != T::zero())
                    || cfg.nominal.gravity[i] != T::zero()
                    || cfg.fwnn[i].enabled
                    || (cfg.friction[i].is_some() && cfg.switches.friction_compensation)
            }),
            cfg,
        };
        ctl.damping = ctl.damping_scales_from_config();
        Ok(ctl)
    }

    fn initial_state(cfg: &StrictConfig<T, N, M>) -> StrictState<T, N, M> {
        let zero_fr = FrictionEstimate {
            sigma0: T::zero(),
            sigma3: T::zero(),
            sigma4: T::zero(),
            alpha: T::zero(),
            z: T::zero(),
        };
        let mut friction = [zero_fr; N];
        for (f, c) in friction.iter_mut().zip(cfg.friction.iter()) {
            if let Some(c) = c {
                *f = c.observer.initial;
            }
        }
        StrictState {
            x_hat: SVector::zeros(),
            theta: cfg.fwnn.map(|f| f.initial),
            deadzone: cfg.deadzone.initial,
            friction,
            filter: [[T::zero(); 2]; N],
            compensation: SVector::zeros(),
            theta_rate: [FwnnWeights::zeros(); N],
            friction_rate: [zero_fr; N],
            last_voltage: T::zero(),
            last_drive: T::zero(),
            initialized: false,
            observer_age: 0,
            filters_set: false,
        }
    }

    /// The damping scales `d_i` the configuration gives (`[0]` is 0): with
    /// [`DampingScale::Rule`] MODEL.md section 8's rule at each step `i >=
    /// 2`, `d_i = min(1, (0.8/T - F_i) / (dlam_(i-1)/dy)^2)` at the operating
    /// point (`F_i` = [`StrictConfig::step_fast_gains`]), evaluated step by
    /// step because `dlam_(i-1)/dy` contains `d_(i-1)`. In command-filtered
    /// mode `dlam_(i-1)/dy` is not available beyond step 1, so `d_i = 0` for
    /// `i >= 3`.
    fn damping_scales_from_config(&self) -> [T; N] {
        let mut d = [T::zero(); N];
        let filtered = matches!(self.cfg.derivatives, Derivatives::CommandFiltered { .. });
        for j in 1..N {
            if filtered && j >= 2 {
                break;
            }
            // section 10: a factor on the steps beyond 2 (1 = section 8's rule)
            let factor = if j >= 2 {
                self.cfg.damping_beyond_step2
            } else {
                T::one()
            };
            d[j] = factor
                * match self.cfg.damping_scale {
                    DampingScale::Fixed(v) => v,
                    DampingScale::Rule | DampingScale::PerPresetRule => {
                        let dy = self.dlam_dy_at_operating_point(&d, j - 1);
                        let fast = self.cfg.step_fast_gains(j);
                        clamp(
                            (c::<T>(0.8) / self.cfg.dt_secs - fast) / (dy * dy),
                            T::zero(),
                            T::one(),
                        )
                    }
                };
        }
        d
    }

    /// `dlam[k]/dy` at the operating point (`y = x1_hat = y_d = q0`, the
    /// observer at the nominal rest state there, initial estimates) with damping scales `d`.
    fn dlam_dy_at_operating_point(&self, d: &[T; N], k: usize) -> T {
        let q0 = self.cfg.nominal.q0_rad;
        let mut st = self.state;
        st.x_hat = rest_state(&self.cfg, q0);
        let r = ReferenceN::constant(q0);
        let ctx = self.ctx(&st, *d);
        let x = self.ext(q0, &r, &st);
        let terms = chain::channel_terms(&ctx, &x, N);
        let top = chain::top::<<Order<N> as SupportedOrder>::Chain, T, N, M>(&ctx, &x, &terms);
        top.dlam_dy.get(k).copied().unwrap_or(T::zero())
    }

    /// The damping scales `d_i` in use (`[i]` is step `i + 1`; `[0]` is 0).
    pub fn damping_scales(&self) -> [T; N] {
        self.damping
    }

    /// The boundary-layer width `phi` in use.
    pub fn boundary_layer(&self) -> T {
        self.phi
    }

    /// The configuration.
    pub fn config(&self) -> &StrictConfig<T, N, M> {
        &self.cfg
    }

    /// The estimator state.
    pub fn state(&self) -> &StrictState<T, N, M> {
        &self.state
    }

    /// The error surfaces `w_1 .. w_n` of the last accepted step.
    pub fn errors(&self) -> [T; N] {
        self.last_w
    }

    /// The number of values [`StrictSmc::export`] writes: the whole
    /// estimator state of an order-`N` controller with `M` rules.
    pub const EXPORT_LEN: usize = N // x_hat
        + 2 * N * (M + 2) // theta, theta_rate (phi, then wf, per channel)
        + 4 // deadzone
        + 2 * 5 * N // friction, friction_rate (sigma0, sigma3, sigma4, alpha, z)
        + 2 * N // filter
        + N // compensation
        + 2 // last_voltage, last_drive
        + 3 // initialized, observer_age, filters_set
        + 1 // consecutive gate rejections
        + N; // the last step's errors w

    /// Writes the estimator state as a flat array of `T`, for those who log
    /// or persist it themselves (a warm start after a restart): `x_hat`,
    /// the FWNN weights per channel (`phi` then `w_f`) and their last
    /// updates, the deadzone estimates, the friction estimates and their
    /// last updates, the command filters and compensation, the last voltage
    /// and observer input, the flags and counters (as 0/1 and whole
    /// numbers), the gate's rejection count and the last errors:
    /// [`StrictSmc::EXPORT_LEN`] values. [`StrictSmc::import`] on a
    /// controller of the same configuration continues bit-identically.
    /// Returns the count written, or an error if `out` is shorter.
    pub fn export(&self, out: &mut [T]) -> Result<usize, ConfigError> {
        if out.len() < Self::EXPORT_LEN {
            return Err(ConfigError::OutOfRange {
                field: "export: output length",
            });
        }
        let st = &self.state;
        let mut k = 0usize;
        let mut put = |x: T| {
            if let Some(o) = out.get_mut(k) {
                *o = x;
            }
            k += 1;
        };
        let flag = |b: bool| if b { T::one() } else { T::zero() };
        // counters beyond 2^24 are exact in f32 no more; they only matter
        // below the gate's settle count
        let count = |n: u32| c::<T>(f64::from(n.min(1 << 24)));
        st.x_hat.iter().for_each(|x| put(*x));
        for w in st.theta.iter().chain(st.theta_rate.iter()) {
            w.phi.iter().chain(w.wf.iter()).for_each(|x| put(*x));
        }
        let d = &st.deadzone;
        [d.mr, d.ml, d.dmr, d.dml].into_iter().for_each(&mut put);
        for f in st.friction.iter().chain(st.friction_rate.iter()) {
            [f.sigma0, f.sigma3, f.sigma4, f.alpha, f.z]
                .into_iter()
                .for_each(&mut put);
        }
        st.filter.iter().flatten().for_each(|x| put(*x));
        st.compensation.iter().for_each(|x| put(*x));
        put(st.last_voltage);
        put(st.last_drive);
        put(flag(st.initialized));
        put(count(st.observer_age));
        put(flag(st.filters_set));
        put(count(self.rejections));
        self.last_w.iter().for_each(|x| put(*x));
        Ok(k)
    }

    /// Restores what [`StrictSmc::export`] wrote (the configuration is not
    /// in it: restore into a controller built from the same configuration).
    /// The state goes through [`StrictSmc::set_state`]: a non-finite value
    /// is refused, estimates are projected into their bounds. A slice of
    /// another length is refused and the controller left as it was.
    pub fn import(&mut self, values: &[T]) -> Result<(), ConfigError> {
        if values.len() != Self::EXPORT_LEN {
            return Err(ConfigError::OutOfRange {
                field: "import: input length",
            });
        }
        let mut it = values.iter().copied();
        let mut next = || it.next().unwrap_or_else(T::zero);
        let mut st = self.state;
        st.x_hat.iter_mut().for_each(|x| *x = next());
        for w in st.theta.iter_mut().chain(st.theta_rate.iter_mut()) {
            w.phi
                .iter_mut()
                .chain(w.wf.iter_mut())
                .for_each(|x| *x = next());
        }
        let d = &mut st.deadzone;
        for x in [&mut d.mr, &mut d.ml, &mut d.dmr, &mut d.dml] {
            *x = next();
        }
        for f in st.friction.iter_mut().chain(st.friction_rate.iter_mut()) {
            for x in [
                &mut f.sigma0,
                &mut f.sigma3,
                &mut f.sigma4,
                &mut f.alpha,
                &mut f.z,
            ] {
                *x = next();
            }
        }
        st.filter.iter_mut().flatten().for_each(|x| *x = next());
        st.compensation.iter_mut().for_each(|x| *x = next());
        st.last_voltage = next();
        st.last_drive = next();
        let count = |x: T| -> u32 {
            let v: f64 = x.to_subset().unwrap_or(0.0);
            if v.is_finite() && v > 0.0 {
                v.min(f64::from(u32::MAX)) as u32
            } else {
                0
            }
        };
        st.initialized = next() != T::zero();
        st.observer_age = count(next());
        st.filters_set = next() != T::zero();
        let rejections = count(next());
        let mut last_w = [T::zero(); N];
        last_w.iter_mut().for_each(|x| *x = next());
        if !last_w.iter().all(|x| x.is_finite()) {
            return Err(ConfigError::NonFinite { field: "import: w" });
        }
        self.set_state(st)?;
        self.rejections = rejections;
        self.last_w = last_w;
        Ok(())
    }

    /// Back to the initial estimates.
    pub fn reset(&mut self) {
        self.state = Self::initial_state(&self.cfg);
        self.rejections = 0;
        self.last_w = [T::zero(); N];
    }

    /// Everything the controller carries from one step to the next beyond
    /// its configuration: [`StrictSmc::restore`] on a controller built
    /// from the same configuration continues bit-identically. With the
    /// `serde` feature the controller itself serialises as its
    /// configuration and this snapshot.
    pub fn snapshot(&self) -> StrictSnapshot<T, N, M> {
        StrictSnapshot {
            state: self.state,
            rejections: self.rejections,
            last_w: self.last_w,
        }
    }

    /// Restores a [`StrictSmc::snapshot`] (through
    /// [`StrictSmc::set_state`]: projected, a non-finite one refused and
    /// the controller left as it was).
    pub fn restore(&mut self, snapshot: &StrictSnapshot<T, N, M>) -> Result<(), ConfigError> {
        if !snapshot.last_w.iter().all(|w| w.is_finite()) {
            return Err(ConfigError::NonFinite { field: "last_w" });
        }
        self.set_state(snapshot.state)?;
        self.rejections = snapshot.rejections;
        self.last_w = snapshot.last_w;
        Ok(())
    }

    /// A warm start with a fresh observer: back to the initial state
    /// ([`StrictSmc::reset`]), then the *learned* estimates of `learned`
    /// (a state saved from an earlier run, of this or another
    /// controller of the same order and rules): the FWNN weights, the
    /// deadzone and the friction parameters (`sigma0`, `sigma3`,
    /// `sigma4`, `alpha`), projected into this configuration's bounds.
    /// Everything that describes the plant's motion at the moment it was
    /// saved starts afresh: the observer (the next step sets `x1_hat = y`),
    /// the bristle estimates `z_hat`, the estimates' rates, the last
    /// voltage and the command filters. Use it after a restart, when the
    /// link has moved while the controller was off; use
    /// [`StrictSmc::restore`] to continue a run exactly.
    pub fn warm_start(&mut self, learned: &StrictState<T, N, M>) -> Result<(), ConfigError> {
        let mut st = Self::initial_state(&self.cfg);
        st.theta = learned.theta;
        st.deadzone = learned.deadzone;
        for (f, l) in st.friction.iter_mut().zip(learned.friction.iter()) {
            *f = FrictionEstimate { z: f.z, ..*l };
        }
        self.set_state(st)?;
        self.rejections = 0;
        self.last_w = [T::zero(); N];
        Ok(())
    }

    /// Replaces the estimator state; projected into its bounds; a
    /// non-finite state is refused.
    pub fn set_state(&mut self, mut state: StrictState<T, N, M>) -> Result<(), ConfigError> {
        let rates_finite = state.theta_rate.iter().all(FwnnWeights::is_finite)
            && state.friction_rate.iter().all(|f| {
                [f.sigma0, f.sigma3, f.sigma4, f.alpha]
                    .iter()
                    .all(|x| x.is_finite())
            });
        if !(state.is_finite() && rates_finite) {
            return Err(ConfigError::NonFinite { field: "state" });
        }
        self.cfg.deadzone.bounds.project(&mut state.deadzone);
        for (f, c) in state.friction.iter_mut().zip(self.cfg.friction.iter()) {
            if let Some(c) = c {
                c.observer.project(f);
            }
        }
        for (th, fw) in state.theta.iter_mut().zip(self.cfg.fwnn.iter()) {
            // weights the law left on the ball stay as they are, to the bit
            if !th.within(fw.radius) {
                th.project(fw.radius);
            }
        }
        state.last_voltage = clamp(
            state.last_voltage,
            -self.cfg.v_max_volts,
            self.cfg.v_max_volts,
        );
        self.state = state;
        Ok(())
    }

    fn ctx<'a>(&'a self, st: &'a StrictState<T, N, M>, damping: [T; N]) -> Ctx<'a, T, N, M> {
        Ctx {
            cfg: &self.cfg,
            damping,
            theta: &st.theta,
            theta_rate: &st.theta_rate,
            friction: &st.friction,
            friction_rate: &st.friction_rate,
            friction_on: self.cfg.switches.friction_compensation,
            innovation: self.cfg.innovation_in_derivatives(),
            active: self.active,
        }
    }

    /// The state-dependent part of the extended state at `T`.
    fn ext(&self, y: T, r: &ReferenceN<T, N>, st: &StrictState<T, N, M>) -> Ext<T, N> {
        let mut x = Ext {
            y,
            xh: [T::zero(); N],
            yd: r.y_d,
            ydd: r.derivatives,
            z: st.friction.map(|f| f.z),
        };
        x.xh.iter_mut()
            .zip(st.x_hat.iter())
            .for_each(|(o, v)| *o = *v);
        x
    }

    fn rejected(&self, faults: Faults) -> StepOutput<T> {
        let v = match self.cfg.fault_output {
            FaultOutput::HoldLast => self.state.last_voltage,
            FaultOutput::Zero => T::zero(),
        };
        let v = if v.is_finite() {
            clamp(v, -self.cfg.v_max_volts, self.cfg.v_max_volts)
        } else {
            T::zero()
        };
        let z = T::zero();
        StepOutput {
            voltage: v,
            v_desired: v,
            v_unsaturated: v,
            terms: Terms::zero(),
            w1: z,
            w2: z,
            s: z,
            friction_hat: z,
            faults,
        }
    }

    /// One control step: measurement `y` (rad) and the reference with its
    /// first `N` derivatives. Returns the voltage to hold over the next
    /// period. A non-finite input, or finite inputs that produce a
    /// non-finite intermediate, leave the state unchanged and return the
    /// [`FaultOutput`] voltage with the fault flagged.
    ///
    /// In the output, `w1` is `w_1`, `w2` the last step's error `w_n`, and
    /// `s` the sliding surface; `terms.fwnn` and `terms.friction` are the
    /// last channel's compensation (the lower channels' enter through the
    /// recursion and count as `backstepping`); `friction_hat` is the
    /// estimate of the highest channel that has a friction observer.
    /// [`StrictSmc::errors`] gives every `w_i`.
    pub fn step(&mut self, y: T, reference: ReferenceN<T, N>) -> StepOutput<T> {
        self.step_with(y, reference, StepInput::default())
    }

    /// [`StrictSmc::step`] with what the caller knows beyond the measurement
    /// ([`StepInput`]): the voltage the drive actually applied over the last
    /// period. When it differs from the voltage this controller returned
    /// (a drive that clips at its own limit, adds its own feed-forward, or
    /// applies the command late), the state observer's last prediction is
    /// corrected to the applied voltage (the observer is linear in its
    /// input, so the correction is exact), and the adaptive laws hold this
    /// step, as they do while the controller's own output saturates
    /// ([`SaturationFreeze`](crate::SaturationFreeze)): a torque the
    /// controller did not command would otherwise be learnt as deadzone,
    /// friction or FWNN error. [`Faults::drive_mismatch`] says so. With
    /// `applied_volts: None` this is [`StrictSmc::step`], to the bit.
    pub fn step_with(
        &mut self,
        y: T,
        reference: ReferenceN<T, N>,
        input: StepInput<T>,
    ) -> StepOutput<T> {
        if !(y.is_finite()
            && reference.y_d.is_finite()
            && reference.derivatives.iter().all(|x| x.is_finite())
            && input.applied_volts.is_none_or(|v| v.is_finite())
            && input.known_accel.is_finite())
        {
            return self.rejected(Faults {
                non_finite_input: true,
                ..Faults::default()
            });
        }
        // The step works on the state in place; `backup` restores it when the
        // step is rejected (one copy of the state per step).
        let backup = self.state;
        let mismatch = self.correct_for_applied(input.applied_volts);
        let st = &mut self.state;
        if !st.initialized {
            st.x_hat = rest_state(&self.cfg, y);
            st.initialized = true;
            st.observer_age = 0;
        }
        let gate = self.cfg.gate;
        let mut resync = false;
        if gate.innovation_limit_rad > T::zero()
            && (y - st.x_hat[0]).abs() > gate.innovation_limit_rad
        {
            if self.rejections < gate.max_rejections {
                self.rejections = self.rejections.saturating_add(1);
                self.state = backup;
                return self.rejected(Faults {
                    measurement_rejected: true,
                    ..Faults::default()
                });
            }
            st.x_hat[0] = y;
            st.observer_age = 0;
            resync = true;
        }
        let law = self.evaluate(y, &reference, &self.state, input.known_accel);
        if law.finite {
            Self::update(&self.cfg, &self.disc, &law, mismatch, &mut self.state);
        }
        let mut out = law.out;
        out.faults.drive_mismatch = mismatch;
        if !(law.finite && self.state.is_finite_after_step(&self.cfg)) {
            self.state = backup;
            return self.rejected(Faults {
                numerical: true,
                ..Faults::default()
            });
        }
        self.rejections = 0;
        out.faults.observer_resync = resync;
        self.last_w = law.w;
        out
    }

    /// Corrects the observer's prediction of the last period to the voltage
    /// the drive reports it applied, and says whether that differs from the
    /// one returned (by more than 1e-9 of `V_max`).
    fn correct_for_applied(&mut self, applied: Option<T>) -> bool {
        let Some(applied) = applied else {
            return false;
        };
        let st = &mut self.state;
        if !st.initialized {
            return false;
        }
        let cfg = &self.cfg;
        if (applied - st.last_voltage).abs() <= c::<T>(1e-9) * cfg.v_max_volts {
            return false;
        }
        let d = if cfg.switches.deadzone_compensation {
            st.deadzone.model(applied)
        } else {
            applied
        };
        let delta = cfg.nominal.b_u_hat * d - st.last_drive;
        match cfg.observer_discretization {
            // x_n += T drive
            ObserverDiscretization::ForwardEuler => st.x_hat[N - 1] += cfg.dt_secs * delta,
            // x += Gamma e_n drive
            ObserverDiscretization::ZeroOrderHold => {
                for (x, g) in st
                    .x_hat
                    .iter_mut()
                    .zip(self.disc.obs_gamma.column(N - 1).iter())
                {
                    *x += *g * delta;
                }
            }
        }
        st.last_drive += delta;
        st.last_voltage = applied;
        true
    }

    /// The virtual controls, errors and `Omega_n` at this sample.
    #[inline]
    ///
    /// `known` is [`StepInput::known_accel`]: it joins the last channel's
    /// nominal term `F_n`, in the law and in the observer's prediction.
    fn evaluate(
        &self,
        y: T,
        r: &ReferenceN<T, N>,
        st: &StrictState<T, N, M>,
        known: T,
    ) -> Law<T, N, M> {
        let cfg = &self.cfg;
        let g = &cfg.gains;
        let sw = cfg.switches;
        let half = c::<T>(0.5);
        let b_u = cfg.nominal.b_u_hat;
        let x1t = y - st.x_hat[0];
        // the observer's output correction inside `Omega_i`: the literal
        // form (and n = 2) only, MODEL.md section 10
        let x1t_in_omega = if cfg.innovation_in_derivatives() {
            x1t
        } else {
            T::zero()
        };
        let x1_rel = st.x_hat[0] - cfg.nominal.q0_rad;
        let x2h = st.x_hat[1];

        // Each channel's known terms at T, with the regressors the updates need.
        let zero = T::zero();
        let mut terms = [ChannelTerms {
            nominal: zero,
            fwnn: zero,
            friction: zero,
        }; N];
        let gravity = cfg.nominal.gravity.iter().any(|g| *g != zero);
        let cos_x1 = if gravity {
            crate::scalar::sin_cos(st.x_hat[0]).1
        } else {
            zero
        };
        if self.nominal_active {
            let mut xh = [zero; N];
            xh.iter_mut()
                .zip(st.x_hat.iter())
                .for_each(|(o, v)| *o = *v);
            for (i, t) in terms.iter_mut().enumerate() {
                t.nominal = chain::nominal_term(cfg, &xh, i, cos_x1);
            }
        }
        // `F_n` enters only `Omega_n` and the observer's last row: no partial
        // derivative of a lower virtual control contains it.
        if known != zero {
            terms[N - 1].nominal += known;
        }
        let mut xi = [Regressor {
            psi: SVector::zeros(),
            varphi: SVector::zeros(),
        }; N];
        let mut h_v = [(T::zero(), T::zero()); N];
        for (i, ((t, xi_i), h)) in terms
            .iter_mut()
            .zip(xi.iter_mut())
            .zip(h_v.iter_mut())
            .enumerate()
        {
            let fw = &cfg.fwnn[i];
            if i == 0 {
                if fw.enabled {
                    let mut r = fw.network.regressor(&Vector2::new(x1_rel, T::zero()));
                    // channel 1: the first input's memberships alone
                    for (p, rule) in r.psi.iter_mut().zip(fw.network.rules.iter()) {
                        *p = rule[0].value(x1_rel);
                    }
                    r.varphi[1] = T::zero();
                    t.fwnn = st.theta[0].output(&r);
                    *xi_i = r;
                }
            } else {
                if fw.enabled {
                    *xi_i = fw.network.regressor(&Vector2::new(x1_rel, x2h));
                    t.fwnn = st.theta[i].output(xi_i);
                }
            }
            if let (true, Some(f)) = (sw.friction_compensation, &cfg.friction[i]) {
                let v = st.x_hat[i] * f.velocity_scale;
                let hv = f.observer.stribeck.h(v);
                *h = (hv, v);
                t.friction = f.b_hat * st.friction[i].force_with_h(hv, v);
            }
        }

        let mut w = [T::zero(); N];
        let mut dy = [T::zero(); N];
        let mut lam0 = [T::zero(); N];
        let mut filter = st.filter;
        let filtered = matches!(cfg.derivatives, Derivatives::CommandFiltered { .. });
        // e: the errors the law and the adaptation use (compensated when filtered)
        let mut e = [T::zero(); N];
        let omega_n;
        let tanh1;
        if !filtered {
            let top = self.exact_chain(y, r, st, &terms);
            tanh1 = top.tanh1;
            w = top.w;
            w[N - 1] = st.x_hat[N - 1] - top.lam[N - 2];
            dy = top.dlam_dy;
            omega_n =
                x1t_in_omega * cfg.observer_gains[N - 1] + terms[N - 1].nominal + terms[N - 1].fwnn
                    - terms[N - 1].friction
                    - top.lam_last_rate
                    - r.derivatives[N - 1];
            e = w;
        } else {
            // lam_1 and its y-partial (one dual level), then the filtered chain
            w[0] = y - r.y_d;
            let u = chain::Step1 {
                c: g.c[0] + half,
                rho: g.rho[0],
                kappa: g.kappa[0],
            };
            // Farrell's structure (MODEL.md section 9, "command filtering as
            // Farrell wrote it"): the linear gains act on the uncompensated
            // errors, whose lag the compensation states carry with the same
            // gains; every other term (robust, damping) acts on the
            // compensated errors `e`, so that `e_i' = e_(i+1) - c_i e_i -
            // e_(i-1) - (terms in e_i)` is autonomous.
            e[0] = w[0] - st.compensation[0];
            // u(e1) - (c1 + 1/2) xi_1 = -(c1 + 1/2) w1 - rho1 tanh(rho1 e1 / kappa1)
            let (value, slope, t1) = u.value_and_derivative(e[0]);
            lam0[0] = value - u.c * st.compensation[0] - terms[0].total() + r.derivatives[0];
            dy[0] = slope;
            tanh1 = t1;
            if !st.filters_set {
                filter[0] = [lam0[0], T::zero()];
            }
            for j in 1..N - 1 {
                w[j] = st.x_hat[j] - filter[j - 1][0];
                e[j] = w[j] - st.compensation[j];
                let omega =
                    cfg.observer_gains[j] * x1t_in_omega + terms[j].total() - filter[j - 1][1];
                let damping = if j == 1 {
                    self.damping[1] * dy[0] * dy[0] * e[j]
                } else {
                    T::zero()
                };
                let t = (g.rho[j] * e[j] / g.kappa[j]).tanh();
                lam0[j] = -g.c[j] * w[j] - e[j - 1] - omega - damping - g.rho[j] * t;
                if !st.filters_set {
                    filter[j] = [lam0[j], T::zero()];
                }
            }
            w[N - 1] = st.x_hat[N - 1] - filter[N - 2][0];
            e[N - 1] = w[N - 1];
            omega_n =
                cfg.observer_gains[N - 1] * x1t_in_omega + terms[N - 1].total() - filter[N - 2][1];
        }

        // The last step (45): damping and the cross term, then sliding mode or
        // plain backstepping.
        let last = N - 1;
        let d_last = if filtered && last >= 2 {
            T::zero()
        } else {
            self.damping[last]
        };
        let damping = d_last * dy[last - 1] * dy[last - 1] * w[last];
        let (a_sliding, a_rest, s) = if sw.sliding_mode {
            let mut s = T::zero();
            for (k, ek) in e.iter().enumerate().take(last) {
                s += g.gamma[k] * *ek;
            }
            let s = s + e[last];
            let switching = if self.phi > T::zero() {
                sat(s / self.phi)
            } else {
                sgn(s)
            };
            // sum gamma_k e_k' (its known part), e_k' = e_(k+1) - c_k e_k - e_(k-1) - d_k (..)^2 e_k - rho_k tanh_k
            let mut known = T::zero();
            for k in 0..last {
                // the robust and damping terms act on `e` (= `w` in exact mode)
                let tk = if k == 0 {
                    tanh1
                } else {
                    (g.rho[k] * e[k] / g.kappa[k]).tanh()
                };
                let ek_dot = if k == 0 {
                    e[1] - (g.c[0] + half) * e[0] - g.rho[0] * tk
                } else {
                    let dk = if filtered && k >= 2 {
                        T::zero()
                    } else {
                        self.damping[k]
                    };
                    e[k + 1]
                        - g.c[k] * e[k]
                        - e[k - 1]
                        - dk * dy[k - 1] * dy[k - 1] * e[k]
                        - g.rho[k] * tk
                };
                known += g.gamma[k] * ek_dot;
            }
            let a_sm = -known
                - g.rho[last] * (g.rho[last] * s / g.kappa[last]).tanh()
                - g.big_k1 * s
                - g.big_k2 * switching;
            (a_sm, -e[last - 1] - damping, s)
        } else {
            (
                T::zero(),
                -e[last - 1]
                    - damping
                    - g.c[last] * w[last]
                    - g.rho[last] * (g.rho[last] * w[last] / g.kappa[last]).tanh(),
                e[last],
            )
        };
        let a_d = -omega_n + a_sliding + a_rest;
        let v_d = a_d / b_u;
        let v = if sw.deadzone_compensation {
            st.deadzone.inverse(v_d)
        } else {
            v_d
        };
        let v_max = cfg.v_max_volts;
        let v_sat = clamp(v, -v_max, v_max);
        let saturated = v_sat != v;

        let mut driver = [T::zero(); N];
        for (k, d) in driver.iter_mut().enumerate() {
            *d = if k == last {
                s
            } else if sw.sliding_mode {
                g.gamma[k] * s + e[k]
            } else {
                e[k]
            };
        }
        let tl = &terms[last];
        let friction_hat = cfg
            .friction
            .iter()
            .zip(terms.iter())
            .rev()
            .find_map(|(f, t)| f.as_ref().map(|f| t.friction / f.b_hat))
            .unwrap_or(T::zero());
        let out = StepOutput {
            voltage: v_sat,
            v_desired: v_d,
            v_unsaturated: v,
            terms: Terms {
                sliding_mode: a_sliding / b_u,
                fwnn: -tl.fwnn / b_u,
                friction: tl.friction / b_u,
                deadzone: v - v_d,
                backstepping: (a_d - a_sliding + tl.fwnn - tl.friction) / b_u,
            },
            w1: w[0],
            // the second surface at every order (`errors()` has them all)
            w2: w[1],
            s,
            friction_hat,
            faults: Faults {
                saturated,
                ..Faults::default()
            },
        };
        Law {
            // the drivers too: a projection would turn a NaN update into a bound
            finite: v.is_finite()
                && a_d.is_finite()
                && s.is_finite()
                && driver.iter().all(|d| d.is_finite()),
            out,
            x1t,
            a_d,
            known,
            terms,
            xi,
            h_v,
            driver,
            lam0,
            w,
            filter,
        }
    }

    /// The exact recursion at this sample (its own function: its nested dual
    /// numbers take the stack only when the exact mode runs).
    #[inline(never)]
    fn exact_chain(
        &self,
        y: T,
        r: &ReferenceN<T, N>,
        st: &StrictState<T, N, M>,
        terms: &[ChannelTerms<T>; N],
    ) -> chain::Top<T, N> {
        let ctx = self.ctx(st, self.damping);
        let x = self.ext(y, r, st);
        chain::top::<<Order<N> as SupportedOrder>::Chain, T, N, M>(&ctx, &x, terms)
    }

    /// The updates of one sample, in order: FWNN weights, friction
    /// observers (`z_hat`, then the gated laws), deadzone laws, state
    /// observer, command filters and compensation, bookkeeping.
    #[inline]
    fn update(
        cfg: &StrictConfig<T, N, M>,
        disc: &Discrete<T, N>,
        law: &Law<T, N, M>,
        mismatch: bool,
        st: &mut StrictState<T, N, M>,
    ) {
        let sw = cfg.switches;
        let dt = cfg.dt_secs;
        let b_u = cfg.nominal.b_u_hat;
        let out = &law.out;
        let v_sat = out.voltage;
        let x1t = law.x1t;
        // the drive did not apply what was commanded: hold the laws as when saturated
        let saturated = out.faults.saturated || mismatch;
        let applied = if sw.deadzone_compensation {
            st.deadzone.model(v_sat)
        } else {
            v_sat
        };
        let drive = match cfg.observer_drive {
            ObserverDrive::AppliedAcceleration => b_u * applied,
            ObserverDrive::DesiredAcceleration => law.a_d,
        };
        let hold_fwnn_friction = saturated && cfg.saturation_freeze.freezes_fwnn_and_friction();
        let hold_deadzone = saturated && cfg.saturation_freeze.freezes_deadzone();
        let settled = st.observer_age >= cfg.gate_settle_samples;
        let inv_dt = T::one() / dt;
        // 1. FWNN weights
        for (i, ((th, rate), fw)) in st
            .theta
            .iter_mut()
            .zip(st.theta_rate.iter_mut())
            .zip(cfg.fwnn.iter())
            .enumerate()
        {
            if !fw.enabled {
                continue;
            }
            let before = *th;
            if !hold_fwnn_friction {
                th.add_scaled(&law.xi[i], dt * fw.rate * law.driver[i]);
                th.project(fw.radius);
            }
            rate.phi = (th.phi - before.phi) * inv_dt;
            rate.wf = (th.wf - before.wf) * inv_dt;
        }
        // 2. friction observers: z_hat with this instant's estimates, then the laws
        for (i, ((f, rate), fc)) in st
            .friction
            .iter_mut()
            .zip(st.friction_rate.iter_mut())
            .zip(cfg.friction.iter())
            .enumerate()
        {
            let Some(fc) = fc else { continue };
            if !sw.friction_compensation {
                continue;
            }
            let (h, v) = law.h_v[i];
            let before = *f;
            let mut z = *f;
            let v_z = if fc.innovation_gain != T::zero() {
                v + fc.innovation_gain * x1t
            } else {
                v
            };
            z.advance_z_with_h(h, v_z, dt);
            if settled && !hold_fwnn_friction && x1t.abs() < fc.observer.gate_rad {
                fc.observer.adapt_with_h(f, h, v, law.driver[i], dt);
            }
            f.z = z.z;
            *rate = FrictionEstimate {
                sigma0: (f.sigma0 - before.sigma0) * inv_dt,
                sigma3: (f.sigma3 - before.sigma3) * inv_dt,
                sigma4: (f.sigma4 - before.sigma4) * inv_dt,
                alpha: (f.alpha - before.alpha) * inv_dt,
                z: T::zero(),
            };
        }
        // 3. deadzone
        let deadzone_gate_open = match cfg.deadzone.gate_rad {
            Some(gate) => settled && x1t.abs() < gate,
            None => true,
        };
        if sw.deadzone_compensation && !hold_deadzone && deadzone_gate_open {
            cfg.deadzone.adapt(
                &mut st.deadzone,
                out.v_desired >= T::zero(),
                v_sat,
                law.driver[N - 1],
                dt,
            );
        }
        // 4. state observer
        match cfg.observer_discretization {
            ObserverDiscretization::ForwardEuler => {
                let mut xdot = [T::zero(); N];
                for (k, (d, t)) in xdot.iter_mut().zip(law.terms.iter()).enumerate() {
                    let next = if k + 1 < N { st.x_hat[k + 1] } else { drive };
                    *d = next + cfg.observer_gains[k] * x1t + t.nominal + t.fwnn - t.friction;
                }
                for (x, d) in st.x_hat.iter_mut().zip(xdot.iter()) {
                    *x += dt * *d;
                }
            }
            ObserverDiscretization::ZeroOrderHold => {
                // u = K (y - x1_hat) + e_n drive + (F - linear part) + theta xi
                // - b F_f, held over the period (separation: the innovation
                // is an input, not part of the exponential)
                let mut u = SVector::<T, N>::zeros();
                let gravity_cos = crate::scalar::sin_cos(st.x_hat[0]).1;
                for (k, (uk, t)) in u.iter_mut().zip(law.terms.iter()).enumerate() {
                    *uk =
                        cfg.observer_gains[k] * x1t + cfg.nominal.gravity[k] * gravity_cos + t.fwnn
                            - t.friction;
                }
                u[N - 1] += drive + law.known;
                st.x_hat = disc.obs_phi * st.x_hat + disc.obs_gamma * u;
            }
        }
        // 5. command filters and compensation
        if let Derivatives::CommandFiltered { .. } = cfg.derivatives {
            let mut du = SVector::<T, N>::zeros();
            for j in 0..N - 1 {
                let f = law.filter[j];
                du[j] = f[0] - law.lam0[j];
                let p = disc.filt_phi * Vector2::new(f[0], f[1]) + disc.filt_gamma * law.lam0[j];
                st.filter[j] = [p[0], p[1]];
            }
            st.compensation = disc.comp_phi * st.compensation + disc.comp_gamma * du;
            st.compensation[N - 1] = T::zero();
            st.filters_set = true;
        }
        // 6. bookkeeping
        st.observer_age = st.observer_age.saturating_add(1);
        st.last_voltage = v_sat;
        st.last_drive = drive;
    }
}
