//! The two benchmark plants of higher order of MODEL.md section 9, built
//! from the Scorbot link of section 1:
//!
//! - [`MotorLink`] (order 3 in the controller's view): the drive's armature
//!   circuit replaces the static gain `K_u`,
//!   `L_m i' = D(V) - R_m i - n k_t q'`, torque `n k_t i`;
//!   state `(q, q', i, z)`;
//! - [`FlexibleJoint`] (order 4): a torsional spring between drive and
//!   link (Spong's model), `J q1'' = -G(q1) - k (q1 - q2)`,
//!   `J_m q2'' = K_u D(V) + k (q1 - q2) - F_f(q2')`, elasto-plastic friction
//!   on the drive side; state `(q1, q1', q2, q2', z)`.
//!
//! Both are integrated as the link is, under a zero-order hold of the
//! voltage: by default with the adaptive Dormand–Prince 5(4) pair of
//! `ode.rs` ([`Integrator::Adaptive`]), or with fixed RK4 sub-steps
//! ([`Integrator::Rk4`], what [`MotorLink::new`] and [`FlexibleJoint::new`]
//! start with), a sub-step split deterministically (into
//! `ceil(rate dt / 1.5)` pieces, at most [`MAX_SPLIT`]) where the bristle
//! dynamics are stiff (`sigma0 |v| / g(v) dt > 1.5`, `v` the velocity the
//! friction acts on), and the splits counted. The right-hand sides use the
//! model's reference functions (`bsmc_core::ElastoPlastic`), with no folded
//! kernel.

use bsmc_core::{paper, Deadzone, ElastoPlastic};
use nalgebra::SVector;

use crate::ode::{FnRhs, Stepper};
use crate::plant::{Integrator, MassGeometry, MAX_SPLIT};

/// Split rule: a sub-step longer than this many bristle time constants is split.
const SPLIT_AT: f64 = 1.5;

/// The link, drive and friction constants the two plants share (paper values).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointParams {
    /// Link mass `m` (kg).
    pub mass_kg: f64,
    /// Link length `L` (m).
    pub length_m: f64,
    /// Gravity `g` (m/s^2).
    pub gravity_m_s2: f64,
    /// Gear ratio `n` (-).
    pub gear_ratio: f64,
    /// Torque constant `k_t` (Nm/A).
    pub torque_constant_nm_per_a: f64,
    /// Armature resistance `R_m` (Ohm).
    pub resistance_ohm: f64,
    /// Gravity torque `G(q) = tau_g cos q` on or off.
    pub gravity_enabled: bool,
    /// Actuator deadzone on the voltage.
    pub deadzone: Deadzone<f64>,
    /// Friction model; `None` for a frictionless plant (physics tests).
    pub friction: Option<ElastoPlastic<f64>>,
    /// The link's inertia and gravity torque per kilogram (the paper's
    /// `J = m L^2 / 3`, `tau_g = m g L` by default).
    pub geometry: MassGeometry,
}

impl Default for JointParams {
    fn default() -> Self {
        Self {
            mass_kg: paper::MASS_KG,
            length_m: paper::LENGTH_M,
            gravity_m_s2: paper::GRAVITY_M_S2,
            gear_ratio: paper::GEAR_RATIO,
            torque_constant_nm_per_a: paper::TORQUE_CONSTANT_NM_PER_A,
            resistance_ohm: paper::RESISTANCE_OHM,
            gravity_enabled: true,
            deadzone: Deadzone::paper(),
            friction: Some(ElastoPlastic::paper()),
            geometry: MassGeometry::default(),
        }
    }
}

impl JointParams {
    /// Link inertia `J` (kg m^2): `m L^2 / 3` unless the geometry sets it.
    pub fn link_inertia_kg_m2(&self) -> f64 {
        self.geometry.inertia_kg_m2(self.mass_kg, self.length_m)
    }

    /// The gravity torque's peak `tau_g` (Nm): `m g L` unless the geometry
    /// sets it; 0 with gravity off.
    pub fn gravity_torque_peak_nm(&self) -> f64 {
        if self.gravity_enabled {
            self.geometry
                .gravity_torque_peak_nm(self.mass_kg, self.length_m, self.gravity_m_s2)
        } else {
            0.0
        }
    }

