//! Robustness in the objective: the candidate run on perturbed plants (the
//! true `[plant]` scaled, the controller's model kept), scored by the worst.

use crate::{Scenario, SimError};
use serde::{Deserialize, Serialize};

/// A perturbed plant, as factors on the scenario's own (1 = unchanged).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Perturbation {
    /// The link's inertia `J` (the mass and gravity torque kept).
    pub inertia: f64,
    /// A payload: the mass, and with it the inertia and the gravity torque.
    pub payload: f64,
    /// Coulomb, static and viscous friction (`F_c`, `F_s`, `sigma2`).
    pub friction: f64,
    /// The deadzone's break points (`d_r`, `d_l`).
    pub deadzone: f64,
}

/// The ranges the perturbed plants are drawn from: each factor within
/// `1 -/+ spread`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Inertia: +/- 20 %.
    pub inertia: f64,
    /// Payload: +/- 20 %.
    pub payload: f64,
    /// Friction: +/- 50 %.
    pub friction: f64,
    /// Deadzone: +/- 30 %.
    pub deadzone: f64,
}

impl Default for Spread {
    fn default() -> Self {
        Self {
            inertia: 0.2,
            payload: 0.2,
            friction: 0.5,
            deadzone: 0.3,
        }
    }
}

/// The `i`-th term of the van der Corput sequence in `base` (in `[0, 1)`).
fn radical_inverse(mut i: u64, base: u64) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while i > 0 {
        f /= base as f64;
        r += f * (i % base) as f64;
        i /= base;
    }
    r
}

impl Perturbation {
    /// The identity (the scenario's own plant).
    pub const NONE: Perturbation = Perturbation {
        inertia: 1.0,
        payload: 1.0,
        friction: 1.0,
        deadzone: 1.0,
    };

    /// `count` plants spread over the ranges by a Halton sequence (bases 2,
    /// 3, 5, 7) from index `first + 1`: deterministic, space-filling, no
    /// random generator. The tuner's set starts at 0; a held-out set for
    /// checking a tuned result starts elsewhere (`first = 1000`), so the two
    /// share no plant.
    pub fn halton(count: usize, first: u64, spread: &Spread) -> Vec<Perturbation> {
        (0..count as u64)
            .map(|k| {
                let i = first + k + 1;
                let f = |base: u64, s: f64| 1.0 + s * (2.0 * radical_inverse(i, base) - 1.0);
                Perturbation {
                    inertia: f(2, spread.inertia),
                    payload: f(3, spread.payload),
                    friction: f(5, spread.friction),
                    deadzone: f(7, spread.deadzone),
                }
            })
            .collect()
    }

    /// `base` with its true plant perturbed and the controller's model kept
    /// at `base`'s.
    pub fn apply(&self, base: &Scenario) -> Result<Scenario, SimError> {
        let mut s = base.with_model_frozen();
        let lp = base.link_params();
        let m0 = base.plant.m;
        let p = &mut s.plant;
        p.m = m0 * self.payload;
        p.J = Some(lp.inertia_kg_m2(m0) * self.payload * self.inertia);
        if p.gravity {
            p.tau_g = Some(lp.gravity_torque_peak_nm(m0) * self.payload);
        }
        p.F_c *= self.friction;
        p.F_s *= self.friction;
        p.sigma2 *= self.friction;
        p.d_r *= self.deadzone;
        p.d_l *= self.deadzone;
        s.validate()?;
        Ok(s)
    }
}
