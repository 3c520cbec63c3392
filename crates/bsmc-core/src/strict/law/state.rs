//! The order-`n` controller's state: the reference it tracks, its
//! estimator state and snapshots of it.
#![allow(clippy::indexing_slicing)]

use super::*;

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
pub(super) fn rest_state<T: Real, const N: usize, const M: usize>(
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
    pub(super) fn is_finite_after_step(&self, cfg: &StrictConfig<T, N, M>) -> bool {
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
