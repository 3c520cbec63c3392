//! The sampled-data closed loop: controller step, zero-order hold of the
//! voltage over `T`, plant sub-steps; per-instant records and metrics.

use std::ops::ControlFlow;

use bsmc_core::{BacksteppingSmc, Preset, StepInput};
use serde::Serialize;

use crate::error::SimError;
use crate::scenario::{PlantKind, Scenario};

macro_rules! columns {
    ($( $(#[doc = $doc:expr])* $name:ident ),* $(,)?) => {
        /// Everything known at one control instant (all SI units: rad, rad/s, V, Nm).
        #[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
        pub struct Sample {
            $( $(#[doc = $doc])* pub $name: f64, )*
            /// The order-`n` plants' columns ([`order_n_columns`]); none for the link.
            #[serde(skip)]
            pub extra: Extra,
        }

        /// A run's record: one vector per [`Sample`] field, one entry per control instant.
        #[derive(Clone, Debug, PartialEq, Default)]
        pub struct Recording {
            $( $(#[doc = $doc])* pub $name: Vec<f64>, )*
            /// The names of the order-`n` columns this run recorded
            /// ([`order_n_columns`]; empty for the paper's link).
            pub extra_names: &'static [&'static str],
            /// Their values, one vector per name.
            pub extra: Vec<Vec<f64>>,
        }

        impl Recording {
            /// Column names every run records, in order (an order-`n` run
            /// adds [`Recording::extra_names`]: see [`Recording::column_names`]).
            pub const COLUMNS: &'static [&'static str] = &[$(stringify!($name)),*];

            /// Appends one instant.
            pub fn push(&mut self, s: &Sample) {
                $( self.$name.push(s.$name); )*
                if !s.extra.names.is_empty() {
                    if self.extra_names != s.extra.names {
                        self.extra_names = s.extra.names;
                        self.extra = vec![Vec::new(); s.extra.names.len()];
                    }
                    for (col, v) in self.extra.iter_mut().zip(s.extra.values) {
                        col.push(v);
                    }
                }
            }

            /// A column by name.
            pub fn column(&self, name: &str) -> Option<&[f64]> {
                match name {
                    $( stringify!($name) => Some(&self.$name), )*
                    _ => self
                        .extra_names
                        .iter()
                        .position(|n| *n == name)
                        .and_then(|i| self.extra.get(i))
                        .map(Vec::as_slice),
                }
            }

            /// Every column this run recorded: [`Recording::COLUMNS`], then
            /// the order-`n` ones.
            pub fn column_names(&self) -> Vec<&'static str> {
                Self::COLUMNS
                    .iter()
                    .chain(self.extra_names)
                    .copied()
                    .collect()
            }

            /// Reserves room for `n` instants of the order-`n` columns `names`
            /// (failing like [`Recording::try_with_capacity`]).
            pub fn try_reserve_extra(&mut self, names: &'static [&'static str], n: u64) -> Result<(), SimError> {
                let bytes = n.saturating_mul(8 * names.len() as u64);
                let oom = |message: String| SimError::OutOfMemory {
                    what: format!("the order-n columns of {n} control steps"),
                    bytes,
                    message,
                };
                let n = usize::try_from(n).map_err(|e| oom(e.to_string()))?;
                self.extra_names = names;
                self.extra = vec![Vec::new(); names.len()];
                for c in &mut self.extra {
                    c.try_reserve_exact(n).map_err(|e| oom(e.to_string()))?;
                }
                Ok(())
            }

            /// Reserves room for `n` instants.
            pub fn with_capacity(n: usize) -> Self {
                Self { $( $name: Vec::with_capacity(n), )* ..Self::default() }
            }

            /// Reserves room for exactly `n` instants, failing with
            /// [`SimError::OutOfMemory`] (instead of aborting) if the
            /// allocator refuses. Pushing `n` instants then never reallocates.
            pub fn try_with_capacity(n: u64) -> Result<Self, SimError> {
                let bytes = n.saturating_mul(8 * Self::COLUMNS.len() as u64);
                let oom = |message: String| SimError::OutOfMemory {
                    what: format!("a recording of {n} control steps"),
                    bytes,
                    message,
                };
                let n = usize::try_from(n).map_err(|e| oom(e.to_string()))?;
                let mut r = Self::default();
                $( r.$name.try_reserve_exact(n).map_err(|e| oom(e.to_string()))?; )*
                Ok(r)
            }

            /// The columns, moved out, in [`Recording::column_names`] order.
            pub fn into_columns(self) -> Vec<(&'static str, Vec<f64>)> {
                let mut v = vec![$( (stringify!($name), self.$name), )*];
                v.extend(self.extra_names.iter().copied().zip(self.extra));
                v
            }
        }

        impl Sample {
            /// The values in [`Recording::COLUMNS`] order.
            pub fn values(&self) -> [f64; Recording::COLUMNS.len()] {
                [$(self.$name),*]
            }
        }
    };
}

columns! {
    /// Time (s).
    t,
    /// Measured angle (rad).
    y,
    /// Reference (rad).
    y_d,
    /// Tracking error `y - y_d` (rad).
    e,
    /// True angle (rad).
    q,
    /// True velocity (rad/s).
    v,
    /// True bristle deflection (rad).
    z,
    /// Applied (saturated) controller voltage (V).
    voltage,
    /// Desired deadzone output `V_d` (V).
    v_d,
    /// Voltage before saturation (V).
    v_unsat,
    /// Deadzone output `D(V)` of the controller voltage (V).
    d_v,
    /// Disturbance voltage (V).
    v_dist,
    /// True friction torque (Nm).
    friction,
    /// Estimated friction torque (Nm).
    friction_hat,
    /// Observer angle (rad).
    x1_hat,
    /// Observer velocity (rad/s).
    x2_hat,
    /// Surface `w2` (rad/s).
    w2,
    /// Sliding surface `s`.
    s,
    /// `||theta2||`.
    theta2_norm,
    /// `mr_hat`.
    mr,
    /// `ml_hat`.
    ml,
    /// `dmr_hat` (V).
    dmr,
    /// `dml_hat` (V).
    dml,
    /// `sigma0_hat`.
    sigma0,
    /// `sigma3_hat`.
    sigma3,
    /// `sigma4_hat`.
    sigma4,
    /// `alpha_hat`.
    alpha,
    /// `z_hat` (rad).
    z_hat,
    /// Backstepping share of the voltage (V).
    term_backstepping,
    /// Sliding-mode share (V).
    term_sliding_mode,
    /// FWNN share (V).
    term_fwnn,
    /// Friction-compensation share (V).
    term_friction,
    /// Deadzone-inverse share (V).
    term_deadzone,
    /// 1 if the voltage saturated.
    saturated,
    /// 1 if the step was rejected (fault).
    fault,
}

impl Sample {
    /// The columns a controller step gives, whatever the plant: the
    /// voltages, the terms, `w2`, `s`, `F_f_hat` and the fault flags (the
    /// others 0, for the caller to fill).
    pub(crate) fn from_output(out: &bsmc_core::StepOutput<f64>) -> Self {
        Self {
            voltage: out.voltage,
            v_d: out.v_desired,
            v_unsat: out.v_unsaturated,
            friction_hat: out.friction_hat,
            w2: out.w2,
            s: out.s,
            term_backstepping: out.terms.backstepping,
            term_sliding_mode: out.terms.sliding_mode,
            term_fwnn: out.terms.fwnn,
            term_friction: out.terms.friction,
            term_deadzone: out.terms.deadzone,
            saturated: f64::from(u8::from(out.faults.saturated)),
            fault: f64::from(u8::from(out.faults.rejected())),
            ..Self::default()
        }
    }
}

/// Most order-`n` columns a plant records.
pub const MAX_EXTRA_COLUMNS: usize = 7;

/// The columns an order-`n` plant records beyond [`Recording::COLUMNS`]
/// (where the link's columns take the link's states: `q`, `v` the link,
/// `x1_hat`, `x2_hat`, `w2`, `s` the first steps, `z`, `friction` and the
/// friction estimates those of the friction channel, `theta2_norm` channel
/// 2's FWNN):
/// - `x3_hat`, `x4_hat`: the observer's states 3 and 4, in the controller's
///   coordinates (docs/MODEL.md 9.13: motor-link `x3 = (n k_t / J) i`;
///   flexible-joint `x3 = (k/J) q2`, `x4 = (k/J) q2'`);
/// - `w3`, `w4`: the error surfaces `w_i = x_i_hat - lam_(i-1)`;
/// - `current`: the true armature current `i` (A, motor-link);
/// - `q_drive`, `v_drive`: the true drive angle `q2` and velocity `q2'`
///   (rad, rad/s, flexible-joint);
/// - `theta3_norm`, `theta4_norm`: the weight norm of the last channel's
///   FWNN, the one the shipped scenarios enable (`theta2_norm` is channel 2's).
pub fn order_n_columns(kind: PlantKind) -> &'static [&'static str] {
    match kind {
        PlantKind::Link => &[],
        PlantKind::MotorLink => &["x3_hat", "w3", "current", "theta3_norm"],
        PlantKind::FlexibleJoint => &[
            "x3_hat",
            "x4_hat",
            "w3",
            "w4",
            "q_drive",
            "v_drive",
            "theta4_norm",
        ],
    }
}

/// The order-`n` columns of one instant: their names ([`order_n_columns`])
/// and values, in that order (the rest of `values` unused).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Extra {
    /// Column names (empty for the paper's link).
    pub names: &'static [&'static str],
    /// Values, `values[i]` for `names[i]`.
    pub values: [f64; MAX_EXTRA_COLUMNS],
}

