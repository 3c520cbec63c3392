//! The sampled-data closed loop of the order-`n` plants (`motor-link`,
//! `flexible-joint`) with the order-`n` controller: the same records,
//! metrics, `[[faults]]` and applied-voltage report as the link's loop
//! ([`crate::runner`]), the columns carrying the link's states and the
//! estimates of the friction channel.
//!
//! Both plants start at rest at `q0` with the drive holding the link against
//! gravity (its static equilibrium), and the controller's observer starts at
//! the nominal model's rest state through the first measurement, so that a
//! run starts without a transient when the model is right.

use std::ops::ControlFlow;

use bsmc_core::{ElastoPlastic, Preset, StepInput, StrictSmc};

use crate::error::SimError;
use crate::higher_order::{FlexibleJoint, MotorLink};
use crate::metrics::{Finish, Metrics, Tally};
use crate::sample::{order_n_columns, Extra, Sample, MAX_EXTRA_COLUMNS};
use crate::scenario::{PlantKind, Scenario};
use nalgebra::SVector;

/// What the loop needs of a plant (the order-`n` ones, and the link for
/// the baselines' loop, [`crate::runner_baseline`]).
pub(crate) trait OrderNPlant {
    /// `(q, q', z)` of the link (and the bristles of the friction channel).
    fn link(&self) -> (f64, f64, f64);
    fn friction_torque(&self) -> f64;
    fn set_mass_kg(&mut self, kg: f64);
    fn mass_kg(&self) -> f64;
    /// The friction's constants from now on (a `friction-increase` fault).
    fn set_friction(&mut self, friction: ElastoPlastic<f64>);
    fn advance(&mut self, voltage: f64, period_secs: f64);
    fn splits(&self) -> u64;
    fn steps(&self) -> u64;
    /// The order-`n` columns ([`order_n_columns`]) from the observer state
    /// and the error surfaces.
    fn extra<const N: usize>(
        &self,
        x_hat: &SVector<f64, N>,
        w: &[f64; N],
        theta_last: f64,
    ) -> Extra;
}

/// The trait's methods both plants implement the same way (their own
/// inherent methods, the link mass in their parameters).
macro_rules! delegate_plant {
    ($plant:ident) => {
        fn friction_torque(&self) -> f64 {
            $plant::friction_torque(self)
        }
        fn set_mass_kg(&mut self, kg: f64) {
            self.params.mass_kg = kg;
        }
        fn mass_kg(&self) -> f64 {
            self.params.mass_kg
        }
        fn set_friction(&mut self, friction: ElastoPlastic<f64>) {
            // a frictionless plant (physics tests) stays frictionless
            if self.params.friction.is_some() {
                self.params.friction = Some(friction);
            }
        }
        fn advance(&mut self, voltage: f64, period_secs: f64) {
            $plant::advance(self, voltage, period_secs);
        }
        fn splits(&self) -> u64 {
            $plant::splits(self)
        }
        fn steps(&self) -> u64 {
            $plant::steps(self)
        }
    };
}

fn at<const N: usize>(v: &[f64; N], i: usize) -> f64 {
    v.get(i).copied().unwrap_or(f64::NAN)
}

impl OrderNPlant for crate::plant::Plant {
    fn link(&self) -> (f64, f64, f64) {
        let s = self.state();
        (s.q, s.v, s.z)
    }
    fn friction_torque(&self) -> f64 {
        crate::plant::Plant::friction_torque(self)
    }
    fn set_mass_kg(&mut self, kg: f64) {
        crate::plant::Plant::set_mass_kg(self, kg);
    }
    fn mass_kg(&self) -> f64 {
        crate::plant::Plant::mass_kg(self)
    }
    fn set_friction(&mut self, friction: ElastoPlastic<f64>) {
        self.params.friction = friction;
    }
    fn advance(&mut self, voltage: f64, period_secs: f64) {
        crate::plant::Plant::advance(self, voltage, period_secs);
    }
    fn splits(&self) -> u64 {
        crate::plant::Plant::splits(self)
    }
    fn steps(&self) -> u64 {
        crate::plant::Plant::steps(self)
    }
    /// The link has no order-`n` columns.
    fn extra<const N: usize>(&self, _: &SVector<f64, N>, _: &[f64; N], _: f64) -> Extra {
        Extra::default()
    }
}

