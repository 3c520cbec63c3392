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

mod discrete;
mod evaluate;
mod persist;
mod state;
#[cfg(test)]
pub(crate) use discrete::observer_error_matrix;
pub(crate) use discrete::{discretize, Discrete};
use state::rest_state;
pub use state::{ReferenceN, StrictSnapshot, StrictState};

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
    /// The last [`StepInput::timestamp_secs`] (the period check).
    last_timestamp: Option<f64>,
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
            last_timestamp: None,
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
    /// In the output, `w1` is `w_1`, `w2` is `w_2` and `s` the sliding
    /// surface; `terms.fwnn` and `terms.friction` are the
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
    ///
    /// With [`StepInput::timestamp_secs`] the step also checks its own
    /// period ([`Faults::timing`]); the law is the same either way.
    pub fn step_with(
        &mut self,
        y: T,
        reference: ReferenceN<T, N>,
        input: StepInput<T>,
    ) -> StepOutput<T> {
        let timing = self.check_period(input.timestamp_secs);
        let mut out = self.step_checked(y, reference, input);
        out.faults.timing = timing;
        out
    }

    /// Records the sample's time and says whether the time since the last
    /// one is off the configured period by more than [`crate::PERIOD_TOLERANCE`]
    /// (a non-finite time, or one that does not advance, is off; it is not
    /// recorded when non-finite).
    fn check_period(&mut self, now: Option<f64>) -> bool {
        let dt: f64 = self.cfg.dt_secs.to_subset().unwrap_or(f64::NAN);
        crate::output::period_is_off(&mut self.last_timestamp, now, dt)
    }

    fn step_checked(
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