    /// `K_u = n k_t / R_m` (Nm/V): the static drive gain.
    pub fn torque_gain(&self) -> f64 {
        self.gear_ratio * self.torque_constant_nm_per_a / self.resistance_ohm
    }

    /// Gravity torque `G(q)` (Nm).
    pub fn gravity_torque(&self, q: f64) -> f64 {
        if self.gravity_enabled {
            self.gravity_torque_peak_nm() * q.cos()
        } else {
            0.0
        }
    }

    /// The potential energy whose negative slope is `-G(q)`: `tau_g sin q` (J).
    pub fn potential_energy(&self, q: f64) -> f64 {
        if self.gravity_enabled {
            self.gravity_torque_peak_nm() * q.sin()
        } else {
            0.0
        }
    }

    /// `(z', F_f)` at bristle deflection `z` and velocity `v` (0 without friction).
    fn friction(&self, z: f64, v: f64) -> (f64, f64) {
        match &self.friction {
            Some(f) => f.z_dot_and_force(z, v),
            None => (0.0, 0.0),
        }
    }

    /// The bristle deflection's scale `F_c / sigma0` (rad; 1 without
    /// friction): its absolute tolerance is the angles' times this.
    fn bristle_scale(&self) -> f64 {
        self.friction.map_or(1.0, |f| f.stribeck.f_c / f.sigma0)
    }

    /// The bristle relaxation rate at velocity `v` (1/s; 0 without friction).
    fn bristle_rate(&self, v: f64) -> f64 {
        self.friction.map_or(0.0, |f| f.bristle_rate(v))
    }
}

/// Fixed RK4 over `period` in sub-steps of about `substep`, with the split rule.
fn rk4_period<const D: usize>(
    x: &mut SVector<f64, D>,
    f: impl Fn(&SVector<f64, D>) -> SVector<f64, D>,
    rate: impl Fn(&SVector<f64, D>) -> f64,
    period: f64,
    substep: f64,
    splits: &mut u64,
    steps: &mut u64,
) {
    let n = (period / substep).round().max(1.0) as u64;
    let h = period / n as f64;
    let step = |x: &SVector<f64, D>, h: f64| {
        let k1 = f(x);
        let k2 = f(&(x + k1 * (h / 2.0)));
        let k3 = f(&(x + k2 * (h / 2.0)));
        let k4 = f(&(x + k3 * h));
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    };
    for _ in 0..n {
        let stiffness = rate(x) * h;
        if stiffness > SPLIT_AT {
            let pieces = ((stiffness / SPLIT_AT).ceil() as u32).clamp(2, MAX_SPLIT);
            let hp = h / f64::from(pieces);
            for _ in 0..pieces {
                *x = step(x, hp);
            }
            *splits += 1;
            *steps += u64::from(pieces);
        } else {
            *x = step(x, h);
            *steps += 1;
        }
    }
}

/// How a plant of higher order integrates its periods: the integrator and
/// the adaptive one's state.
#[derive(Clone, Copy, Debug)]
struct Integration {
    integrator: Integrator,
    stepper: Stepper,
    substep: f64,
    rk4_splits: u64,
    rk4_steps: u64,
}

impl Integration {
    fn rk4(substep: f64) -> Self {
        Self {
            integrator: Integrator::Rk4,
            stepper: Stepper::new(substep),
            substep,
            rk4_splits: 0,
            rk4_steps: 0,
        }
    }

    /// Split sub-steps (RK4) or rejected steps (adaptive).
    fn splits(&self) -> u64 {
        match self.integrator {
            Integrator::Rk4 => self.rk4_splits,
            Integrator::Adaptive(_) => self.stepper.rejected,
        }
    }

    /// RK4 steps (split pieces each counted) or accepted adaptive steps.
    fn steps(&self) -> u64 {
        match self.integrator {
            Integrator::Rk4 => self.rk4_steps,
            Integrator::Adaptive(_) => self.stepper.accepted,
        }
    }

