//! Runs of the paper's law for a preset: the one loop
//! ([`crate::closed_loop`]) at the scenario's order
//! ([`Scenario::at_order`]), with its records and metrics.

use std::ops::ControlFlow;

use bsmc_core::{Order, Preset, SupportedOrder};

use crate::closed_loop::{run_loop, LoopRun, PaperLaw};
use crate::dispatch::{AtOrder, OrderParts};
use crate::error::SimError;
use crate::metrics::Metrics;
use crate::sample::{Recording, Sample};
use crate::scenario::Scenario;
use crate::sim_plant::SimPlant;

/// Options of one run.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RunOptions {
    /// Override the scenario's duration (s).
    pub t_end: Option<f64>,
    /// Keep the per-instant [`Recording`].
    pub record: bool,
}

/// A finished run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// Metrics.
    pub metrics: Metrics,
    /// The record (when asked for).
    pub recording: Option<Recording>,
}

/// Runs one closed loop. With `opts.record`, the recording is checked
/// against [`crate::MAX_RECORDED_VALUES`] and allocated at its full size
/// ([`Recording::try_with_capacity`]) before the first step: too long a
/// recording is a [`SimError::Config`], a refused allocation a
/// [`SimError::OutOfMemory`], never an abort.
pub fn run(scenario: &Scenario, preset: Preset, opts: RunOptions) -> Result<RunResult, SimError> {
    run_until(scenario, preset, opts, || false).map(|(r, _)| r)
}

impl Recording {
    /// A recording with room for every instant of `scenario` run for
    /// `t_end` s (`None`: its `duration_secs`), its plant's order-`n`
    /// columns included: checked against the recording budget
    /// ([`Scenario::budget`]) and allocated in full before the first step,
    /// so that a refused allocation is a [`SimError::OutOfMemory`], never an
    /// abort mid-run.
    pub fn try_for(scenario: &Scenario, t_end: Option<f64>) -> Result<Self, SimError> {
        let b = scenario.budget(t_end, true)?;
        let mut r = Recording::try_with_capacity(b.control_steps)?;
        let extra = scenario.order_n_columns();
        if !extra.is_empty() {
            r.try_reserve_extra(extra, b.control_steps)?;
        }
        Ok(r)
    }
}

/// [`run`] that stops early when `stop()` returns true (it is asked after
/// every control instant): returns the result so far and whether it stopped.
/// For cancelling runs from another thread (a flag `stop` reads).
pub fn run_until(
    scenario: &Scenario,
    preset: Preset,
    opts: RunOptions,
    stop: impl FnMut() -> bool,
) -> Result<(RunResult, bool), SimError> {
    crate::run_law_until(scenario, preset.into(), opts, stop)
}

/// Runs one closed loop, handing every control instant to `sink`.
pub fn run_with(
    scenario: &Scenario,
    preset: Preset,
    opts: RunOptions,
    mut sink: impl FnMut(&Sample),
) -> Result<Metrics, SimError> {
    run_with_stop(scenario, preset, opts, |s| {
        sink(s);
        ControlFlow::Continue(())
    })
}

/// [`run_with`] whose `sink` may end the run after any instant by returning
/// [`ControlFlow::Break`]: the metrics then cover the instants handed to it.
/// The run's step and sub-step budget ([`Scenario::budget`], with
/// `opts.t_end`) is checked before the first step.
pub fn run_with_stop(
    scenario: &Scenario,
    preset: Preset,
    opts: RunOptions,
    mut sink: impl FnMut(&Sample) -> ControlFlow<()>,
) -> Result<Metrics, SimError> {
    // the duration's range and the step counts, checked once (Scenario::budget)
    let steps = scenario.budget(opts.t_end, false)?.control_steps;
    let duration = opts.t_end.unwrap_or(scenario.duration_secs);
    scenario.at_order(PresetLoop {
        preset,
        steps,
        duration,
        sink: &mut sink,
    })
}

/// The paper's law for a preset in the loop, at the scenario's order.
struct PresetLoop<'s, S> {
    preset: Preset,
    steps: u64,
    duration: f64,
    sink: &'s mut S,
}

impl<S: FnMut(&Sample) -> ControlFlow<()>> AtOrder for PresetLoop<'_, S> {
    type Output = Result<Metrics, SimError>;
    fn at<const N: usize, P: SimPlant>(self, parts: OrderParts<'_, N, P>) -> Self::Output
    where
        Order<N>: SupportedOrder,
    {
        let ctl = parts.controller(self.preset)?;
        let run = LoopRun {
            scenario: parts.scenario,
            name: self.preset.name(),
            friction_compensation: ctl.config().switches.friction_compensation,
            steps: self.steps,
            duration: self.duration,
        };
        let mut law = PaperLaw::new(ctl);
        let reference = parts.reference_fn();
        Ok(run_loop(
            run,
            &mut law,
            parts.plant(),
            reference,
            &mut *self.sink,
        ))
    }
}
