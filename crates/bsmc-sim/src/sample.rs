//! What one control instant records ([`Sample`]), a run's record of them
//! ([`Recording`]) and the order-`n` plants' extra columns ([`Extra`]):
//! the data the loop ([`crate::closed_loop`], for every plant and law)
//! writes and the metrics ([`crate::metrics`]) read.

use serde::Serialize;

use crate::error::SimError;
use crate::scenario::PlantKind;

macro_rules! columns {
    ($( $(#[doc = $doc:expr])* $name:ident ),* $(,)?) => {
        /// Everything known at one control instant (all SI units: rad, rad/s, V, Nm).
        #[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
        pub struct Sample {
            $( $(#[doc = $doc])* pub $name: f64, )*
            /// The order-`n` plants' columns ([`order_n_columns`]); none for the link.
            #[serde(skip)]
            pub extra: Extra,
        }

        /// A run's record: one vector per [`Sample`] field, one entry per control instant.
        #[derive(Clone, Debug, PartialEq, Default)]
        pub struct Recording {
            $( $(#[doc = $doc])* pub $name: Vec<f64>, )*
            /// The names of the order-`n` columns this run recorded
            /// ([`order_n_columns`]; empty for the paper's link).
            pub extra_names: &'static [&'static str],
            /// Their values, one vector per name.
            pub extra: Vec<Vec<f64>>,
        }

        impl Recording {
            /// Column names every run records, in order (an order-`n` run
            /// adds [`Recording::extra_names`]: see [`Recording::column_names`]).
            pub const COLUMNS: &'static [&'static str] = &[$(stringify!($name)),*];

            /// Appends one instant.
            pub fn push(&mut self, s: &Sample) {
                $( self.$name.push(s.$name); )*
                if !s.extra.names.is_empty() {
                    if self.extra_names != s.extra.names {
                        self.extra_names = s.extra.names;
                        self.extra = vec![Vec::new(); s.extra.names.len()];
                    }
                    for (col, v) in self.extra.iter_mut().zip(s.extra.values) {
                        col.push(v);
                    }
                }
            }

            /// A column by name.
            pub fn column(&self, name: &str) -> Option<&[f64]> {
                match name {
                    $( stringify!($name) => Some(&self.$name), )*
                    _ => self
                        .extra_names
                        .iter()
                        .position(|n| *n == name)
                        .and_then(|i| self.extra.get(i))
                        .map(Vec::as_slice),
                }
            }

            /// Every column this run recorded: [`Recording::COLUMNS`], then
            /// the order-`n` ones.
            pub fn column_names(&self) -> Vec<&'static str> {
                Self::COLUMNS
                    .iter()
                    .chain(self.extra_names)
                    .copied()
                    .collect()
            }

            /// Reserves room for `n` instants of the order-`n` columns `names`
            /// (failing like [`Recording::try_with_capacity`]).
            pub fn try_reserve_extra(&mut self, names: &'static [&'static str], n: u64) -> Result<(), SimError> {
                let bytes = n.saturating_mul(8 * names.len() as u64);
                let oom = |message: String| SimError::OutOfMemory {
                    what: format!("the order-n columns of {n} control steps"),
                    bytes,
                    message,
                };
                let n = usize::try_from(n).map_err(|e| oom(e.to_string()))?;
                self.extra_names = names;
                self.extra = vec![Vec::new(); names.len()];
                for c in &mut self.extra {
                    c.try_reserve_exact(n).map_err(|e| oom(e.to_string()))?;
                }
                Ok(())
            }

            /// Reserves room for `n` instants.
            pub fn with_capacity(n: usize) -> Self {
                Self { $( $name: Vec::with_capacity(n), )* ..Self::default() }
            }

            /// Reserves room for exactly `n` instants, failing with
            /// [`SimError::OutOfMemory`] (instead of aborting) if the
            /// allocator refuses. Pushing `n` instants then never reallocates.
            pub fn try_with_capacity(n: u64) -> Result<Self, SimError> {
                let bytes = n.saturating_mul(8 * Self::COLUMNS.len() as u64);
                let oom = |message: String| SimError::OutOfMemory {
                    what: format!("a recording of {n} control steps"),
                    bytes,
                    message,
                };
                let n = usize::try_from(n).map_err(|e| oom(e.to_string()))?;
                let mut r = Self::default();
                $( r.$name.try_reserve_exact(n).map_err(|e| oom(e.to_string()))?; )*
                Ok(r)
            }

            /// The columns, moved out, in [`Recording::column_names`] order.
            pub fn into_columns(self) -> Vec<(&'static str, Vec<f64>)> {
                let mut v = vec![$( (stringify!($name), self.$name), )*];
                v.extend(self.extra_names.iter().copied().zip(self.extra));
                v
            }
        }

        impl Sample {
            /// The values in [`Recording::COLUMNS`] order.
            pub fn values(&self) -> [f64; Recording::COLUMNS.len()] {
                [$(self.$name),*]
            }
        }
    };
}

columns! {
    /// Time (s).
    t,
    /// Measured angle (rad).
    y,
    /// Reference (rad).
    y_d,
    /// Tracking error `y - y_d` (rad).
    e,
    /// True angle (rad).
    q,
    /// True velocity (rad/s).
    v,
    /// True bristle deflection (rad).
    z,
    /// Applied (saturated) controller voltage (V).
    voltage,
    /// Desired deadzone output `V_d` (V).
    v_d,
    /// Voltage before saturation (V).
    v_unsat,
    /// Deadzone output `D(V)` of the controller voltage (V).
    d_v,
    /// Disturbance voltage (V).
    v_dist,
    /// True friction torque (Nm).
    friction,
    /// Estimated friction torque (Nm).
    friction_hat,
    /// Observer angle (rad).
    x1_hat,
    /// Observer velocity (rad/s).
    x2_hat,
    /// Surface `w2` (rad/s).
    w2,
    /// Sliding surface `s`.
    s,
    /// `||theta2||`.
    theta2_norm,
    /// `mr_hat`.
    mr,
    /// `ml_hat`.
    ml,
    /// `dmr_hat` (V).
    dmr,
    /// `dml_hat` (V).
    dml,
    /// `sigma0_hat`.
    sigma0,
    /// `sigma3_hat`.
    sigma3,
    /// `sigma4_hat`.
    sigma4,
    /// `alpha_hat`.
    alpha,
    /// `z_hat` (rad).
    z_hat,
    /// Backstepping share of the voltage (V).
    term_backstepping,
    /// Sliding-mode share (V).
    term_sliding_mode,
    /// FWNN share (V).
    term_fwnn,
    /// Friction-compensation share (V).
    term_friction,
    /// Deadzone-inverse share (V).
    term_deadzone,
    /// 1 if the voltage saturated.
    saturated,
    /// 1 if the step was rejected (fault).
    fault,
}

impl Sample {
    /// The columns a controller step gives, whatever the plant: the
    /// voltages, the terms, `w2`, `s`, `F_f_hat` and the fault flags (the
    /// others 0, for the caller to fill).
    pub(crate) fn from_output(out: &bsmc_core::StepOutput<f64>) -> Self {
        Self {
            voltage: out.voltage,
            v_d: out.v_desired,
            v_unsat: out.v_unsaturated,
            friction_hat: out.friction_hat,
            w2: out.w2,
            s: out.s,
            term_backstepping: out.terms.backstepping,
            term_sliding_mode: out.terms.sliding_mode,
            term_fwnn: out.terms.fwnn,
            term_friction: out.terms.friction,
            term_deadzone: out.terms.deadzone,
            saturated: f64::from(u8::from(out.faults.saturated)),
            fault: f64::from(u8::from(out.faults.rejected())),
            ..Self::default()
        }
    }
}

/// Most order-`n` columns a plant records.
pub const MAX_EXTRA_COLUMNS: usize = 7;

/// The columns an order-`n` plant records beyond [`Recording::COLUMNS`]
/// (where the link's columns take the link's states: `q`, `v` the link,
/// `x1_hat`, `x2_hat`, `w2`, `s` the first steps, `z`, `friction` and the
/// friction estimates those of the friction channel, `theta2_norm` channel
/// 2's FWNN):
/// - `x3_hat`, `x4_hat`: the observer's states 3 and 4, in the controller's
///   coordinates (docs/MODEL.md 9.13: motor-link `x3 = (n k_t / J) i`;
///   flexible-joint `x3 = (k/J) q2`, `x4 = (k/J) q2'`);
/// - `w3`, `w4`: the error surfaces `w_i = x_i_hat - lam_(i-1)`;
/// - `current`: the true armature current `i` (A, motor-link);
/// - `q_drive`, `v_drive`: the true drive angle `q2` and velocity `q2'`
///   (rad, rad/s, flexible-joint);
/// - `theta3_norm`, `theta4_norm`: the weight norm of the last channel's
///   FWNN, the one the shipped scenarios enable (`theta2_norm` is channel 2's).
pub fn order_n_columns(kind: PlantKind) -> &'static [&'static str] {
    match kind {
        PlantKind::Link => &[],
        PlantKind::MotorLink => &["x3_hat", "w3", "current", "theta3_norm"],
        PlantKind::FlexibleJoint => &[
            "x3_hat",
            "x4_hat",
            "w3",
            "w4",
            "q_drive",
            "v_drive",
            "theta4_norm",
        ],
    }
}

/// Every order-`n` column any plant records, each once, in the order of
/// [`order_n_columns`] over the plants.
pub fn all_order_n_columns() -> Vec<&'static str> {
    let mut all: Vec<&'static str> = Vec::new();
    for kind in [PlantKind::MotorLink, PlantKind::FlexibleJoint] {
        for c in order_n_columns(kind) {
            if !all.contains(c) {
                all.push(c);
            }
        }
    }
    all
}

impl crate::Scenario {
    /// The order-`n` columns its plant records ([`order_n_columns`]).
    pub fn order_n_columns(&self) -> &'static [&'static str] {
        order_n_columns(self.plant.kind)
    }
}

/// The order-`n` columns of one instant: their names ([`order_n_columns`])
/// and values, in that order (the rest of `values` unused).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Extra {
    /// Column names (empty for the paper's link).
    pub names: &'static [&'static str],
    /// Values, `values[i]` for `names[i]`.
    pub values: [f64; MAX_EXTRA_COLUMNS],
}

impl Extra {
    /// The value of column `name`, if this instant has it.
    pub fn get(&self, name: &str) -> Option<f64> {
        let i = self.names.iter().position(|n| *n == name)?;
        self.values.get(i).copied()
    }
}
