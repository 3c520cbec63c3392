// The crate root: its docs are README.md; the modules are private and every
// public item is exported once, here.
#![doc = include_str!("../README.md")]
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    clippy::unreachable,
    clippy::todo
)]

// The test plants in tests/common are shared with the unit tests, which name the crate.
#[cfg(test)]
extern crate self as bsmc_core;

mod baseline;
mod config;
mod controller;
mod deadzone;
mod error;
mod friction;
mod fwnn;
mod joint;
mod linear;
mod observer;
mod output;
pub mod paper;
#[cfg(feature = "serde")]
mod persist;
mod preset;
mod scalar;
#[cfg(feature = "serde")]
mod serde_arrays;
mod sincos_f32;
mod strict;

pub use baseline::{
    Ladrc, LadrcConfig, LinearLaw, Pid, PidConfig, LADRC_MAX_ORDER, LINEAR_LAW_MAX_STATES,
};
pub use config::{
    BoundaryLayer, ControllerConfig, DampingScale, FaultOutput, FwnnChannel, Gains,
    MeasurementGate, NominalPlant, ObserverDrive, ObserverGains, SaturationFreeze,
};
pub use controller::{BacksteppingSmc, ControllerSnapshot, ControllerState};
pub use deadzone::{
    deadzone, Deadzone, DeadzoneBounds, DeadzoneConfig, DeadzoneEstimate, DeadzoneLaw,
    DeadzoneRates,
};
pub use error::{ConfigError, Renamed};
pub use friction::{
    AdhesionModel, ElastoPlastic, FrictionEstimate, FrictionObserverConfig, FrictionRates, Stribeck,
};
pub use fwnn::{
    FuzzyWaveletNetwork, FwnnWeights, Membership, MembershipShape, Regressor, RegressorGradient,
};
pub use joint::{JointSpec, WorkingRange, FWNN_CEILING_FRACTION};
pub use linear::{
    analyze, eigenvalues, largest_stable, linearize, spectral_radius, Knob, LinearizationOptions,
    LoopAnalysis, Verdict, LOOP_DIM,
};
pub use output::{Estimates, Faults, Reference, StepInput, StepOutput, Terms, PERIOD_TOLERANCE};
pub use preset::{Preset, Switches, UnknownPreset};
pub use scalar::Real;

/// The `nalgebra` this crate's public types use (`SVector`, `SMatrix` in
/// [`StrictState`], [`StrictNominal`], the FWNN weights): name them through
/// `bsmc_core::nalgebra` and the versions always match.
pub use nalgebra;
#[cfg(feature = "std")]
pub use strict::{
    analyze_strict, analyze_strict_against, analyze_strict_with, balanced_eigenvalues,
    radius_by_powers, NoiseGain, StrictLoopAnalysis, StrictPlant,
};
pub use strict::{
    kalman_gains_for, observer_gains_for, schur, zoh, Ad, Base, Derivatives, DrivenLink, Dual2,
    FrictionChannel, LawForm, Level, ObserverDiscretization, Order, ReferenceN, StrictConfig,
    StrictGains, StrictModel, StrictNominal, StrictSmc, StrictSnapshot, StrictSpec, StrictState,
    SupportedOrder, Univariate, Up,
};

/// The paper's controller: `f64`, 7 fuzzy rules.
pub type PaperController = BacksteppingSmc<f64, 7>;
/// The paper's controller in single precision (for a Cortex-M4F).
pub type PaperControllerF32 = BacksteppingSmc<f32, 7>;
