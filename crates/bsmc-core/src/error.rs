//! Typed configuration errors.

use core::fmt;

/// Why a configuration was rejected by `validate()` or a constructor.
///
/// Every variant names the offending field by its Rust path from
/// [`ControllerConfig`](crate::ControllerConfig) (for example `gains.c1`,
/// `friction.rates.eta_0`, `deadzone.bounds.mr`); [`ConfigError::renamed`]
/// words the message with other names (the simulator uses its scenario keys).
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
        /// Dotted path of the bound pair (for example `deadzone.bounds.mr`).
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
    /// The linearised sampled loop of these gains is unstable at this sample
    /// period even without adaptation ([`ControllerConfig::for_joint`](crate::ControllerConfig::for_joint)
    /// cannot place the FWNN rate below a ceiling that does not exist).
    LoopUnstable,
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
                "observer.k1"
            }
            ConfigError::LoopUnstable => "gains",
        }
    }
}

impl ConfigError {
    /// The same error about `field` instead (a wrapper naming its own fields).
    pub(crate) fn with_field(self, field: &'static str) -> Self {
        match self {
            ConfigError::NonFinite { .. } => ConfigError::NonFinite { field },
            ConfigError::NotPositive { .. } => ConfigError::NotPositive { field },
            ConfigError::Negative { .. } => ConfigError::Negative { field },
            ConfigError::Positive { .. } => ConfigError::Positive { field },
            ConfigError::InvertedBounds { .. } => ConfigError::InvertedBounds { field },
            ConfigError::OutsideBounds { .. } => ConfigError::OutsideBounds { field },
            ConfigError::OutOfRange { .. } => ConfigError::OutOfRange { field },
            other => other,
        }
    }

    /// The message with every field named by `name(field)` instead of its
    /// Rust path: a shell (the simulator, a firmware's own parameter store)
    /// maps the path once to the name its users wrote. `Display` is
    /// `renamed(|f| f)`.
    pub fn renamed<F: Fn(&'static str) -> &'static str>(&self, name: F) -> Renamed<F> {
        Renamed { error: *self, name }
    }
}

/// A [`ConfigError`]'s message with the fields renamed; see
/// [`ConfigError::renamed`].
#[derive(Clone, Copy, Debug)]
pub struct Renamed<F> {
    error: ConfigError,
    name: F,
}

impl<F: Fn(&'static str) -> &'static str> fmt::Display for Renamed<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = &self.name;
        match self.error {
            ConfigError::NonFinite { field } => write!(f, "`{}` must be a finite number", n(field)),
            ConfigError::NotPositive { field } => write!(f, "`{}` must be > 0", n(field)),
            ConfigError::Negative { field } => write!(f, "`{}` must be >= 0", n(field)),
            ConfigError::Positive { field } => write!(f, "`{}` must be <= 0", n(field)),
            ConfigError::InvertedBounds { field } => {
                write!(f, "`{}`: the lower bound exceeds the upper bound", n(field))
            }
            ConfigError::OutsideBounds { field } => {
                write!(
                    f,
                    "`{}`: the initial estimate lies outside its bounds",
                    n(field)
                )
            }
            ConfigError::OutOfRange { field } => write!(f, "`{}` is out of range", n(field)),
            ConfigError::ObserverNotHurwitz => write!(
                f,
                "`{}`, `{}`: observer gains must both be > 0 (A = [[-k1, 1], [-k2, 0]] Hurwitz)",
                n("observer.k1"),
                n("observer.k2")
            ),
            ConfigError::ObserverUnstableAtSamplePeriod => write!(
                f,
                "`{}`, `{}`: the forward-Euler observer I + T A is unstable at this sample period",
                n("observer.k1"),
                n("observer.k2")
            ),
            ConfigError::LoopUnstable => write!(
                f,
                "`{}`: the linearised sampled loop is unstable at this sample period even without adaptation (check with `analyze`)",
                n("gains")
            ),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.renamed(|field| field).fmt(f)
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
