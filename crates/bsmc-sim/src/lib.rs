//! Simulator of the Scorbot link of Han & Lee (2013) for `bsmc-core`:
//! the plant (deadzone on the voltage, elasto-plastic friction, gravity),
//! the sampled-data loop (zero-order hold, RK4 sub-steps), scenarios as TOML
//! files, and closed-loop runs with metrics.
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

pub mod analysis;
pub mod error;
pub mod faults;
pub mod mcap_export;
pub mod plant;
pub mod runner;
pub mod scenario;

#[doc(no_inline)]
pub use error::SimError;
#[doc(no_inline)]
pub use faults::{FaultInjector, FaultKind, FaultSpec};
#[doc(no_inline)]
pub use plant::{LinkParams, Plant, PlantState};
#[doc(no_inline)]
pub use runner::{
    run, run_with, DisturbancePeak, Metrics, Recording, RunOptions, RunResult, Sample,
};
#[doc(no_inline)]
pub use scenario::Scenario;
