//! Simulated runs as MCAP logs: the simulator's [`Sample`] mapped onto the
//! `bsmc-log` records, and a runner that logs every control instant.
//!
//! The mapping is kept here (not in `bsmc-log`, which depends on the core
//! only, nor in the CLI) so the CLI, `bsmc reproduce` and the Python
//! bindings write the same files.
//!
//! ```
//! use std::io::Cursor;
//! use bsmc_sim::run_logged;
//! use bsmc_log::{LogOptions, Logger};
//! use bsmc_sim::{RunOptions, Scenario};
//!
//! let scenario = Scenario::load("paper-sim").unwrap();
//! let mut log = Logger::new(Cursor::new(Vec::new()), LogOptions::new()).unwrap();
//! let opts = RunOptions { t_end: Some(0.2), record: false };
//! let metrics = run_logged(&scenario, bsmc_core::Preset::Bsdfc, opts, &mut log, |_| {}).unwrap();
//! let bytes = log.finish().unwrap().into_inner();
//! let n = mcap::MessageStream::new(&bytes).unwrap().count() as u64;
//! assert_eq!(n, 5 * metrics.steps); // five channels, one message per step each
//! ```

use std::ops::ControlFlow;

use crate::{
    run_law_with_stop, Baseline, LoopLaw, Metrics, RunOptions, Sample, Scenario, SimError,
};
/// One control instant as the five records (bsmc-log's, where the loggers take it).
#[doc(inline)]
pub use bsmc_log::StepRecords;
use bsmc_log::{
    ControlRecord, DeadzoneRecord, EstimatesRecord, FaultsRecord, FrictionRecord, LogError,
    LogSink, MeasurementRecord, PlantRecord, ReferenceRecord, RunInfo, TermsRecord,
};

/// Maps a [`Sample`] onto the records. The reference's derivatives come from
/// the scenario (the sample holds `y_d` only); `theta1_norm` is left out (the
/// sample does not hold it); the fault kind is told apart by the inputs'
/// finiteness, as the controller does.
pub fn records_from_sample(scenario: &Scenario, s: &Sample) -> StepRecords {
    let r = scenario.reference_at(s.t);
    let rejected = s.fault != 0.0;
    // the order-n columns: present exactly where the plant records them
    let x = |name: &str| s.extra.get(name);
    let finite_inputs = [s.y, s.y_d, r.y_d_dot, r.y_d_ddot]
        .iter()
        .all(|x| x.is_finite());
    StepRecords {
        reference: ReferenceRecord {
            y_d: s.y_d,
            y_d_dot: r.y_d_dot,
            y_d_ddot: r.y_d_ddot,
        },
        measurement: MeasurementRecord { y: s.y },
        control: ControlRecord {
            voltage: s.voltage,
            v_desired: s.v_d,
            v_unsaturated: s.v_unsat,
            terms: TermsRecord {
                backstepping: s.term_backstepping,
                sliding_mode: s.term_sliding_mode,
                fwnn: s.term_fwnn,
                friction: s.term_friction,
                deadzone: s.term_deadzone,
            },
            w1: s.e,
            w2: s.w2,
            s: s.s,
            w3: x("w3"),
            w4: x("w4"),
            friction_hat: s.friction_hat,
            faults: FaultsRecord {
                non_finite_input: rejected && !finite_inputs,
                numerical: rejected && finite_inputs,
                saturated: s.saturated != 0.0,
                rejected,
                // a simulated loop steps at exactly its period
                timing: false,
            },
        },
        estimates: EstimatesRecord {
            x1_hat: s.x1_hat,
            x2_hat: s.x2_hat,
            x3_hat: x("x3_hat"),
            x4_hat: x("x4_hat"),
            theta1_norm: None,
            theta2_norm: s.theta2_norm,
            theta3_norm: x("theta3_norm"),
            theta4_norm: x("theta4_norm"),
            deadzone: DeadzoneRecord {
                mr: s.mr,
                ml: s.ml,
                dmr: s.dmr,
                dml: s.dml,
            },
            friction: FrictionRecord {
                sigma0: s.sigma0,
                sigma3: s.sigma3,
                sigma4: s.sigma4,
                alpha: s.alpha,
                z: s.z_hat,
            },
        },
        plant: PlantRecord {
            q: s.q,
            v: s.v,
            z: s.z,
            friction: s.friction,
            d_v: s.d_v,
            v_dist: s.v_dist,
            current: x("current"),
            q_drive: x("q_drive"),
            v_drive: x("v_drive"),
        },
    }
}

