//! The paper's `n = 2` controller (MODEL.md section 5, paper sections
//! 3.1-3.2): a thin wrapper of the order-`n` law [`StrictSmc`] at `N = 2`
//! that keeps the `n = 2` configuration ([`ControllerConfig`]), its
//! validation and its `Reference` (`y_d`, `y_d'`, `y_d''`). There is one
//! implementation of the law, in `crate::strict`.

use crate::config::ControllerConfig;
use crate::error::ConfigError;
use crate::output::{Estimates, Reference, StepInput, StepOutput};
use crate::scalar::Real;
use crate::strict::{ReferenceN, StrictSmc, StrictSnapshot, StrictState};

/// What [`BacksteppingSmc::snapshot`] returns.
pub type ControllerSnapshot<T, const M: usize> = StrictSnapshot<T, 2, M>;

/// The estimator state of the `n = 2` controller: the order-`n` state at
/// `N = 2` (`x_hat = [x1_hat, x2_hat]`, `theta[0]` channel 1, `theta[1]`
/// channel 2, the friction observer in `friction[1]`). `Copy`, so a
/// snapshot is cheap.
pub type ControllerState<T, const M: usize> = StrictState<T, 2, M>;

/// The adaptive output-feedback backstepping sliding-mode controller.
///
/// `T` is the scalar (`f64` or `f32`), `M` the number of fuzzy rules.
/// Create it with [`BacksteppingSmc::new`], call [`BacksteppingSmc::step`]
/// once per sample period. `step` does not allocate, has no panicking path
/// and always returns a finite voltage in `[-V_max, V_max]`.
#[derive(Clone, Debug)]
pub struct BacksteppingSmc<T: Real, const M: usize> {
    cfg: ControllerConfig<T, M>,
    inner: StrictSmc<T, 2, M>,
}

impl<T: Real, const M: usize> BacksteppingSmc<T, M> {
    /// Validates `cfg` and creates the controller with the initial estimates.
    pub fn new(cfg: ControllerConfig<T, M>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self {
            // the order-n law's checks name its fields (`gains.c[0]`):
            // this controller's own are `gains.c1`, ...
            inner: StrictSmc::new(cfg.to_strict())
                .map_err(|e| e.with_field(n2_field(e.field())))?,
            cfg,
        })
    }

    /// Back to the initial estimates; the next step sets `x1_hat = y`.
    pub fn reset(&mut self) {
        self.inner.reset();
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig<T, M> {
        &self.cfg
    }

    /// The damping scale `d2` in use.
    pub fn damping_scale(&self) -> T {
        self.inner.damping_scales()[1]
    }

    /// The boundary-layer width `phi` in use.
    pub fn boundary_layer(&self) -> T {
        self.inner.boundary_layer()
    }

    /// The full estimator state.
    pub fn state(&self) -> &ControllerState<T, M> {
        self.inner.state()
    }

    /// The number of values [`BacksteppingSmc::export`] writes.
    pub const EXPORT_LEN: usize = StrictSmc::<T, 2, M>::EXPORT_LEN;

    /// The estimator state as a flat array (see [`StrictSmc::export`]).
    pub fn export(&self, out: &mut [T]) -> Result<usize, ConfigError> {
        self.inner.export(out)
    }

    /// Restores what [`BacksteppingSmc::export`] wrote into a controller of
    /// the same configuration: it then continues bit-identically (see
    /// [`StrictSmc::import`]).
    pub fn import(&mut self, values: &[T]) -> Result<(), ConfigError> {
        self.inner.import(values)
    }

    /// Everything carried between steps ([`StrictSmc::snapshot`]).
    pub fn snapshot(&self) -> ControllerSnapshot<T, M> {
        self.inner.snapshot()
    }

    /// Restores a [`BacksteppingSmc::snapshot`] into a controller of the
    /// same configuration: it then continues bit-identically.
    pub fn restore(&mut self, snapshot: &ControllerSnapshot<T, M>) -> Result<(), ConfigError> {
        self.inner.restore(snapshot)
    }

    /// Starts from the learned estimates of `learned` with a fresh
    /// observer (see [`StrictSmc::warm_start`]).
    pub fn warm_start(&mut self, learned: &ControllerState<T, M>) -> Result<(), ConfigError> {
        self.inner.warm_start(learned)
    }

    /// The order-`n` controller this wraps.
    pub fn as_strict(&self) -> &StrictSmc<T, 2, M> {
        &self.inner
    }

    /// Replaces the estimator state (for example to restore a snapshot). The
    /// state is projected into its bounds; a non-finite state is refused.
    pub fn set_state(&mut self, state: ControllerState<T, M>) -> Result<(), ConfigError> {
        self.inner.set_state(state)
    }

    /// A summary of the estimates.
    pub fn estimates(&self) -> Estimates<T> {
        let s = self.inner.state();
        Estimates {
            x1_hat: s.x_hat.x,
            x2_hat: s.x_hat.y,
            theta1_norm: s.theta[0].norm(),
            theta2_norm: s.theta[1].norm(),
            deadzone: s.deadzone,
            friction: s.friction[1],
        }
    }

    /// One control step at the current sample: measurement `y` (rad) and the
    /// reference. Returns the voltage to hold over the next period.
    ///
    /// If any input is non-finite, or finite inputs produce a non-finite
    /// intermediate, the state is left unchanged and the step returns the
    /// [`FaultOutput`](crate::FaultOutput) voltage (by default the last applied one) with
    /// [`Faults::non_finite_input`](crate::Faults::non_finite_input) or [`Faults::numerical`](crate::Faults::numerical) set; the next
    /// finite input resumes normally.
    #[inline]
    pub fn step(&mut self, y: T, reference: Reference<T>) -> StepOutput<T> {
        self.step_with(y, reference, StepInput::default())
    }

    /// [`BacksteppingSmc::step`] told what the drive actually applied over
    /// the last period ([`StepInput::applied_volts`]): see
    /// [`StrictSmc::step_with`].
    #[inline]
    pub fn step_with(
        &mut self,
        y: T,
        reference: Reference<T>,
        input: StepInput<T>,
    ) -> StepOutput<T> {
        self.inner.step_with(
            y,
            ReferenceN {
                y_d: reference.y_d,
                derivatives: [reference.y_d_dot, reference.y_d_ddot],
            },
            input,
        )
    }
}

/// A field of the order-n configuration ([`StrictConfig`](crate::StrictConfig))
/// by its name in [`ControllerConfig`] (the `n = 2` law is that
/// configuration with `N = 2`).
fn n2_field(strict: &'static str) -> &'static str {
    match strict {
        "gains.c[0]" => "gains.c1",
        "gains.c[1]" => "gains.c2",
        "gains.gamma[0]" | "gains.gamma[1]" => "gains.gamma1",
        "gains.rho[0]" => "gains.rho1",
        "gains.rho[1]" => "gains.rho2",
        "gains.kappa[0]" => "gains.kappa1",
        "gains.kappa[1]" => "gains.kappa2",
        "fwnn.rate[0]" => "fwnn1.rate",
        "fwnn.rate[1]" => "fwnn2.rate",
        "fwnn.radius[0]" => "fwnn1.radius",
        "fwnn.radius[1]" => "fwnn2.radius",
        "fwnn.initial[0]" => "fwnn1.initial",
        "fwnn.initial[1]" => "fwnn2.initial",
        "friction.b_hat[1]" => "nominal.b_hat",
        other => other,
    }
}

#[cfg(test)]
mod tests;
