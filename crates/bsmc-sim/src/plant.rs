//! The Scorbot link (MODEL.md section 1): `J q'' = K_u D(V + V_dist) - G(q) - F_f`
//! with elasto-plastic friction, integrated with fixed-step RK4 sub-steps
//! under a zero-order hold of the voltage.

use bsmc_core::{paper, AdhesionModel, Deadzone, ElastoPlastic, Stribeck};

/// Physical parameters of the link, paper values by default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkParams {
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
    /// Gravity torque `G(q) = m L g cos q` on or off.
    pub gravity_enabled: bool,
    /// Actuator deadzone on the voltage.
    pub deadzone: Deadzone<f64>,
    /// Friction model.
    pub friction: ElastoPlastic<f64>,
    /// Encoder resolution (rad); 0 for an ideal encoder.
    pub encoder_resolution_rad: f64,
}

impl Default for LinkParams {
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
            friction: ElastoPlastic::paper(),
            encoder_resolution_rad: 0.0,
        }
    }
}

impl LinkParams {
    /// `J = m L^2 / 3` (kg m^2) for a given mass.
    pub fn inertia_kg_m2(&self, mass_kg: f64) -> f64 {
        mass_kg * self.length_m * self.length_m / 3.0
    }

    /// `K_u = n k_t / R_m` (Nm/V).
    pub fn torque_gain(&self) -> f64 {
        self.gear_ratio * self.torque_constant_nm_per_a / self.resistance_ohm
    }

    /// A LuGre variant of these parameters (`alpha = 1`).
    pub fn lugre(mut self) -> Self {
        self.friction.adhesion = AdhesionModel::LuGre;
        self
    }

    /// The nominal Stribeck curve.
    pub fn stribeck(&self) -> Stribeck<f64> {
        self.friction.stribeck
    }
}

/// The plant state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PlantState {
    /// Link angle `q` (rad).
    pub q: f64,
    /// Link velocity `v` (rad/s).
    pub v: f64,
    /// Bristle deflection `z` (rad).
    pub z: f64,
}

/// Largest number of pieces a sub-step is split into (keeps a step bounded).
pub const MAX_SPLIT: u32 = 4096;

/// The simulated link.
#[derive(Clone, Debug)]
pub struct Plant {
    /// Parameters (the mass is the initial one; see [`Plant::mass_kg`]).
    pub params: LinkParams,
    state: PlantState,
    mass_kg: f64,
    time_secs: f64,
    substep_secs: f64,
    splits: u64,
}

impl Plant {
    /// A plant at rest at `q0` with sub-step `substep_secs` (default 1e-4 s).
    pub fn new(params: LinkParams, q0_rad: f64, substep_secs: f64) -> Self {
        Self {
            mass_kg: params.mass_kg,
            params,
            state: PlantState {
                q: q0_rad,
                v: 0.0,
                z: 0.0,
            },
            time_secs: 0.0,
            substep_secs,
            splits: 0,
        }
    }

    /// The current state.
    pub fn state(&self) -> PlantState {
        self.state
    }

    /// Sets the state.
    pub fn set_state(&mut self, s: PlantState) {
        self.state = s;
    }

    /// Simulated time (s).
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// The current link mass (kg).
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    /// Changes the link mass (a payload change): `J` and `G` follow.
    pub fn set_mass_kg(&mut self, m: f64) {
        self.mass_kg = m;
    }

    /// How many times a sub-step was split because the bristle dynamics were stiff.
    pub fn splits(&self) -> u64 {
        self.splits
    }

    /// The encoder reading of the current angle (quantised if configured).
    pub fn measure(&self) -> f64 {
        let r = self.params.encoder_resolution_rad;
        if r > 0.0 {
            (self.state.q / r).round() * r
        } else {
            self.state.q
        }
    }

    /// Friction torque `F_f` at the current state (Nm).
    pub fn friction_torque(&self) -> f64 {
        self.params.friction.force(self.state.z, self.state.v)
    }

    /// Gravity torque `G(q)` (Nm).
    pub fn gravity_torque(&self, q: f64) -> f64 {
        if self.params.gravity_enabled {
            self.mass_kg * self.params.length_m * self.params.gravity_m_s2 * q.cos()
        } else {
            0.0
        }
    }

    /// `(q', v', z')` for a deadzone output `u` (V, already through `D`).
    #[inline]
    pub fn derivatives(&self, s: &PlantState, u: f64) -> PlantState {
        let (zd, ff) = self.params.friction.z_dot_and_force(s.z, s.v);
        let j = self.params.inertia_kg_m2(self.mass_kg);
        let torque = self.params.torque_gain() * u - self.gravity_torque(s.q) - ff;
        PlantState {
            q: s.v,
            v: torque / j,
            z: zd,
        }
    }

    fn rk4(&self, s: &PlantState, u: f64, h: f64) -> PlantState {
        let add = |a: &PlantState, k: &PlantState, f: f64| PlantState {
            q: a.q + f * k.q,
            v: a.v + f * k.v,
            z: a.z + f * k.z,
        };
        let k1 = self.derivatives(s, u);
        let k2 = self.derivatives(&add(s, &k1, 0.5 * h), u);
        let k3 = self.derivatives(&add(s, &k2, 0.5 * h), u);
        let k4 = self.derivatives(&add(s, &k3, h), u);
        PlantState {
            q: s.q + h / 6.0 * (k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q),
            v: s.v + h / 6.0 * (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v),
            z: s.z + h / 6.0 * (k1.z + 2.0 * k2.z + 2.0 * k3.z + k4.z),
        }
    }

    /// Holds the drive voltage `voltage` (V, incl. any disturbance) for
    /// `period_secs`: fixed RK4 sub-steps of `substep_secs`; a sub-step whose
    /// bristle rate `sigma0 |v| / g(v)` times its length exceeds 1.5 is split
    /// deterministically into `ceil(rate dt / 1.5)` pieces (at most
    /// [`MAX_SPLIT`]), and counted in [`Plant::splits`].
    pub fn advance(&mut self, voltage: f64, period_secs: f64) {
        let u = self.params.deadzone.output(voltage);
        let n = (period_secs / self.substep_secs).round().max(1.0) as u64;
        let h = period_secs / n as f64;
        let mut s = self.state;
        for _ in 0..n {
            let stiffness = self.params.friction.bristle_rate(s.v) * h;
            if stiffness > 1.5 && stiffness.is_finite() {
                let pieces = ((stiffness / 1.5).ceil() as u32).clamp(2, MAX_SPLIT);
                let hp = h / pieces as f64;
                for _ in 0..pieces {
                    s = self.rk4(&s, u, hp);
                }
                self.splits += 1;
            } else {
                s = self.rk4(&s, u, h);
            }
        }
        self.state = s;
        self.time_secs += period_secs;
    }
}
