//! PID on the measured angle with a filtered derivative, clamping
//! anti-windup and reference feed-forward through the nominal input gain.
//!
//! The discrete law, at sample `k` (period `T`, error `e_k = y_d,k - y_k`):
//!
//! ```text
//! v_k  = a v_(k-1) + (1 - a) (y_k - y_(k-1)) / T,   a = tau / (tau + T)
//! I_k  = I_(k-1) + ki T e_k      (held when it would push a saturated
//!                                 output further, and kept in [-V_max, V_max])
//! u_k  = kp e_k + kd (y_d,k' - v_k) + I_k + y_d,k^(n) / b0
//! ```
//!
//! `v` is the measured velocity through a first-order filter of time
//! constant `tau` (backward difference, so the derivative acts on the
//! measurement and a reference step gives no kick; `y_d'` enters as its own
//! term). The first step only primes `y_(k-1)` (`v_0 = 0`). The
//! feed-forward is the nominal model's inverse, `y^(n) = b0 u`: `b0` is the
//! chain's input gain (the link: `b_u_hat = K_u / J`).

use super::{Contract, LinearLaw, LINEAR_LAW_MAX_STATES};
use crate::config::FaultOutput;
use crate::error::{check, ConfigError};
use crate::output::{StepInput, StepOutput};
use crate::strict::ReferenceN;
use crate::Real;

/// The configuration of a [`Pid`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct PidConfig<T> {
    /// Sample period `T` (s).
    pub dt_secs: T,
    /// Voltage limit `V_max` (V).
    pub v_max_volts: T,
    /// Proportional gain `kp >= 0` (V/rad).
    pub kp: T,
    /// Integral gain `ki >= 0` (V/(rad s)).
    pub ki: T,
    /// Derivative gain `kd >= 0` (V s/rad).
    pub kd: T,
    /// Time constant `tau >= 0` of the derivative's filter (s); 0 is the
    /// plain backward difference.
    pub derivative_filter_secs: T,
    /// Nominal input gain `b0 > 0` of the chain, `y^(n) = b0 u`
    /// ((rad/s^n)/V), for the feed-forward `y_d^(n) / b0`; `None`: no
    /// feed-forward.
    pub feed_forward_gain: Option<T>,
    /// The voltage of a rejected step.
    pub fault_output: FaultOutput,
}

impl<T: Real> PidConfig<T> {
    /// The bandwidth rule for the nominal double integrator `y'' = b0 u`:
    /// every closed-loop pole at `-omega` (rad/s), `(s + omega)^3 = s^3 +
    /// b0 kd s^2 + b0 kp s + b0 ki`, so `kp = 3 omega^2 / b0`, `ki = omega^3
    /// / b0`, `kd = 3 omega / b0`; the derivative filtered at ten times the
    /// bandwidth (`tau = 0.1 / omega`) and the feed-forward through `b0`.
    /// A starting point for tuning (`bsmc tune`), as `omega_c` is for ADRC.
    pub fn for_bandwidth(dt_secs: T, v_max_volts: T, b0: T, omega: T) -> Self {
        let three = T::one() + T::one() + T::one();
        let ten = three * three + T::one();
        Self {
            dt_secs,
            v_max_volts,
            kp: three * omega * omega / b0,
            ki: omega * omega * omega / b0,
            kd: three * omega / b0,
            derivative_filter_secs: T::one() / (ten * omega),
            feed_forward_gain: Some(b0),
            fault_output: FaultOutput::HoldLast,
        }
    }

    /// Checks every field, naming the first that is wrong.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.dt_secs, "dt_secs")?;
        check::positive(self.v_max_volts, "v_max_volts")?;
        check::non_negative(self.kp, "kp")?;
        check::non_negative(self.ki, "ki")?;
        check::non_negative(self.kd, "kd")?;
        check::non_negative(self.derivative_filter_secs, "derivative_filter_secs")?;
        if let Some(b0) = self.feed_forward_gain {
            check::positive(b0, "feed_forward_gain")?;
        }
        Ok(())
    }
}

