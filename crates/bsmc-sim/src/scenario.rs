//! Scenarios: TOML files naming gains, plant, reference, disturbances,
//! operating point, duration and initial estimate offsets.
//!
//! Every field has a default (the paper-simulation value), every section is
//! optional, unknown keys are errors. Keys are the MODEL.md symbols
//! (`gains.c1`, `gains.K2`, `plant.v_s`, `controller.damping_scale`, ...);
//! the same dotted paths work with [`Scenario::set`] (the CLI's `--set`).

mod budget;
mod build;
mod joint;
mod load;
mod order_n;
mod reference;
mod schema;
pub(crate) mod signals;
mod signals_n;

pub use budget::RunBudget;
pub use reference::key_reference_markdown;
pub use schema::*;

#[cfg(test)]
mod tests;