impl Extra {
    /// The value of column `name`, if this instant has it.
    pub fn get(&self, name: &str) -> Option<f64> {
        let i = self.names.iter().position(|n| *n == name)?;
        self.values.get(i).copied()
    }
}

/// The peak error after one disturbance event.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DisturbancePeak {
    /// Event time (s).
    pub time_secs: f64,
    /// `"pulse-start"` or `"mass-change"`.
    pub kind: &'static str,
    /// `max |e|` over `[time, time + 1 s)` (rad).
    pub peak_error_rad: f64,
}

/// What the metrics window `[metrics_start_secs, end]` of a run holds, and so
/// whether its window metrics were scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MetricsWindow {
    /// The run covered the whole window: the window metrics are scored.
    Full,
    /// The run diverged inside the window: the window metrics cover
    /// `[metrics_start_secs, diverged_at_secs]` only (and the run is never ranked).
    CutShort,
    /// The run diverged before the window started: no window metrics.
    DivergedBefore,
    /// The window holds no control instant (`metrics_start_secs` at or past
    /// the end of the run): no window metrics.
    Empty,
}

/// Summary metrics over `[metrics_start_secs, end]`.
///
/// The window metrics (`rms_error_rad`, `max_error_rad`,
/// `voltage_chatter_volts`, `rms_voltage_volts`, `deadzone_error_rms_volts`,
/// `saturation_fraction`, the friction fit) are `None` (`null` in JSON) when
/// [`Metrics::window`] is [`MetricsWindow::DivergedBefore`] or
/// [`MetricsWindow::Empty`]: such a run is not scored, never 0.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Scenario name.
    pub scenario: String,
    /// Preset name.
    pub preset: String,
    /// Simulated time (s).
    pub duration_secs: f64,
    /// Control steps run.
    pub steps: u64,
    /// What the metrics window holds (`"full"`, `"cut-short"`,
    /// `"diverged-before"`, `"empty"`).
    pub window: MetricsWindow,
    /// Control instants in the metrics window.
    pub window_steps: u64,
    /// RMS of the true tracking error `q - y_d` (rad; equals `y - y_d` with
    /// an ideal encoder); null when the window has no sample.
    pub rms_error_rad: Option<f64>,
    /// Max of `|q - y_d|` (rad); null when the window has no sample.
    pub max_error_rad: Option<f64>,
    /// Peak error within 1 s after each disturbance event.
    pub disturbance_peaks: Vec<DisturbancePeak>,
    /// Std of the per-sample voltage change (V); null with fewer than 3 window samples.
    pub voltage_chatter_volts: Option<f64>,
    /// RMS voltage (V); null when the window has no sample.
    pub rms_voltage_volts: Option<f64>,
    /// Pearson correlation of true and estimated friction (null without friction compensation).
    pub friction_correlation: Option<f64>,
    /// RMS(F_hat - F) / RMS(F) (null without friction compensation).
    pub friction_nrmse: Option<f64>,
    /// RMS of `D(V) - V_d` (V); null when the window has no sample.
    pub deadzone_error_rms_volts: Option<f64>,
    /// Fraction of window samples at the voltage limit; null when the window has no sample.
    pub saturation_fraction: Option<f64>,
    /// Rejected (faulted) steps.
    pub fault_steps: u64,
    /// Steps at which the observer re-synchronised after rejected measurements.
    pub resync_steps: u64,
    /// Plant sub-steps that were split (stiff bristles; `plant.integrator =
    /// "rk4"`), or adaptive steps rejected (`"adaptive"`).
    pub substep_splits: u64,
    /// Plant integration steps taken: RK4 steps (every piece of a split
    /// sub-step counted) or accepted adaptive steps.
    pub plant_steps: u64,
    /// `|e|` exceeded `divergence_rad` (the run stopped there).
    pub diverged: bool,
    /// Lost tracking (MODEL.md section 10): over the metrics window the RMS
    /// error exceeds half the RMS of the reference about `q0`, or the
    /// voltage is saturated on more than 1 % of the samples (not counting
    /// the 0.5 s after each disturbance event: a pulse's start and end, a
    /// payload change), or the run diverged. Catches what `diverged` misses:
    /// a loop pinned at the voltage limit, a link that never moves. Null
    /// when the window has no sample.
    pub lost_tracking: Option<bool>,
    /// When it diverged (s).
    pub diverged_at_secs: Option<f64>,
    /// `||theta2||` at the end.
    pub final_theta2_norm: f64,
}

