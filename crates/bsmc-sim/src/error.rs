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
    ///
    /// A value the scenario does not set itself but derives from several
    /// keys (the nominal `b_hat` from `nominal.m` and `nominal.L`, the
    /// friction observer's bounds from `nominal.sigma*`) is reported by those
    /// keys ([`derived_from`]), never by its internal name.
    #[error("{}", controller_message(.0))]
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
            SimError::Controller(e) => Some(
                derived_from(e.field())
                    .and_then(|(keys, _)| keys.first().copied())
                    .unwrap_or_else(|| scenario_key(e.field())),
            ),
            SimError::Config { field, .. } => Some(field),
            SimError::BadSet { key, .. } => Some(key),
            _ => None,
        }
    }
}

/// The scenario keys a derived [`bsmc_core::ConfigError`] field is computed
/// from, and what it is in their terms: `(keys, value)`. `None` for a field
/// that is a scenario key of its own ([`scenario_key`]). A `nominal.*` key
/// left unset takes the `plant.*` value, so the message names both.
pub fn derived_from(core_field: &'static str) -> Option<(&'static [&'static str], &'static str)> {
    match core_field {
        "nominal.b_hat" => Some((
            &["nominal.m", "nominal.L"],
            "the nominal b_hat = 3 / (m L^2)",
        )),
        "nominal.b_u_hat" => Some((
            &[
                "nominal.n",
                "nominal.k_t",
                "nominal.R_m",
                "nominal.m",
                "nominal.L",
            ],
            "the nominal b_u_hat = 3 n k_t / (R_m m L^2)",
        )),
        "friction.sigma0_bounds" => Some((
            &["nominal.sigma0"],
            "the bounds of sigma0_hat (around sigma0)",
        )),
        "friction.sigma3_bounds" => Some((
            &["nominal.sigma0", "nominal.sigma1"],
            "the bounds of sigma3_hat (around sigma0 sigma1)",
        )),
        "friction.sigma4_bounds" => Some((
            &["nominal.sigma1", "nominal.sigma2"],
            "the bounds of sigma4_hat (around sigma1 + sigma2)",
        )),
        "friction.initial.sigma0" => Some((
            &["initial.sigma0_factor", "nominal.sigma0"],
            "the initial sigma0_hat = sigma0_factor sigma0",
        )),
        "friction.initial.sigma3" => Some((
            &["initial.sigma3_factor", "nominal.sigma0", "nominal.sigma1"],
            "the initial sigma3_hat = sigma3_factor sigma0 sigma1",
        )),
        "friction.initial.sigma4" => Some((
            &["initial.sigma4_factor", "nominal.sigma1", "nominal.sigma2"],
            "the initial sigma4_hat = sigma4_factor (sigma1 + sigma2)",
        )),
        "deadzone.bounds.mr" => Some((&["nominal.m_r"], "the bounds of mr_hat (around m_r)")),
        "deadzone.bounds.ml" => Some((&["nominal.m_l"], "the bounds of ml_hat (around m_l)")),
        "deadzone.bounds.dmr" => Some((
            &["nominal.m_r", "nominal.d_r"],
            "the bounds of dmr_hat (around m_r d_r)",
        )),
        "deadzone.bounds.dml" => Some((
            &["nominal.m_l", "nominal.d_l"],
            "the bounds of dml_hat (around m_l d_l)",
        )),
        "deadzone.initial.mr" => Some((
            &["initial.mr_offset", "nominal.m_r"],
            "the initial mr_hat = m_r + mr_offset",
        )),
        "deadzone.initial.ml" => Some((
            &["initial.ml_offset", "nominal.m_l"],
            "the initial ml_hat = m_l + ml_offset",
        )),
        "deadzone.initial.dmr" => Some((
            &["initial.dmr_offset", "nominal.m_r", "nominal.d_r"],
            "the initial dmr_hat = m_r d_r + dmr_offset",
        )),
        "deadzone.initial.dml" => Some((
            &["initial.dml_offset", "nominal.m_l", "nominal.d_l"],
            "the initial dml_hat = m_l d_l + dml_offset",
        )),
        _ => None,
    }
}

/// The one-line message of [`SimError::Controller`]: the scenario key, or
/// for a derived value the keys it comes from.
fn controller_message(e: &bsmc_core::ConfigError) -> String {
    match derived_from(e.field()) {
        Some((keys, what)) => {
            let keys: Vec<String> = keys
                .iter()
                .map(|k| match k.strip_prefix("nominal.") {
                    Some(name) => format!("`{k}` (or `plant.{name}` when `{k}` is unset)"),
                    None => format!("`{k}`"),
                })
                .collect();
            format!("invalid {}: {}", keys.join(", "), e.renamed(|_| what))
        }
        None => format!(
            "invalid `{}`: {}",
            scenario_key(e.field()),
            e.renamed(scenario_key)
        ),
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
        // the order-n constructor's own fields (`StrictSpec`)
        "observer_pole_rad_s" => "order_n.observer_pole_rad_s",
        "damping_beyond_step2" => "order_n.damping_beyond_step2",
        "eta_theta" => "order_n.eta_theta",
        "friction_innovation_gain" => "order_n.friction_innovation_gain",
        "m_theta" => "adaptation.m_theta",
        "friction_gate_rad" => "controller.friction_gate_rad",
        // the order-n law's per-step gains (`StrictConfig`): the list keys
        other => match other.split_once('[').map(|(base, _)| base) {
            Some("gains.c") => "order_n.c",
            Some("gains.gamma") => "order_n.gamma",
            Some("gains.rho") => "order_n.rho",
            Some("gains.kappa") => "order_n.kappa",
            Some("fwnn.rate") => "order_n.eta_theta",
            Some("fwnn.radius") => "adaptation.m_theta",
            _ => other,
        },
    }
}
