//! The baselines' closed loop (issue 31): PID or linear ADRC of the plant's
//! order in place of the paper's law, on every plant, with the same sensor,
//! disturbances, records and metrics, so that a comparison differs in the
//! controller alone.

use std::ops::ControlFlow;

use bsmc_core::{Ladrc, LadrcConfig, Pid, PidConfig, Preset, ReferenceN, StepInput, StepOutput};
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::closed_loop::{run_loop, LoopRun, LoopStep};
use crate::dispatch::{AtOrder, OrderParts};
use crate::error::SimError;
use crate::metrics::Metrics;
use crate::runner::{RunOptions, RunResult};
use crate::sample::{Recording, Sample};
use crate::scenario::Scenario;
use crate::sim_plant::SimPlant;

/// A baseline controller: what a joint runs today.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Baseline {
    /// PID on the measured angle, filtered derivative, anti-windup,
    /// feed-forward through the nominal input gain ([`bsmc_core::Pid`]).
    Pid,
    /// Linear ADRC of the plant's order ([`bsmc_core::Ladrc`]).
    Ladrc,
}

impl Baseline {
    /// Both, in report order.
    pub const ALL: [Baseline; 2] = [Baseline::Pid, Baseline::Ladrc];

    /// Its name (`pid`, `ladrc`).
    pub const fn name(self) -> &'static str {
        match self {
            Baseline::Pid => "pid",
            Baseline::Ladrc => "ladrc",
        }
    }
}

impl std::str::FromStr for Baseline {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "pid" => Ok(Baseline::Pid),
            "ladrc" => Ok(Baseline::Ladrc),
            other => Err(format!("unknown baseline {other:?}: pid or ladrc")),
        }
    }
}

impl std::fmt::Display for Baseline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Scenario {
    /// The nominal model's input gain `b0` ((rad/s^n)/V): the link's `K_u /
    /// J`, an order-`n` chain's `b_u`, times `baseline.b0_scale`.
    pub fn baseline_b0(&self) -> Result<f64, SimError> {
        struct B0;
        impl AtOrder for B0 {
            type Output = Result<f64, SimError>;
            fn at<const N: usize, P>(self, parts: OrderParts<'_, N, P>) -> Self::Output
            where
                bsmc_core::Order<N>: bsmc_core::SupportedOrder,
            {
                Ok(parts.config(Preset::Bc)?.nominal.b_u_hat)
            }
        }
        Ok(self.at_order(B0)? * self.baseline.b0_scale)
    }

    /// The gain PID designs with, on every plant: the rigid joint's
    /// double integrator `q'' = K_u / J_total V` of the nominal model (`K_u
    /// = n k_t / R_m`; `J_total` the link's inertia, plus the drive's on the
    /// flexible joint; the motor-link's electrical pole is far above the
    /// loop's bandwidth), times `baseline.b0_scale`. PID does not know the
    /// plant's order: it runs as the double integrator's PID everywhere.
    pub fn pid_b0(&self) -> f64 {
        let lp = self.nominal_link_params();
        let k_u = lp.gear_ratio * lp.torque_constant_nm_per_a / lp.resistance_ohm;
        k_u / self.nominal_rigid_inertia() * self.baseline.b0_scale
    }

    /// The PID's configuration: `[baseline]`'s gains, each unset one from
    /// the bandwidth rule ([`PidConfig::for_bandwidth`] on [`Self::pid_b0`]).
    pub fn pid_config(&self) -> Result<PidConfig<f64>, SimError> {
        let b = &self.baseline;
        let mut c = PidConfig::for_bandwidth(
            self.controller.dt_secs,
            self.controller.v_max_volts,
            self.pid_b0(),
            b.pid_omega_rad_s,
        );
        c.kp = b.pid_kp.unwrap_or(c.kp);
        c.ki = b.pid_ki.unwrap_or(c.ki);
        c.kd = b.pid_kd.unwrap_or(c.kd);
        c.derivative_filter_secs = b.pid_filter_secs.unwrap_or(c.derivative_filter_secs);
        c.validate()
            .map_err(|e| baseline_error(e, "baseline.pid_"))?;
        Ok(c)
    }

    /// The linear ADRC's configuration: `omega_c`, `omega_o`, `b0`.
    pub fn ladrc_config(&self) -> Result<LadrcConfig<f64>, SimError> {
        let b = &self.baseline;
        let mut c = LadrcConfig::for_bandwidth(
            self.controller.dt_secs,
            self.controller.v_max_volts,
            self.baseline_b0()?,
            b.omega_c_rad_s,
        );
        c.omega_o = b.omega_o_rad_s;
        c.validate().map_err(|e| baseline_error(e, "baseline."))?;
        Ok(c)
    }

    /// The scenario with every PID gain written out (from the bandwidth
    /// rule where unset): what `bsmc tune -p pid` starts from.
    pub fn with_pid_gains_resolved(&self) -> Result<Scenario, SimError> {
        let c = self.pid_config()?;
        let mut s = self.clone();
        s.baseline.pid_kp = Some(c.kp);
        s.baseline.pid_ki = Some(c.ki);
        s.baseline.pid_kd = Some(c.kd);
        s.baseline.pid_filter_secs = Some(c.derivative_filter_secs);
        Ok(s)
    }
}

fn baseline_error(e: bsmc_core::ConfigError, prefix: &str) -> SimError {
    SimError::Config {
        field: format!("{prefix}{}", e.field()),
        message: e.to_string(),
    }
}

/// The two laws behind one step (PID of the double integrator on every
/// plant, LADRC of the plant's order).
// one per run, on the stack of the loop: its size does not matter
#[allow(clippy::large_enum_variant)]
enum Law<const N: usize> {
    Pid(Pid<f64, 2>),
    Ladrc(Ladrc<f64, N>),
}

impl<const N: usize> Law<N> {
    fn new(s: &Scenario, b: Baseline) -> Result<Self, SimError> {
        Ok(match b {
            Baseline::Pid => {
                Law::Pid(Pid::new(s.pid_config()?).map_err(|e| baseline_error(e, "baseline.pid_"))?)
            }
            Baseline::Ladrc => Law::Ladrc(
                Ladrc::new(s.ladrc_config()?).map_err(|e| baseline_error(e, "baseline."))?,
            ),
        })
    }
}

impl<const N: usize> LoopStep<N> for Law<N> {
    fn step(&mut self, y: f64, r: ReferenceN<f64, N>, input: StepInput<f64>) -> StepOutput<f64> {
        match self {
            Law::Pid(c) => {
                let d = |i: usize| r.derivatives.get(i).copied().unwrap_or(0.0);
                c.step_with(
                    y,
                    ReferenceN {
                        y_d: r.y_d,
                        derivatives: [d(0), d(1)],
                    },
                    input,
                )
            }
            Law::Ladrc(c) => c.step_with(y, r, input),
        }
    }

