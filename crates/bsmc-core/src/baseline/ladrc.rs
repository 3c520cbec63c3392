//! Linear ADRC of order `N` (Gao 2003): an extended-state observer (ESO) of
//! order `N + 1` with every pole at `-omega_o`, the law with every pole at
//! `-omega_c`, the input gain `b0` from the nominal model.
//!
//! The model the ESO holds is the chain `x_1' = x_2, ..., x_N' = x_(N+1) +
//! b0 u, x_(N+1)' = 0`: `x_1 .. x_N` the angle and its derivatives, `x_(N+1)`
//! the "total disturbance" (everything of `y^(N)` that is not `b0 u`:
//! gravity, friction, the model's error). It is discretized exactly for a
//! voltage held over the period (`Phi = exp(A T)`, `Gamma = int_0^T exp(A s)
//! ds B`), in the current-estimator form:
//!
//! ```text
//! z-_k = Phi z_(k-1) + Gamma u_(k-1)           (u: the voltage applied)
//! z_k  = z-_k + L (y_k - z-_(k,1))
//! u_k  = (sum_i k_i (y_d^(i-1) - z_(k,i)) + y_d^(N) - z_(k,N+1)) / b0
//! ```
//!
//! with `L` placing every eigenvalue of the estimation error's matrix
//! `(I - L C) Phi` at `exp(-omega_o T)` (Ackermann's formula, in the
//! coordinates `z_i T^(i-1)` where the matrices do not depend on `T`, so the
//! design stays well conditioned at fast rates), and `k_i` the coefficients
//! of `(s + omega_c)^N`. The ESO runs on the applied voltage (the saturated
//! one, or the drive's report): that is ADRC's anti-windup. The first step
//! starts the ESO at the measurement, every derivative and the disturbance
//! at 0.
// Every index is below `N + 1 <= MAX_STATES` (`new` refuses `N > 8`; the
// fields are private, so no `Ladrc` of another `N` exists).
#![allow(clippy::indexing_slicing, clippy::needless_range_loop)]

use super::{all_finite, Contract, LinearLaw, LINEAR_LAW_MAX_STATES};
use crate::config::FaultOutput;
use crate::error::{check, ConfigError};
use crate::output::{StepInput, StepOutput};
use crate::strict::ReferenceN;
use crate::Real;

/// The largest order a [`Ladrc`] takes (the ESO then has 9 states).
pub const MAX_ORDER: usize = 8;
const MAX_STATES: usize = MAX_ORDER + 1;

mod eso_gains;

/// The configuration of a [`Ladrc`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct LadrcConfig<T> {
    /// Sample period `T` (s).
    pub dt_secs: T,
    /// Voltage limit `V_max` (V).
    pub v_max_volts: T,
    /// Controller bandwidth `omega_c > 0` (rad/s): every pole of the law.
    pub omega_c: T,
    /// Observer bandwidth `omega_o > 0` (rad/s): every pole of the ESO
    /// (commonly 3 to 10 times `omega_c`).
    pub omega_o: T,
    /// Input gain `b0 > 0` of the chain, `y^(N) = .. + b0 u` ((rad/s^N)/V):
    /// the nominal model's (the link: `b_u_hat = K_u / J`).
    pub b0: T,
    /// The voltage of a rejected step.
    pub fault_output: FaultOutput,
}

impl<T: Real> LadrcConfig<T> {
    /// Gao's rule: the controller bandwidth `omega_c` (rad/s) and the
    /// observer five times faster (the usual range is 3 to 10), with the
    /// nominal input gain `b0`. A starting point for tuning.
    pub fn for_bandwidth(dt_secs: T, v_max_volts: T, b0: T, omega_c: T) -> Self {
        let five = T::one() + T::one() + T::one() + T::one() + T::one();
        Self {
            dt_secs,
            v_max_volts,
            omega_c,
            omega_o: five * omega_c,
            b0,
            fault_output: FaultOutput::HoldLast,
        }
    }

    /// Checks every field, naming the first that is wrong.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.dt_secs, "dt_secs")?;
        check::positive(self.v_max_volts, "v_max_volts")?;
        check::positive(self.omega_c, "omega_c")?;
        check::positive(self.omega_o, "omega_o")?;
        check::positive(self.b0, "b0")?;
        Ok(())
    }
}

