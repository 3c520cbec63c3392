//! The order-`n` benchmark configurations, shared by the criterion bench
//! (`benches/order_n_step.rs`), the callgrind example
//! (`examples/step_count.rs`) and the Cortex-M4F harness, so the three
//! count the same work: each built as a user builds it, from the joint's
//! physical constants in one call.
//!
//! - `n2`: the paper's BSDFC controller (`ControllerConfig::paper_simulation`)
//!   as an order-2 configuration (`to_strict`);
//! - `n3`: the Scorbot link driven through an armature inductance of 2 mH
//!   (`StrictConfig::motor_link`, BSDFC: the shipped `motor-link` design);
//! - `n4`: the Scorbot link driven through a 100 Nm/rad spring by a
//!   0.02 kg m^2 drive (`StrictConfig::flexible_joint`, BSDFC: the shipped
//!   `flexible-joint` design).
#![allow(dead_code)]

use bsmc_core::{ControllerConfig, Derivatives, DrivenLink, Preset, Real, StrictConfig};

fn mode<T: Real>(filtered: bool, dt: T) -> Derivatives<T> {
    if filtered {
        Derivatives::command_filtered_default(dt)
    } else {
        Derivatives::Exact
    }
}

/// The paper's BSDFC controller as an order-2 configuration, in the given mode.
pub fn n2<T: Real>(filtered: bool) -> StrictConfig<T, 2, 7> {
    let mut c = ControllerConfig::<T, 7>::paper_simulation(Preset::Bsdfc).to_strict();
    c.derivatives = mode(filtered, c.dt_secs);
    c
}

/// The motor-link controller from the Scorbot's constants, in the given mode.
pub fn n3<T: Real>(filtered: bool) -> StrictConfig<T, 3, 7> {
    let link = DrivenLink::<T>::scorbot();
    let mut c = StrictConfig::<T, 3, 7>::motor_link(&link, nalgebra::convert(2e-3), Preset::Bsdfc)
        .expect("the Scorbot's motor-link constants are valid");
    c.derivatives = mode(filtered, c.dt_secs);
    c
}

/// The flexible-joint controller from the Scorbot's constants, in the given mode.
pub fn n4<T: Real>(filtered: bool) -> StrictConfig<T, 4, 7> {
    let link = DrivenLink::<T>::scorbot();
    let mut c = StrictConfig::<T, 4, 7>::flexible_joint(
        &link,
        nalgebra::convert(100.0),
        nalgebra::convert(0.02),
        Preset::Bsdfc,
    )
    .expect("the Scorbot's flexible-joint constants are valid");
    c.derivatives = mode(filtered, c.dt_secs);
    c
}

/// The case names, in order: `n2-exact`, `n2-filtered`, .., `n4-filtered`.
pub const CASES: [&str; 6] = [
    "n2-exact",
    "n2-filtered",
    "n3-exact",
    "n3-filtered",
    "n4-exact",
    "n4-filtered",
];
