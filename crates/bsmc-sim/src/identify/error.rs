//! What can go wrong in `identify`.

use super::*;

/// What can go wrong reading runs or identifying the plant. Every message
/// is one line naming the run, column or option.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum IdentifyError {
    /// Stopped by its caller ([`identify_with_stop`](crate::identify_with_stop): Ctrl-C).
    #[error("interrupted")]
    Interrupted,
    /// A file could not be read or parsed.
    #[error("{source_name}: {message}")]
    Read {
        /// The run (file name).
        source_name: String,
        /// What failed.
        message: String,
    },
    /// A CSV run lacks a column.
    #[error("{source_name}: no column `{column}` (it has: {available}); name it with the column options")]
    MissingColumn {
        /// The run.
        source_name: String,
        /// The column asked for.
        column: String,
        /// The header's columns.
        available: String,
    },
    /// The run's arrays differ in length.
    #[error(
        "{source_name}: t, volts and y must have one value per sample (got {t}, {volts}, {y})"
    )]
    LengthMismatch {
        /// The run.
        source_name: String,
        /// Length of `t`.
        t: usize,
        /// Length of `volts`.
        volts: usize,
        /// Length of `y`.
        y: usize,
    },
    /// A NaN or infinite value.
    #[error("{source_name}: sample {row}: {column} is not finite")]
    NonFinite {
        /// The run.
        source_name: String,
        /// Which array.
        column: &'static str,
        /// 0-based sample.
        row: usize,
    },
    /// Time does not increase strictly.
    #[error("{source_name}: sample {row}: time does not increase ({previous} then {time} s)")]
    TimeNotIncreasing {
        /// The run.
        source_name: String,
        /// 0-based sample.
        row: usize,
        /// The previous time (s).
        previous: f64,
        /// This time (s).
        time: f64,
    },
    /// Too few samples for one modulating window.
    #[error("{source_name}: {duration_secs:.3} s ({samples} samples) is too short: one window needs {needed_secs:.3} s and 20 samples")]
    TooShort {
        /// The run.
        source_name: String,
        /// Its duration (s).
        duration_secs: f64,
        /// Its samples.
        samples: usize,
        /// What one window needs (s).
        needed_secs: f64,
    },
    /// Too few windows in which the link slides.
    #[error("no motion: {usable} of {total} windows have the link sliding (|q'| >= {stick_velocity} rad/s, the minimum speed); at least {needed} are needed (a run that moves, e.g. `bsmc excite`)")]
    NoMotion {
        /// Usable windows.
        usable: usize,
        /// All windows.
        total: usize,
        /// The minimum.
        needed: usize,
        /// The sticking threshold (rad/s).
        stick_velocity: f64,
    },
    /// The data do not determine a parameter.
    #[error("`{parameter}` is not identifiable from these runs: {reason}")]
    NotIdentifiable {
        /// The parameter.
        parameter: &'static str,
        /// Why, and what run would help.
        reason: String,
    },
    /// An option out of range.
    #[error("invalid option `{option}`: {message}")]
    BadOption {
        /// The option.
        option: &'static str,
        /// Why.
        message: String,
    },
    /// Building or writing the scenario failed.
    #[error(transparent)]
    Scenario(#[from] SimError),
}