/// Linear ADRC of a plant of order `N` (`1 <= N <= 8`): see the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ladrc<T, const N: usize> {
    cfg: LadrcConfig<T>,
    /// `Phi` in scaled coordinates (`Phi~_ij = 1/(j-i)!`, `j >= i`).
    phi: [[T; MAX_STATES]; MAX_STATES],
    /// `Gamma` in scaled coordinates, per volt.
    gamma: [T; MAX_STATES],
    /// `L` in scaled coordinates.
    gain: [T; MAX_STATES],
    /// `k_i`, the law's gains.
    law: [T; MAX_ORDER],
    /// `T^(i-1)`: scaled `z~_i = z_i T^(i-1)`.
    scale: [T; MAX_STATES],
    /// The ESO's estimate `z~` after the last correction (`None` before
    /// the first step).
    z: Option<[T; MAX_STATES]>,
    /// The `known_accel` of the last step: it acted over the period the
    /// ESO predicts across, alongside the applied voltage.
    known: T,
    contract: Contract<T>,
}

/// `n!` (`n <= 8`).
fn factorial(n: usize) -> u32 {
    (1..=n as u32).product()
}

/// `binom(n, k)` (`k <= n <= 8`).
fn binomial(n: usize, k: usize) -> u32 {
    factorial(n) / (factorial(k) * factorial(n - k))
}

/// `k` as a `T`, by doubling (exact below 2^24 in `f32`; no conversion
/// through `f64`).
fn integer<T: Real>(mut k: u32) -> T {
    let (mut sum, mut bit) = (T::zero(), T::one());
    while k > 0 {
        if k & 1 == 1 {
            sum += bit;
        }
        bit += bit;
        k >>= 1;
    }
    sum
}

/// `x^k`.
fn power<T: Real>(x: T, k: usize) -> T {
    (0..k).fold(T::one(), |p, _| p * x)
}

impl<T: Real, const N: usize> Ladrc<T, N> {
    /// A linear ADRC with the validated `cfg` (`1 <= N <= 8`); the gains
    /// are designed here, once (in `f64`, whatever `T`).
    pub fn new(cfg: LadrcConfig<T>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        if N == 0 || N > MAX_ORDER {
            return Err(ConfigError::OutOfRange { field: "order" });
        }
        // all in T: no double precision (software on a Cortex-M4F), and the
        // gains in closed form, (1 - beta)^(i+1) times a polynomial with
        // non-negative coefficients, so an f32 design loses nothing to
        // cancellation however slow the observer
        let (dt, b0) = (cfg.dt_secs, cfg.b0);
        let beta = nalgebra::ComplexField::exp(-(cfg.omega_o * dt));
        let d = N + 1;
        let mut out = Self {
            cfg,
            phi: [[T::zero(); MAX_STATES]; MAX_STATES],
            gamma: [T::zero(); MAX_STATES],
            gain: [T::zero(); MAX_STATES],
            law: [T::zero(); MAX_ORDER],
            scale: [T::zero(); MAX_STATES],
            z: None,
            known: T::zero(),
            contract: Contract::new(),
        };
        let dt_n = power(dt, N);
        for i in 0..d {
            for j in i..d {
                out.phi[i][j] = T::one() / integer(factorial(j - i));
            }
            let (den, coefficients) = eso_gains::ESO_GAINS[N - 1][i];
            let r = coefficients
                .iter()
                .rev()
                .fold(T::zero(), |acc, &k| acc * beta + integer(k));
            out.gain[i] = power(T::one() - beta, i + 1) * r / integer(den);
            out.scale[i] = power(dt, i);
            // the input enters x_N' = .. + b0 u: scaled, T^N b0 / (N - i)!
            if i < N {
                out.gamma[i] = dt_n * b0 / integer(factorial(N - i));
            }
        }
        for (i, k) in out.law.iter_mut().enumerate().take(N) {
            *k = integer::<T>(binomial(N, i)) * power(cfg.omega_c, N - i);
        }
        let all = out.phi.iter().flatten().chain(&out.gain).chain(&out.gamma);
        if !all.chain(&out.law).chain(&out.scale).all(|v| v.is_finite()) {
            return Err(ConfigError::OutOfRange { field: "omega_o" });
        }
        Ok(out)
    }

    /// The configuration.
    pub fn config(&self) -> &LadrcConfig<T> {
        &self.cfg
    }

    /// The ESO's estimates `z_1 .. z_(N+1)` after the last step: the angle,
    /// its first `N - 1` derivatives and the total disturbance (zeros before
    /// the first step; entries beyond `N + 1` are 0).
    pub fn estimates(&self) -> [T; MAX_STATES] {
        let mut z = [T::zero(); MAX_STATES];
        if let Some(scaled) = &self.z {
            for i in 0..=N {
                z[i] = scaled[i] / self.scale[i];
            }
        }
        z
    }

