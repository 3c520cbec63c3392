//! The work and memory a run of a scenario implies, and the limits on them
//! ([`MAX_CONTROL_STEPS`], [`MAX_PLANT_SUBSTEPS`], [`MAX_RECORDED_VALUES`]),
//! checked before anything is allocated or run.

use super::*;
use crate::error::SimError;

/// What one run of a scenario costs, counted as the runner counts it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunBudget {
    /// Control steps: `round(duration / controller.dt_secs)`.
    pub control_steps: u64,
    /// Plant sub-steps: control steps times
    /// `max(1, round(controller.dt_secs / plant.substep_secs))`.
    pub plant_substeps: u64,
    /// Values a recording of the run holds: control steps times the
    /// number of [`crate::Recording::COLUMNS`].
    pub recorded_values: u64,
}

impl RunBudget {
    /// Bytes a recording of the run takes (`f64` values).
    pub fn recorded_bytes(&self) -> u64 {
        self.recorded_values.saturating_mul(8)
    }
}

/// A count as a float would round it, saturating at `u64::MAX`.
fn count(x: f64) -> u64 {
    if x.is_finite() && x >= 0.0 {
        // `as` saturates
        x.round() as u64
    } else {
        u64::MAX
    }
}

fn gib(bytes: u64) -> String {
    format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
}

impl Scenario {
    /// The budget of one run of `duration` s (`t_end`; `None` is the
    /// scenario's `duration_secs`), checked against [`MAX_CONTROL_STEPS`]
    /// and [`MAX_PLANT_SUBSTEPS`], and against [`MAX_RECORDED_VALUES`] if
    /// `record`. The error names the keys that produce the count and the
    /// limit it exceeds, in one line; it is [`SimError::Config`] with the key
    /// to change (`controller.dt_secs` for steps and recordings,
    /// `plant.substep_secs` for sub-steps).
    pub fn budget(&self, t_end: Option<f64>, record: bool) -> Result<RunBudget, SimError> {
        let (duration, what) = match t_end {
            Some(t) => (t, "t_end"),
            None => (self.duration_secs, "duration_secs"),
        };
        if !(duration.is_finite() && duration > 0.0 && duration <= MAX_DURATION_SECS) {
            return Err(SimError::Config {
                field: what.to_string(),
                message: format!("must be in (0, {MAX_DURATION_SECS}] s"),
            });
        }
        let dt = self.controller.dt_secs;
        let h = self.plant.substep_secs;
        let steps = count(duration / dt);
        let per_step = count(dt / h).max(1);
        // the shared columns, and an order-n plant's own
        let columns =
            crate::Recording::COLUMNS.len() + crate::order_n_columns(self.plant.kind).len();
        let b = RunBudget {
            control_steps: steps,
            plant_substeps: steps.saturating_mul(per_step),
            recorded_values: steps.saturating_mul(columns as u64),
        };
        let over = |field: &str, message: String| SimError::Config {
            field: field.to_string(),
            message,
        };
        if b.control_steps > MAX_CONTROL_STEPS {
            return Err(over(
                "controller.dt_secs",
                format!(
                    "{what} / controller.dt_secs = {duration} s / {dt} s is {} control steps, \
                     over the limit of {MAX_CONTROL_STEPS} per run (raise controller.dt_secs or shorten {what})",
                    b.control_steps
                ),
            ));
        }
        if b.plant_substeps > MAX_PLANT_SUBSTEPS {
            return Err(over(
                "plant.substep_secs",
                format!(
                    "{what} / plant.substep_secs = {duration} s / {h} s is {} plant sub-steps \
                     ({} control steps of {per_step}), over the limit of {MAX_PLANT_SUBSTEPS} per run \
                     (raise plant.substep_secs or shorten {what})",
                    b.plant_substeps, b.control_steps
                ),
            ));
        }
        if record && b.recorded_values > MAX_RECORDED_VALUES {
            return Err(over(
                "controller.dt_secs",
                format!(
                    "recording {what} / controller.dt_secs = {duration} s / {dt} s is {} control steps x {} columns \
                     = {} values ({}), over the limit of {MAX_RECORDED_VALUES} values ({}) per recorded run \
                     (raise controller.dt_secs, shorten {what}, or run without recording)",
                    b.control_steps,
                    columns,
                    b.recorded_values,
                    gib(b.recorded_bytes()),
                    gib(MAX_RECORDED_VALUES * 8)
                ),
            ));
        }
        Ok(b)
    }
}
