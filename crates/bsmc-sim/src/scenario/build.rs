//! From a scenario to what runs: the plant's parameters, the controller
//! configuration (the one place scenario keys become `ControllerConfig`
//! fields) and the reference.

use bsmc_core::{
    AdhesionModel, BoundaryLayer, ControllerConfig, DampingScale, Deadzone, DeadzoneLaw,
    ElastoPlastic, FuzzyWaveletNetwork, ObserverDrive, Preset, Stribeck,
};

use super::signals;
use super::*;
use crate::error::SimError;
use crate::plant::{Integrator, LinkParams, Plant, Tolerance};

impl Scenario {
    /// The plant parameters.
    pub fn link_params(&self) -> LinkParams {
        link_params_of(&self.plant)
    }

    /// `[plant]`'s integrator (`plant.integrator`, `plant.tolerance`).
    pub fn integrator(&self) -> Integrator {
        match self.plant.integrator {
            IntegratorKind::Adaptive => Integrator::Adaptive(Tolerance {
                absolute: self.plant.tolerance,
                ..Tolerance::default()
            }),
            IntegratorKind::Rk4 => Integrator::Rk4,
        }
    }

    /// The paper's link of the scenario as [`crate::run`] starts it: at
    /// rest at `q0`, `[plant]`'s constants, sub-step and integrator.
    pub fn link_plant(&self) -> Plant {
        Plant::new(self.link_params(), self.q0_rad, self.plant.substep_secs)
            .with_integrator(self.integrator())
    }

    /// The plant as the controller believes it to be: [`Self::link_params`]
    /// with the keys set in `[nominal]` ([`NominalSpec`](crate::NominalSpec)) replaced.
    pub fn nominal_link_params(&self) -> LinkParams {
        link_params_of(&self.nominal_plant_spec())
    }

    /// `[plant]` with the keys set in `[nominal]` replaced.
    pub(super) fn nominal_plant_spec(&self) -> PlantSpec {
        let mut plant = self.plant;
        let (p, n) = (&mut plant, &self.nominal);
        let pairs = [
            (&mut p.m, n.m),
            (&mut p.L, n.L),
            (&mut p.g, n.g),
            (&mut p.n, n.n),
            (&mut p.k_t, n.k_t),
            (&mut p.R_m, n.R_m),
            (&mut p.m_r, n.m_r),
            (&mut p.m_l, n.m_l),
            (&mut p.d_r, n.d_r),
            (&mut p.d_l, n.d_l),
            (&mut p.sigma0, n.sigma0),
            (&mut p.sigma1, n.sigma1),
            (&mut p.sigma2, n.sigma2),
            (&mut p.F_c, n.F_c),
            (&mut p.F_s, n.F_s),
            (&mut p.v_s, n.v_s),
            (&mut p.z_ba_fraction, n.z_ba_fraction),
            (&mut p.L_m, n.L_m),
            (&mut p.k_s, n.k_s),
            (&mut p.J_m, n.J_m),
        ];
        for (field, value) in pairs {
            if let Some(v) = value {
                *field = v;
            }
        }
        // `plant.J` and `plant.tau_g` are per the plant's mass: a nominal
        // mass scales them (as a mass change scales the plant's)
        let scale = plant.m / self.plant.m;
        plant.J = n.J.or(self.plant.J.map(|j| j * scale));
        plant.tau_g = n.tau_g.or(self.plant.tau_g.map(|t| t * scale));
        plant
    }

    /// The same scenario with every `[nominal]` key the plant kind reads set
    /// to the model the controller has now (its inertia and gravity torque
    /// included), so that a change to `[plant]` moves the true plant only:
    /// a perturbed plant for robustness studies (`bsmc tune --robust`).
    pub(crate) fn with_model_frozen(&self) -> Scenario {
        let n = self.nominal_plant_spec();
        let lp = link_params_of(&n);
        let mut s = self.clone();
        let kind = self.plant.kind;
        s.nominal = crate::NominalSpec {
            m: Some(n.m),
            L: Some(n.L),
            g: Some(n.g),
            J: Some(lp.inertia_kg_m2(n.m)),
            tau_g: if n.gravity {
                Some(lp.gravity_torque_peak_nm(n.m))
            } else {
                self.nominal.tau_g
            },
            n: Some(n.n),
            k_t: Some(n.k_t),
            R_m: Some(n.R_m),
            m_r: Some(n.m_r),
            m_l: Some(n.m_l),
            d_r: Some(n.d_r),
            d_l: Some(n.d_l),
            sigma0: Some(n.sigma0),
            sigma1: Some(n.sigma1),
            sigma2: Some(n.sigma2),
            F_c: Some(n.F_c),
            F_s: Some(n.F_s),
            v_s: Some(n.v_s),
            z_ba_fraction: Some(n.z_ba_fraction),
            L_m: (kind == PlantKind::MotorLink)
                .then_some(n.L_m)
                .or(self.nominal.L_m),
            k_s: (kind == PlantKind::FlexibleJoint)
                .then_some(n.k_s)
                .or(self.nominal.k_s),
            J_m: (kind == PlantKind::FlexibleJoint)
                .then_some(n.J_m)
                .or(self.nominal.J_m),
        };
        s
    }

