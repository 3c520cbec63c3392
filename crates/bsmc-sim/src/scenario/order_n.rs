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
    kalman_gains_for, observer_gains_for, Derivatives, FrictionChannel, FwnnChannel, LawForm,
    ObserverDiscretization, Preset, ReferenceN, StrictConfig, StrictGains, StrictNominal,
};
use nalgebra::{SMatrix, SVector};

use super::*;
use crate::error::SimError;
use crate::higher_order::{FlexibleJoint, JointParams, MotorLink};

/// The known part of an order-`n` plant in the controller's coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StrictModel<const N: usize> {
    /// Input gain of the last channel.
    pub b_u: f64,
    /// Lower-triangular couplings `a_ij`.
    pub linear: SMatrix<f64, N, N>,
    /// Coefficients of `cos(x1)`.
    pub gravity: SVector<f64, N>,
    /// The friction channel (0-based), its gain `b_i` on `F_f` and the
    /// physical velocity per unit of its state.
    pub friction: (usize, f64, f64),
}

/// The model of `p` in the coordinates above, for order `N` (3 or 4).
pub(crate) fn strict_model<const N: usize>(p: &PlantSpec) -> StrictModel<N> {
    let j = p.link_inertia_kg_m2();
    let kn = p.n * p.k_t;
    let mgl = p.gravity_torque_peak_nm();
    let mut linear = SMatrix::<f64, N, N>::zeros();
    let mut gravity = SVector::<f64, N>::zeros();
    gravity[1] = -mgl / j;
    match p.kind {
        PlantKind::FlexibleJoint if N == 4 => {
            let (k, jm) = (p.k_s, p.J_m);
            linear[(1, 0)] = -k / j;
            linear[(3, 0)] = k * k / (j * jm);
            linear[(3, 2)] = -k / jm;
            StrictModel {
                b_u: k * (kn / p.R_m) / (j * jm),
                linear,
                gravity,
                friction: (3, k / (j * jm), j / k),
            }
        }
        // motor-link (the only other kind built at order 3)
        _ => {
            linear[(2, 2)] = -p.R_m / p.L_m;
            linear[(2, 1)] = -kn * kn / (j * p.L_m);
            StrictModel {
                b_u: kn / (j * p.L_m),
                linear,
                gravity,
                friction: (1, 1.0 / j, 1.0),
            }
        }
    }
}

/// How an order-`n` plant's adaptation is scaled from the `n = 2` link's
/// (MODEL.md section 9, "adaptation scaled to the plant"; docs/MODEL.md
/// 9.13): `[adaptation]` and `M_theta` are given in the link's units, and
/// each law keeps the adaptation bandwidth it has on the link. An estimate
/// `p` that enters the last channel through a gain `b` obeys, with its law
/// `p' = eta phi s`, `s'' ~ -eta b phi^2 s`: its bandwidth is `sqrt(eta b) |phi|`.
/// So
/// - the deadzone estimates (volts, through `b_u`): `eta / (b_u / b_u,link)`;
/// - the friction parameters (newton metres, through the channel's `b_i`):
///   `eta / (b_i / b_link)`;
/// - the last channel's FWNN learns `f_n` in that channel's own units
///   (`theta` enters with gain 1): its rate is the link's, and its radius
///   `M_theta b_u / b_u,link` gives it the link's authority in volts
///   (`M_theta / b_u,link`; unscaled it had 2.8 mV on the flexible joint);
///   the lower channels' FWNNs (link accelerations) keep `M_theta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct AdaptationScale {
    /// `b_u / b_u,link` (`b_u,link = K_u / J`).
    pub input: f64,
    /// `b_i / b_link` of the friction channel (`b_link = 1 / J`).
    pub friction: f64,
}

