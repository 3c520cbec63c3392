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

pub mod controller;
pub mod deadzone;
pub mod error;
pub mod friction;
pub mod fwnn;
pub mod linear;
pub mod observer;
pub mod paper;
mod scalar;
mod sincos_f32;

pub use controller::{
    BacksteppingSmc, BoundaryLayer, ControllerConfig, ControllerState, DampingScale, Estimates,
    FaultOutput, Faults, FwnnChannel, Gains, MeasurementGate, NominalPlant, ObserverDrive, Preset,
    Reference, SaturationFreeze, StepOutput, Switches, Terms, UnknownPreset, VirtualControl,
};
pub use deadzone::{
    deadzone, Deadzone, DeadzoneBounds, DeadzoneConfig, DeadzoneEstimate, DeadzoneLaw,
    DeadzoneRates,
};
pub use error::ConfigError;
pub use friction::{
    AdhesionModel, ElastoPlastic, FrictionEstimate, FrictionObserverConfig, FrictionRates, Stribeck,
};
pub use fwnn::{
    FuzzyWaveletNetwork, FwnnWeights, Membership, MembershipShape, Regressor, RegressorGradient,
};
pub use linear::{
    analyze, eigenvalues, largest_stable, linearize, spectral_radius, Knob, LinearizationOptions,
    LoopAnalysis, Verdict, LOOP_DIM,
};
pub use observer::StateObserver;
pub use scalar::Real;

/// The paper's controller: `f64`, 7 fuzzy rules.
pub type PaperController = BacksteppingSmc<f64, 7>;
/// The paper's controller in single precision (for a Cortex-M4F).
pub type PaperControllerF32 = BacksteppingSmc<f32, 7>;