    /// One period from `x` under a held input; `scale` the states' scales
    /// for the adaptive tolerance (1 for angles, velocities and currents,
    /// `F_c / sigma0` for the bristle).
    fn hold<const D: usize>(
        &mut self,
        mut x: SVector<f64, D>,
        f: impl Fn(&SVector<f64, D>) -> SVector<f64, D>,
        rate: impl Fn(&SVector<f64, D>) -> f64,
        period: f64,
        scale: SVector<f64, D>,
    ) -> SVector<f64, D> {
        match self.integrator {
            Integrator::Rk4 => {
                rk4_period(
                    &mut x,
                    f,
                    rate,
                    period,
                    self.substep,
                    &mut self.rk4_splits,
                    &mut self.rk4_steps,
                );
                x
            }
            Integrator::Adaptive(tol) => {
                let h_min = self.substep / crate::ode::STEP_FLOOR_DIVISOR;
                let atol = scale * tol.absolute;
                self.stepper
                    .advance(&FnRhs(f), x, period, h_min, &atol, tol.relative)
            }
        }
    }
}

/// The integrator methods both plants share (their `integration` field).
macro_rules! integration_methods {
    () => {
        /// This plant integrated by `integrator` from now on.
        pub fn with_integrator(mut self, integrator: Integrator) -> Self {
            self.integration.integrator = integrator;
            self
        }

        /// Steps taken: RK4 steps (every piece of a split sub-step counted)
        /// with [`Integrator::Rk4`], accepted steps with [`Integrator::Adaptive`].
        pub fn steps(&self) -> u64 {
            self.integration.steps()
        }
    };
}

/// The motor-link state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MotorLinkState {
    /// Link angle `q` (rad).
    pub q: f64,
    /// Link velocity `q'` (rad/s).
    pub v: f64,
    /// Armature current `i` (A).
    pub i: f64,
    /// Bristle deflection `z` (rad).
    pub z: f64,
}

impl MotorLinkState {
    fn to_vector(self) -> SVector<f64, 4> {
        SVector::<f64, 4>::new(self.q, self.v, self.i, self.z)
    }
    fn from_vector(x: &SVector<f64, 4>) -> Self {
        Self {
            q: x[0],
            v: x[1],
            i: x[2],
            z: x[3],
        }
    }
}

/// The Scorbot link driven through its armature circuit (MODEL.md section 9,
/// `motor-link`): `J q'' = n k_t i - G(q) - F_f`, `L_m i' = D(V) - R_m i - n k_t q'`.
#[derive(Clone, Debug)]
pub struct MotorLink {
    /// Link, drive and friction constants.
    pub params: JointParams,
    /// Armature inductance `L_m` (H); 2.0 mH by default (assumed: an
    /// electrical time constant `L_m / R_m` of about 2.4 ms).
    pub inductance_h: f64,
    state: MotorLinkState,
    time_secs: f64,
    integration: Integration,
}

impl MotorLink {
    /// The default armature inductance (H).
    pub const INDUCTANCE_H: f64 = 2.0e-3;
    /// The default sub-step (s): 10 per period of the 5 kHz loop.
    pub const SUBSTEP_SECS: f64 = 2.0e-5;

    /// At rest at `q0` (no current) with sub-step `substep_secs`.
    pub fn new(params: JointParams, q0_rad: f64, substep_secs: f64) -> Self {
        Self {
            params,
            inductance_h: Self::INDUCTANCE_H,
            state: MotorLinkState {
                q: q0_rad,
                ..MotorLinkState::default()
            },
            time_secs: 0.0,
            integration: Integration::rk4(substep_secs),
        }
    }

    integration_methods!();

    /// The state.
    pub fn state(&self) -> MotorLinkState {
        self.state
    }

    /// Sets the state.
    pub fn set_state(&mut self, s: MotorLinkState) {
        self.state = s;
    }

    /// Simulated time (s).
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// Sub-steps split because the bristle dynamics were stiff
    /// ([`Integrator::Rk4`]), or adaptive steps rejected.
    pub fn splits(&self) -> u64 {
        self.integration.splits()
    }

    /// Puts the plant at rest at `q` with the armature current holding the
    /// link against gravity, `i = G(q) / (n k_t)` (no bristle deflection).
    pub fn set_static_equilibrium(&mut self, q: f64) {
        self.state = MotorLinkState {
            q,
            v: 0.0,
            i: self.params.gravity_torque(q) / self.link_torque_constant(),
            z: 0.0,
        };
    }

