//! `bsmc`: the adaptive output-feedback backstepping sliding-mode controller
//! of Han & Lee (IJCAS 2013) with a simulator of its Scorbot link.
//!
//! This root crate holds the `bsmc` command line and re-exports the
//! controller ([`bsmc_core`], `no_std`) and the simulator ([`bsmc_sim`]).

pub use bsmc_core as core;
pub use bsmc_core::Preset;
pub use bsmc_sim as sim;

pub mod analyze;
pub mod identify;
pub mod interrupt;
mod plot;
mod report;
mod report_encoder;
mod report_n;
mod report_tuned;
pub mod reproduce;
mod results;
pub mod tuning;

use bsmc_sim::{Scenario, SimError};

/// Loads a scenario by name or path and applies `KEY=VALUE` overrides.
pub fn load_scenario(name_or_path: &str, sets: &[String]) -> Result<Scenario, SimError> {
    let mut s = Scenario::load(name_or_path)?;
    let pairs = sets
        .iter()
        .map(|kv| {
            kv.split_once('=')
                .map(|(k, v)| (k.trim(), v.trim()))
                .ok_or_else(|| SimError::BadSet {
                    key: kv.clone(),
                    message: "expected KEY=VALUE".into(),
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    // all at once: keys that depend on each other may come in any order
    s.set_all(&pairs)?;
    Ok(s)
}

/// Parses controller names: the presets (`bc`, `bsc`, `bsdc`, `bdfc`,
/// `bsdfc`) and the baselines (`pid`, `ladrc`).
pub fn parse_presets(names: &[String]) -> Result<Vec<bsmc_sim::LoopLaw>, String> {
    names
        .iter()
        .map(|n| {
            n.trim()
                .parse::<bsmc_sim::LoopLaw>()
                .map_err(|e| format!("--presets {n}: {e}"))
        })
        .collect()
}
