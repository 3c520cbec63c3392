//! The baselines a control engineer runs today, with the step contract of
//! the presets (issue #31): [`Pid`] (PID on the measured angle with a
//! filtered derivative, anti-windup and reference feed-forward through the
//! nominal input gain) and [`Ladrc`] (linear ADRC of the plant's order, Gao
//! 2003: an extended-state observer with every pole at `-omega_o`, the law
//! with every pole at `-omega_c`, discretized exactly).
//!
//! Both are `no_std`, heap-free and `f32`/`f64`, and share what a step
//! promises ([`StepOutput`]): a finite voltage in `[-V_max, V_max]`, a
//! non-finite measurement or reference rejected with the state left as it
//! was and the [`FaultOutput`] voltage returned, the drive's applied voltage
//! ([`StepInput::applied_volts`]) used as the input that was applied, and
//! the period check ([`Faults::timing`]). The output's fields read as for
//! the presets: `w1 = y - y_d`; `w2` the velocity error (PID: the filtered
//! measured velocity; LADRC: the observer's); `s = w2`; the per-term
//! breakdown puts the feedback and the reference feed-forward in
//! `terms.backstepping` and the part that cancels the unknown load (PID's
//! integral, LADRC's `-z_(n+1)/b0`) in `terms.fwnn`; the others are 0.

mod ladrc;
mod pid;

pub use ladrc::{Ladrc, LadrcConfig, MAX_ORDER as LADRC_MAX_ORDER};
pub use pid::{Pid, PidConfig};

/// The most states a [`LinearLaw`] has: LADRC's `N + 1` at its largest order.
pub const LINEAR_LAW_MAX_STATES: usize = LADRC_MAX_ORDER + 1;

/// A baseline's law as a linear map, unsaturated, around a constant zero
/// reference: its state `sigma` (the first `dim` entries) and the
/// measurement `y` give the voltage and the next state,
///
/// ```text
/// u_k         = C sigma_k + D y_k
/// sigma_(k+1) = A sigma_k + B y_k
/// ```
///
/// exactly what its `step` computes there once it has taken its first
/// step ([`Pid::linear_law`], [`Ladrc::linear_law`]; unit tests replay
/// `step` through it). With a sampled plant it closes the loop whose
/// spectral radius `bsmc analyze -p pid|ladrc` reports. In `f64`, whatever
/// the controller's `T`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearLaw {
    /// The state's dimension (PID 3: filtered velocity, integral, last
    /// reading; LADRC `N + 1`: the ESO's estimates, in its scaled coordinates).
    pub dim: usize,
    /// `A` (rows and columns beyond `dim` are 0).
    pub a: [[f64; LINEAR_LAW_MAX_STATES]; LINEAR_LAW_MAX_STATES],
    /// `B`.
    pub b: [f64; LINEAR_LAW_MAX_STATES],
    /// `C`.
    pub c: [f64; LINEAR_LAW_MAX_STATES],
    /// `D`.
    pub d: f64,
}

impl LinearLaw {
    /// One step of the map: the voltage, `sigma` advanced in place.
    pub fn step(&self, sigma: &mut [f64; LINEAR_LAW_MAX_STATES], y: f64) -> f64 {
        let n = self.dim.min(LINEAR_LAW_MAX_STATES);
        let u = self
            .c
            .iter()
            .zip(sigma.iter())
            .take(n)
            .map(|(c, x)| c * x)
            .sum::<f64>()
            + self.d * y;
        let mut next = [0.0; LINEAR_LAW_MAX_STATES];
        for ((row, b), out) in self.a.iter().zip(&self.b).zip(next.iter_mut()).take(n) {
            *out = row
                .iter()
                .zip(sigma.iter())
                .take(n)
                .map(|(a, x)| a * x)
                .sum::<f64>()
                + b * y;
        }
        *sigma = next;
        u
    }
}

use crate::config::FaultOutput;
use crate::output::{Faults, StepInput, StepOutput, Terms};
use crate::strict::ReferenceN;
use crate::Real;

