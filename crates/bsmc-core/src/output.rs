//! What goes into and comes out of one step: the [`Reference`], the
//! [`StepOutput`] with its per-term breakdown ([`Terms`]) and fault flags
//! ([`Faults`]), and the [`Estimates`] summary.

use crate::deadzone::DeadzoneEstimate;
use crate::friction::FrictionEstimate;
use crate::scalar::Real;

/// The reference at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct Reference<T> {
    /// `y_d` (rad).
    pub y_d: T,
    /// `y_d'` (rad/s).
    pub y_d_dot: T,
    /// `y_d''` (rad/s^2).
    pub y_d_ddot: T,
}

/// Each term's share of the voltage, in volts. Before saturation,
/// `backstepping + sliding_mode + fwnn + friction + deadzone = v_unsaturated`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct Terms<T> {
    /// Backstepping part of `V_d` (everything not listed below, incl. the
    /// observer-error and reference terms and `c2 w2` without sliding mode).
    pub backstepping: T,
    /// Sliding-mode terms `-gamma1 (...) - rho2 tanh(rho2 s/kappa2) - K1 s - K2 sat(s/phi)`, over `b_u_hat`.
    pub sliding_mode: T,
    /// Channel-2 FWNN compensation `-theta2^T xi2 / b_u_hat`.
    pub fwnn: T,
    /// Friction compensation `b_hat F_f_hat / b_u_hat`.
    pub friction: T,
    /// Deadzone inverse `V - V_d`.
    pub deadzone: T,
}

/// Fault flags of one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Faults {
    /// The measurement or the reference was NaN or infinite: the step was
    /// rejected, the state left unchanged, the [`FaultOutput`](crate::FaultOutput) voltage returned.
    pub non_finite_input: bool,
    /// Finite inputs produced a non-finite intermediate (for example `1e300`
    /// rad): rejected the same way.
    pub numerical: bool,
    /// The voltage was clipped to `[-V_max, V_max]`.
    pub saturated: bool,
    /// The measurement failed the innovation gate ([`MeasurementGate`](crate::MeasurementGate)):
    /// rejected like a non-finite one.
    pub measurement_rejected: bool,
    /// The observer was re-synchronised to the measurement after
    /// `max_rejections` consecutive rejections (the step itself ran normally).
    pub observer_resync: bool,
    /// The drive reported (through [`StepInput::applied_volts`]) a voltage
    /// other than the one returned last: the observer was corrected to it
    /// and the adaptive laws held this step.
    pub drive_mismatch: bool,
    /// The caller passed the sample's time ([`StepInput::timestamp_secs`])
    /// and the time since the last step is not the configured period
    /// within [`PERIOD_TOLERANCE`] (or time did not advance): the law,
    /// discretized for `dt_secs`, is being run at another rate (a 0.5 ms
    /// design stepped every 2 ms drives itself into a saturated limit
    /// cycle). The step itself ran normally; the flag is for the caller's
    /// supervisor.
    pub timing: bool,
}

/// The relative deviation of the measured period from `dt_secs` above which
/// [`Faults::timing`] is set: 0.25, so a loop with 10 % jitter passes and one
/// that runs late by more than a quarter of a period (a missed sample, a
/// controller stepped at 2x or 4x its period) is flagged.
pub const PERIOD_TOLERANCE: f64 = 0.25;

/// Records the sample's time `now` in `last` and says whether the time
/// since the last one is off the period `dt` by more than
/// [`PERIOD_TOLERANCE`] (a non-finite time, or one that does not advance, is
/// off; it is not recorded when non-finite): [`Faults::timing`] of every
/// controller's step.
#[inline]
pub(crate) fn period_is_off(last: &mut Option<f64>, now: Option<f64>, dt: f64) -> bool {
    let Some(now) = now else {
        return false;
    };
    if !now.is_finite() {
        return true;
    }
    let off = last.is_some_and(|last| {
        // a NaN difference (an infinite span) is off too
        let within = (now - last - dt).abs() <= PERIOD_TOLERANCE * dt;
        !within
    });
    *last = Some(now);
    off
}

