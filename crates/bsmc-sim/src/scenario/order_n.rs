//! The order-`n` plants' controller (docs/MODEL.md section 9.13): from a
//! scenario's constants to the strict-feedback coordinates, the nominal
//! model, the observer's placement and the [`StrictConfig`].
//!
//! Coordinates (`J = m L^2 / 3` unless `plant.J` is set, `K_u = n k_t /
//! R_m`, `G(q) = tau_g cos q` with `tau_g = m L g` unless `plant.tau_g` is set):
//! - `motor-link`: `x = (q, q', (n k_t / J) i)`, so that
//!   `x3' = b_u D(V) - (R_m/L_m) x3 - (n k_t)^2/(J L_m) x2` with
//!   `b_u = n k_t / (J L_m)`; gravity `-G/J` and friction `-F_f/J` on channel 2.
//! - `flexible-joint`: `x = (q1, q1', (k/J) q2, (k/J) q2')`, so that
//!   `x2' = x3 - (k/J) x1 - G/J` and
//!   `x4' = b_u D(V) + k^2/(J J_m) x1 - (k/J_m) x3 - k/(J J_m) F_f(q2')`
//!   with `b_u = k K_u / (J J_m)`; the drive velocity is `q2' = (J/k) x4`.

use bsmc_core::{
    kalman_gains_for, Derivatives, DrivenLink, LawForm, Preset, ReferenceN, StrictConfig,
    StrictGains, StrictModel, StrictSpec,
};
use nalgebra::{SMatrix, SVector};

use super::build::link_params_of;
use super::*;
use crate::error::SimError;
use crate::higher_order::{FlexibleJoint, JointParams, MotorLink};

/// The scenario's nominal plant as the core's [`DrivenLink`].
pub(crate) fn driven_link(p: &PlantSpec) -> DrivenLink<f64> {
    let link = link_params_of(p);
    DrivenLink {
        inertia_kg_m2: p.link_inertia_kg_m2(),
        gravity_torque_nm: p.gravity_torque_peak_nm(),
        gear_ratio: p.n,
        torque_constant_nm_per_a: p.k_t,
        resistance_ohm: p.R_m,
        deadzone: link.deadzone,
        friction: link.friction,
    }
}

/// The same model at the order `N` the caller works in (`A == N`, checked
/// by [`Scenario::strict_config`] before).
fn at_order<const A: usize, const N: usize>(m: StrictModel<f64, A>) -> StrictModel<f64, N> {
    let at = |i: usize, j: usize| {
        if i < A && j < A {
            m.linear[(i, j)]
        } else {
            0.0
        }
    };
    StrictModel {
        b_u_hat: m.b_u_hat,
        linear: SMatrix::from_fn(at),
        gravity: SVector::from_fn(|i, _| if i < A { m.gravity[i] } else { 0.0 }),
        friction_channel: m.friction_channel,
        friction_gain: m.friction_gain,
        velocity_scale: m.velocity_scale,
        link: m.link,
    }
}

/// The model of `p` in the controller's coordinates (docs/MODEL.md 9.13),
/// for order `N` (3: `motor-link`, 4: `flexible-joint`).
pub(crate) fn strict_model<const N: usize>(p: &PlantSpec) -> StrictModel<f64, N> {
    let d = driven_link(p);
    match p.kind {
        PlantKind::FlexibleJoint if N == 4 => {
            at_order(StrictModel::<f64, 4>::flexible_joint(&d, p.k_s, p.J_m))
        }
        // motor-link (the only other kind built at order 3)
        _ => at_order(StrictModel::<f64, 3>::motor_link(&d, p.L_m)),
    }
}

/// Values of one `[order_n]` list, checked to have one entry per step.
fn per_step<const N: usize>(v: &[f64], key: &str) -> Result<[f64; N], SimError> {
    <[f64; N]>::try_from(v).map_err(|_| SimError::Config {
        field: format!("order_n.{key}"),
        message: format!(
            "needs {N} values (one per step of the order-{N} plant), got {}",
            v.len()
        ),
    })
}

impl Scenario {
    /// The order `n` of the scenario's plant (2 for the paper's link).
    pub fn order(&self) -> usize {
        self.plant.kind.order()
    }