    /// The friction torque `F_f` at the current state (Nm).
    pub fn friction_torque(&self) -> f64 {
        self.params.friction(self.state.z, self.state.v).1
    }

    /// The torque per ampere at the link, `n k_t` (Nm/A).
    pub fn link_torque_constant(&self) -> f64 {
        self.params.gear_ratio * self.params.torque_constant_nm_per_a
    }

    /// The derivatives for a deadzone output `u` (V, already through `D`).
    pub fn derivatives(&self, s: &MotorLinkState, u: f64) -> MotorLinkState {
        let p = &self.params;
        let (zd, ff) = p.friction(s.z, s.v);
        let kn = self.link_torque_constant();
        MotorLinkState {
            q: s.v,
            v: (kn * s.i - p.gravity_torque(s.q) - ff) / p.link_inertia_kg_m2(),
            i: (u - p.resistance_ohm * s.i - kn * s.v) / self.inductance_h,
            z: zd,
        }
    }

    /// Mechanical plus magnetic plus potential energy,
    /// `J v^2 / 2 + L_m i^2 / 2 + tau_g sin q` (J).
    pub fn energy(&self, s: &MotorLinkState) -> f64 {
        let p = &self.params;
        0.5 * p.link_inertia_kg_m2() * s.v * s.v
            + 0.5 * self.inductance_h * s.i * s.i
            + p.potential_energy(s.q)
    }

    /// Holds `voltage` (V) for `period_secs`.
    pub fn advance(&mut self, voltage: f64, period_secs: f64) {
        let u = self.params.deadzone.output(voltage);
        let scale = SVector::<f64, 4>::new(1.0, 1.0, 1.0, self.params.bristle_scale());
        let mut integration = self.integration;
        let state = integration.hold(
            self.state.to_vector(),
            |x| {
                self.derivatives(&MotorLinkState::from_vector(x), u)
                    .to_vector()
            },
            |x| self.params.bristle_rate(x[1]),
            period_secs,
            scale,
        );
        self.integration = integration;
        self.state = MotorLinkState::from_vector(&state);
        self.time_secs += period_secs;
    }
}

/// The flexible-joint state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FlexibleJointState {
    /// Link angle `q1` (rad): what the encoder measures.
    pub q1: f64,
    /// Link velocity `q1'` (rad/s).
    pub v1: f64,
    /// Drive angle `q2` (rad, at the link side of the gear).
    pub q2: f64,
    /// Drive velocity `q2'` (rad/s).
    pub v2: f64,
    /// Bristle deflection of the drive's friction `z` (rad).
    pub z: f64,
}

impl FlexibleJointState {
    fn to_vector(self) -> SVector<f64, 5> {
        SVector::<f64, 5>::new(self.q1, self.v1, self.q2, self.v2, self.z)
    }
    fn from_vector(x: &SVector<f64, 5>) -> Self {
        Self {
            q1: x[0],
            v1: x[1],
            q2: x[2],
            v2: x[3],
            z: x[4],
        }
    }
}

/// The Scorbot link behind a torsional spring (MODEL.md section 9,
/// `flexible-joint`, Spong's model): `J q1'' = -G(q1) - k (q1 - q2)`,
/// `J_m q2'' = K_u D(V) + k (q1 - q2) - F_f(q2')`.
#[derive(Clone, Debug)]
pub struct FlexibleJoint {
    /// Link, drive and friction constants.
    pub params: JointParams,
    /// Spring stiffness `k` (Nm/rad); 100 by default.
    pub stiffness_nm_per_rad: f64,
    /// Drive inertia `J_m` (kg m^2, at the link side); 0.02 by default.
    pub drive_inertia_kg_m2: f64,
    state: FlexibleJointState,
    time_secs: f64,
    integration: Integration,
}

impl FlexibleJoint {
    /// The default spring stiffness (Nm/rad).
    pub const STIFFNESS_NM_PER_RAD: f64 = 100.0;
    /// The default drive inertia (kg m^2; assumed: first resonance ~11.8 Hz).
    pub const DRIVE_INERTIA_KG_M2: f64 = 0.02;
    /// The default sub-step (s): 10 per period of the 2 kHz loop.
    pub const SUBSTEP_SECS: f64 = 5.0e-5;