    /// The controller configuration for `preset`: nominal model from the
    /// plant's initial parameters (or `[nominal]`), estimates offset by
    /// [`InitialSpec`].
    ///
    /// For an order-`n` plant (`plant.kind` other than `"link"`) this is an
    /// error naming `plant.kind`: its controller is [`Self::strict_config`].
    pub fn controller_config(&self, preset: Preset) -> Result<ControllerConfig<f64, 7>, SimError> {
        if self.plant.kind != PlantKind::Link {
            return Err(SimError::Config {
                field: "plant.kind".into(),
                message: format!(
                    "`{}` is a plant of order {}: it takes the order-n controller of `[order_n]`, not the paper's n = 2 one",
                    self.plant.kind.name(),
                    self.plant.kind.order()
                ),
            });
        }
        let c = self.link_config(preset);
        c.validate()?;
        Ok(c)
    }

    /// The `n = 2` configuration without validation: the controller of the
    /// paper's link, and the parts of it (deadzone, friction observer, gates,
    /// rules) that the order-`n` configuration shares.
    pub(super) fn link_config(&self, preset: Preset) -> ControllerConfig<f64, 7> {
        let mut c = ControllerConfig::<f64, 7>::paper_simulation(preset);
        let g = &self.gains;
        c.gains = bsmc_core::Gains {
            c1: g.c1,
            c2: g.c2,
            gamma1: g.gamma1,
            big_k1: g.K1,
            big_k2: g.K2,
            rho1: g.rho1,
            kappa1: g.kappa1,
            rho2: g.rho2,
            kappa2: g.kappa2,
        };
        c.observer = bsmc_core::ObserverGains { k1: g.k1, k2: g.k2 };
        let cs = &self.controller;
        c.dt_secs = cs.dt_secs;
        c.damping_scale = match cs.damping_scale {
            DampingSpec::Rule(DampingRule::Rule) => DampingScale::Rule,
            DampingSpec::Rule(DampingRule::PerPresetRule) => DampingScale::PerPresetRule,
            DampingSpec::Value(v) => DampingScale::Fixed(v),
        };
        c.boundary_layer = match cs.boundary_layer {
            RuleOr::Rule(_) => BoundaryLayer::Rule,
            RuleOr::Value(v) => BoundaryLayer::Width(v),
        };
        c.v_max_volts = cs.v_max_volts;
        c.observer_drive = match cs.observer_drive {
            Drive::Applied => ObserverDrive::AppliedAcceleration,
            Drive::Desired => ObserverDrive::DesiredAcceleration,
        };
        c.deadzone.law = match cs.deadzone_law {
            Law::Corrected => DeadzoneLaw::Corrected,
            Law::Printed => DeadzoneLaw::Printed,
        };
        c.saturation_freeze = match cs.freeze_when_saturated {
            Freeze::All => bsmc_core::SaturationFreeze::AllLaws,
            Freeze::Deadzone => bsmc_core::SaturationFreeze::DeadzoneOnly,
            Freeze::None => bsmc_core::SaturationFreeze::Off,
        };
        c.gate_settle_samples = cs.gate_settle_samples;
        c.deadzone.gate_rad = match cs.deadzone_gate_rad {
            GateSpec::Value(v) => Some(v),
            GateSpec::Off(_) => None,
        };
        let (net1, net2) = match cs.fwnn {
            FwnnPreset::Paper => (FuzzyWaveletNetwork::paper(), FuzzyWaveletNetwork::paper()),
            FwnnPreset::Matched => {
                let a = self.reference.amplitude_rad.max(1e-4);
                let w = a * self.reference.frequency_rad_s.max(1e-3);
                (
                    FuzzyWaveletNetwork::matched([a]),
                    FuzzyWaveletNetwork::matched([a, w]),
                )
            }
        };
        c.fwnn1.enabled = cs.fwnn1_enabled;
        c.fwnn1.network = net1;
        c.fwnn2.network = net2;
        let a = &self.adaptation;
        c.fwnn1.rate = a.eta_theta;
        c.fwnn2.rate = a.eta_theta;
        c.fwnn1.radius = a.m_theta;
        c.fwnn2.radius = a.m_theta;
        c.deadzone.rates = bsmc_core::DeadzoneRates {
            eta_mr: a.eta_mr,
            eta_ml: a.eta_ml,
            eta_dr: a.eta_dr,
            eta_dl: a.eta_dl,
        };
        c.friction.rates = bsmc_core::FrictionRates {
            eta_0: a.eta_0,
            eta_3: a.eta_3,
            eta_4: a.eta_4,
            eta_alpha: a.eta_alpha,
        };
        c.friction.gate_rad = cs.friction_gate_rad;
        c.gate = bsmc_core::MeasurementGate {
            innovation_limit_rad: cs.innovation_limit_rad,
            max_rejections: cs.max_rejections,
        };

        let link = self.nominal_link_params();
        c.nominal = bsmc_core::NominalPlant {
            b_hat: 1.0 / link.inertia_kg_m2(link.mass_kg),
            b_u_hat: link.torque_gain() / link.inertia_kg_m2(link.mass_kg),
            q0_rad: self.q0_rad,
        };
        // Friction: nominal from the plant, bounds around it, initial offsets.
        let mut fr = bsmc_core::FrictionObserverConfig::nominal(&link.friction, c.friction.rates);
        fr.gate_rad = cs.friction_gate_rad;
        let i = &self.initial;
        fr.initial.sigma0 *= i.sigma0_factor;
        fr.initial.sigma3 *= i.sigma3_factor;
        fr.initial.sigma4 *= i.sigma4_factor;
        fr.initial.alpha = i.alpha;
        c.friction = fr;
        let mut dz = link.deadzone.as_estimate();
        dz.mr += i.mr_offset;
        dz.ml += i.ml_offset;
        dz.dmr += i.dmr_offset;
        dz.dml += i.dml_offset;
        c.deadzone.initial = dz;
        c
    }