    /// The law as a linear map ([`LinearLaw`]) on the ESO's scaled
    /// estimates `z~` after the last correction: with `F z~` the voltage
    /// (`-(sum_i k_i z~_i / T^(i-1) + z~_(N+1) / T^N) / b0` at a zero
    /// reference), the prediction `M = Phi + Gamma F` with the voltage last
    /// applied, then the correction, `A = (I - L e_1') M`, `B = L`, `C = F
    /// A`, `D = F L`.
    pub fn linear_law(&self) -> LinearLaw
    where
        T: Into<f64>,
    {
        let d = N + 1;
        let b0: f64 = self.cfg.b0.into();
        let mut f = [0.0; LINEAR_LAW_MAX_STATES];
        for i in 0..N {
            let (k, s): (f64, f64) = (self.law[i].into(), self.scale[i].into());
            f[i] = -k / (s * b0);
        }
        f[N] = -1.0 / (Into::<f64>::into(self.scale[N]) * b0);
        let mut m = [[0.0; LINEAR_LAW_MAX_STATES]; LINEAR_LAW_MAX_STATES];
        for i in 0..d {
            for j in 0..d {
                m[i][j] =
                    Into::<f64>::into(self.phi[i][j]) + Into::<f64>::into(self.gamma[i]) * f[j];
            }
        }
        let gain: [f64; LINEAR_LAW_MAX_STATES] = core::array::from_fn(|i| self.gain[i].into());
        let mut law = LinearLaw {
            dim: d,
            a: [[0.0; LINEAR_LAW_MAX_STATES]; LINEAR_LAW_MAX_STATES],
            b: [0.0; LINEAR_LAW_MAX_STATES],
            c: [0.0; LINEAR_LAW_MAX_STATES],
            d: (0..d).map(|i| f[i] * gain[i]).sum(),
        };
        for i in 0..d {
            for j in 0..d {
                law.a[i][j] = m[i][j] - gain[i] * m[0][j];
            }
            law.b[i] = gain[i];
        }
        for j in 0..d {
            law.c[j] = (0..d).map(|i| f[i] * law.a[i][j]).sum();
        }
        law
    }

    /// The state of [`Ladrc::linear_law`]: the scaled estimates `z~` (0
    /// before the first step).
    pub fn linear_state(&self) -> [f64; LINEAR_LAW_MAX_STATES]
    where
        T: Into<f64>,
    {
        let mut s = [0.0; LINEAR_LAW_MAX_STATES];
        if let Some(z) = &self.z {
            for (out, v) in s.iter_mut().zip(z) {
                *out = (*v).into();
            }
        }
        s
    }

    /// Back to the state before the first step.
    pub fn reset(&mut self) {
        self.z = None;
        self.known = T::zero();
        self.contract = Contract::new();
    }

    /// One step at the measurement `y` (rad).
    pub fn step(&mut self, y: T, reference: ReferenceN<T, N>) -> StepOutput<T> {
        self.step_with(y, reference, StepInput::default())
    }

    /// [`Ladrc::step`] with what the caller knows beyond the measurement:
    /// the voltage the drive applied (the ESO predicts with it,
    /// [`Faults::drive_mismatch`](crate::Faults::drive_mismatch)), a known part of `y^(N)`
    /// (`known_accel`: the ESO predicts with it as with the voltage, so its
    /// disturbance estimate is left only the unknown rest, and the law
    /// cancels both)
    /// and the sample's time ([`Faults::timing`](crate::Faults::timing)).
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
        let d = N + 1;
        // predict with the voltage applied over the last period, correct
        let mut z = [T::zero(); MAX_STATES];
        match &self.z {
            Some(last) => {
                for i in 0..d {
                    z[i] = (i..d).fold(T::zero(), |sum, j| sum + self.phi[i][j] * last[j])
                        + self.gamma[i] * (applied + self.known / self.cfg.b0);
                }
                let innovation = y - z[0];
                for i in 0..d {
                    z[i] += self.gain[i] * innovation;
                }
            }
            None => z[0] = y,
        }
        // the law on the unscaled estimates
        let est = |i: usize| z[i] / self.scale[i];
        let r = |i: usize| match i {
            0 => reference.y_d,
            i => reference.derivatives[i - 1],
        };
        let u0 = (0..N).fold(T::zero(), |sum, i| sum + self.law[i] * (r(i) - est(i))) + r(N);
        let b0 = self.cfg.b0;
        let feedback = u0 / b0;
        let load = -(est(N) + input.known_accel) / b0;
        let w2 = if N >= 2 { est(1) - r(1) } else { T::zero() };
        let out = if all_finite(&z[..d]) {
            let w1 = y - reference.y_d;
            self.contract
                .output(feedback, load, self.cfg.v_max_volts, w1, w2, faults)
        } else {
            None
        };
        let Some(out) = out else {
            faults.numerical = true;
            return self
                .contract
                .rejected(y, reference.y_d, self.cfg.fault_output, faults);
        };
        self.z = Some(z);
        self.known = input.known_accel;
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    // the direct design, in f64: the oracle of the closed-form table
    type Square = [[f64; MAX_STATES]; MAX_STATES];

