//! The law itself: the n = 2 output-feedback backstepping sliding-mode
//! controller (MODEL.md section 5, paper sections 3.1-3.2), its estimator
//! state and `step()`: a pure evaluation of the law, then the updates of the
//! estimators in one function whose order reads top to bottom.

use nalgebra::{Vector1, Vector2};

use crate::config::{ControllerConfig, FaultOutput, ObserverDrive};
use crate::deadzone::DeadzoneEstimate;
use crate::error::ConfigError;
use crate::friction::FrictionEstimate;
use crate::fwnn::{FwnnWeights, Regressor};
use crate::observer::StateObserver;
use crate::output::{Estimates, Faults, Reference, StepOutput, Terms};
use crate::scalar::{c, clamp, sat, sgn, Real};

/// The estimator state of the controller. `Copy`, so a snapshot is cheap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerState<T: Real, const M: usize> {
    /// State observer.
    pub observer: StateObserver<T>,
    /// Channel-1 FWNN weights.
    pub theta1: FwnnWeights<T, 1, M>,
    /// Channel-2 FWNN weights.
    pub theta2: FwnnWeights<T, 2, M>,
    /// Deadzone estimates.
    pub deadzone: DeadzoneEstimate<T>,
    /// Friction estimates and `z_hat`.
    pub friction: FrictionEstimate<T>,
    /// The last applied voltage (V).
    pub last_voltage: T,
    /// `false` until the first accepted step sets `x1_hat = y(0)`.
    pub initialized: bool,
    /// Samples the observer has run since it was last set to the
    /// measurement (the first step or a resync), saturating; the friction
    /// and deadzone gates wait for [`ControllerConfig::gate_settle_samples`].
    pub observer_age: u32,
}

impl<T: Real, const M: usize> ControllerState<T, M> {
    fn is_finite(&self) -> bool {
        let d = &self.deadzone;
        let f = &self.friction;
        [
            self.observer.x1_hat,
            self.observer.x2_hat,
            d.mr,
            d.ml,
            d.dmr,
            d.dml,
            f.sigma0,
            f.sigma3,
            f.sigma4,
            f.alpha,
            f.z,
            self.last_voltage,
        ]
        .iter()
        .all(|x| x.is_finite())
            && self.theta1.is_finite()
            && self.theta2.is_finite()
    }
}

/// The adaptive output-feedback backstepping sliding-mode controller.
///
/// `T` is the scalar (`f64` or `f32`), `M` the number of fuzzy rules.
/// Create it with [`BacksteppingSmc::new`], call [`BacksteppingSmc::step`]
/// once per sample period. `step` does not allocate, has no panicking path
/// and always returns a finite voltage in `[-V_max, V_max]`.
#[derive(Clone, Debug)]
pub struct BacksteppingSmc<T: Real, const M: usize> {
    cfg: ControllerConfig<T, M>,
    d2: T,
    phi: T,
    state: ControllerState<T, M>,
    /// Consecutive gate rejections (fault monitor, not estimator state).
    rejections: u32,
}

/// The virtual control `lam1` and its partial derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VirtualControl<T> {
    /// `lam1` (rad/s).
    pub lam1: T,
    /// `dlam1/dy = -(c1 + 1/2) - (rho1^2/kappa1) sech^2(rho1 w1/kappa1)`; `dlam1/dyd = -dlam1/dy`.
    pub d_dy: T,
    /// `dlam1/dx1_hat = -theta1^T dxi1/dx1`.
    pub d_dx1_hat: T,
    /// `tanh(rho1 w1 / kappa1)`.
    pub tanh1: T,
}

/// The law evaluated at one sample: the output and what the updates need.
struct Law<T: Real, const M: usize> {
    /// Every output number finite (otherwise the step is rejected).
    finite: bool,
    out: StepOutput<T>,
    /// Output innovation `y - x1_hat`.
    x1t: T,
    x2h: T,
    /// The friction observer's `h(x2_hat)`.
    h_v: T,
    /// The observer's `x1_hat'`.
    x1h_dot: T,
    /// Desired acceleration `a_d`.
    a_d: T,
    /// Channel-2 FWNN output.
    th2xi2: T,
    /// Channel-2 regressor.
    xi2: Regressor<T, 2, M>,
    /// Channel-1 weights after this sample's projected update.
    theta1_next: FwnnWeights<T, 1, M>,
}

impl<T: Real, const M: usize> BacksteppingSmc<T, M> {
    /// Validates `cfg` and creates the controller with the initial estimates.
    pub fn new(cfg: ControllerConfig<T, M>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let state = Self::initial_state(&cfg);
        Ok(Self {
            d2: cfg.damping_scale(),
            phi: cfg.phi(),
            cfg,
            state,
            rejections: 0,
        })
    }

