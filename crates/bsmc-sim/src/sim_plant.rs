//! One plant trait for the closed loop ([`SimPlant`]): the paper's link
//! ([`Plant`], with its fast RK4 kernel), `motor-link` ([`MotorLink`]) and
//! `flexible-joint` ([`FlexibleJoint`]); and [`AnyPlant`], the scenario's
//! plant of whichever kind, built once ([`crate::Scenario::any_plant`]) for code
//! that holds a plant across calls (the Python `bsmc.Plant`).
//!
//! The sensor model ([`crate::Sensor`]) and the `[[faults]]`
//! ([`crate::FaultInjector`]) wrap any of them from outside: they act on
//! the link angle the trait reads ([`SimPlant::link`]), the voltage it is
//! driven with ([`SimPlant::advance`]) and its friction
//! ([`SimPlant::set_friction`]).

use bsmc_core::ElastoPlastic;
use nalgebra::SVector;

use crate::higher_order::{FlexibleJoint, MotorLink};
use crate::plant::{LinkParams, Plant};
use crate::sample::{order_n_columns, Extra, MAX_EXTRA_COLUMNS};
use crate::scenario::PlantKind;

/// What the closed loop needs of a simulated plant.
pub trait SimPlant {
    /// `(q, q', z)` of the link (and the bristles of its friction: the
    /// drive's on `flexible-joint`).
    fn link(&self) -> (f64, f64, f64);
    /// The whole state by name (`q`, `v`, `z` for the link; `q`, `v`, `i`,
    /// `z` for `motor-link`; `q1`, `v1`, `q2`, `v2`, `z` for
    /// `flexible-joint`).
    fn full_state(&self) -> Vec<(&'static str, f64)>;
    /// The true friction torque `F_f` at the current state (Nm).
    fn friction_torque(&self) -> f64;
    /// Changes the link mass (a payload change).
    fn set_mass_kg(&mut self, kg: f64);
    /// The current link mass (kg).
    fn mass_kg(&self) -> f64;
    /// The friction's constants from now on (a `friction-increase` fault).
    fn set_friction(&mut self, friction: ElastoPlastic<f64>);
    /// Holds `voltage` over `period_secs` (zero-order hold).
    fn advance(&mut self, voltage: f64, period_secs: f64);
    /// Sub-steps split for the friction's stiffness (RK4) or steps
    /// rejected (adaptive) so far.
    fn splits(&self) -> u64;
    /// Integration steps taken so far.
    fn steps(&self) -> u64;
    /// The order-`n` columns ([`order_n_columns`]) from the observer state
    /// `x_hat`, the error surfaces `w` and the last channel's weight norm.
    fn extra<const N: usize>(
        &self,
        x_hat: &SVector<f64, N>,
        w: &[f64; N],
        theta_last: f64,
    ) -> Extra;
    /// The link's constants now (`base`: the scenario's,
    /// [`crate::Scenario::link_params`]) and the plant's own beyond them, by name.
    fn constants(&self, base: LinkParams) -> (LinkParams, Vec<(&'static str, f64)>);
}

/// The trait's methods both order-`n` plants implement the same way (their
/// own inherent methods, the link mass in their parameters).
macro_rules! delegate_plant {
    ($plant:ident) => {
        fn friction_torque(&self) -> f64 {
            $plant::friction_torque(self)
        }
        fn set_mass_kg(&mut self, kg: f64) {
            self.params.mass_kg = kg;
        }
        fn mass_kg(&self) -> f64 {
            self.params.mass_kg
        }
        fn set_friction(&mut self, friction: ElastoPlastic<f64>) {
            // a frictionless plant (physics tests) stays frictionless
            if self.params.friction.is_some() {
                self.params.friction = Some(friction);
            }
        }
        fn advance(&mut self, voltage: f64, period_secs: f64) {
            $plant::advance(self, voltage, period_secs);
        }
        fn splits(&self) -> u64 {
            $plant::splits(self)
        }
        fn steps(&self) -> u64 {
            $plant::steps(self)
        }
    };
}

fn at<const N: usize>(v: &[f64; N], i: usize) -> f64 {
    v.get(i).copied().unwrap_or(f64::NAN)
}

impl SimPlant for Plant {
    fn link(&self) -> (f64, f64, f64) {
        let s = self.state();
        (s.q, s.v, s.z)
    }
    fn full_state(&self) -> Vec<(&'static str, f64)> {
        let s = self.state();
        vec![("q", s.q), ("v", s.v), ("z", s.z)]
    }
    fn friction_torque(&self) -> f64 {
        Plant::friction_torque(self)
    }
    fn set_mass_kg(&mut self, kg: f64) {
        Plant::set_mass_kg(self, kg);
    }
    fn mass_kg(&self) -> f64 {
        Plant::mass_kg(self)
    }
    fn set_friction(&mut self, friction: ElastoPlastic<f64>) {
        self.params.friction = friction;
    }
    fn advance(&mut self, voltage: f64, period_secs: f64) {
        Plant::advance(self, voltage, period_secs);
    }
    fn splits(&self) -> u64 {
        Plant::splits(self)
    }
    fn steps(&self) -> u64 {
        Plant::steps(self)
    }
    /// The link has no order-`n` columns.
    fn extra<const N: usize>(&self, _: &SVector<f64, N>, _: &[f64; N], _: f64) -> Extra {
        Extra::default()
    }
    /// Its own parameters (a friction fault's constants included), at the
    /// current mass.
    fn constants(&self, _: LinkParams) -> (LinkParams, Vec<(&'static str, f64)>) {
        (
            LinkParams {
                mass_kg: self.mass_kg(),
                ..self.params
            },
            Vec::new(),
        )
    }
}

impl SimPlant for MotorLink {
    fn link(&self) -> (f64, f64, f64) {
        let s = self.state();
        (s.q, s.v, s.z)
    }
    fn full_state(&self) -> Vec<(&'static str, f64)> {
        let s = self.state();
        vec![("q", s.q), ("v", s.v), ("i", s.i), ("z", s.z)]
    }
    delegate_plant!(MotorLink);
    fn extra<const N: usize>(
        &self,
        x_hat: &SVector<f64, N>,
        w: &[f64; N],
        theta_last: f64,
    ) -> Extra {
        let x = x_hat.as_slice();
        let mut values = [f64::NAN; MAX_EXTRA_COLUMNS];
        values[0] = x.get(2).copied().unwrap_or(f64::NAN);
        values[1] = at(w, 2);
        values[2] = self.state().i;
        values[3] = theta_last;
        Extra {
            names: order_n_columns(PlantKind::MotorLink),
            values,
        }
    }
    fn constants(&self, base: LinkParams) -> (LinkParams, Vec<(&'static str, f64)>) {
        (
            LinkParams {
                mass_kg: self.params.mass_kg,
                ..base
            },
            vec![("inductance_h", self.inductance_h)],
        )
    }
}

impl SimPlant for FlexibleJoint {
    fn link(&self) -> (f64, f64, f64) {
        let s = self.state();
        (s.q1, s.v1, s.z)
    }
    fn full_state(&self) -> Vec<(&'static str, f64)> {
        let s = self.state();
        vec![
            ("q1", s.q1),
            ("v1", s.v1),
            ("q2", s.q2),
            ("v2", s.v2),
            ("z", s.z),
        ]
    }
    delegate_plant!(FlexibleJoint);
    fn extra<const N: usize>(
        &self,
        x_hat: &SVector<f64, N>,
        w: &[f64; N],
        theta_last: f64,
    ) -> Extra {
        let x = x_hat.as_slice();
        let s = self.state();
        let values = [
            x.get(2).copied().unwrap_or(f64::NAN),
            x.get(3).copied().unwrap_or(f64::NAN),
            at(w, 2),
            at(w, 3),
            s.q2,
            s.v2,
            theta_last,
        ];
        Extra {
            names: order_n_columns(PlantKind::FlexibleJoint),
            values,
        }
    }
    fn constants(&self, base: LinkParams) -> (LinkParams, Vec<(&'static str, f64)>) {
        (
            LinkParams {
                mass_kg: self.params.mass_kg,
                ..base
            },
            vec![
                ("stiffness_nm_per_rad", self.stiffness_nm_per_rad),
                ("drive_inertia_kg_m2", self.drive_inertia_kg_m2),
                ("elastic_mode_rad_s", self.elastic_mode_rad_s()),
            ],
        )
    }
}

/// A scenario's plant, of its kind ([`crate::Scenario::any_plant`]): what code
/// that keeps a plant between calls holds. Every method forwards to the
/// plant inside ([`SimPlant`]).
#[derive(Clone, Debug)]
// one per holder: the variants' sizes do not matter
#[allow(clippy::large_enum_variant)]
pub enum AnyPlant {
    /// The paper's link (`plant.kind = "link"`).
    Link(Plant),
    /// `motor-link` (order 3).
    MotorLink(MotorLink),
    /// `flexible-joint` (order 4).
    FlexibleJoint(FlexibleJoint),
}

impl From<Plant> for AnyPlant {
    fn from(p: Plant) -> Self {
        AnyPlant::Link(p)
    }
}

impl From<MotorLink> for AnyPlant {
    fn from(p: MotorLink) -> Self {
        AnyPlant::MotorLink(p)
    }
}

impl From<FlexibleJoint> for AnyPlant {
    fn from(p: FlexibleJoint) -> Self {
        AnyPlant::FlexibleJoint(p)
    }
}

/// `$body` with `$p` bound to the plant of whichever kind.
macro_rules! each_plant {
    ($plant:expr, $p:ident => $body:expr) => {
        match $plant {
            AnyPlant::Link($p) => $body,
            AnyPlant::MotorLink($p) => $body,
            AnyPlant::FlexibleJoint($p) => $body,
        }
    };
}

impl AnyPlant {
    /// Every state variable finite.
    pub fn is_finite(&self) -> bool {
        self.full_state().iter().all(|(_, v)| v.is_finite())
    }
}

impl SimPlant for AnyPlant {
    fn link(&self) -> (f64, f64, f64) {
        each_plant!(self, p => p.link())
    }
    fn full_state(&self) -> Vec<(&'static str, f64)> {
        each_plant!(self, p => p.full_state())
    }
    fn friction_torque(&self) -> f64 {
        each_plant!(self, p => SimPlant::friction_torque(p))
    }
    fn set_mass_kg(&mut self, kg: f64) {
        each_plant!(self, p => SimPlant::set_mass_kg(p, kg))
    }
    fn mass_kg(&self) -> f64 {
        each_plant!(self, p => SimPlant::mass_kg(p))
    }
    fn set_friction(&mut self, friction: ElastoPlastic<f64>) {
        each_plant!(self, p => p.set_friction(friction))
    }
    fn advance(&mut self, voltage: f64, period_secs: f64) {
        each_plant!(self, p => SimPlant::advance(p, voltage, period_secs))
    }
    fn splits(&self) -> u64 {
        each_plant!(self, p => SimPlant::splits(p))
    }
    fn steps(&self) -> u64 {
        each_plant!(self, p => SimPlant::steps(p))
    }
    fn extra<const N: usize>(
        &self,
        x_hat: &SVector<f64, N>,
        w: &[f64; N],
        theta_last: f64,
    ) -> Extra {
        each_plant!(self, p => p.extra(x_hat, w, theta_last))
    }
    fn constants(&self, base: LinkParams) -> (LinkParams, Vec<(&'static str, f64)>) {
        each_plant!(self, p => p.constants(base))
    }
}