    /// The baselines estimate nothing: the estimate columns stay 0, the
    /// order-n ones NaN but the plant's states.
    fn fill<P: SimPlant>(&self, plant: &P, s: &mut Sample) {
        s.extra = plant.extra(&SVector::<f64, N>::zeros(), &[f64::NAN; N], f64::NAN);
    }

    fn theta_norm(&self) -> f64 {
        0.0
    }
}

/// Runs a baseline's closed loop on the scenario's plant, handing every
/// control instant to `sink` (which may end the run), as
/// [`crate::run_with_stop`] does for a preset. The estimate columns
/// (`x1_hat`, the deadzone and friction estimates, ...) are 0: the
/// baselines estimate none of them. The scenario's `[[faults]]` and
/// `controller.report_applied` act as for the presets (the same loop,
/// `closed_loop.rs`).
pub fn run_baseline_with_stop(
    scenario: &Scenario,
    baseline: Baseline,
    opts: RunOptions,
    mut sink: impl FnMut(&Sample) -> ControlFlow<()>,
) -> Result<Metrics, SimError> {
    let steps = scenario.budget(opts.t_end, false)?.control_steps;
    let duration = opts.t_end.unwrap_or(scenario.duration_secs);
    scenario.at_order(BaselineLoop {
        baseline,
        steps,
        duration,
        sink: &mut sink,
    })
}

/// A baseline in the loop, at the scenario's order.
struct BaselineLoop<'s, S> {
    baseline: Baseline,
    steps: u64,
    duration: f64,
    sink: &'s mut S,
}