impl OrderNPlant for MotorLink {
    fn link(&self) -> (f64, f64, f64) {
        let s = self.state();
        (s.q, s.v, s.z)
    }
    delegate_plant!(MotorLink);
    fn extra<const N: usize>(
        &self,
        x_hat: &SVector<f64, N>,
        w: &[f64; N],
        theta_last: f64,
    ) -> Extra {
        let x = x_hat.as_slice();
        let mut values = [f64::NAN; MAX_EXTRA_COLUMNS];
        values[0] = x.get(2).copied().unwrap_or(f64::NAN);
        values[1] = at(w, 2);
        values[2] = self.state().i;
        values[3] = theta_last;
        Extra {
            names: order_n_columns(PlantKind::MotorLink),
            values,
        }
    }
}

impl OrderNPlant for FlexibleJoint {
    fn link(&self) -> (f64, f64, f64) {
        let s = self.state();
        (s.q1, s.v1, s.z)
    }
    delegate_plant!(FlexibleJoint);
    fn extra<const N: usize>(
        &self,
        x_hat: &SVector<f64, N>,
        w: &[f64; N],
        theta_last: f64,
    ) -> Extra {
        let x = x_hat.as_slice();
        let s = self.state();
        let values = [
            x.get(2).copied().unwrap_or(f64::NAN),
            x.get(3).copied().unwrap_or(f64::NAN),
            at(w, 2),
            at(w, 3),
            s.q2,
            s.v2,
            theta_last,
        ];
        Extra {
            names: order_n_columns(PlantKind::FlexibleJoint),
            values,
        }
    }
}

/// The motor-link loop (order 3).
pub(crate) fn run_motor_link(
    scenario: &Scenario,
    preset: Preset,
    steps: u64,
    duration: f64,
    sink: impl FnMut(&Sample) -> ControlFlow<()>,
) -> Result<Metrics, SimError> {
    let plant = scenario.motor_link();
    run_n::<3, _>(scenario, preset, steps, duration, plant, sink)
}

/// The flexible-joint loop (order 4).
pub(crate) fn run_flexible_joint(
    scenario: &Scenario,
    preset: Preset,
    steps: u64,
    duration: f64,
    sink: impl FnMut(&Sample) -> ControlFlow<()>,
) -> Result<Metrics, SimError> {
    let plant = scenario.flexible_joint();
    run_n::<4, _>(scenario, preset, steps, duration, plant, sink)
}

fn run_n<const N: usize, P: OrderNPlant>(
    scenario: &Scenario,
    preset: Preset,
    steps: u64,
    duration: f64,
    mut plant: P,
    mut sink: impl FnMut(&Sample) -> ControlFlow<()>,
) -> Result<Metrics, SimError>
where
    bsmc_core::Order<N>: bsmc_core::SupportedOrder,
{
    let cfg = scenario.strict_config::<N>(preset)?;
    let mut ctl = StrictSmc::new(cfg)?;
    // the channel whose friction estimates the columns carry (the last one configured)
    let fc = cfg.friction.iter().rposition(Option::is_some).unwrap_or(1);
    let dz = scenario.link_params().deadzone;
    let dt = cfg.dt_secs;
    let dist = &scenario.disturbances;
    let mut tally = Tally::new(scenario, duration);
    let mut sensor = scenario.sensor();
    let mut injector =
        crate::faults::FaultInjector::new(&scenario.faults, scenario.link_params(), dt);
    let mut done = 0u64;
    // what the drive applied over the last period, when it reports it
    let mut applied: Option<f64> = None;
    for k in 0..steps {
        let t = k as f64 * dt;
        let mass = dist.mass_at(scenario.plant.m, t);
        if mass != plant.mass_kg() {
            plant.set_mass_kg(mass);
        }
        if injector.changes_plant() {
            plant.set_friction(injector.plant_params(t).friction);
        }
        let (q, v, z) = plant.link();
        let y = injector.reading(t, sensor.read(q));
        let r = scenario.reference_n::<N>(t);
        let out = ctl.step_with(
            y,
            r,
            StepInput {
                applied_volts: applied,
                ..StepInput::default()
            },
        );
        let st = ctl.state();
        let v_dist = dist.voltage_at(t);
        let e_true = q - r.y_d;
        let fr = &st.friction[fc];
        let sample = Sample {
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
            x1_hat: st.x_hat[0],
            x2_hat: st.x_hat[1],
            theta2_norm: st.theta[1].norm(),
            mr: st.deadzone.mr,
            ml: st.deadzone.ml,
            dmr: st.deadzone.dmr,
            dml: st.deadzone.dml,
            sigma0: fr.sigma0,
            sigma3: fr.sigma3,
            sigma4: fr.sigma4,
            alpha: fr.alpha,
            z_hat: fr.z,
            extra: plant.extra(&st.x_hat, &ctl.errors(), st.theta[N - 1].norm()),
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
    let theta_norm = ctl.state().theta[1].norm();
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
        theta_norm,
    ))
}
