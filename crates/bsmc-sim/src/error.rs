//! Errors of the simulator crate.

/// Everything that can go wrong loading or running a scenario. Each message
/// is one line and names the offending key, file or value.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// Malformed TOML, an unknown key or a value of the wrong type.
    #[error("{source_name}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Scenario {
        /// File or scenario name.
        source_name: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// What is wrong (names the key).
        message: String,
    },
    /// The controller configuration built from the scenario fails
    /// [`bsmc_core`]'s validation; the message names the scenario key
    /// ([`scenario_key`]), [`SimError::key`] returns it.
    #[error("invalid `{}`: {}", scenario_key(.0.field()), .0.renamed(scenario_key))]
    Controller(#[from] bsmc_core::ConfigError),
    /// A value that fails validation.
    #[error("invalid `{field}`: {message}")]
    Config {
        /// Dotted key.
        field: String,
        /// Why.
        message: String,
    },
    /// A bad `--set KEY=VALUE`.
    #[error("--set {key}: {message}")]
    BadSet {
        /// Dotted key.
        key: String,
        /// Why.
        message: String,
    },
    /// Not a shipped scenario and not a file.
    #[error("unknown scenario `{name}` (shipped: {known}; or give a path to a .toml file)")]
    UnknownScenario {
        /// What was asked for.
        name: String,
        /// The shipped names.
        known: String,
    },
    /// A value could not be serialized (for a log's metadata).
    #[error("cannot serialize {what}: {message}")]
    Serialize {
        /// What was being serialized.
        what: &'static str,
        /// The serializer's message.
        message: String,
    },
    /// Memory for a run's recording could not be allocated (the allocator
    /// refused it; the process keeps running).
    #[error("cannot allocate {bytes} bytes for {what}: {message}")]
    OutOfMemory {
        /// What the memory was for.
        what: String,
        /// How much was asked for.
        bytes: u64,
        /// The allocator's message.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The OS error.
        message: String,
    },
}

impl SimError {
    /// The scenario key (or `--set` key) the error is about, if it is about
    /// one: what a binding attaches to its exception.
    pub fn key(&self) -> Option<&str> {
        match self {
            SimError::Controller(e) => Some(scenario_key(e.field())),
            SimError::Config { field, .. } => Some(field),
            SimError::BadSet { key, .. } => Some(key),
            _ => None,
        }
    }
}

/// Maps a [`bsmc_core::ConfigError`] field (a Rust path in
/// `ControllerConfig`) to the scenario key a user writes, the one place this
/// mapping exists. Paths without a scenario key of their own (derived
/// values such as `nominal.b_hat`, the projection bounds) keep a dotted name.
pub fn scenario_key(core_field: &'static str) -> &'static str {
    match core_field {
        "dt_secs" => "controller.dt_secs",
        "damping_scale" => "controller.damping_scale",
        "boundary_layer" => "controller.boundary_layer",
        "v_max_volts" => "controller.v_max_volts",
        "gate.innovation_limit_rad" => "controller.innovation_limit_rad",
        "gains.big_k1" => "gains.K1",
        "gains.big_k2" => "gains.K2",
        "observer.k1" => "gains.k1",
        "observer.k2" => "gains.k2",
        "nominal.q0_rad" => "q0_rad",
        "fwnn1.rate" | "fwnn2.rate" => "adaptation.eta_theta",
        "fwnn1.radius" | "fwnn2.radius" => "adaptation.m_theta",
        "deadzone.rates.eta_mr" => "adaptation.eta_mr",
        "deadzone.rates.eta_ml" => "adaptation.eta_ml",
        "deadzone.rates.eta_dr" => "adaptation.eta_dr",
        "deadzone.rates.eta_dl" => "adaptation.eta_dl",
        "deadzone.initial.mr" => "initial.mr_offset",
        "deadzone.initial.ml" => "initial.ml_offset",
        "deadzone.initial.dmr" => "initial.dmr_offset",
        "deadzone.initial.dml" => "initial.dml_offset",
        "deadzone.gate_rad" => "controller.deadzone_gate_rad",
        "friction.rates.eta_0" => "adaptation.eta_0",
        "friction.rates.eta_3" => "adaptation.eta_3",
        "friction.rates.eta_4" => "adaptation.eta_4",
        "friction.rates.eta_alpha" => "adaptation.eta_alpha",
        // the nominal friction curve comes from `[nominal]` (or `[plant]`)
        "friction.stribeck.f_c" => "nominal.F_c",
        "friction.stribeck.f_s" => "nominal.F_s",
        "friction.stribeck.v_s" => "nominal.v_s",
        "friction.initial.sigma0" => "initial.sigma0_factor",
        "friction.initial.sigma3" => "initial.sigma3_factor",
        "friction.initial.sigma4" => "initial.sigma4_factor",
        "friction.initial.alpha" => "initial.alpha",
        "friction.gate_rad" => "controller.friction_gate_rad",
        other => other,
    }
}