impl Metrics {
    /// `true` if the run's window metrics are complete: it covered the whole
    /// window without diverging (its numbers are shown; whether it may be
    /// ranked is [`Metrics::ranked`]).
    pub fn scored(&self) -> bool {
        self.window == MetricsWindow::Full && !self.diverged
    }

    /// `true` if the run may be ranked: [`Metrics::scored`] and it kept
    /// tracking (`lost_tracking == Some(false)`, MODEL.md section 10). A run
    /// that lost tracking is never ranked: the paper's disturbed runs at q0 =
    /// 0, whose payload step leaves every preset 3.1-9.3 mrad RMS off a 5 mrad
    /// sine, are shown and not ranked.
    pub fn ranked(&self) -> bool {
        self.scored() && self.lost_tracking == Some(false)
    }

    /// The RMS error of a [`Metrics::ranked`] run (`None` otherwise): what
    /// rankings compare.
    pub fn ranked_rms_error_rad(&self) -> Option<f64> {
        self.rms_error_rad.filter(|_| self.ranked())
    }
}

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

#[derive(Default)]
struct Moments {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
    sdd: f64,
}

/// Runs one closed loop. With `opts.record`, the recording is checked
/// against [`crate::MAX_RECORDED_VALUES`] and allocated at its full size
/// ([`Recording::try_with_capacity`]) before the first step: too long a
/// recording is a [`SimError::Config`], a refused allocation a
/// [`SimError::OutOfMemory`], never an abort.
pub fn run(scenario: &Scenario, preset: Preset, opts: RunOptions) -> Result<RunResult, SimError> {
    run_until(scenario, preset, opts, || false).map(|(r, _)| r)
}

