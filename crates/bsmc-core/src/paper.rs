//! The Scorbot link constants of the paper (MODEL.md section 1).

use crate::scalar::{c, Real};

/// Link mass `m` (kg).
pub const MASS_KG: f64 = 3.59;
/// Link length `L` (m).
pub const LENGTH_M: f64 = 0.41;
/// Gravity `g` (m/s^2).
pub const GRAVITY_M_S2: f64 = 9.806;
/// Gear ratio `n` (-).
pub const GEAR_RATIO: f64 = 65.5;
/// Motor torque constant `k_t` (Nm/A).
pub const TORQUE_CONSTANT_NM_PER_A: f64 = 1.82e-2;
/// Armature resistance `R_m` (Ohm).
pub const RESISTANCE_OHM: f64 = 0.8294;
/// Sample period of both paper scenarios (s).
pub const SAMPLE_PERIOD_SECS: f64 = 0.002;

/// `J = m L^2 / 3` (kg m^2).
pub fn inertia_kg_m2<T: Real>() -> T {
    c(MASS_KG * LENGTH_M * LENGTH_M / 3.0)
}

/// `K_u = n k_t / R_m` (Nm/V).
pub fn torque_gain_nm_per_volt<T: Real>() -> T {
    c(GEAR_RATIO * TORQUE_CONSTANT_NM_PER_A / RESISTANCE_OHM)
}
