//! Simulator of the Scorbot link of Han & Lee (2013) for `bsmc-core`:
//! the plant (deadzone on the voltage, elasto-plastic friction, gravity),
//! the sampled-data loop (zero-order hold; adaptive Dormand–Prince 5(4) steps,
//! or fixed RK4 sub-steps), scenarios as TOML
//! files, and closed-loop runs with metrics. Two plants of higher order
//! built from the same link, `motor-link` (n = 3) and `flexible-joint`
//! (n = 4), run the order-`n` controller through the same loop and metrics
//! (`plant.kind` and `[order_n]` in a scenario; docs/MODEL.md 9.13).
//!
//! How a run flows: a [`Scenario`] (TOML, `--set`) is dispatched once at
//! its plant's order ([`Scenario::at_order`], `dispatch.rs`: the plant, the
//! paper's law for a preset and its reference, handed to [`AtOrder`] code);
//! the one loop (`closed_loop.rs`) reads the link angle through the sensor
//! ([`Sensor`]) and the `[[faults]]` ([`FaultInjector`]), steps the law,
//! holds the voltage over `T` while the plant ([`SimPlant`]) integrates,
//! and hands every instant ([`Sample`]) to the metrics and the caller's
//! sink ([`run_with`], [`run_logged`] for MCAP). Code that keeps a plant
//! or a controller between calls holds [`AnyPlant`] and [`AnyController`].
//!
//! ```
//! use bsmc_sim::{run, RunOptions, Scenario};
//! use bsmc_core::Preset;
//!
//! let scenario = Scenario::load("paper-sim").unwrap();
//! let result = run(&scenario, Preset::Bsdfc, RunOptions { t_end: Some(3.0), record: true }).unwrap();
//! assert!(!result.metrics.diverged);
//! assert_eq!(result.recording.unwrap().t.len(), 1500);
//! ```
#![deny(missing_docs)]

// The modules are private: every public item is exported once, here.
mod analysis;
mod analysis_baseline;
mod any_baseline;
mod any_controller;
mod closed_loop;
mod dispatch;
mod error;
mod excite;
mod faults;
mod higher_order;
mod identify;
mod mcap_export;
mod metrics;
mod ode;
mod plant;
mod runner;
mod runner_baseline;
mod sample;
mod scenario;
mod sensor;
mod sim_plant;
mod tune;

pub use analysis::{
    analyze_config, analyze_order_n, analyze_scenario, nominal_radius, radius_grid, render,
    Analysis, Eigen, GridAxis, JointCheck, Margin, NoiseGainReport,
};
pub use analysis_baseline::{analyze_baseline, baseline_loop, BaselineAnalysis};
pub use any_baseline::{AnyLadrc, AnyOrder, AnyPid};
pub use any_controller::AnyController;
pub use dispatch::{AtOrder, ConfigRecord, OrderParts};
pub use error::{derived_from, scenario_key, SimError};
pub use excite::{
    check_excitable, design_excitation, excitation_scenario, Excitation, ExciteSpec, Segment,
    EXCITE_PRESET,
};
pub use faults::{FaultInjector, FaultKind, FaultSpec};
pub use higher_order::{FlexibleJoint, FlexibleJointState, JointParams, MotorLink, MotorLinkState};
pub use identify::{
    identify, identify_with_stop, order_n_note, residuals_and_jacobian, AccelModel, CsvColumns,
    Estimate, Fit, IdentifyError, IdentifyOptions, ModelCheck, ReportRow, RunData, RunSummary,
    WindowFit, FOLDS, MAX_DISPERSION, MAX_PREDICTION_RATIO, MAX_SPREAD, N_PARAMS, PARAM_NAMES,
    PARAM_UNITS,
};
pub use mcap_export::{
    log_sample, records_from_sample, run_info, run_logged, ExportError, StepRecords,
};
pub use metrics::{DisturbancePeak, Metrics, MetricsWindow};
pub use plant::{Integrator, LinkParams, MassGeometry, Plant, PlantState, Tolerance, MAX_SPLIT};
pub use runner::{run, run_until, run_with, run_with_stop, RunOptions, RunResult};
pub use runner_baseline::{
    run_baseline, run_baseline_with_stop, run_law, run_law_until, run_law_with_stop, Baseline,
    LoopLaw,
};
pub use sample::{
    all_order_n_columns, order_n_columns, Extra, Recording, Sample, MAX_EXTRA_COLUMNS,
};
pub use scenario::{
    key_reference_markdown, AdaptationSpec, BaselineSpec, ControllerSpec, DampingRule, DampingSpec,
    DerivativeMode, Disturbances, Drive, Freeze, FrictionModel, FwnnPreset, GainsSpec, GateSpec,
    InitialSpec, IntegratorKind, Law, LawFormSpec, MassChange, NominalSpec, ObserverGainsSpec,
    OffWord, OrderNSpec, PlantKind, PlantSpec, ReferenceKind, ReferenceSegment, ReferenceSpec,
    RuleOr, RuleWord, RunBudget, Scenario, SensorSpec, VoltagePulse, MAX_CONTROL_STEPS,
    MAX_DURATION_SECS, MAX_PLANT_SUBSTEPS, MAX_RECORDED_VALUES, MAX_RECORDING_BYTES,
    MAX_SCENARIO_BYTES, MAX_TRAJECTORY_BYTES, SHIPPED,
};
pub use sensor::Sensor;
pub use sim_plant::{AnyPlant, SimPlant};
pub use tune::{
    apply, current_value, default_parameters, evaluate, Candidate, Evaluation, Objective,
    Perturbation, Rejection, Scores, Screen, Spread, TuneParam, TuneSpec, TuneSummary, TunedKey,
    Tuner,
};