/// [`run`] that stops early when `stop()` returns true (it is asked after
/// every control instant): returns the result so far and whether it stopped.
/// For cancelling runs from another thread (a flag `stop` reads).
pub fn run_until(
    scenario: &Scenario,
    preset: Preset,
    opts: RunOptions,
    mut stop: impl FnMut() -> bool,
) -> Result<(RunResult, bool), SimError> {
    let mut rec = if opts.record {
        let b = scenario.budget(opts.t_end, true)?;
        let mut r = Recording::try_with_capacity(b.control_steps)?;
        let extra = order_n_columns(scenario.plant.kind);
        if !extra.is_empty() {
            r.try_reserve_extra(extra, b.control_steps)?;
        }
        Some(r)
    } else {
        None
    };
    let mut stopped = false;
    let metrics = run_with_stop(scenario, preset, opts, |s| {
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
            preset,
            steps: done,
            dt,
            friction_compensation: cfg.switches.friction_compensation,
            substep_splits: plant.splits(),
            plant_steps: plant.steps(),
        },
        ctl.estimates().theta2_norm,
    ))
}

/// The metrics of a run, accumulated one control instant at a time (every
/// plant's runner shares them).
pub(crate) struct Tally {
    metrics_start_secs: f64,
    divergence_rad: f64,
    diverged_at: Option<f64>,
    peaks: Vec<DisturbancePeak>,
    sum_e2: f64,
    max_e: f64,
    n_win: u64,
    sum_v2: f64,
    sum_dz2: f64,
    n_sat: u64,
    faults: u64,
    resyncs: u64,
    fm: Moments,
    chatter: Moments,
    last_v: Option<f64>,
    /// Operating point (the reference's RMS is taken about it).
    q0: f64,
    /// Sum of `(y_d - q0)^2` over the window.
    sum_ref2: f64,
    /// The disturbance events (s) whose following 0.5 s do not count as
    /// saturation for lost tracking.
    events: Vec<f64>,
    /// Saturated window samples outside those 0.5 s.
    n_sat_counted: u64,
}

