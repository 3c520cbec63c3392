//! The input every controller-step measurement feeds the controller: the
//! `paper-sim` reference `y_d = 0.005 sin(1.2566 t)` sampled at T = 2 ms, and a
//! measurement `y` that tracks it with a 4 ms lag (a tracking error of about
//! 25 urad, the size the closed loop reaches), so every branch of the law runs
//! as it does in operation.
//!
//! One source file shared by the criterion benches, the callgrind example
//! (`examples/step_count.rs`) and the Cortex-M4F harness
//! (`embedded/m4-harness`), so the three count the same work. It is `no_std`
//! and calls no transcendental function: the sines advance by an exact
//! rotation whose constants were computed offline in f64 (for `f32` the
//! conversion of each literal folds at compile time), so the harness's
//! setup pulls in no `libm` routine and no software double arithmetic.

use bsmc_core::{Real, Reference, ReferenceN};

/// Amplitude of the reference (rad).
const AMPLITUDE_RAD: f64 = 0.005;
/// Frequency of the reference (rad/s).
const OMEGA_RAD_S: f64 = 1.2566;
/// `cos(omega T)`, `sin(omega T)` for T = 2 ms.
const COS_STEP: f64 = 0.999_996_841_914_542_3;
const SIN_STEP: f64 = 0.002_513_197_354_365_985_3;
/// `cos(omega tau)`, `sin(omega tau)` for the 4 ms measurement lag.
const COS_LAG: f64 = 0.999_987_367_678_116;
const SIN_LAG: f64 = 0.005_026_378_834_947_936;

/// An endless sequence of `(y, reference)` samples, one per control period.
#[derive(Clone, Copy, Debug)]
pub struct Trajectory<T> {
    sin: T,
    cos: T,
}

impl<T: Real> Default for Trajectory<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> Trajectory<T> {
    /// Starts at `t = 0`.
    pub fn new() -> Self {
        Self {
            sin: T::zero(),
            cos: T::one(),
        }
    }

    /// The sample at the current instant; then advances by one period.
    #[inline(always)]
    pub fn next_sample(&mut self) -> (T, Reference<T>) {
        let a: T = nalgebra::convert(AMPLITUDE_RAD);
        let w: T = nalgebra::convert(OMEGA_RAD_S);
        let (cl, sl): (T, T) = (nalgebra::convert(COS_LAG), nalgebra::convert(SIN_LAG));
        let (s, c) = (self.sin, self.cos);
        let y = a * (s * cl - c * sl);
        let r = Reference {
            y_d: a * s,
            y_d_dot: a * w * c,
            y_d_ddot: -(a * w * w) * s,
        };
        let (cs, ss): (T, T) = (nalgebra::convert(COS_STEP), nalgebra::convert(SIN_STEP));
        self.sin = s * cs + c * ss;
        self.cos = c * cs - s * ss;
        (y, r)
    }

    /// [`Self::next_sample`] for an order-`N` controller: the reference with
    /// its first `N` derivatives (`a w^k sin(w t + k pi/2)`), the same `y`.
    #[inline(always)]
    #[allow(dead_code)] // used by the order-n measurements, not by every includer
    pub fn next_sample_n<const N: usize>(&mut self) -> (T, ReferenceN<T, N>) {
        let a: T = nalgebra::convert(AMPLITUDE_RAD);
        let w: T = nalgebra::convert(OMEGA_RAD_S);
        let (s, c) = (self.sin, self.cos);
        let mut derivatives = [T::zero(); N];
        let mut amp = a;
        for (k, d) in derivatives.iter_mut().enumerate() {
            amp *= w;
            *d = match (k + 1) % 4 {
                1 => amp * c,
                2 => -(amp * s),
                3 => -(amp * c),
                _ => amp * s,
            };
        }
        let (y, r) = self.next_sample();
        (
            y,
            ReferenceN {
                y_d: r.y_d,
                derivatives,
            },
        )
    }
}