/// What a step may be told beyond the measurement and the reference
/// ([`StrictSmc::step_with`](crate::StrictSmc::step_with),
/// [`BacksteppingSmc::step_with`](crate::BacksteppingSmc::step_with)).
/// `Default` is "nothing more": the plain `step`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct StepInput<T> {
    /// The voltage the drive actually applied over the last period (V),
    /// when it can report it: a drive that clips at a lower limit than
    /// `V_max`, adds its own feed-forward or applies the command a period
    /// late. `None`: the controller's own last output was applied.
    pub applied_volts: Option<T>,
    /// A known feed-forward: the part of the last state's derivative `x_n'`
    /// (the link's acceleration, rad/s^2, at `n = 2`) that the caller knows
    /// this period and the nominal model does not have, for example
    /// `-m L g cos(y) / J` from a gravity model, or a payload's known
    /// torque over `J`. The law cancels it (it adds `-known_accel /
    /// b_u_hat` volts to `v_d`, reported in
    /// [`Terms::backstepping`]) and the state observer predicts with it, so
    /// the FWNN and the robust terms are left only the unknown rest: it
    /// protects the start-up (an FWNN starting from zero must otherwise learn
    /// the whole gravity load while the link falls) and the estimates
    /// (nothing known is learnt as FWNN or friction error). 0 (the default)
    /// is the plain law, to the bit.
    pub known_accel: T,
    /// The time of this sample (s, any monotonic clock: the loop's timer,
    /// `CLOCK_MONOTONIC`, a cycle counter scaled to seconds), when the caller
    /// has one. The controller compares the time since the last timestamped
    /// step with its `dt_secs` and sets [`Faults::timing`] when they differ by
    /// more than [`PERIOD_TOLERANCE`]; the first timestamped step (and the
    /// first after `reset`, `warm_start`, `restore` or `import`, which do not
    /// carry the clock) only records it. `None`: no check. Always `f64`,
    /// whatever the controller's scalar: an `f32` clock resolves only
    /// 0.12 ms after 1000 s of uptime, coarser than a 0.5 ms loop's
    /// tolerance (f64 resolves 1 ns for 100 days).
    pub timestamp_secs: Option<f64>,
}

impl<T: Real> Default for StepInput<T> {
    fn default() -> Self {
        Self {
            applied_volts: None,
            known_accel: T::zero(),
            timestamp_secs: None,
        }
    }
}

impl<T: Real> StepInput<T> {
    /// The drive applied `volts` over the last period.
    pub fn applied(volts: T) -> Self {
        Self {
            applied_volts: Some(volts),
            ..Self::default()
        }
    }

    /// A known feed-forward acceleration (see [`StepInput::known_accel`]).
    pub fn known(accel: T) -> Self {
        Self {
            known_accel: accel,
            ..Self::default()
        }
    }

    /// The sample's time, for the period check (see
    /// [`StepInput::timestamp_secs`]).
    pub fn at(timestamp_secs: f64) -> Self {
        Self {
            timestamp_secs: Some(timestamp_secs),
            ..Self::default()
        }
    }

    /// `self` with the sample's time set (builder form:
    /// `StepInput::applied(v).with_timestamp(t)`).
    pub fn with_timestamp(self, timestamp_secs: f64) -> Self {
        Self {
            timestamp_secs: Some(timestamp_secs),
            ..self
        }
    }
}

impl<T: Real> Reference<T> {
    /// A constant set point `y_d` (zero derivatives).
    pub fn constant(y_d: T) -> Self {
        Self {
            y_d,
            y_d_dot: T::zero(),
            y_d_ddot: T::zero(),
        }
    }
}

impl<T: Real> Default for Reference<T> {
    fn default() -> Self {
        Self::constant(T::zero())
    }
}

impl<T: Real> Terms<T> {
    /// All terms zero.
    pub fn zero() -> Self {
        let z = T::zero();
        Self {
            backstepping: z,
            sliding_mode: z,
            fwnn: z,
            friction: z,
            deadzone: z,
        }
    }
}

impl Faults {
    /// `true` if the step was rejected.
    pub fn rejected(&self) -> bool {
        self.non_finite_input || self.numerical || self.measurement_rejected
    }

    /// `true` if any flag is set.
    pub fn any(&self) -> bool {
        self.rejected()
            || self.saturated
            || self.observer_resync
            || self.drive_mismatch
            || self.timing
    }
}

/// What one [`BacksteppingSmc::step`](crate::BacksteppingSmc::step) returns.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct StepOutput<T> {
    /// The drive voltage to apply, in `[-V_max, V_max]` (V). Always finite.
    pub voltage: T,
    /// Desired deadzone output `V_d = a_d / b_u_hat` (V).
    pub v_desired: T,
    /// The voltage before saturation (V).
    pub v_unsaturated: T,
    /// Per-term breakdown (V).
    pub terms: Terms<T>,
    /// Tracking error `w1 = y - y_d` (rad).
    pub w1: T,
    /// Second error surface `w2 = x2_hat - lam1` (rad/s), at every order
    /// (an order-`n` controller's others: `StrictSmc::errors`).
    pub w2: T,
    /// Sliding surface `s = gamma1 w1 + w2` (equals `w2` without sliding
    /// mode); at order `n`, `s = gamma_1 w_1 + .. + gamma_(n-1) w_(n-1) + w_n`.
    pub s: T,
    /// Friction estimate `F_f_hat` used in this step (Nm).
    pub friction_hat: T,
    /// Fault flags.
    pub faults: Faults,
}

/// A summary of the estimates, for logs and displays.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct Estimates<T> {
    /// `x1_hat` (rad).
    pub x1_hat: T,
    /// `x2_hat` (rad/s).
    pub x2_hat: T,
    /// `||theta1||`.
    pub theta1_norm: T,
    /// `||theta2||`.
    pub theta2_norm: T,
    /// Deadzone estimates.
    pub deadzone: DeadzoneEstimate<T>,
    /// Friction estimates.
    pub friction: FrictionEstimate<T>,
}