    fn multiply(a: &Square, b: &Square, d: usize) -> Square {
        let mut m = [[0.0; MAX_STATES]; MAX_STATES];
        for i in 0..d {
            for j in 0..d {
                m[i][j] = (0..d).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        m
    }

    /// Solves `a x = rhs` (`d x d`, Gaussian elimination with partial pivoting);
    /// `None` when `a` is singular.
    fn solve(mut a: Square, mut rhs: [f64; MAX_STATES], d: usize) -> Option<[f64; MAX_STATES]> {
        for col in 0..d {
            let pivot = (col..d).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
            if a[pivot][col].abs() < 1e-300 {
                return None;
            }
            a.swap(col, pivot);
            rhs.swap(col, pivot);
            for row in col + 1..d {
                let f = a[row][col] / a[col][col];
                for k in col..d {
                    a[row][k] -= f * a[col][k];
                }
                rhs[row] -= f * rhs[col];
            }
        }
        let mut x = [0.0; MAX_STATES];
        for row in (0..d).rev() {
            let tail: f64 = (row + 1..d).map(|k| a[row][k] * x[k]).sum();
            x[row] = (rhs[row] - tail) / a[row][row];
        }
        Some(x)
    }

    /// The ESO's design for order `n` in scaled coordinates (`T = 1`): `Phi~`
    /// and the gain `L~` placing every eigenvalue of `(I - L C) Phi` at `beta`.
    fn design(n: usize, beta: f64) -> Option<(Square, [f64; MAX_STATES])> {
        let d = n + 1;
        let mut phi = [[0.0; MAX_STATES]; MAX_STATES];
        for (i, row) in phi.iter_mut().enumerate().take(d) {
            for (j, v) in row.iter_mut().enumerate().take(d).skip(i) {
                *v = 1.0 / f64::from(factorial(j - i));
            }
        }
        // (I - L C) Phi = Phi - L (C Phi): the predictor form with output row
        // C Phi. Ackermann: L = p(Phi) O^-1 e_d, O's rows C Phi^(i+1)
        let mut observability = [[0.0; MAX_STATES]; MAX_STATES];
        let mut power = phi;
        for row in observability.iter_mut().take(d) {
            *row = power[0];
            power = multiply(&power, &phi, d);
        }
        let mut e_d = [0.0; MAX_STATES];
        e_d[n] = 1.0;
        let q = solve(observability, e_d, d)?;
        // p(Phi) = (Phi - beta I)^d
        let mut shifted = phi;
        for (i, row) in shifted.iter_mut().enumerate().take(d) {
            row[i] -= beta;
        }
        let mut p = [[0.0; MAX_STATES]; MAX_STATES];
        for (i, row) in p.iter_mut().enumerate().take(d) {
            row[i] = 1.0;
        }
        for _ in 0..d {
            p = multiply(&p, &shifted, d);
        }
        let mut gain = [0.0; MAX_STATES];
        for (i, g) in gain.iter_mut().enumerate().take(d) {
            *g = (0..d).map(|k| p[i][k] * q[k]).sum();
        }
        Some((phi, gain))
    }

    fn cfg(dt: f64) -> LadrcConfig<f64> {
        LadrcConfig {
            dt_secs: dt,
            v_max_volts: 24.0,
            omega_c: 30.0,
            omega_o: 150.0,
            b0: 20.0,
            fault_output: FaultOutput::HoldLast,
        }
    }

    /// The characteristic polynomial's coefficients of the `d x d` matrix
    /// `m` (Faddeev-LeVerrier): `c[k]` of `lambda^(d-k)`.
    fn char_poly(m: &Square, d: usize) -> [f64; MAX_STATES + 1] {
        let mut c = [0.0; MAX_STATES + 1];
        c[0] = 1.0;
        let mut mk = [[0.0; MAX_STATES]; MAX_STATES]; // M_0 = 0
        for k in 1..=d {
            // M_k = m (M_(k-1) + c_(k-1) I)
            let mut inner = mk;
            for (i, row) in inner.iter_mut().enumerate().take(d) {
                row[i] += c[k - 1];
            }
            mk = multiply(m, &inner, d);
            let trace: f64 = (0..d).map(|i| mk[i][i]).sum();
            c[k] = -trace / k as f64;
        }
        c
    }

    #[test]
    fn the_eso_error_has_every_eigenvalue_at_exp_minus_omega_o_t() {
        for n in 1..=MAX_ORDER.min(6) {
            for (dt, wo) in [(0.002, 150.0), (5e-4, 400.0), (2e-4, 60.0)] {
                let beta: f64 = f64::exp(-wo * dt);
                let (phi, gain) = design(n, beta).unwrap();
                let d = n + 1;
                // (I - L C) Phi
                let mut m = phi;
                for i in 0..d {
                    for j in 0..d {
                        m[i][j] -= gain[i] * phi[0][j];
                    }
                }
                let c = char_poly(&m, d);
                for k in 0..=d {
                    let want = f64::from(binomial(d, k)) * (-beta).powi(k as i32);
                    assert!(
                        (c[k] - want).abs() <= 1e-9 * f64::from(binomial(d, k)),
                        "n {n} dt {dt}: lambda^{} coefficient {} vs {want}",
                        d - k,
                        c[k]
                    );
                }
            }
        }
    }

    #[test]
    fn the_closed_form_gains_are_ackermanns() {
        for n in 1..=6 {
            for beta in [0.2, 0.6, 0.9, 0.95] {
                let (_, want) = design(n, beta).unwrap();
                for i in 0..=n {
                    let (den, cs) = eso_gains::ESO_GAINS[n - 1][i];
                    let r = cs.iter().rev().fold(0.0, |a, &k| a * beta + f64::from(k));
                    let got = (1.0 - beta).powi(i as i32 + 1) * r / f64::from(den);
                    assert!(
                        (got - want[i]).abs() <= 1e-7 * want[i].abs(),
                        "n {n} beta {beta} L{i}: {got} vs {want:?}"
                    );
                }
            }
        }
    }

    /// An `f32` design (all in single precision) still places the ESO's
    /// eigenvalues, at a fast rate and a slow observer (beta near 1).
    #[test]
    fn an_f32_design_places_the_eigenvalues_too() {
        let ctl = Ladrc::<f32, 4>::new(LadrcConfig {
            dt_secs: 5e-4,
            v_max_volts: 24.0,
            omega_c: 20.0,
            omega_o: 60.0,
            b0: 20.0,
            fault_output: FaultOutput::Zero,
        })
        .unwrap();
        let d = 5;
        let beta = (-60.0f64 * 5e-4).exp();
        let mut m = [[0.0; MAX_STATES]; MAX_STATES];
        for i in 0..d {
            for j in 0..d {
                let phi = f64::from(ctl.phi[i][j]);
                m[i][j] = phi - f64::from(ctl.gain[i]) * f64::from(ctl.phi[0][j]);
            }
        }
        let c = char_poly(&m, d);
        // the roots: |lambda - beta| from the polynomial's value at points
        // around beta; stable (all within the unit circle) and near beta
        let value = |x: f64| (0..=d).fold(0.0, |a, k| a * x + c[k]);
        for k in 0..=d {
            let want = f64::from(binomial(d, k)) * (-beta).powi(k as i32);
            assert!(
                (c[k] - want).abs() <= 2e-5 * f64::from(binomial(d, k)),
                "{k}: {} vs {want}",
                c[k]
            );
        }
        assert!(value(1.0) > 0.0, "a root at or beyond 1");
    }

    /// The plant the ESO models, `y'' = b u + f` with a constant unknown
    /// `f`, simulated exactly over each period.
    #[test]
    fn it_estimates_a_constant_disturbance_and_tracks() {
        let dt = 0.002;
        let mut ctl = Ladrc::<f64, 2>::new(cfg(dt)).unwrap();
        let (b, f) = (25.0, -30.0); // b0 = 20 is off by 25 %
        let (mut q, mut v) = (0.0_f64, 0.0_f64);
        let mut last = 0.0;
        for k in 0..5000 {
            let t = k as f64 * dt;
            let y_d = 0.2 * (2.0 * t).sin();
            let r = ReferenceN {
                y_d,
                derivatives: [0.4 * (2.0 * t).cos(), -0.8 * (2.0 * t).sin()],
            };
            let out = ctl.step(q, r);
            assert!(out.voltage.is_finite() && out.voltage.abs() <= 24.0);
            last = (q - y_d).abs();
            let a = b * out.voltage + f;
            q += v * dt + 0.5 * a * dt * dt;
            v += a * dt;
        }
        assert!(last < 2e-3, "tracking error {last}");
        // the disturbance estimate moved to the truth, as the ESO sees it:
        // y'' = b0 u + (f + (b - b0) u)
        let z = ctl.estimates();
        let u = ctl.contract.last_voltage;
        let truth = f + (b - 20.0) * u;
        assert!(
            (z[2] - truth).abs() < 0.05 * truth.abs().max(1.0),
            "{} vs {truth}",
            z[2]
        );
    }

    /// A disturbance given as `known_accel` is not estimated again: the
    /// ESO's estimate is left only the model's error, and the loop tracks.
    #[test]
    fn a_known_acceleration_is_not_counted_twice() {
        let dt = 0.002;
        let mut ctl = Ladrc::<f64, 2>::new(cfg(dt)).unwrap();
        let (b, f) = (20.0, -30.0); // b0 exact: the known part is all there is
        let (mut q, mut v) = (0.0_f64, 0.0_f64);
        let mut last = 0.0;
        for k in 0..5000 {
            let t = k as f64 * dt;
            let y_d = 0.2 * (2.0 * t).sin();
            let r = ReferenceN {
                y_d,
                derivatives: [0.4 * (2.0 * t).cos(), -0.8 * (2.0 * t).sin()],
            };
            let input = StepInput {
                known_accel: f,
                ..StepInput::default()
            };
            let out = ctl.step_with(q, r, input);
            last = (q - y_d).abs();
            let a = b * out.voltage + f;
            q += v * dt + 0.5 * a * dt * dt;
            v += a * dt;
        }
        assert!(last < 2e-3, "tracking error {last}");
        let z = ctl.estimates();
        assert!(
            z[2].abs() < 0.5,
            "disturbance estimate {} (the known part counted)",
            z[2]
        );
    }

    #[test]
    fn the_law_has_every_pole_at_minus_omega_c() {
        let ctl = Ladrc::<f64, 3>::new(cfg(0.001)).unwrap();
        // (s + 30)^3 = s^3 + 90 s^2 + 2700 s + 27000
        let law: [f64; 3] = [ctl.law[0], ctl.law[1], ctl.law[2]];
        assert_eq!(law, [27_000.0, 2700.0, 90.0]);
    }

    #[test]
    fn rejected_inputs_and_bad_gains() {
        let mut ctl = Ladrc::<f64, 2>::new(cfg(0.002)).unwrap();
        let r = ReferenceN::constant(0.1);
        for _ in 0..100 {
            ctl.step(0.0, r);
        }
        let before = ctl;
        let out = ctl.step(f64::NAN, r);
        assert!(out.faults.non_finite_input && out.voltage == before.contract.last_voltage);
        assert_eq!(ctl.z, before.z);
        let out = ctl.step(1e300, ReferenceN::constant(-1e300));
        assert!(out.voltage.is_finite() && out.voltage.abs() <= 24.0);
        for (c, field) in [
            (
                LadrcConfig {
                    omega_o: 0.0,
                    ..cfg(0.002)
                },
                "omega_o",
            ),
            (
                LadrcConfig {
                    b0: -1.0,
                    ..cfg(0.002)
                },
                "b0",
            ),
            (
                LadrcConfig {
                    omega_c: f64::NAN,
                    ..cfg(0.002)
                },
                "omega_c",
            ),
        ] {
            assert_eq!(Ladrc::<f64, 2>::new(c).unwrap_err().field(), field);
        }
        assert!(Ladrc::<f64, 9>::new(cfg(0.002)).is_err());
        assert!(Ladrc::<f32, 4>::new(LadrcConfig {
            dt_secs: 5e-4_f32,
            v_max_volts: 24.0,
            omega_c: 30.0,
            omega_o: 150.0,
            b0: 20.0,
            fault_output: FaultOutput::Zero,
        })
        .is_ok());
    }
}