/// Logs one control instant on the five channels.
pub fn log_sample<L: LogSink + ?Sized>(
    log: &mut L,
    scenario: &Scenario,
    s: &Sample,
) -> Result<(), LogError> {
    let r = records_from_sample(scenario, s);
    log.log_step_and_plant(s.t, &r)
}

/// The run's metadata: scenario, preset (or baseline), this program's
/// version, the full controller configuration (a baseline's
/// [`bsmc_core::PidConfig`] or [`bsmc_core::LadrcConfig`], with its `law`)
/// and the scenario definition.
pub fn run_info(
    scenario: &Scenario,
    law: impl Into<LoopLaw>,
    opts: RunOptions,
) -> Result<RunInfo, SimError> {
    let law = law.into();
    let definition = serde_json::to_value(scenario).map_err(|e| SimError::Serialize {
        what: "the scenario",
        message: e.to_string(),
    })?;
    let info = RunInfo::new(scenario.name.clone(), law.name())
        .application(concat!("bsmc ", env!("CARGO_PKG_VERSION")));
    // the configuration the run's controller is built from, of its order
    let info = match law {
        LoopLaw::Baseline(b) => {
            // by hand: bsmc-sim builds the core without its `serde` feature
            let (config, debug) = match b {
                Baseline::Pid => {
                    let c = scenario.pid_config()?;
                    let config = serde_json::json!({
                        "law": b.name(),
                        "dt_secs": c.dt_secs,
                        "v_max_volts": c.v_max_volts,
                        "kp": c.kp,
                        "ki": c.ki,
                        "kd": c.kd,
                        "derivative_filter_secs": c.derivative_filter_secs,
                        "feed_forward_gain": c.feed_forward_gain,
                        "fault_output": format!("{:?}", c.fault_output),
                    });
                    (config, format!("{c:?}"))
                }
                Baseline::Ladrc => {
                    let c = scenario.ladrc_config()?;
                    let config = serde_json::json!({
                        "law": b.name(),
                        "order": scenario.order(),
                        "dt_secs": c.dt_secs,
                        "v_max_volts": c.v_max_volts,
                        "omega_c": c.omega_c,
                        "omega_o": c.omega_o,
                        "b0": c.b0,
                        "fault_output": format!("{:?}", c.fault_output),
                    });
                    (config, format!("{c:?}"))
                }
            };
            let mut info = info;
            info.controller = Some(config);
            info.controller_debug = Some(debug);
            info
        }
        LoopLaw::Preset(preset) => {
            let (config, debug) = scenario.config_record(preset)?;
            let mut info = info;
            info.controller = Some(config);
            info.controller_debug = Some(debug);
            info
        }
    };
    Ok(info
        .scenario_definition(definition)
        .with("description", scenario.description.clone())
        .with(
            "t_end_secs",
            opts.t_end.unwrap_or(scenario.duration_secs).to_string(),
        ))
}

/// A failed logged run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The simulation could not run.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The log could not be written.
    #[error("log: {0}")]
    Log(#[from] LogError),
}

/// Runs one closed loop ([`crate::run_with`]) and logs it: the run's metadata first,
/// every control instant on the five channels, the metrics last. `also` sees
/// every sample after it is logged (to record or pace the run). The log is
/// left open: finish it with its `finish` or `close`.
///
/// The run stops at the first log error (it does not go on to its end),
/// which is returned.
pub fn run_logged<L: LogSink + ?Sized>(
    scenario: &Scenario,
    law: impl Into<LoopLaw>,
    opts: RunOptions,
    log: &mut L,
    mut also: impl FnMut(&Sample),
) -> Result<Metrics, ExportError> {
    let law = law.into();
    log.write_run_info(&run_info(scenario, law, opts)?)?;
    let mut failed: Option<LogError> = None;
    let metrics = run_law_with_stop(scenario, law, opts, |s| {
        if let Err(e) = log_sample(log, scenario, s) {
            failed = Some(e);
            return ControlFlow::Break(());
        }
        also(s);
        ControlFlow::Continue(())
    })?;
    if let Some(e) = failed {
        return Err(e.into());
    }
    let summary = serde_json::to_value(&metrics).map_err(LogError::from)?;
    log.write_summary_value(&summary)?;
    Ok(metrics)
}