/// PID of a plant of order `N` (the reference carries `y_d` and its first
/// `N` derivatives; the feed-forward takes the `N`-th): see the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pid<T, const N: usize> {
    cfg: PidConfig<T>,
    /// `a = tau / (tau + T)`.
    filter: T,
    /// The last measurement (`None` before the first step).
    y_prev: Option<T>,
    /// The filtered measured velocity `v`.
    velocity: T,
    /// The integral `I`.
    integral: T,
    contract: Contract<T>,
}

impl<T: Real, const N: usize> Pid<T, N> {
    /// A PID with the validated `cfg` (`N >= 1`).
    pub fn new(cfg: PidConfig<T>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        if N == 0 {
            return Err(ConfigError::OutOfRange { field: "order" });
        }
        let tau = cfg.derivative_filter_secs;
        Ok(Self {
            filter: tau / (tau + cfg.dt_secs),
            cfg,
            y_prev: None,
            velocity: T::zero(),
            integral: T::zero(),
            contract: Contract::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PidConfig<T> {
        &self.cfg
    }

    /// The integral term `I` (V).
    pub fn integral(&self) -> T {
        self.integral
    }

    /// The filtered measured velocity `v` (rad/s).
    pub fn velocity(&self) -> T {
        self.velocity
    }

    /// The law as a linear map ([`LinearLaw`]) on the state `(v, I,
    /// y_prev)`: with `e = -y`, `v' = a v + (1 - a)(y - y_prev)/T`,
    /// `I' = I + ki T e` and `u = kp e - kd v' + I'` (the feed-forward is 0
    /// at a constant reference).
    pub fn linear_law(&self) -> LinearLaw
    where
        T: Into<f64>,
    {
        let c = &self.cfg;
        let (a, dt): (f64, f64) = (self.filter.into(), c.dt_secs.into());
        let (kp, ki, kd): (f64, f64, f64) = (c.kp.into(), c.ki.into(), c.kd.into());
        let slope = (1.0 - a) / dt;
        let mut law = LinearLaw {
            dim: 3,
            a: [[0.0; LINEAR_LAW_MAX_STATES]; LINEAR_LAW_MAX_STATES],
            b: [0.0; LINEAR_LAW_MAX_STATES],
            c: [0.0; LINEAR_LAW_MAX_STATES],
            d: -kp - kd * slope - ki * dt,
        };
        law.a[0][0] = a;
        law.a[0][2] = -slope;
        law.a[1][1] = 1.0;
        law.b[..3].copy_from_slice(&[slope, -ki * dt, 1.0]);
        law.c[..3].copy_from_slice(&[-kd * a, 1.0, kd * slope]);
        law
    }

    /// The state of [`Pid::linear_law`]: `(v, I, y_prev)` (`y_prev` 0
    /// before the first step).
    pub fn linear_state(&self) -> [f64; LINEAR_LAW_MAX_STATES]
    where
        T: Into<f64>,
    {
        let mut s = [0.0; LINEAR_LAW_MAX_STATES];
        s[0] = self.velocity.into();
        s[1] = self.integral.into();
        s[2] = self.y_prev.map_or(0.0, Into::into);
        s
    }

    /// Back to the state before the first step.
    pub fn reset(&mut self) {
        *self = Self {
            cfg: self.cfg,
            filter: self.filter,
            y_prev: None,
            velocity: T::zero(),
            integral: T::zero(),
            contract: Contract::new(),
        };
    }

    /// One step at the measurement `y` (rad).
    pub fn step(&mut self, y: T, reference: ReferenceN<T, N>) -> StepOutput<T> {
        self.step_with(y, reference, StepInput::default())
    }

    /// [`Pid::step`] with what the caller knows beyond the measurement: the
    /// voltage the drive applied (a drive that clipped below the command
    /// holds the integral as saturation does, [`Faults::drive_mismatch`](crate::Faults::drive_mismatch))
    /// and the sample's time ([`Faults::timing`](crate::Faults::timing)). `known_accel` is added
    /// to the feed-forward (`-known_accel / b0`) when there is one.
    pub fn step_with(
        &mut self,
        y: T,
        reference: ReferenceN<T, N>,
        input: StepInput<T>,
    ) -> StepOutput<T> {
        let c = &self.cfg;
        let (applied, mut faults) = match self.contract.begin(
            y,
            &reference,
            &input,
            (c.dt_secs, c.v_max_volts, c.fault_output),
        ) {
            Ok(started) => started,
            Err(rejected) => return rejected,
        };
        let y_dot_d = reference.derivatives.first().copied().unwrap_or(T::zero());
        let top = reference.derivatives.last().copied().unwrap_or(T::zero());
        let e = reference.y_d - y;
        let velocity = match self.y_prev {
            Some(prev) => {
                self.filter * self.velocity + (T::one() - self.filter) * (y - prev) / c.dt_secs
            }
            None => T::zero(),
        };
        let feed_forward = c
            .feed_forward_gain
            .map_or(T::zero(), |b0| (top - input.known_accel) / b0);
        let feedback = c.kp * e + c.kd * (y_dot_d - velocity) + feed_forward;
        // clamping anti-windup: the integral moves unless the output it would
        // give is saturated in the direction the error pushes it, or the
        // drive applied less than commanded in that direction; and it never
        // leaves the range the drive can apply
        let v_max = c.v_max_volts;
        let candidate = (self.integral + c.ki * c.dt_secs * e).clamp(-v_max, v_max);
        let pushes = |excess: T| excess * e > T::zero();
        let unsat = feedback + candidate;
        let saturated_further =
            (unsat > v_max && pushes(unsat - v_max)) || (unsat < -v_max && pushes(unsat + v_max));
        let drive_blocked = faults.drive_mismatch && pushes(self.contract.last_voltage - applied);
        let integral = if saturated_further || drive_blocked {
            self.integral
        } else {
            candidate
        };
        let out = if velocity.is_finite() {
            self.contract
                .output(feedback, integral, v_max, -e, velocity - y_dot_d, faults)
        } else {
            None
        };
        let Some(out) = out else {
            faults.numerical = true;
            return self
                .contract
                .rejected(y, reference.y_d, self.cfg.fault_output, faults);
        };
        self.y_prev = Some(y);
        self.velocity = velocity;
        self.integral = integral;
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn cfg() -> PidConfig<f64> {
        PidConfig {
            dt_secs: 0.002,
            v_max_volts: 12.0,
            kp: 40.0,
            ki: 100.0,
            kd: 2.0,
            derivative_filter_secs: 0.004,
            feed_forward_gain: Some(20.0),
            fault_output: FaultOutput::HoldLast,
        }
    }

    fn r(y_d: f64, v: f64, a: f64) -> ReferenceN<f64, 2> {
        ReferenceN {
            y_d,
            derivatives: [v, a],
        }
    }

    #[test]
    fn the_law_is_its_difference_equation() {
        let c = cfg();
        let mut pid = Pid::<f64, 2>::new(c).unwrap();
        let (t, tau) = (c.dt_secs, c.derivative_filter_secs);
        let a = tau / (tau + t);
        let (mut v, mut i, mut prev) = (0.0, 0.0, None::<f64>);
        for k in 0..400 {
            let time = k as f64 * t;
            let (y_d, yd1, yd2) = (0.05 * time.sin(), 0.05 * time.cos(), -0.05 * time.sin());
            let y = 0.04 * (1.3 * time).sin() + 1e-3 * (k % 7) as f64;
            let out = pid.step(y, r(y_d, yd1, yd2));
            v = match prev {
                Some(p) => a * v + (1.0 - a) * (y - p) / t,
                None => 0.0,
            };
            prev = Some(y);
            let e = y_d - y;
            i += c.ki * t * e;
            let u = c.kp * e + c.kd * (yd1 - v) + i + yd2 / 20.0;
            assert!(!out.faults.saturated, "{k}: {u}");
            assert!((out.voltage - u).abs() <= 1e-12 * u.abs().max(1.0), "{k}");
            assert!(
                (out.terms.fwnn - i).abs() <= 1e-12,
                "{k}: the integral term"
            );
            assert!((out.w1 + e).abs() < 1e-15);
        }
    }

    #[test]
    fn anti_windup_bounds_the_integral_under_a_blocked_actuator() {
        let mut pid = Pid::<f64, 2>::new(cfg()).unwrap();
        // the link does not move: 0.5 rad short of the reference, for 20 s
        for _ in 0..10_000 {
            let out = pid.step(0.0, r(0.5, 0.0, 0.0));
            assert_eq!(out.voltage, 12.0);
            assert!(pid.integral().abs() <= 12.0);
        }
        // the integral held where the saturation began, not 20 s of error
        assert!(pid.integral() < 12.0 && pid.integral() >= 0.0);
        // the error reverses: the output leaves the limit at once
        let out = pid.step(0.6, r(0.5, 0.0, 0.0));
        assert!(out.voltage < 12.0, "wound up: {}", out.voltage);
        // a drive that clips at 6 V holds the integral as well
        let mut pid = Pid::<f64, 2>::new(PidConfig {
            kp: 1.0,
            kd: 0.0,
            ..cfg()
        })
        .unwrap();
        let mut last = 0.0;
        for _ in 0..5000 {
            let out = pid.step_with(
                0.0,
                r(0.5, 0.0, 0.0),
                StepInput {
                    applied_volts: Some(f64::min(last, 6.0)),
                    ..StepInput::default()
                },
            );
            last = out.voltage;
        }
        // it stopped once the command passed 6 V: 6 - kp e, plus one step
        assert!(pid.integral() < 5.5 + 0.2, "{}", pid.integral());
    }

    #[test]
    fn a_non_finite_input_is_rejected_and_the_state_kept() {
        let mut pid = Pid::<f64, 2>::new(cfg()).unwrap();
        for k in 0..50 {
            pid.step(0.001 * k as f64, r(0.1, 0.0, 0.0));
        }
        let before = pid;
        for bad in [f64::NAN, f64::INFINITY] {
            let out = pid.step(bad, r(0.1, 0.0, 0.0));
            assert!(out.faults.non_finite_input && out.voltage.is_finite());
            assert_eq!(out.voltage, before.contract.last_voltage, "held");
            assert_eq!(pid.integral, before.integral);
            let out = pid.step(0.0, r(bad, 0.0, 0.0));
            assert!(out.faults.non_finite_input);
        }
        let mut zero = Pid::<f64, 2>::new(PidConfig {
            fault_output: FaultOutput::Zero,
            ..cfg()
        })
        .unwrap();
        zero.step(0.0, r(0.1, 0.0, 0.0));
        assert_eq!(zero.step(f64::NAN, r(0.1, 0.0, 0.0)).voltage, 0.0);
        // huge finite values: finite, saturated output
        let out = pid.step(1e300, r(-1e300, 1e300, 1e300));
        assert!(out.voltage.is_finite() && out.voltage.abs() <= 12.0);
    }

    #[test]
    fn the_bandwidth_rule_places_the_nominal_poles() {
        let (b0, w) = (7.0_f64, 20.0_f64);
        let c = PidConfig::for_bandwidth(0.002, 12.0, b0, w);
        // (s + w)^3 against s^3 + b0 kd s^2 + b0 kp s + b0 ki
        assert!((b0 * c.kd - 3.0 * w).abs() < 1e-12);
        assert!((b0 * c.kp - 3.0 * w * w).abs() < 1e-9);
        assert!((b0 * c.ki - w * w * w).abs() < 1e-9);
        assert!(Pid::<f64, 2>::new(c).is_ok());
    }

    #[test]
    fn bad_gains_are_named() {
        for (c, field) in [
            (PidConfig { kp: -1.0, ..cfg() }, "kp"),
            (
                PidConfig {
                    ki: f64::NAN,
                    ..cfg()
                },
                "ki",
            ),
            (
                PidConfig {
                    dt_secs: 0.0,
                    ..cfg()
                },
                "dt_secs",
            ),
            (
                PidConfig {
                    feed_forward_gain: Some(0.0),
                    ..cfg()
                },
                "feed_forward_gain",
            ),
        ] {
            assert_eq!(Pid::<f64, 2>::new(c).unwrap_err().field(), field);
        }
        assert!(Pid::<f64, 0>::new(cfg()).is_err());
    }
}