    /// At rest at `q0`, spring relaxed (`q2 = q1`), with sub-step `substep_secs`.
    pub fn new(params: JointParams, q0_rad: f64, substep_secs: f64) -> Self {
        Self {
            params,
            stiffness_nm_per_rad: Self::STIFFNESS_NM_PER_RAD,
            drive_inertia_kg_m2: Self::DRIVE_INERTIA_KG_M2,
            state: FlexibleJointState {
                q1: q0_rad,
                q2: q0_rad,
                ..FlexibleJointState::default()
            },
            time_secs: 0.0,
            integration: Integration::rk4(substep_secs),
        }
    }

    integration_methods!();

    /// The state.
    pub fn state(&self) -> FlexibleJointState {
        self.state
    }

    /// Sets the state.
    pub fn set_state(&mut self, s: FlexibleJointState) {
        self.state = s;
    }

    /// Simulated time (s).
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// Sub-steps split because the bristle dynamics were stiff
    /// ([`Integrator::Rk4`]), or adaptive steps rejected.
    pub fn splits(&self) -> u64 {
        self.integration.splits()
    }

    /// Puts the plant at rest at link angle `q` with the spring holding the
    /// link against gravity, `q2 = q + G(q) / k` (no bristle deflection).
    pub fn set_static_equilibrium(&mut self, q: f64) {
        self.state = FlexibleJointState {
            q1: q,
            v1: 0.0,
            q2: q + self.params.gravity_torque(q) / self.stiffness_nm_per_rad,
            v2: 0.0,
            z: 0.0,
        };
    }

    /// The friction torque `F_f` on the drive at the current state (Nm).
    pub fn friction_torque(&self) -> f64 {
        self.params.friction(self.state.z, self.state.v2).1
    }

    /// The elastic mode's angular frequency without gravity and friction,
    /// `sqrt(k (1/J + 1/J_m))` (rad/s).
    pub fn elastic_mode_rad_s(&self) -> f64 {
        let j = self.params.link_inertia_kg_m2();
        (self.stiffness_nm_per_rad * (1.0 / j + 1.0 / self.drive_inertia_kg_m2)).sqrt()
    }

    /// The derivatives for a deadzone output `u` (V, already through `D`).
    pub fn derivatives(&self, s: &FlexibleJointState, u: f64) -> FlexibleJointState {
        let p = &self.params;
        let (zd, ff) = p.friction(s.z, s.v2);
        let spring = self.stiffness_nm_per_rad * (s.q1 - s.q2);
        FlexibleJointState {
            q1: s.v1,
            v1: (-p.gravity_torque(s.q1) - spring) / p.link_inertia_kg_m2(),
            q2: s.v2,
            v2: (p.torque_gain() * u + spring - ff) / self.drive_inertia_kg_m2,
            z: zd,
        }
    }

    /// Kinetic, elastic and potential energy (J).
    pub fn energy(&self, s: &FlexibleJointState) -> f64 {
        let p = &self.params;
        let twist = s.q1 - s.q2;
        0.5 * p.link_inertia_kg_m2() * s.v1 * s.v1
            + 0.5 * self.drive_inertia_kg_m2 * s.v2 * s.v2
            + 0.5 * self.stiffness_nm_per_rad * twist * twist
            + p.potential_energy(s.q1)
    }

    /// Holds `voltage` (V) for `period_secs`.
    pub fn advance(&mut self, voltage: f64, period_secs: f64) {
        let u = self.params.deadzone.output(voltage);
        let scale = SVector::<f64, 5>::new(1.0, 1.0, 1.0, 1.0, self.params.bristle_scale());
        let mut integration = self.integration;
        let state = integration.hold(
            self.state.to_vector(),
            |x| {
                self.derivatives(&FlexibleJointState::from_vector(x), u)
                    .to_vector()
            },
            |x| self.params.bristle_rate(x[3]),
            period_secs,
            scale,
        );
        self.integration = integration;
        self.state = FlexibleJointState::from_vector(&state);
        self.time_secs += period_secs;
    }
}

#[cfg(test)]
mod tests;
