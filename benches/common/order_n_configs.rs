//! The order-`n` benchmark configurations, shared by the criterion bench
//! (`benches/order_n_step.rs`), the callgrind example
//! (`examples/step_count.rs`) and the Cortex-M4F harness, so the three
//! count the same work. The including crate also includes
//! `crates/bsmc-core/tests/common/order_n.rs` as `order_n`.
//!
//! - `n2`: the paper's BSDFC controller (`ControllerConfig::paper_simulation`)
//!   as an order-2 configuration (`to_strict`);
//! - `n3`: the motor-link-like test plant (FWNN on channel 3, friction on
//!   channel 2, BSDFC);
//! - `n4`: the flexible-joint-like test plant (FWNNs on channels 2 and 4,
//!   friction on channel 4, BSDFC).
#![allow(dead_code)]

use bsmc_core::{ControllerConfig, Derivatives, Preset, Real, StrictConfig};

use super::order_n;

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

/// The motor-link-like test plant's configuration in the given mode.
pub fn n3<T: Real>(filtered: bool) -> StrictConfig<T, 3, 7> {
    order_n::motor_link_like::<T>(mode(filtered, nalgebra::convert(order_n::DT)))
}

/// The flexible-joint-like test plant's configuration in the given mode.
pub fn n4<T: Real>(filtered: bool) -> StrictConfig<T, 4, 7> {
    order_n::flexible_joint_like::<T>(mode(filtered, nalgebra::convert(order_n::DT)))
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
