//! Field names of the order-`n` configuration's per-channel settings, for
//! the errors that name them (`gains.c[2]`).

/// `["<base>[0]", .., "<base>[7]"]`: field names of per-channel settings in errors.
macro_rules! indexed {
    ($base:literal) => {
        [
            concat!($base, "[0]"),
            concat!($base, "[1]"),
            concat!($base, "[2]"),
            concat!($base, "[3]"),
            concat!($base, "[4]"),
            concat!($base, "[5]"),
            concat!($base, "[6]"),
            concat!($base, "[7]"),
        ]
    };
}

/// The name of entry `i` of an indexed field (entries past 7 share the last name).
pub(crate) fn name(names: &'static [&'static str; 8], i: usize) -> &'static str {
    names.get(i).copied().unwrap_or(names[7])
}

pub(crate) static C: [&str; 8] = indexed!("gains.c");
pub(crate) static GAMMA: [&str; 8] = indexed!("gains.gamma");
pub(crate) static RHO: [&str; 8] = indexed!("gains.rho");
pub(crate) static KAPPA: [&str; 8] = indexed!("gains.kappa");
pub(crate) static K: [&str; 8] = indexed!("observer_gains");
pub(crate) static FWNN_NET: [&str; 8] = indexed!("fwnn.network");
pub(crate) static FWNN_RATE: [&str; 8] = indexed!("fwnn.rate");
pub(crate) static FWNN_RADIUS: [&str; 8] = indexed!("fwnn.radius");
pub(crate) static FWNN_INITIAL: [&str; 8] = indexed!("fwnn.initial");
pub(crate) static FR_B: [&str; 8] = indexed!("friction.b_hat");
pub(crate) static FR_SCALE: [&str; 8] = indexed!("friction.velocity_scale");
pub(crate) static FR_L: [&str; 8] = indexed!("friction.innovation_gain");
pub(crate) static LINEAR: [&str; 8] = indexed!("nominal.linear");
pub(crate) static GRAVITY: [&str; 8] = indexed!("nominal.gravity");
