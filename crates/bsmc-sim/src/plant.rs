//! The Scorbot link (MODEL.md section 1): `J q'' = K_u D(V + V_dist) - G(q) - F_f`
//! with elasto-plastic friction, integrated under a zero-order hold of the
//! voltage: with fixed-step RK4 sub-steps ([`Integrator::Rk4`]) or the
//! adaptive Dormand–Prince 5(4) pair of `ode.rs` ([`Integrator::Adaptive`],
//! the scenarios' default), both on the same kernel.
//!
//! [`Plant::derivatives`] writes the right-hand side with the model's
//! reference functions (`bsmc_core::ElastoPlastic`). [`Plant::advance`]
//! evaluates the same right-hand side through a per-period kernel with the
//! constants folded in and the operations ordered for a short dependency
//! chain (the four RK4 stages of a sub-step are serial, so their latency,
//! not their instruction count, sets the simulator's speed). The kernel
//! agrees with [`Plant::derivatives`] to a few ulp of the largest term, and
//! whole periods with a plain RK4 on [`Plant::derivatives`] to 1e-12 rad
//! (unit tests); it is not bit-identical to that RK4. Its `exp` and `sin`
//! are inline polynomials (within 3 and 3.4 ulp of the C library's, tested)
//! and its multiply-adds are `f64::mul_add`: on an x86 CPU with FMA,
//! [`Plant::advance`] runs a copy compiled with FMA instructions (chosen at
//! run time); elsewhere the same code uses the target's `fma` (an instruction
//! on aarch64, the C library's `fma` on x86 without FMA). `mul_add` is
//! exactly rounded either way (given a correctly rounded C `fma`, as glibc's
//! is), so both copies give the same bits (unit test). The few C-library
//! calls left (`sin_cos` once per period for gravity, `cos` for angle steps
//! over 0.03 rad within a period, `ln` when the Stribeck curve changes) are
//! not correctly rounded and may differ in the last bit between C libraries.

use bsmc_core::{paper, AdhesionModel, Deadzone, ElastoPlastic, Stribeck};

pub use crate::ode::Tolerance;
use crate::ode::{ratio, worst, OdeState, Rhs, Stepper};
use kernel::{stribeck_y_cut, Kernel, StageInput};

/// How [`Plant::advance`] integrates a period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Integrator {
    /// Fixed RK4 sub-steps of the plant's `substep_secs`, a sub-step split
    /// where the bristle state is stiff (the kernel before issue 34; kept
    /// for comparison and as the reference at a small sub-step).
    Rk4,
    /// Dormand–Prince 5(4) with error control (see `ode.rs`):
    /// steps from `substep_secs / 2048` up to a whole period, sized to
    /// the tolerance. The simulator's default.
    Adaptive(Tolerance),
}

impl Default for Integrator {
    fn default() -> Self {
        Self::Adaptive(Tolerance::default())
    }
}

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
    /// Gravity torque `G(q) = tau_g cos q` on or off.
    pub gravity_enabled: bool,
    /// Actuator deadzone on the voltage.
    pub deadzone: Deadzone<f64>,
    /// Friction model.
    pub friction: ElastoPlastic<f64>,
    /// Encoder resolution (rad); 0 for an ideal encoder.
    pub encoder_resolution_rad: f64,
    /// How the mass is distributed: see [`MassGeometry`]; the paper's
    /// `J = m L^2 / 3`, `tau_g = m g L` by default.
    pub geometry: MassGeometry,
}

/// The link's inertia and gravity torque per kilogram of its mass, so that
/// a payload change (`set_mass_kg`, a scenario's `mass_changes`) scales
/// both with the mass. `None` is the paper's model, `J = m L^2 / 3` and
/// `G(q) = m g L cos q` (a rod's inertia with its whole weight at the tip,
/// MODEL.md section 1); a scenario's `plant.J` and `plant.tau_g` set them
/// directly: a uniform rod pivoted at one end is `J = m L^2 / 3`, `tau_g =
/// m g L / 2`; a point mass at `L` is `J = m L^2`, `tau_g = m g L`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MassGeometry {
    /// `J / m` (m^2); `None` = `L^2 / 3`.
    pub inertia_per_kg_m2: Option<f64>,
    /// `tau_g / m` (Nm/kg), the gravity torque's peak per kilogram; `None` =
    /// `g L`.
    pub gravity_torque_per_kg: Option<f64>,
}