    /// The order-`n` plants' constants from `[plant]`.
    pub fn joint_params(&self) -> JointParams {
        let l = self.link_params();
        JointParams {
            mass_kg: l.mass_kg,
            length_m: l.length_m,
            gravity_m_s2: l.gravity_m_s2,
            gear_ratio: l.gear_ratio,
            torque_constant_nm_per_a: l.torque_constant_nm_per_a,
            resistance_ohm: l.resistance_ohm,
            gravity_enabled: l.gravity_enabled,
            deadzone: l.deadzone,
            friction: Some(l.friction),
            geometry: l.geometry,
        }
    }

    /// The `motor-link` plant of the scenario as [`crate::run`] starts it:
    /// at rest at `q0` with the drive current holding the link against
    /// gravity (its static equilibrium), `[plant]`'s `L_m`, sub-step and integrator.
    pub fn motor_link(&self) -> MotorLink {
        let p = &self.plant;
        let mut plant = MotorLink::new(self.joint_params(), self.q0_rad, p.substep_secs)
            .with_integrator(self.integrator());
        plant.inductance_h = p.L_m;
        plant.set_static_equilibrium(self.q0_rad);
        plant
    }

    /// The inertia the drive moves as one rigid body in the nominal model
    /// (kg m^2): the link's, plus the drive's own on `flexible-joint` (the
    /// spring taken as rigid).
    pub(crate) fn nominal_rigid_inertia(&self) -> f64 {
        let lp = self.nominal_link_params();
        let link = lp.inertia_kg_m2(lp.mass_kg);
        match self.plant.kind {
            PlantKind::FlexibleJoint => link + self.nominal.J_m.unwrap_or(self.plant.J_m),
            PlantKind::Link | PlantKind::MotorLink => link,
        }
    }

    /// The `flexible-joint` plant of the scenario as [`crate::run`] starts
    /// it: at rest at `q0` with the spring and the drive holding the link
    /// against gravity, `[plant]`'s `k_s`, `J_m`, sub-step and integrator.
    pub fn flexible_joint(&self) -> FlexibleJoint {
        let p = &self.plant;
        let mut plant = FlexibleJoint::new(self.joint_params(), self.q0_rad, p.substep_secs)
            .with_integrator(self.integrator());
        plant.stiffness_nm_per_rad = p.k_s;
        plant.drive_inertia_kg_m2 = p.J_m;
        plant.set_static_equilibrium(self.q0_rad);
        plant
    }

    /// The angle sensor of every plant ([`SensorSpec`]), with
    /// `plant.encoder_resolution_rad` as its resolution where
    /// `sensor.resolution_rad` is 0 (the earlier key keeps working).
    pub fn sensor_spec(&self) -> SensorSpec {
        let mut s = self.sensor;
        if s.resolution_rad == 0.0 {
            s.resolution_rad = self.plant.encoder_resolution_rad;
        }
        s
    }

    /// A fresh [`crate::Sensor`] of [`Scenario::sensor_spec`] for one run.
    pub fn sensor(&self) -> crate::Sensor {
        crate::Sensor::new(self.sensor_spec())
    }