/// What both baselines keep between steps for the step contract.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Contract<T> {
    /// The voltage returned last (0 before the first step).
    last_voltage: T,
    /// The time of the last timestamped step.
    last_timestamp: Option<f64>,
}

impl<T: Real> Contract<T> {
    fn new() -> Self {
        Self {
            last_voltage: T::zero(),
            last_timestamp: None,
        }
    }

    /// The start of a step: the period check ([`Faults::timing`]), the
    /// voltage applied over the last period (the drive's report when it
    /// gives a finite one, clipped to the limit it could not exceed, else
    /// the voltage returned last; [`Faults::drive_mismatch`] when they
    /// differ), and the input check: `Err` with the rejected step's output
    /// when the measurement, the reference (every derivative, used or not)
    /// or `known_accel` is not finite.
    // inlined, so that a step without a timestamp (`StepInput::default`)
    // carries no f64 period check: the f32 build links no software double
    #[inline]
    fn begin<const N: usize>(
        &mut self,
        y: T,
        reference: &ReferenceN<T, N>,
        input: &StepInput<T>,
        (dt, v_max, on_fault): (T, T, FaultOutput),
    ) -> Result<(T, Faults), StepOutput<T>> {
        let dt: f64 = dt.to_subset().unwrap_or(f64::NAN);
        let timing =
            crate::output::period_is_off(&mut self.last_timestamp, input.timestamp_secs, dt);
        let (applied, mismatch) = match input.applied_volts {
            Some(v) if v.is_finite() => {
                let v = v.clamp(-v_max, v_max);
                (v, v != self.last_voltage)
            }
            _ => (self.last_voltage, false),
        };
        let mut faults = Faults {
            timing,
            drive_mismatch: mismatch,
            ..Faults::default()
        };
        let finite = all_finite(&[y, reference.y_d, input.known_accel])
            && all_finite(&reference.derivatives);
        if !finite {
            faults.non_finite_input = true;
            return Err(self.rejected(y, reference.y_d, on_fault, faults));
        }
        Ok((applied, faults))
    }

    /// The output of a rejected step: the state is left as it was.
    fn rejected(&mut self, y: T, y_d: T, on_fault: FaultOutput, faults: Faults) -> StepOutput<T> {
        let voltage = match on_fault {
            FaultOutput::HoldLast => self.last_voltage,
            FaultOutput::Zero => T::zero(),
        };
        self.last_voltage = voltage;
        let w1 = y - y_d;
        let finite = |x: T| if x.is_finite() { x } else { T::zero() };
        StepOutput {
            voltage,
            v_desired: voltage,
            v_unsaturated: voltage,
            terms: Terms {
                backstepping: voltage,
                sliding_mode: T::zero(),
                fwnn: T::zero(),
                friction: T::zero(),
                deadzone: T::zero(),
            },
            w1: finite(w1),
            w2: T::zero(),
            s: T::zero(),
            friction_hat: T::zero(),
            faults,
        }
    }

    /// The output of a step whose unsaturated voltage is `feedback + load`:
    /// saturated to `v_max`, recorded as the last voltage; `None` (nothing
    /// recorded) when it is not finite.
    fn output(
        &mut self,
        feedback: T,
        load: T,
        v_max: T,
        w1: T,
        w2: T,
        mut faults: Faults,
    ) -> Option<StepOutput<T>> {
        let v = feedback + load;
        if !all_finite(&[v, feedback, load, w1, w2]) {
            return None;
        }
        let voltage = v.clamp(-v_max, v_max);
        faults.saturated = voltage != v;
        self.last_voltage = voltage;
        Some(StepOutput {
            voltage,
            v_desired: v,
            v_unsaturated: v,
            terms: Terms {
                backstepping: feedback,
                sliding_mode: T::zero(),
                fwnn: load,
                friction: T::zero(),
                deadzone: T::zero(),
            },
            w1,
            w2,
            s: w2,
            friction_hat: T::zero(),
            faults,
        })
    }
}

/// `true` when every value is finite.
fn all_finite<T: Real>(values: &[T]) -> bool {
    values.iter().all(|v| v.is_finite())
}
