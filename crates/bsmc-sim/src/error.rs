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
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The OS error.
        message: String,
    },
}
