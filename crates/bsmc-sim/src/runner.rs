//! The sampled-data closed loop: controller step, zero-order hold of the
//! voltage over `T`, plant sub-steps; per-instant records and metrics.

use std::ops::ControlFlow;

use bsmc_core::{BacksteppingSmc, Preset, StepInput};

use crate::error::SimError;
use crate::metrics::{Finish, Metrics, Tally};
use crate::sample::{order_n_columns, Recording, Sample};
use crate::scenario::{PlantKind, Scenario};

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
        let extra = order_n_columns(scenario.plant.kind);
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
    match scenario.plant.kind {
        PlantKind::Link => {}
        PlantKind::MotorLink => {
            return crate::runner_n::run_motor_link(scenario, preset, steps, duration, sink)
        }
        PlantKind::FlexibleJoint => {
            return crate::runner_n::run_flexible_joint(scenario, preset, steps, duration, sink)
        }
    }
    let cfg = scenario.controller_config(preset)?;
    let mut ctl = BacksteppingSmc::new(cfg)?;
    let params = scenario.link_params();
    let dz = params.deadzone;
    let mut plant = scenario.link_plant();
    let dt = cfg.dt_secs;
    let dist = &scenario.disturbances;
    let mut tally = Tally::new(scenario, duration);
    let mut injector = crate::faults::FaultInjector::new(&scenario.faults, params, dt);
    let mut sensor = scenario.sensor();
    let mut done = 0u64;
    // what the drive applied over the last period, when it reports it
    let mut applied: Option<f64> = None;

    for k in 0..steps {
        let t = k as f64 * dt;
        // payload changes take effect at the first instant at or after their time
        let mass = dist.mass_at(scenario.plant.m, t);
        if mass != plant.mass_kg() {
            plant.set_mass_kg(mass);
        }
        if injector.changes_plant() {
            plant.params = injector.plant_params(t);
        }
        let y = injector.reading(t, sensor.read(plant.state().q));
        let r = scenario.reference_at(t);
        let out = ctl.step_with(
            y,
            r,
            StepInput {
                applied_volts: applied,
                ..StepInput::default()
            },
        );
        let st = plant.state();
        let est = ctl.estimates();
        let v_dist = dist.voltage_at(t);
        let e = y - r.y_d;
        // metrics and divergence use the true error: a faulty encoder must not hide it
        let e_true = st.q - r.y_d;
        let d_v = dz.output(out.voltage);
        let sample = Sample {
            t,
            y,
            y_d: r.y_d,
            e,
            q: st.q,
            v: st.v,
            z: st.z,
            d_v,
            v_dist,
            friction: plant.friction_torque(),
            x1_hat: est.x1_hat,
            x2_hat: est.x2_hat,
            theta2_norm: est.theta2_norm,
            mr: est.deadzone.mr,
            ml: est.deadzone.ml,
            dmr: est.deadzone.dmr,
            dml: est.deadzone.dml,
            sigma0: est.friction.sigma0,
            sigma3: est.friction.sigma3,
            sigma4: est.friction.sigma4,
            alpha: est.friction.alpha,
            z_hat: est.friction.z,
            ..Sample::from_output(&out)
        };
        let flow = sink(&sample);
        done = k + 1;
        if tally.observe(&sample, e_true, &out.faults) {
            break;
        }
        if flow.is_break() {
            break;
        }
        plant.advance(injector.drive(t, out.voltage + v_dist), dt);
        if scenario.controller.report_applied {
            applied = Some(injector.drive(t, out.voltage));
        }
    }
    Ok(tally.finish(
        Finish {
            scenario,
            preset: preset.name(),
            steps: done,
            dt,
            friction_compensation: cfg.switches.friction_compensation,
            substep_splits: plant.splits(),
            plant_steps: plant.steps(),
        },
        ctl.estimates().theta2_norm,
    ))
}