    fn initial_state(cfg: &ControllerConfig<T, M>) -> ControllerState<T, M> {
        ControllerState {
            observer: StateObserver {
                x1_hat: T::zero(),
                x2_hat: T::zero(),
            },
            theta1: FwnnWeights::zeros(),
            theta2: FwnnWeights::zeros(),
            deadzone: cfg.deadzone.initial,
            friction: cfg.friction.initial,
            last_voltage: T::zero(),
            initialized: false,
            observer_age: 0,
        }
    }

    /// Back to the initial estimates; the next step sets `x1_hat = y`.
    pub fn reset(&mut self) {
        self.state = Self::initial_state(&self.cfg);
        self.rejections = 0;
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig<T, M> {
        &self.cfg
    }

    /// The damping scale `d2` in use.
    pub fn damping_scale(&self) -> T {
        self.d2
    }

    /// The boundary-layer width `phi` in use.
    pub fn boundary_layer(&self) -> T {
        self.phi
    }

    /// The full estimator state.
    pub fn state(&self) -> &ControllerState<T, M> {
        &self.state
    }

    /// Replaces the estimator state (for example to restore a snapshot). The
    /// state is projected into its bounds; a non-finite state is refused.
    pub fn set_state(&mut self, mut state: ControllerState<T, M>) -> Result<(), ConfigError> {
        if !state.is_finite() {
            return Err(ConfigError::NonFinite { field: "state" });
        }
        self.cfg.deadzone.bounds.project(&mut state.deadzone);
        self.cfg.friction.project(&mut state.friction);
        state.theta1.project(self.cfg.fwnn1.radius);
        state.theta2.project(self.cfg.fwnn2.radius);
        state.last_voltage = clamp(
            state.last_voltage,
            -self.cfg.v_max_volts,
            self.cfg.v_max_volts,
        );
        self.state = state;
        Ok(())
    }

    /// A summary of the estimates.
    pub fn estimates(&self) -> Estimates<T> {
        let s = &self.state;
        Estimates {
            x1_hat: s.observer.x1_hat,
            x2_hat: s.observer.x2_hat,
            theta1_norm: s.theta1.norm(),
            theta2_norm: s.theta2.norm(),
            deadzone: s.deadzone,
            friction: s.friction,
        }
    }

    /// The virtual control (39) and its partials, for tracking error `w1`,
    /// channel-1 FWNN output `th1xi1` and gradient `th1_grad` (w.r.t. `x1_hat`).
    #[inline]
    pub fn virtual_control(&self, w1: T, y_d_dot: T, th1xi1: T, th1_grad: T) -> VirtualControl<T> {
        let g = &self.cfg.gains;
        let half = c::<T>(0.5);
        let t1 = (g.rho1 * w1 / g.kappa1).tanh();
        let lam1 = -(g.c1 + half) * w1 - th1xi1 - g.rho1 * t1 + y_d_dot;
        let d_dy = -(g.c1 + half) - g.rho1 * g.rho1 / g.kappa1 * (T::one() - t1 * t1);
        VirtualControl {
            lam1,
            d_dy,
            d_dx1_hat: -th1_grad,
            tanh1: t1,
        }
    }

    /// The safe output of a rejected step.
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

    /// One control step at the current sample: measurement `y` (rad) and the
    /// reference. Returns the voltage to hold over the next period.
    ///
    /// If any input is non-finite, or finite inputs produce a non-finite
    /// intermediate, the state is left unchanged and the step returns the
    /// [`FaultOutput`] voltage (by default the last applied one) with
    /// [`Faults::non_finite_input`] or [`Faults::numerical`] set; the next
    /// finite input resumes normally.
    pub fn step(&mut self, y: T, reference: Reference<T>) -> StepOutput<T> {
        let Reference {
            y_d,
            y_d_dot,
            y_d_ddot,
        } = reference;
        if !(y.is_finite() && y_d.is_finite() && y_d_dot.is_finite() && y_d_ddot.is_finite()) {
            return self.rejected(Faults {
                non_finite_input: true,
                ..Faults::default()
            });
        }
        let mut next = self.state;
        if !next.initialized {
            next.observer = StateObserver {
                x1_hat: y,
                x2_hat: T::zero(),
            };
            next.initialized = true;
            next.observer_age = 0;
        }
        let gate = self.cfg.gate;
        let mut resync = false;
        if gate.innovation_limit_rad > T::zero()
            && (y - next.observer.x1_hat).abs() > gate.innovation_limit_rad
        {
            if self.rejections < gate.max_rejections {
                self.rejections = self.rejections.saturating_add(1);
                return self.rejected(Faults {
                    measurement_rejected: true,
                    ..Faults::default()
                });
            }
            next.observer.x1_hat = y;
            next.observer_age = 0;
            resync = true;
        }
        let law = self.evaluate(y, reference, &next);
        if law.finite {
            self.update(&law, &mut next);
        }
        let mut out = law.out;
        if !(law.finite && next.is_finite()) {
            return self.rejected(Faults {
                numerical: true,
                ..Faults::default()
            });
        }
        self.rejections = 0;
        out.faults.observer_resync = resync;
        self.state = next;
        out
    }

    /// Evaluates the law at this sample from the state `st` (nothing is
    /// changed): the output and everything the updates need.
    #[inline]
    fn evaluate(&self, y: T, r: Reference<T>, st: &ControllerState<T, M>) -> Law<T, M> {
        let cfg = &self.cfg;
        let g = &cfg.gains;
        let sw = cfg.switches;
        let dt = cfg.dt_secs;
        let b_hat = cfg.nominal.b_hat;
        let b_u = cfg.nominal.b_u_hat;
        let x1h = st.observer.x1_hat;
        let x2h = st.observer.x2_hat;
        // the FWNNs' position input: x1_hat relative to the operating point
        let x1_rel = x1h - cfg.nominal.q0_rad;

        // Channel-1 FWNN (off by default).
        let (xi1, th1xi1, th1_grad) = if cfg.fwnn1.enabled {
            let (xi, grad) = cfg
                .fwnn1
                .network
                .regressor_with_gradient(&Vector1::new(x1_rel));
            let out = st.theta1.output(&xi);
            let gr = st.theta1.output_gradient(&grad).x;
            (Some(xi), out, gr)
        } else {
            (None, T::zero(), T::zero())
        };
        // Channel-2 FWNN.
        let xi2 = cfg.fwnn2.network.regressor(&Vector2::new(x1_rel, x2h));
        let th2xi2 = if cfg.fwnn2.enabled {
            st.theta2.output(&xi2)
        } else {
            T::zero()
        };
        // Friction estimate at v_hat = x2_hat; h(v_hat) serves force, advance_z and adapt.
        let h_v = if sw.friction_compensation {
            cfg.friction.stribeck.h(x2h)
        } else {
            T::zero()
        };
        let f_hat = if sw.friction_compensation {
            st.friction.force_with_h(h_v, x2h)
        } else {
            T::zero()
        };

        let w1 = y - r.y_d;
        let x1t = y - x1h;
        let vc = self.virtual_control(w1, r.y_d_dot, th1xi1, th1_grad);
        let w2 = x2h - vc.lam1;
        let s = if sw.sliding_mode {
            g.gamma1 * w1 + w2
        } else {
            w2
        };
        // Channel drivers: channel 2 adapts on s (w2 without sliding mode);
        // channel 1 on gamma1 s + w1 (w1 without sliding mode).
        let driver1 = if sw.sliding_mode {
            g.gamma1 * s + w1
        } else {
            w1
        };

        let x1h_dot = x2h + cfg.observer.k1 * x1t + th1xi1;
        // The channel-1 update this step applies (projected onto the ball),
        // and -dlam1/dtheta1 theta1' = xi1^T theta1' with that applied rate:
        // eta1 ||xi1||^2 driver1 inside the ball, (theta1+ - theta1)^T xi1 / T
        // when the projection acts. (While saturated with the freeze on, the
        // update is withheld afterwards; the voltage is clipped then, so the
        // term only decides how far beyond the limit the command lies.)
        let (theta1_next, xi1_theta1_dot) = match &xi1 {
            Some(xi) => {
                let mut next = st.theta1;
                next.add_scaled(xi, dt * cfg.fwnn1.rate * driver1);
                let rate_term = if next.project(cfg.fwnn1.radius) {
                    (next.output(xi) - th1xi1) / dt
                } else {
                    cfg.fwnn1.rate * xi.norm_squared() * driver1
                };
                (next, rate_term)
            }
            None => (st.theta1, T::zero()),
        };
        let omega2 = cfg.observer.k2 * x1t + th2xi2
            - b_hat * f_hat
            - vc.d_dy * (x2h + th1xi1 - r.y_d_dot)
            - r.y_d_ddot
            - vc.d_dx1_hat * x1h_dot
            + xi1_theta1_dot;

        let damping = self.d2 * vc.d_dy * vc.d_dy * w2;
        let (a_sliding, a_rest) = if sw.sliding_mode {
            let half = c::<T>(0.5);
            let switching = if self.phi > T::zero() {
                sat(s / self.phi)
            } else {
                sgn(s)
            };
            let a_sm = -g.gamma1 * (w2 - (g.c1 + half) * w1 - g.rho1 * vc.tanh1)
                - g.rho2 * (g.rho2 * s / g.kappa2).tanh()
                - g.big_k1 * s
                - g.big_k2 * switching;
            (a_sm, -w1 - damping)
        } else {
            (
                T::zero(),
                -w1 - damping - g.c2 * w2 - g.rho2 * (g.rho2 * w2 / g.kappa2).tanh(),
            )
        };
        let a_d = -omega2 + a_sliding + a_rest;
        let v_d = a_d / b_u;

        let v = if sw.deadzone_compensation {
            st.deadzone.inverse(v_d)
        } else {
            v_d
        };
        let v_max = cfg.v_max_volts;
        let v_sat = clamp(v, -v_max, v_max);
        let saturated = v_sat != v;

        let terms = Terms {
            sliding_mode: a_sliding / b_u,
            fwnn: -th2xi2 / b_u,
            friction: b_hat * f_hat / b_u,
            deadzone: v - v_d,
            backstepping: (a_d - a_sliding + th2xi2 - b_hat * f_hat) / b_u,
        };
        let out = StepOutput {
            voltage: v_sat,
            v_desired: v_d,
            v_unsaturated: v,
            terms,
            w1,
            w2,
            s,
            friction_hat: f_hat,
            faults: Faults {
                saturated,
                ..Faults::default()
            },
        };
        Law {
            finite: v.is_finite() && a_d.is_finite() && s.is_finite(),
            out,
            x1t,
            x2h,
            h_v,
            x1h_dot,
            a_d,
            th2xi2,
            xi2,
            theta1_next,
        }
    }

    /// Applies one sample's updates to `st`, all from the quantities the law
    /// was evaluated with, in this order: the FWNN weights, the friction
    /// observer's `z_hat` and its gated laws, the gated deadzone laws, the
    /// state observer, the bookkeeping. Adaptation holds while the voltage
    /// saturates ([`SaturationFreeze`](crate::SaturationFreeze)); the
    /// friction and deadzone laws also wait for a settled observer whose
    /// innovation is inside their gate (MODEL.md section 8).
    #[inline]
    fn update(&self, law: &Law<T, M>, st: &mut ControllerState<T, M>) {
        let cfg = &self.cfg;
        let sw = cfg.switches;
        let dt = cfg.dt_secs;
        let b_u = cfg.nominal.b_u_hat;
        let out = &law.out;
        let (s, v_sat, x1t, x2h) = (out.s, out.voltage, law.x1t, law.x2h);
        let saturated = out.faults.saturated;

        // What the observer's x2_hat channel is driven by (section 8).
        let applied = if sw.deadzone_compensation {
            st.deadzone.model(v_sat)
        } else {
            v_sat
        };
        let drive = match cfg.observer_drive {
            ObserverDrive::AppliedAcceleration => b_u * applied,
            ObserverDrive::DesiredAcceleration => law.a_d,
        };
        let x2h_dot =
            drive + cfg.observer.k2 * x1t + law.th2xi2 - cfg.nominal.b_hat * out.friction_hat;

        let hold_fwnn_friction = saturated && cfg.saturation_freeze.freezes_fwnn_and_friction();
        let hold_deadzone = saturated && cfg.saturation_freeze.freezes_deadzone();
        let settled = st.observer_age >= cfg.gate_settle_samples;
        // 1. FWNN weights (channel 1's projected update was computed with the law)
        if !hold_fwnn_friction {
            st.theta1 = law.theta1_next;
            if cfg.fwnn2.enabled {
                st.theta2.add_scaled(&law.xi2, dt * cfg.fwnn2.rate * s);
                st.theta2.project(cfg.fwnn2.radius);
            }
        }
        // 2. friction: z_hat advances with the estimates of this instant,
        //    before they adapt
        if sw.friction_compensation {
            let mut z = st.friction;
            z.advance_z_with_h(law.h_v, x2h, dt);
            if settled && !hold_fwnn_friction && x1t.abs() < cfg.friction.gate_rad {
                cfg.friction
                    .adapt_with_h(&mut st.friction, law.h_v, x2h, s, dt);
            }
            st.friction.z = z.z;
        }
        // 3. deadzone
        let deadzone_gate_open = match cfg.deadzone.gate_rad {
            Some(gate) => settled && x1t.abs() < gate,
            None => true,
        };
        if sw.deadzone_compensation && !hold_deadzone && deadzone_gate_open {
            cfg.deadzone
                .adapt(&mut st.deadzone, out.v_desired >= T::zero(), v_sat, s, dt);
        }
        // 4. state observer
        st.observer.advance((law.x1h_dot, x2h_dot), dt);
        // 5. bookkeeping
        st.observer_age = st.observer_age.saturating_add(1);
        st.last_voltage = v_sat;
    }
}

#[cfg(test)]
mod tests;