/// What [`Tally::finish`] needs besides the tally.
pub(crate) struct Finish<'a> {
    pub scenario: &'a Scenario,
    pub preset: Preset,
    pub steps: u64,
    pub dt: f64,
    pub friction_compensation: bool,
    pub substep_splits: u64,
    pub plant_steps: u64,
}

impl Tally {
    /// An empty tally with one peak per disturbance event before `duration`.
    pub(crate) fn new(scenario: &Scenario, duration: f64) -> Self {
        let dist = &scenario.disturbances;
        let mut events: Vec<(f64, &'static str)> = Vec::new();
        for p in &dist.voltage_pulses {
            // the 1 s window after a pulse's start covers its end (pulses are shorter)
            events.push((p.start_secs, "pulse-start"));
        }
        for m in &dist.mass_changes {
            events.push((m.time_secs, "mass-change"));
        }
        events.retain(|(t, _)| *t < duration);
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let peaks = events
            .iter()
            .map(|(t, k)| DisturbancePeak {
                time_secs: *t,
                kind: k,
                peak_error_rad: 0.0,
            })
            .collect();
        Self {
            metrics_start_secs: scenario.metrics_start_secs,
            divergence_rad: scenario.divergence_rad,
            diverged_at: None,
            peaks,
            sum_e2: 0.0,
            max_e: 0.0,
            n_win: 0,
            sum_v2: 0.0,
            sum_dz2: 0.0,
            n_sat: 0,
            faults: 0,
            resyncs: 0,
            fm: Moments::default(),
            chatter: Moments::default(),
            last_v: None,
            q0: scenario.q0_rad,
            sum_ref2: 0.0,
            events: dist
                .voltage_pulses
                .iter()
                .flat_map(|p| [p.start_secs, p.end_secs])
                .chain(dist.mass_changes.iter().map(|m| m.time_secs))
                .collect(),
            n_sat_counted: 0,
        }
    }

    /// One control instant: its sample, the true error `q - y_d` and the
    /// step's fault flags. Returns `true` if the run diverged there (`|e|`
    /// beyond `divergence_rad`, or NaN): the loop stops.
    pub(crate) fn observe(
        &mut self,
        sample: &Sample,
        e_true: f64,
        faults: &bsmc_core::Faults,
    ) -> bool {
        let t = sample.t;
        if faults.rejected() {
            self.faults += 1;
        }
        if faults.observer_resync {
            self.resyncs += 1;
        }
        for p in self.peaks.iter_mut() {
            if t >= p.time_secs && t < p.time_secs + 1.0 {
                p.peak_error_rad = p.peak_error_rad.max(e_true.abs());
            }
        }
        if t >= self.metrics_start_secs {
            self.n_win += 1;
            self.sum_e2 += e_true * e_true;
            self.max_e = self.max_e.max(e_true.abs());
            self.sum_v2 += sample.voltage * sample.voltage;
            let de = sample.d_v - sample.v_d;
            self.sum_dz2 += de * de;
            if faults.saturated {
                self.n_sat += 1;
                if !self.events.iter().any(|&e| t >= e && t < e + 0.5) {
                    self.n_sat_counted += 1;
                }
            }
            let r = sample.y_d - self.q0;
            self.sum_ref2 += r * r;
            let (x, yh) = (sample.friction, sample.friction_hat);
            let fm = &mut self.fm;
            fm.n += 1.0;
            fm.sx += x;
            fm.sy += yh;
            fm.sxx += x * x;
            fm.syy += yh * yh;
            fm.sxy += x * yh;
            fm.sdd += (yh - x) * (yh - x);
            if let Some(lv) = self.last_v {
                let d = sample.voltage - lv;
                self.chatter.n += 1.0;
                self.chatter.sx += d;
                self.chatter.sxx += d * d;
            }
            self.last_v = Some(sample.voltage);
        }
        // metrics and divergence use the true error: a faulty encoder must not hide it
        let diverged = e_true.is_nan() || e_true.abs() > self.divergence_rad;
        if diverged {
            self.diverged_at = Some(t);
        }
        diverged
    }

    /// The run's metrics; `final_theta_norm` is the FWNN weight norm at the end.
    pub(crate) fn finish(self, f: Finish<'_>, final_theta_norm: f64) -> Metrics {
        let n_win = self.n_win;
        let window = match (n_win > 0, self.diverged_at.is_some()) {
            (true, false) => MetricsWindow::Full,
            (true, true) => MetricsWindow::CutShort,
            (false, true) => MetricsWindow::DivergedBefore,
            (false, false) => MetricsWindow::Empty,
        };
        let nw = n_win as f64;
        let scored = n_win > 0;
        let rms = |s: f64| scored.then(|| (s / nw).sqrt());
        let fm = &self.fm;
        let (friction_correlation, friction_nrmse) = if f.friction_compensation && fm.n > 1.0 {
            let cov = fm.sxy - fm.sx * fm.sy / fm.n;
            let vx = fm.sxx - fm.sx * fm.sx / fm.n;
            let vy = fm.syy - fm.sy * fm.sy / fm.n;
            let corr = if vx > 0.0 && vy > 0.0 {
                Some(cov / (vx * vy).sqrt())
            } else {
                None
            };
            let nrmse = if fm.sxx > 0.0 {
                Some((fm.sdd / fm.sxx).sqrt())
            } else {
                None
            };
            (corr, nrmse)
        } else {
            (None, None)
        };
        // lost tracking: half the reference's RMS about q0 (when it moves at
        // all), 1 % saturated outside the events' 0.5 s, or diverged
        let lost_tracking = scored.then(|| {
            let rms_e = (self.sum_e2 / nw).sqrt();
            let rms_ref = (self.sum_ref2 / nw).sqrt();
            self.diverged_at.is_some()
                || (rms_ref > 0.0 && (rms_e.is_nan() || rms_e > 0.5 * rms_ref))
                || self.n_sat_counted as f64 > 0.01 * nw
        });
        let chatter = &self.chatter;
        let chatter_std = (chatter.n > 1.0).then(|| {
            let mean = chatter.sx / chatter.n;
            ((chatter.sxx / chatter.n - mean * mean).max(0.0)).sqrt()
        });
        Metrics {
            scenario: f.scenario.name.clone(),
            preset: f.preset.name().to_string(),
            duration_secs: f.steps as f64 * f.dt,
            steps: f.steps,
            window,
            window_steps: n_win,
            rms_error_rad: rms(self.sum_e2),
            max_error_rad: scored.then_some(self.max_e),
            disturbance_peaks: self.peaks,
            voltage_chatter_volts: chatter_std,
            rms_voltage_volts: rms(self.sum_v2),
            friction_correlation,
            friction_nrmse,
            deadzone_error_rms_volts: rms(self.sum_dz2),
            saturation_fraction: scored.then(|| self.n_sat as f64 / nw),
            fault_steps: self.faults,
            resync_steps: self.resyncs,
            substep_splits: f.substep_splits,
            plant_steps: f.plant_steps,
            diverged: self.diverged_at.is_some(),
            lost_tracking: lost_tracking.or(self.diverged_at.map(|_| true)),
            diverged_at_secs: self.diverged_at,
            final_theta2_norm: final_theta_norm,
        }
    }
}