impl AdaptationScale {
    fn of<const N: usize>(
        model: &StrictModel<N>,
        link: &bsmc_core::ControllerConfig<f64, 7>,
    ) -> Self {
        Self {
            input: model.b_u / link.nominal.b_u_hat,
            friction: model.friction.1 / link.nominal.b_hat,
        }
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
        let observer_gains = match o.observer {
            ObserverGainsSpec::Poles => observer_gains_for(&model.linear, o.observer_pole_rad_s)
                .filter(|_| o.observer_pole_rad_s.is_finite() && o.observer_pole_rad_s > 0.0)
                .ok_or_else(|| SimError::Config {
                    field: "order_n.observer_pole_rad_s".into(),
                    message: "must be a finite number > 0".into(),
                })?,
            ObserverGainsSpec::Kalman => {
                // MODEL.md section 10: the encoder's rounding as white noise
                // of q^2/12, plus its noise; the process noise a held input
                // disturbance of kalman_input_noise_volts, b_u w on x_n'
                let sensor = self.sensor_spec();
                let r = sensor.resolution_rad.powi(2) / 12.0 + sensor.noise_rad.powi(2);
                if r.is_nan() || r <= 0.0 {
                    return Err(SimError::Config {
                        field: "order_n.observer".into(),
                        message:
                            "\"kalman\" needs the sensor's variance: set sensor.resolution_rad \
                                  or sensor.noise_rad (the ideal sensor has none)"
                                .into(),
                    });
                }
                let sv = o.kalman_input_noise_volts * model.b_u;
                kalman_gains_for(&model.linear, self.controller.dt_secs, r, sv * sv).ok_or_else(
                    || SimError::Config {
                        field: "order_n.kalman_input_noise_volts".into(),
                        message: "must be a finite number > 0 for which the Riccati equation \
                                  converges"
                            .into(),
                    },
                )?
            }
        };
        let adapt = AdaptationScale::of(&model, &link);
        let mut fwnn = [FwnnChannel {
            enabled: false,
            network: link.fwnn2.network,
            rate: o.eta_theta,
            radius: link.fwnn2.radius,
            initial: bsmc_core::FwnnWeights::zeros(),
        }; N];
        fwnn[N - 1].radius = link.fwnn2.radius * adapt.input;
        for (i, &ch) in o.fwnn_channels.iter().enumerate() {
            let slot = (ch as usize)
                .checked_sub(1)
                .and_then(|k| fwnn.get_mut(k))
                .ok_or_else(|| SimError::Config {
                    field: format!("order_n.fwnn_channels[{i}]"),
                    message: format!("must be a channel 1 ..= {N}, got {ch}"),
                })?;
            if slot.enabled {
                return Err(SimError::Config {
                    field: format!("order_n.fwnn_channels[{i}]"),
                    message: format!("channel {ch} is listed twice"),
                });
            }
            slot.enabled = true;
        }
        let mut friction = [None; N];
        let (fc, b_f, scale) = model.friction;
        let mut observer = link.friction;
        let r = &mut observer.rates;
        for eta in [&mut r.eta_0, &mut r.eta_3, &mut r.eta_4, &mut r.eta_alpha] {
            *eta /= adapt.friction;
        }
        let mut deadzone = link.deadzone;
        let r = &mut deadzone.rates;
        for eta in [&mut r.eta_mr, &mut r.eta_ml, &mut r.eta_dr, &mut r.eta_dl] {
            *eta /= adapt.input;
        }
        friction[fc] = Some(FrictionChannel {
            observer,
            b_hat: b_f,
            velocity_scale: scale,
            innovation_gain: o.friction_innovation_gain,
        });
        let derivatives = match o.derivatives {
            DerivativeMode::Exact => Derivatives::Exact,
            DerivativeMode::CommandFiltered => Derivatives::CommandFiltered {
                omega_n: o.filter_omega_n_t / self.controller.dt_secs,
                zeta: o.filter_zeta,
            },
        };
        let cfg = StrictConfig {
            dt_secs: link.dt_secs,
            switches: preset.switches(),
            gains: StrictGains {
                c: per_step(&o.c, "c")?,
                gamma: per_step(&o.gamma, "gamma")?,
                rho: per_step(&o.rho, "rho")?,
                kappa: per_step(&o.kappa, "kappa")?,
                big_k1: self.gains.K1,
                big_k2: self.gains.K2,
            },
            observer_gains,
            observer_discretization: ObserverDiscretization::ZeroOrderHold,
            derivatives,
            damping_scale: link.damping_scale,
            damping_beyond_step2: o.damping_beyond_step2,
            form: match o.form {
                LawFormSpec::Robust => LawForm::Robust,
                LawFormSpec::Literal => LawForm::Literal,
            },
            boundary_layer: link.boundary_layer,
            v_max_volts: link.v_max_volts,
            nominal: StrictNominal {
                b_u_hat: model.b_u,
                linear: model.linear,
                gravity: model.gravity,
                q0_rad: self.q0_rad,
            },
            observer_drive: link.observer_drive,
            fault_output: link.fault_output,
            gate: link.gate,
            fwnn,
            deadzone,
            friction,
            saturation_freeze: link.saturation_freeze,
            gate_settle_samples: link.gate_settle_samples,
        };
        cfg.validate()?;
        Ok(cfg)
    }

    /// The reference and its first `N` derivatives at `t`: the sine of
    /// `[reference]` (the one kind an order-`n` scenario takes: it is
    /// differentiable to every order), `y_d^(k) = a w^k sin(w t + k pi/2)`,
    /// times the fade-in envelope of `reference.fade_in_secs` (Leibniz's
    /// rule for the derivatives; `N <= 4`).
    pub fn reference_n<const N: usize>(&self, t: f64) -> ReferenceN<f64, N> {
        let (a, w) = (self.reference.amplitude_rad, self.reference.frequency_rad_s);
        let phase = w * t;
        let mut sine = [0.0; 5];
        let mut gain = a;
        for (k, d) in sine.iter_mut().enumerate() {
            *d = gain * (phase + k as f64 * core::f64::consts::FRAC_PI_2).sin();
            gain *= w;
        }
        let y = super::signals::faded(
            &super::signals::fade_envelope(self.reference.fade_in_secs, t),
            &sine,
        );
        let mut derivatives = [0.0; N];
        for (d, v) in derivatives.iter_mut().zip(&y[1..]) {
            *d = *v;
        }
        ReferenceN {
            y_d: self.q0_rad + y[0],
            derivatives,
        }
    }

    /// Checks an order-`n` scenario's configuration for every preset, and
    /// what its runner supports.
    pub(super) fn check_order_n(&self) -> Result<(), SimError> {
        let unsupported = |field: &str, what: &str| SimError::Config {
            field: field.into(),
            message: format!(
                "{what} is not supported for `plant.kind = \"{}\"` (an order-{} plant)",
                self.plant.kind.name(),
                self.order()
            ),
        };
        if self.reference.kind != ReferenceKind::Sine || !self.reference.schedule.is_empty() {
            return Err(unsupported(
                "reference.kind",
                "a reference other than a sine without schedule (the law needs y_d's first n derivatives)",
            ));
        }
        if !self.faults.is_empty() {
            return Err(unsupported("faults", "fault injection"));
        }
        if self.controller.report_applied {
            // without faults the drive applies the command: nothing to report
            return Err(unsupported(
                "controller.report_applied",
                "reporting the applied voltage",
            ));
        }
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
