//! The parts of the law ([`Switches`]) and the paper's five controllers
//! ([`Preset`], MODEL.md section 6).

use core::fmt;
use core::str::FromStr;

/// Which parts of the law are active. All 8 combinations work; the paper's
/// five are the [`Preset`]s.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Switches {
    /// Sliding surface `s = gamma1 w1 + w2` with `K1 s + K2 sat(s/phi)`; off:
    /// plain backstepping with `c2 w2`.
    pub sliding_mode: bool,
    /// Adaptive deadzone inverse; off: `V = V_d`.
    pub deadzone_compensation: bool,
    /// Friction observer and compensation `b_hat F_f_hat`; off: `F_f_hat = 0`.
    pub friction_compensation: bool,
}

/// The five controllers compared in the paper (MODEL.md section 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Preset {
    /// Backstepping only.
    Bc,
    /// Backstepping + sliding mode.
    Bsc,
    /// Backstepping + sliding mode + deadzone compensation.
    Bsdc,
    /// Backstepping + deadzone + friction compensation.
    Bdfc,
    /// Backstepping + sliding mode + deadzone + friction compensation (the proposed controller).
    Bsdfc,
}

impl Preset {
    /// All five, in the paper's order.
    pub const ALL: [Preset; 5] = [
        Preset::Bc,
        Preset::Bsc,
        Preset::Bsdc,
        Preset::Bdfc,
        Preset::Bsdfc,
    ];

    /// The switches of this preset.
    pub const fn switches(self) -> Switches {
        let (sm, dz, fr) = match self {
            Preset::Bc => (false, false, false),
            Preset::Bsc => (true, false, false),
            Preset::Bsdc => (true, true, false),
            Preset::Bdfc => (false, true, true),
            Preset::Bsdfc => (true, true, true),
        };
        Switches {
            sliding_mode: sm,
            deadzone_compensation: dz,
            friction_compensation: fr,
        }
    }

    /// Lower-case name (`"bsdfc"`).
    pub const fn name(self) -> &'static str {
        match self {
            Preset::Bc => "bc",
            Preset::Bsc => "bsc",
            Preset::Bsdc => "bsdc",
            Preset::Bdfc => "bdfc",
            Preset::Bsdfc => "bsdfc",
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of [`Preset::from_str`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UnknownPreset;

impl fmt::Display for UnknownPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("unknown preset (expected one of bc, bsc, bsdc, bdfc, bsdfc)")
    }
}

impl core::error::Error for UnknownPreset {}

impl FromStr for Preset {
    type Err = UnknownPreset;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(s))
            .ok_or(UnknownPreset)
    }
}