impl MassGeometry {
    /// `J` (kg m^2) of a link of `mass_kg`, length `length_m`.
    pub fn inertia_kg_m2(&self, mass_kg: f64, length_m: f64) -> f64 {
        // the paper's `m L^2 / 3` in its order of operations (bit-identical runs)
        match self.inertia_per_kg_m2 {
            Some(per_kg) => mass_kg * per_kg,
            None => mass_kg * length_m * length_m / 3.0,
        }
    }

    /// The gravity torque's peak `tau_g` (Nm, `G(q) = tau_g cos q`) of a
    /// link of `mass_kg`, length `length_m` under gravity `g`.
    pub fn gravity_torque_peak_nm(&self, mass_kg: f64, length_m: f64, g: f64) -> f64 {
        // the paper's `m L g` in its order of operations (bit-identical runs)
        match self.gravity_torque_per_kg {
            Some(per_kg) => mass_kg * per_kg,
            None => mass_kg * length_m * g,
        }
    }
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
            geometry: MassGeometry::default(),
        }
    }
}

impl LinkParams {
    /// `J` (kg m^2) for a given mass: `m L^2 / 3` unless
    /// [`MassGeometry::inertia_per_kg_m2`] is set.
    pub fn inertia_kg_m2(&self, mass_kg: f64) -> f64 {
        self.geometry.inertia_kg_m2(mass_kg, self.length_m)
    }