    /// The order-`N` controller configuration for `preset` of a
    /// `"motor-link"` (`N = 3`) or `"flexible-joint"` (`N = 4`) scenario:
    /// the nominal model of [`PlantSpec`] with `[nominal]` applied in the
    /// coordinates of docs/MODEL.md section 9.13, the gains of `[order_n]`,
    /// the deadzone, friction observer, gates and rules as for the link.
    pub fn strict_config<const N: usize>(
        &self,
        preset: Preset,
    ) -> Result<StrictConfig<f64, N, 7>, SimError> {
        if self.order() != N || N < 3 {
            return Err(SimError::Config {
                field: "plant.kind".into(),
                message: format!(
                    "`{}` is a plant of order {}, not {N}",
                    self.plant.kind.name(),
                    self.order()
                ),
            });
        }
        let o = &self.order_n;
        let model = strict_model::<N>(&self.nominal_plant_spec());
        let link = self.link_config(preset);
        let mut fwnn_channels = [false; N];
        for (i, &ch) in o.fwnn_channels.iter().enumerate() {
            let slot = (ch as usize)
                .checked_sub(1)
                .and_then(|k| fwnn_channels.get_mut(k))
                .ok_or_else(|| SimError::Config {
                    field: format!("order_n.fwnn_channels[{i}]"),
                    message: format!("must be a channel 1 ..= {N}, got {ch}"),
                })?;
            if *slot {
                return Err(SimError::Config {
                    field: format!("order_n.fwnn_channels[{i}]"),
                    message: format!("channel {ch} is listed twice"),
                });
            }
            *slot = true;
        }
        let nominal = self.nominal_link_params();
        // the core's constructor from the plant's constants, with this
        // scenario's gains and `[adaptation]` (in the link's units)
        let spec = StrictSpec::<f64, N, 7> {
            dt_secs: link.dt_secs,
            model,
            q0_rad: self.q0_rad,
            deadzone: nominal.deadzone,
            friction: nominal.friction,
            gains: StrictGains {
                c: per_step(&o.c, "c")?,
                gamma: per_step(&o.gamma, "gamma")?,
                rho: per_step(&o.rho, "rho")?,
                kappa: per_step(&o.kappa, "kappa")?,
                big_k1: self.gains.K1,
                big_k2: self.gains.K2,
            },
            observer_pole_rad_s: o.observer_pole_rad_s,
            damping_beyond_step2: o.damping_beyond_step2,
            boundary_layer: link.boundary_layer,
            v_max_volts: link.v_max_volts,
            fwnn_channels,
            network: link.fwnn2.network,
            eta_theta: o.eta_theta,
            m_theta: link.fwnn2.radius,
            deadzone_rates: link.deadzone.rates,
            friction_rates: link.friction.rates,
            friction_gate_rad: link.friction.gate_rad,
            friction_innovation_gain: o.friction_innovation_gain,
            preset,
        };
        let mut cfg = StrictConfig::for_plant(&spec)?;
        // what a scenario sets beyond the constructor's defaults
        if o.observer == ObserverGainsSpec::Kalman {
            // MODEL.md section 10: the encoder's rounding as white noise
            // of q^2/12, plus its noise; the process noise a held input
            // disturbance of kalman_input_noise_volts, b_u w on x_n'
            let sensor = self.sensor_spec();
            let r = sensor.resolution_rad.powi(2) / 12.0 + sensor.noise_rad.powi(2);
            if r.is_nan() || r <= 0.0 {
                return Err(SimError::Config {
                    field: "order_n.observer".into(),
                    message: "\"kalman\" needs the sensor's variance: set sensor.resolution_rad \
                              or sensor.noise_rad (the ideal sensor has none)"
                        .into(),
                });
            }
            let sv = o.kalman_input_noise_volts * cfg.nominal.b_u_hat;
            cfg.observer_gains =
                kalman_gains_for(&cfg.nominal.linear, self.controller.dt_secs, r, sv * sv)
                    .ok_or_else(|| SimError::Config {
                        field: "order_n.kalman_input_noise_volts".into(),
                        message: "must be a finite number > 0 for which the Riccati equation \
                                  converges"
                            .into(),
                    })?;
        }
        cfg.derivatives = match o.derivatives {
            DerivativeMode::Exact => Derivatives::Exact,
            DerivativeMode::CommandFiltered => Derivatives::CommandFiltered {
                omega_n: o.filter_omega_n_t / self.controller.dt_secs,
                zeta: o.filter_zeta,
            },
        };
        cfg.form = match o.form {
            LawFormSpec::Robust => LawForm::Robust,
            LawFormSpec::Literal => LawForm::Literal,
        };
        cfg.damping_scale = link.damping_scale;
        cfg.observer_drive = link.observer_drive;
        cfg.fault_output = link.fault_output;
        cfg.gate = link.gate;
        cfg.saturation_freeze = link.saturation_freeze;
        cfg.gate_settle_samples = link.gate_settle_samples;
        cfg.deadzone = bsmc_core::DeadzoneConfig {
            rates: cfg.deadzone.rates,
            ..link.deadzone
        };
        if let Some(f) = cfg.friction.iter_mut().flatten().next() {
            // `[initial]`'s offsets and `[controller]`'s gate, the rates scaled
            f.observer = bsmc_core::FrictionObserverConfig {
                rates: f.observer.rates,
                ..link.friction
            };
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// The reference and its first `N` derivatives at `t`, for the order-`N`
    /// laws and the baselines (every kind: `scenario/signals_n.rs`). The sine
    /// follows its schedule (phase continuous; its derivatives jump where a
    /// segment starts, as the link's do), `y_d^(k) = a w^k sin(phi + k
    /// pi/2)`, times the fade-in envelope of `reference.fade_in_secs`
    /// (Leibniz's rule); the step and the ramp pass through a prefilter of
    /// order `max(3, N)`. Derivatives above the fourth are 0 (the simulator's
    /// plants are of order 4 at most).
    pub fn reference_n<const N: usize>(&self, t: f64) -> ReferenceN<f64, N> {
        let y = self.reference_derivatives(t, N);
        let mut derivatives = [0.0; N];
        for (d, v) in derivatives.iter_mut().zip(&y[1..]) {
            *d = *v;
        }
        ReferenceN {
            y_d: self.q0_rad + y[0],
            derivatives,
        }
    }

    /// `y_d - q0` and its first four derivatives at `t` for a law of order `n`.
    fn reference_derivatives(&self, t: f64, n: usize) -> [f64; 5] {
        use super::signals;
        use super::signals_n;
        let r = &self.reference;
        let local = t - r.start_secs;
        let m = n.max(3);
        let with = |(y, v, a): signals::Triple, (j, s): (f64, f64)| [y, v, a, j, s];
        match r.kind {
            ReferenceKind::Sine => {}
            ReferenceKind::Step if m == 3 => {
                let mut y =
                    signals_n::filtered_step(r.amplitude_rad, r.time_constant_secs, 3, local);
                // the first three bit for bit the link's
                let (a, b, c) =
                    signals::filtered_step(r.amplitude_rad, r.time_constant_secs, local);
                y[..3].copy_from_slice(&[a, b, c]);
                return y;
            }
            ReferenceKind::Step => {
                return signals_n::filtered_step(r.amplitude_rad, r.time_constant_secs, m, local)
            }
            ReferenceKind::Ramp if m == 3 => {
                let mut y = signals_n::filtered_ramp(r.rate_rad_s, r.time_constant_secs, 3, local);
                let (a, b, c) = signals::filtered_ramp(r.rate_rad_s, r.time_constant_secs, local);
                y[..3].copy_from_slice(&[a, b, c]);
                return y;
            }
            ReferenceKind::Ramp => {
                return signals_n::filtered_ramp(r.rate_rad_s, r.time_constant_secs, m, local)
            }
            ReferenceKind::Chirp => {
                let args = (
                    r.amplitude_rad,
                    r.frequency_rad_s,
                    r.end_frequency_rad_s,
                    r.sweep_secs,
                );
                return with(
                    signals::chirp(args.0, args.1, args.2, args.3, local),
                    signals_n::chirp_higher(args.0, args.1, args.2, args.3, local),
                );
            }
            ReferenceKind::MinJerk => {
                return with(
                    signals::min_jerk(r.amplitude_rad, r.move_secs, local),
                    signals_n::min_jerk_higher(r.amplitude_rad, r.move_secs, local),
                )
            }
            ReferenceKind::Csv => {
                return r
                    .trajectory
                    .as_ref()
                    .map_or([0.0; 5], |tr| with(tr.at(local), tr.higher(local)))
            }
        }
        let (mut a, mut w, mut phase, mut since) = (r.amplitude_rad, r.frequency_rad_s, 0.0, 0.0);
        for seg in r.schedule.iter().take_while(|g| g.start_secs <= t) {
            phase += w * (seg.start_secs - since);
            since = seg.start_secs;
            a = seg.amplitude_rad;
            w = seg.frequency_rad_s;
        }
        let phase = phase + w * (t - since);
        let mut sine = [0.0; 5];
        let mut gain = a;
        for (k, d) in sine.iter_mut().enumerate() {
            *d = gain * (phase + k as f64 * core::f64::consts::FRAC_PI_2).sin();
            gain *= w;
        }
        signals::faded(&signals::fade_envelope(r.fade_in_secs, t), &sine)
    }

    /// Checks an order-`n` scenario's configuration for every preset.
    pub(super) fn check_order_n(&self) -> Result<(), SimError> {
        for preset in Preset::ALL {
            match self.order() {
                3 => drop(self.strict_config::<3>(preset)?),
                4 => drop(self.strict_config::<4>(preset)?),
                _ => {}
            }
        }
        Ok(())
    }
}
