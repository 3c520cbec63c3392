//! Typed configuration errors.

use core::fmt;

/// Why a configuration was rejected by `validate()` or a constructor.
///
/// Every variant names the offending field by its dotted path, the same path
/// the scenario files and the CLI's `--set` use (for example `gains.c1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigError {
    /// The field is NaN or infinite.
    NonFinite {
        /// Dotted path of the field.
        field: &'static str,
    },
    /// The field must be strictly positive.
    NotPositive {
        /// Dotted path of the field.
        field: &'static str,
    },
    /// The field must be zero or positive.
    Negative {
        /// Dotted path of the field.
        field: &'static str,
    },
    /// The field must be zero or negative.
    Positive {
        /// Dotted path of the field.
        field: &'static str,
    },
    /// A bound pair with `min > max`.
    InvertedBounds {
        /// Dotted path of the bound pair (for example `deadzone.mr_bounds`).
        field: &'static str,
    },
    /// An initial estimate lies outside its projection bounds.
    OutsideBounds {
        /// Dotted path of the estimate.
        field: &'static str,
    },
    /// A value outside its admissible range (given in the docs of the field).
    OutOfRange {
        /// Dotted path of the field.
        field: &'static str,
    },
    /// The observer gains do not make `A = [[-k1, 1], [-k2, 0]]` Hurwitz
    /// (both must be positive).
    ObserverNotHurwitz,
    /// The forward-Euler observer `I + T A` is not stable at the sample period.
    ObserverUnstableAtSamplePeriod,
}

impl ConfigError {
    /// The dotted path of the offending field.
    pub fn field(&self) -> &'static str {
        match *self {
            ConfigError::NonFinite { field }
            | ConfigError::NotPositive { field }
            | ConfigError::Negative { field }
            | ConfigError::Positive { field }
            | ConfigError::InvertedBounds { field }
            | ConfigError::OutsideBounds { field }
            | ConfigError::OutOfRange { field } => field,
            ConfigError::ObserverNotHurwitz | ConfigError::ObserverUnstableAtSamplePeriod => {
                "gains.k1"
            }
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ConfigError::NonFinite { field } => write!(f, "`{field}` must be a finite number"),
            ConfigError::NotPositive { field } => write!(f, "`{field}` must be > 0"),
            ConfigError::Negative { field } => write!(f, "`{field}` must be >= 0"),
            ConfigError::Positive { field } => write!(f, "`{field}` must be <= 0"),
            ConfigError::InvertedBounds { field } => {
                write!(f, "`{field}`: the lower bound exceeds the upper bound")
            }
            ConfigError::OutsideBounds { field } => {
                write!(f, "`{field}`: the initial estimate lies outside its bounds")
            }
            ConfigError::OutOfRange { field } => write!(f, "`{field}` is out of range"),
            ConfigError::ObserverNotHurwitz => write!(
                f,
                "`gains.k1`, `gains.k2`: observer gains must both be > 0 (A = [[-k1, 1], [-k2, 0]] Hurwitz)"
            ),
            ConfigError::ObserverUnstableAtSamplePeriod => write!(
                f,
                "`gains.k1`, `gains.k2`: the forward-Euler observer I + T A is unstable at this sample period"
            ),
        }
    }
}

impl core::error::Error for ConfigError {}

/// Helpers for validation.
pub(crate) mod check {
    use super::ConfigError;
    use crate::Real;

    pub fn finite<T: Real>(x: T, field: &'static str) -> Result<(), ConfigError> {
        if x.is_finite() {
            Ok(())
        } else {
            Err(ConfigError::NonFinite { field })
        }
    }
    pub fn positive<T: Real>(x: T, field: &'static str) -> Result<(), ConfigError> {
        finite(x, field)?;
        if x > T::zero() {
            Ok(())
        } else {
            Err(ConfigError::NotPositive { field })
        }
    }
    pub fn non_negative<T: Real>(x: T, field: &'static str) -> Result<(), ConfigError> {
        finite(x, field)?;
        if x >= T::zero() {
            Ok(())
        } else {
            Err(ConfigError::Negative { field })
        }
    }
    pub fn non_positive<T: Real>(x: T, field: &'static str) -> Result<(), ConfigError> {
        finite(x, field)?;
        if x <= T::zero() {
            Ok(())
        } else {
            Err(ConfigError::Positive { field })
        }
    }
    pub fn bounds<T: Real>(lo: T, hi: T, field: &'static str) -> Result<(), ConfigError> {
        finite(lo, field)?;
        finite(hi, field)?;
        if lo <= hi {
            Ok(())
        } else {
            Err(ConfigError::InvertedBounds { field })
        }
    }
    pub fn within<T: Real>(x: T, lo: T, hi: T, field: &'static str) -> Result<(), ConfigError> {
        finite(x, field)?;
        if x >= lo && x <= hi {
            Ok(())
        } else {
            Err(ConfigError::OutsideBounds { field })
        }
    }
}
