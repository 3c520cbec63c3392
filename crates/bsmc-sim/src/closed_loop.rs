//! The one sampled-data closed loop, for every plant and every law
//! ([`run_loop`]): the sensor reads the link angle, the `[[faults]]` act on
//! the reading, the drive and the friction, the law steps (told what the
//! drive applied when `controller.report_applied` is set), the voltage is
//! held over `T` while the plant integrates, and every instant becomes a
//! [`Sample`] for the sink and the metrics.
//!
//! Every plant starts at rest at `q0` (the order-`n` ones with the drive
//! holding the link against gravity, their static equilibrium), and the
//! paper's law's observer starts at the nominal model's rest state through
//! the first measurement, so that a run starts without a transient when
//! the model is right.

use std::ops::ControlFlow;

use bsmc_core::{Order, ReferenceN, StepInput, StepOutput, StrictSmc, SupportedOrder};

use crate::any_controller::friction_channel;
use crate::metrics::{Finish, Metrics, Tally};
use crate::sample::Sample;
use crate::scenario::Scenario;
use crate::sim_plant::SimPlant;

/// A law the loop runs at order `N`.
pub(crate) trait LoopStep<const N: usize> {
    /// One step at measurement `y` and reference `r`.
    fn step(&mut self, y: f64, r: ReferenceN<f64, N>, input: StepInput<f64>) -> StepOutput<f64>;
    /// Its estimate columns of `sample` and the plant's order-`n` ones
    /// (before the step's sample is handed on).
    fn fill<P: SimPlant>(&self, plant: &P, sample: &mut Sample);
    /// The weight norm `||theta_2||` at the end (0 for a law without one).
    fn theta_norm(&self) -> f64;
}

/// The paper's law at order `N`, with the channel its friction columns
/// carry.
pub(crate) struct PaperLaw<const N: usize>
where
    Order<N>: SupportedOrder,
{
    ctl: StrictSmc<f64, N, 7>,
    fc: usize,
}

impl<const N: usize> PaperLaw<N>
where
    Order<N>: SupportedOrder,
{
    pub(crate) fn new(ctl: StrictSmc<f64, N, 7>) -> Self {
        let fc = friction_channel(&ctl);
        Self { ctl, fc }
    }
}

impl<const N: usize> LoopStep<N> for PaperLaw<N>
where
    Order<N>: SupportedOrder,
{
    fn step(&mut self, y: f64, r: ReferenceN<f64, N>, input: StepInput<f64>) -> StepOutput<f64> {
        self.ctl.step_with(y, r, input)
    }

    fn fill<P: SimPlant>(&self, plant: &P, s: &mut Sample) {
        let st = self.ctl.state();
        let fr = &st.friction[self.fc];
        s.x1_hat = st.x_hat[0];
        s.x2_hat = st.x_hat[1];
        s.theta2_norm = st.theta[1].norm();
        s.mr = st.deadzone.mr;
        s.ml = st.deadzone.ml;
        s.dmr = st.deadzone.dmr;
        s.dml = st.deadzone.dml;
        s.sigma0 = fr.sigma0;
        s.sigma3 = fr.sigma3;
        s.sigma4 = fr.sigma4;
        s.alpha = fr.alpha;
        s.z_hat = fr.z;
        s.extra = plant.extra(&st.x_hat, &self.ctl.errors(), st.theta[N - 1].norm());
    }

    fn theta_norm(&self) -> f64 {
        self.ctl.state().theta[1].norm()
    }
}

/// What a run is, besides its law and plant.
pub(crate) struct LoopRun<'a> {
    pub scenario: &'a Scenario,
    /// The law's name in the metrics.
    pub name: &'static str,
    pub friction_compensation: bool,
    /// Control steps (checked against the budget).
    pub steps: u64,
    /// The run's duration (s).
    pub duration: f64,
}

/// Runs the closed loop of `law` on `plant` following `reference`, handing
/// every instant to `sink` (which may end the run).
pub(crate) fn run_loop<const N: usize, P: SimPlant, L: LoopStep<N>>(
    run: LoopRun<'_>,
    law: &mut L,
    mut plant: P,
    reference: impl Fn(f64) -> ReferenceN<f64, N>,
    mut sink: impl FnMut(&Sample) -> ControlFlow<()>,
) -> Metrics {
    let scenario = run.scenario;
    let dz = scenario.link_params().deadzone;
    let dt = scenario.controller.dt_secs;
    let dist = &scenario.disturbances;
    let mut tally = Tally::new(scenario, run.duration);
    let mut sensor = scenario.sensor();
    let mut injector =
        crate::faults::FaultInjector::new(&scenario.faults, scenario.link_params(), dt);
    let mut done = 0u64;
    // what the drive applied over the last period, when it reports it
    let mut applied: Option<f64> = None;
    for k in 0..run.steps {
        let t = k as f64 * dt;
        // payload changes take effect at the first instant at or after their time
        let mass = dist.mass_at(scenario.plant.m, t);
        if mass != plant.mass_kg() {
            plant.set_mass_kg(mass);
        }
        if injector.changes_plant() {
            plant.set_friction(injector.plant_params(t).friction);
        }
        let (q, v, z) = plant.link();
        let y = injector.reading(t, sensor.read(q));
        let r = reference(t);
        let out = law.step(
            y,
            r,
            StepInput {
                applied_volts: applied,
                ..StepInput::default()
            },
        );
        let v_dist = dist.voltage_at(t);
        // metrics and divergence use the true error: a faulty encoder must not hide it
        let e_true = q - r.y_d;
        let mut sample = Sample {
            t,
            y,
            y_d: r.y_d,
            e: y - r.y_d,
            q,
            v,
            z,
            d_v: dz.output(out.voltage),
            v_dist,
            friction: plant.friction_torque(),
            ..Sample::from_output(&out)
        };
        law.fill(&plant, &mut sample);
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
    tally.finish(
        Finish {
            scenario,
            preset: run.name,
            steps: done,
            dt,
            friction_compensation: run.friction_compensation,
            substep_splits: plant.splits(),
            plant_steps: plant.steps(),
        },
        law.theta_norm(),
    )
}
