//! The order-`n` controller (MODEL.md section 9): the paper's law for any
//! strict-feedback plant of order `N >= 2`, with exact (automatic
//! differentiation) or command-filtered derivatives of the virtual controls.
//!
//! Indexing: every array here has length `N` and every index is below `N`
//! by construction (`Order<N>: SupportedOrder` holds for `2 <= N <= 8`
//! only, so `N - 1` and `N - 2` are valid); the panicking-index lint is
//! allowed in these modules for that reason.

mod ad;
#[cfg(feature = "std")]
mod analysis;
mod chain;
mod config;
mod law;
mod names;
mod placement;
mod spec;
mod validate;
mod zoh;

pub use ad::{Ad, Dual2, Univariate};
#[cfg(feature = "std")]
pub use analysis::{
    analyze_strict, analyze_strict_against, analyze_strict_with, balanced_eigenvalues,
    radius_by_powers, NoiseGain, StrictLoopAnalysis, StrictPlant,
};
pub use chain::{Base, Level, Order, SupportedOrder, Up};
pub use config::{
    Derivatives, FrictionChannel, LawForm, ObserverDiscretization, StrictConfig, StrictGains,
    StrictNominal,
};
pub use law::{ReferenceN, StrictSmc, StrictSnapshot, StrictState};
pub use placement::{kalman_gains_for, observer_gains_for};
pub use spec::{DrivenLink, StrictModel, StrictSpec};
pub use zoh::{schur, zoh};

#[cfg(test)]
mod tests;