    /// The reference at time `t`.
    pub fn reference_at(&self, t: f64) -> bsmc_core::Reference<f64> {
        let r = &self.reference;
        let local = t - r.start_secs;
        let signal = match r.kind {
            ReferenceKind::Sine => None,
            ReferenceKind::Step => Some(signals::filtered_step(
                r.amplitude_rad,
                r.time_constant_secs,
                local,
            )),
            ReferenceKind::Ramp => Some(signals::filtered_ramp(
                r.rate_rad_s,
                r.time_constant_secs,
                local,
            )),
            ReferenceKind::Chirp => Some(signals::chirp(
                r.amplitude_rad,
                r.frequency_rad_s,
                r.end_frequency_rad_s,
                r.sweep_secs,
                local,
            )),
            ReferenceKind::MinJerk => Some(signals::min_jerk(r.amplitude_rad, r.move_secs, local)),
            // validation guarantees the samples are loaded
            ReferenceKind::Csv => Some(
                r.trajectory
                    .as_ref()
                    .map_or((0.0, 0.0, 0.0), |tr| tr.at(local)),
            ),
        };
        if let Some((y, v, a)) = signal {
            return bsmc_core::Reference {
                y_d: self.q0_rad + y,
                y_d_dot: v,
                y_d_ddot: a,
            };
        }
        let (mut a, mut w, mut phase, mut since) = (r.amplitude_rad, r.frequency_rad_s, 0.0, 0.0);
        for seg in r.schedule.iter().take_while(|g| g.start_secs <= t) {
            phase += w * (seg.start_secs - since);
            since = seg.start_secs;
            a = seg.amplitude_rad;
            w = seg.frequency_rad_s;
        }
        let (s, c) = (phase + w * (t - since)).sin_cos();
        let sine = [a * s, a * w * c, -a * w * w * s, 0.0, 0.0];
        let y = if r.fade_in_secs > 0.0 {
            signals::faded(&signals::fade_envelope(r.fade_in_secs, t), &sine)
        } else {
            sine
        };
        bsmc_core::Reference {
            y_d: self.q0_rad + y[0],
            y_d_dot: y[1],
            y_d_ddot: y[2],
        }
    }
}

/// The simulator's link parameters from `[plant]` constants `p`.
pub(super) fn link_params_of(p: &PlantSpec) -> LinkParams {
    LinkParams {
        mass_kg: p.m,
        length_m: p.L,
        gravity_m_s2: p.g,
        gear_ratio: p.n,
        torque_constant_nm_per_a: p.k_t,
        resistance_ohm: p.R_m,
        gravity_enabled: p.gravity,
        deadzone: Deadzone {
            m_r: p.m_r,
            m_l: p.m_l,
            d_r_volts: p.d_r,
            d_l_volts: p.d_l,
        },
        friction: ElastoPlastic {
            sigma0: p.sigma0,
            sigma1: p.sigma1,
            sigma2: p.sigma2,
            stribeck: Stribeck {
                f_c: p.F_c,
                f_s: p.F_s,
                v_s: p.v_s,
            },
            z_ba: p.z_ba_fraction * p.F_c / p.sigma0,
            adhesion: match p.friction_model {
                FrictionModel::ElastoPlastic => AdhesionModel::ElastoPlastic,
                FrictionModel::Lugre => AdhesionModel::LuGre,
            },
        },
        encoder_resolution_rad: p.encoder_resolution_rad,
        geometry: p.geometry(),
    }
}