impl<S: FnMut(&Sample) -> ControlFlow<()>> AtOrder for BaselineLoop<'_, S> {
    type Output = Result<Metrics, SimError>;
    fn at<const N: usize, P: SimPlant>(self, parts: OrderParts<'_, N, P>) -> Self::Output {
        let scenario = parts.scenario;
        let mut law = Law::<N>::new(scenario, self.baseline)?;
        let run = LoopRun {
            scenario,
            name: self.baseline.name(),
            friction_compensation: false,
            steps: self.steps,
            duration: self.duration,
        };
        // the order-n reference at every order (OrderParts::reference)
        Ok(run_loop(
            run,
            &mut law,
            parts.plant(),
            |t| scenario.reference_n::<N>(t),
            &mut *self.sink,
        ))
    }
}

/// [`run_baseline_with_stop`] to the end, metrics only.
pub fn run_baseline(
    scenario: &Scenario,
    baseline: Baseline,
    opts: RunOptions,
) -> Result<Metrics, SimError> {
    run_baseline_with_stop(scenario, baseline, opts, |_| ControlFlow::Continue(()))
}

/// What runs in the loop: one of the paper's presets or a baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LoopLaw {
    /// The paper's law ([`crate::run_with_stop`]).
    Preset(Preset),
    /// A baseline ([`run_baseline_with_stop`]).
    Baseline(Baseline),
}

impl LoopLaw {
    /// Every name `--preset` / `--presets` takes.
    pub const NAMES: [&'static str; 7] = ["bc", "bsc", "bsdc", "bdfc", "bsdfc", "pid", "ladrc"];

    /// Its name.
    pub const fn name(self) -> &'static str {
        match self {
            LoopLaw::Preset(p) => p.name(),
            LoopLaw::Baseline(b) => b.name(),
        }
    }

    /// The preset, if it is one.
    pub const fn preset(self) -> Option<Preset> {
        match self {
            LoopLaw::Preset(p) => Some(p),
            LoopLaw::Baseline(_) => None,
        }
    }
}

impl From<Preset> for LoopLaw {
    fn from(p: Preset) -> Self {
        LoopLaw::Preset(p)
    }
}

impl From<Baseline> for LoopLaw {
    fn from(b: Baseline) -> Self {
        LoopLaw::Baseline(b)
    }
}

impl std::str::FromStr for LoopLaw {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if let Ok(p) = s.trim().parse::<Preset>() {
            return Ok(LoopLaw::Preset(p));
        }
        s.parse::<Baseline>().map(LoopLaw::Baseline).map_err(|_| {
            format!(
                "unknown controller {s:?}: one of {}",
                Self::NAMES.join(", ")
            )
        })
    }
}

impl std::fmt::Display for LoopLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Runs a preset's or a baseline's closed loop (metrics only).
pub fn run_law(scenario: &Scenario, law: LoopLaw, opts: RunOptions) -> Result<Metrics, SimError> {
    run_law_with_stop(scenario, law, opts, |_| ControlFlow::Continue(()))
}

/// [`crate::run_with_stop`] or [`run_baseline_with_stop`].
pub fn run_law_with_stop(
    scenario: &Scenario,
    law: LoopLaw,
    opts: RunOptions,
    sink: impl FnMut(&Sample) -> ControlFlow<()>,
) -> Result<Metrics, SimError> {
    match law {
        LoopLaw::Preset(p) => crate::run_with_stop(scenario, p, opts, sink),
        LoopLaw::Baseline(b) => run_baseline_with_stop(scenario, b, opts, sink),
    }
}

/// [`crate::run_until`] for a preset or a baseline: the metrics and, if
/// `opts.record`, the recording (a baseline estimates nothing: its estimate
/// columns are 0, as [`run_baseline_with_stop`] says), stopped early once `stop()`
/// is true (asked after every step; the `bool` says whether it was).
pub fn run_law_until(
    scenario: &Scenario,
    law: LoopLaw,
    opts: RunOptions,
    mut stop: impl FnMut() -> bool,
) -> Result<(RunResult, bool), SimError> {
    let mut rec = if opts.record {
        Some(Recording::try_for(scenario, opts.t_end)?)
    } else {
        None
    };
    let mut stopped = false;
    let metrics = run_law_with_stop(scenario, law, opts, |s| {
        if let Some(r) = rec.as_mut() {
            r.push(s);
        }
        if stop() {
            stopped = true;
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })?;
    Ok((
        RunResult {
            metrics,
            recording: rec,
        },
        stopped,
    ))
}