    /// The gravity torque's peak `tau_g` (Nm) for a given mass, 0 with
    /// gravity off: `m g L` unless [`MassGeometry::gravity_torque_per_kg`] is set.
    pub fn gravity_torque_peak_nm(&self, mass_kg: f64) -> f64 {
        if self.gravity_enabled {
            self.geometry
                .gravity_torque_peak_nm(mass_kg, self.length_m, self.gravity_m_s2)
        } else {
            0.0
        }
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

// the integrators' arithmetic on the link's state
impl OdeState for PlantState {
    #[inline(always)]
    fn combine(x: &Self, h: f64, terms: &[(f64, &Self)]) -> Self {
        let (mut q, mut v, mut z) = (0.0, 0.0, 0.0);
        for (a, k) in terms {
            q += a * k.q;
            v += a * k.v;
            z += a * k.z;
        }
        PlantState {
            q: h.mul_add(q, x.q),
            v: h.mul_add(v, x.v),
            z: h.mul_add(z, x.z),
        }
    }
    #[inline(always)]
    fn error_norm(e: &Self, x0: &Self, x1: &Self, atol: &Self, rtol: f64) -> f64 {
        worst(
            [
                ratio(e.q, atol.q, rtol, x0.q, x1.q),
                ratio(e.v, atol.v, rtol, x0.v, x1.v),
                ratio(e.z, atol.z, rtol, x0.z, x1.z),
            ]
            .into_iter(),
        )
    }
    fn zero() -> Self {
        Self::default()
    }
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
    rk4_steps: u64,
    integrator: Integrator,
    stepper: Stepper,
    /// `(F_c, F_s, y_cut)` of the last period: the Stribeck cut-off (a `ln`)
    /// is recomputed only when the curve changes.
    cut_cache: (f64, f64, f64),
}

impl Plant {
    /// A plant at rest at `q0` with sub-step `substep_secs` (default 1e-4
    /// s), integrated by fixed RK4 sub-steps ([`Integrator::Rk4`]; see
    /// [`Plant::with_integrator`] for the adaptive one the scenarios use).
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
            rk4_steps: 0,
            integrator: Integrator::Rk4,
            stepper: Stepper::new(substep_secs),
            cut_cache: (f64::NAN, f64::NAN, 0.0),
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

    /// This plant integrated by `integrator` from now on.
    pub fn with_integrator(mut self, integrator: Integrator) -> Self {
        self.integrator = integrator;
        self
    }

    /// The integrator.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// How many times a sub-step was split because the bristle dynamics
    /// were stiff ([`Integrator::Rk4`]), or how many adaptive steps were
    /// rejected ([`Integrator::Adaptive`]).
    pub fn splits(&self) -> u64 {
        match self.integrator {
            Integrator::Rk4 => self.splits,
            Integrator::Adaptive(_) => self.stepper.rejected,
        }
    }

    /// Steps taken so far: RK4 steps (every piece of a split sub-step
    /// counted) with [`Integrator::Rk4`], accepted steps with
    /// [`Integrator::Adaptive`].
    pub fn steps(&self) -> u64 {
        match self.integrator {
            Integrator::Rk4 => self.rk4_steps,
            Integrator::Adaptive(_) => self.stepper.accepted,
        }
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
            self.params.gravity_torque_peak_nm(self.mass_kg) * q.cos()
        } else {
            0.0
        }
    }

    /// `(q', v', z')` for a deadzone output `u` (V, already through `D`),
    /// written with the model's reference functions (what
    /// [`Plant::advance`] integrates, to a few ulp).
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

    /// Holds the drive voltage `voltage` (V, incl. any disturbance) for
    /// `period_secs`: fixed RK4 sub-steps of `substep_secs`; a sub-step whose
    /// bristle rate `sigma0 |v| / g(v)` times its length exceeds 1.5 is split
    /// deterministically into `ceil(rate dt / 1.5)` pieces (at most
    /// [`MAX_SPLIT`]), and counted in [`Plant::splits`].
    ///
    /// The sub-steps evaluate [`Plant::derivatives`] through a kernel with
    /// the period's constants folded in (see the module docs); it agrees with
    /// [`Plant::derivatives`] to a few ulp (tested), not bit for bit.
    pub fn advance(&mut self, voltage: f64, period_secs: f64) {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        if std::is_x86_feature_detected!("fma") {
            // SAFETY: `advance_fma` only requires the FMA instructions, and
            // the CPU has them (checked just above).
            #[allow(unsafe_code)]
            unsafe {
                self.advance_fma(voltage, period_secs)
            };
            return;
        }
        self.advance_portable(voltage, period_secs);
    }

    /// [`Self::advance`] compiled with FMA instructions: the kernel's
    /// `mul_add`s become single instructions instead of calls to the C
    /// library's `fma`. The same results (`mul_add` is exactly rounded
    /// either way, given a correctly rounded C `fma`; unit test
    /// `fma_and_portable_paths_are_bit_identical`).
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    #[target_feature(enable = "fma")]
    #[allow(unsafe_code)]
    unsafe fn advance_fma(&mut self, voltage: f64, period_secs: f64) {
        self.advance_portable(voltage, period_secs);
    }

    /// The body of [`Self::advance`], for any CPU.
    #[inline(always)]
    fn advance_portable(&mut self, voltage: f64, period_secs: f64) {
        let u = self.params.deadzone.output(voltage);
        let n = (period_secs / self.substep_secs).round().max(1.0) as u64;
        let h = period_secs / n as f64;
        let st = self.params.friction.stribeck;
        let (c_fc, c_fs, _) = self.cut_cache;
        if st.f_c.to_bits() != c_fc.to_bits() || st.f_s.to_bits() != c_fs.to_bits() {
            self.cut_cache = (st.f_c, st.f_s, stribeck_y_cut(st.f_c, st.f_s));
        }
        let kernel = Kernel::new(self, u, self.cut_cache.2);
        if let Integrator::Adaptive(tol) = self.integrator {
            let f = &self.params.friction;
            let z_scale = f.stribeck.f_c / f.sigma0;
            let h_min = self.substep_secs / crate::ode::STEP_FLOOR_DIVISOR;
            let atol = PlantState {
                q: tol.absolute,
                v: tol.absolute,
                z: tol.absolute * z_scale,
            };
            self.state =
                self.stepper
                    .advance(&kernel, self.state, period_secs, h_min, &atol, tol.relative);
            self.time_secs += period_secs;
            return;
        }
        let mut x = StageInput {
            s: self.state,
            r: self.state.v * kernel.r_scale,
        };
        for _ in 0..n {
            let k1 = kernel.derivatives(&x);
            if let Some(stiffness) = kernel.split_stiffness(x.s.v, h) {
                let pieces = ((stiffness / 1.5).ceil() as u32).clamp(2, MAX_SPLIT);
                let hp = h / pieces as f64;
                x = kernel.rk4(&x, &k1, hp);
                for _ in 1..pieces {
                    let k1 = kernel.derivatives(&x);
                    x = kernel.rk4(&x, &k1, hp);
                }
                self.splits += 1;
                self.rk4_steps += u64::from(pieces);
            } else {
                x = kernel.rk4(&x, &k1, h);
                self.rk4_steps += 1;
            }
        }
        self.state = x.s;
        self.time_secs += period_secs;
    }
}

mod kernel;

impl Rhs<PlantState> for Kernel {
    #[inline(always)]
    fn eval(&self, s: &PlantState) -> PlantState {
        self.derivatives(&StageInput {
            s: *s,
            r: s.v * self.r_scale,
        })
        .d
    }
}

#[cfg(test)]
mod tests;
