//! What the sampled-loop analysis needs to see the scenario's own joint
//! (issue 33): the drive's gain at the operating point through the
//! deadzone, the friction the linearised plant carries, and the plant the
//! controller meets when `[nominal]` is not `[plant]` (a robustness line).
//!
//! The drive's gain is `b_u D'(V_op)`, `V_op` the voltage that holds the
//! link at `q0` against gravity (`D(V_op) = m g L cos(q0) / K_u`): with the
//! law's deadzone inverse the command reaches the plant with the slope's
//! ratio to the controller's estimate (`m_r / m_r_hat`, 1 when the estimate
//! is exact); without it, with the slope itself, or not at all when `V_op`
//! is inside the deadzone (the link horizontal holds ~10 V beyond it, the
//! vertical one holds nothing: an uncompensated loop there is open for
//! small errors, which is why BC and BSC leave the deadzone only on large
//! errors). Gravity's slope at `q0` is left to the FWNN as it is in the
//! nominal analysis.

use bsmc_core::{DeadzoneEstimate, LinearizationOptions, Preset, StrictConfig, StrictPlant};
use nalgebra::SMatrix;

use super::build::link_params_of;
use super::order_n::strict_model;
use super::{PlantKind, PlantSpec, Scenario};

/// Below this the holding voltage is taken to be inside the deadzone (V).
const AT_REST_VOLTS: f64 = 1e-9;

impl Scenario {
    /// The deadzone output that holds `spec`'s link at the operating point
    /// (V): gravity's torque over the torque per volt.
    fn holding_output(&self, spec: &PlantSpec) -> f64 {
        let torque = spec.gravity_torque_peak_nm() * self.q0_rad.cos();
        torque / link_params_of(spec).torque_gain()
    }

    /// The voltage that holds `[plant]` (`truth`) or the controller's model
    /// of it at the operating point against gravity (V; 0 when nothing
    /// needs holding): beyond `V_max` the drive cannot hold the link there
    /// and no gain setting makes the loop work.
    pub(crate) fn holding_volts(&self, truth: bool) -> f64 {
        let spec = self.analysed_spec(truth);
        let d = self.holding_output(&spec);
        if d.abs() <= AT_REST_VOLTS {
            0.0
        } else if d > 0.0 {
            spec.d_r + d / spec.m_r
        } else {
            spec.d_l + d / spec.m_l
        }
    }

    /// `D'(V_op)` as the plant `spec` applies it: the deadzone's slope on the
    /// holding voltage's side, over the controller's estimate `est` when the
    /// law inverts the deadzone, 0 inside an uncompensated deadzone.
    pub(crate) fn deadzone_gain(
        &self,
        spec: &PlantSpec,
        preset: Preset,
        est: &DeadzoneEstimate<f64>,
    ) -> f64 {
        let d = self.holding_output(spec);
        let inside = d.abs() <= AT_REST_VOLTS;
        if preset.switches().deadzone_compensation {
            let (r, l) = (spec.m_r / est.mr, spec.m_l / est.ml);
            if inside {
                0.5 * (r + l)
            } else if d > 0.0 {
                r
            } else {
                l
            }
        } else if inside {
            0.0
        } else if d > 0.0 {
            spec.m_r
        } else {
            spec.m_l
        }
    }

    /// `[plant]` (the joint itself) or the controller's model of it.
    fn analysed_spec(&self, truth: bool) -> PlantSpec {
        if truth {
            self.plant
        } else {
            self.nominal_plant_spec()
        }
    }

    /// The `n = 2` linearisation of `spec` (the nominal plant, or the true
    /// one for the robustness line) under the controller `cfg`: its viscous
    /// friction `sigma2` (the sliding regime's slope; what the law's
    /// friction compensation leaves of it) and the drive's gain relative to
    /// the law's `b_u_hat`.
    pub(crate) fn link_linearization(
        &self,
        truth: bool,
        preset: Preset,
        cfg: &bsmc_core::ControllerConfig<f64, 7>,
    ) -> LinearizationOptions<f64> {
        let spec = &self.analysed_spec(truth);
        let p = link_params_of(spec);
        let j = p.inertia_kg_m2(p.mass_kg);
        let plant_gain = p.torque_gain() / j / cfg.nominal.b_u_hat
            * self.deadzone_gain(spec, preset, &cfg.deadzone.initial);
        // the plant's viscous damping (1/s); a friction-compensating law
        // cancels its model's, `b_hat sigma2_hat` in acceleration, which
        // reaches the plant times the drive gain: the plant keeps the rest
        // (0 on the nominal plant, as section 8's loop assumes)
        let mut damping = spec.sigma2 / j;
        if preset.switches().friction_compensation {
            damping -= plant_gain * cfg.nominal.b_hat * self.nominal_plant_spec().sigma2;
        }
        LinearizationOptions {
            // the linearisation multiplies by the controller's b_hat = 1/J_hat
            viscous_nm_s_per_rad: damping / cfg.nominal.b_hat,
            include_fwnn: true,
            plant_gain,
        }
    }

    /// The order-`n` plant of `spec` under the controller `cfg`: its
    /// couplings, input gain through the deadzone, and presliding friction.
    pub(crate) fn strict_plant<const N: usize>(
        &self,
        truth: bool,
        preset: Preset,
        cfg: &StrictConfig<f64, N, 7>,
    ) -> StrictPlant<N> {
        let spec = &self.analysed_spec(truth);
        let model = strict_model::<N>(spec);
        let (fc, b, scale) = (
            model.friction_channel,
            model.friction_gain,
            model.velocity_scale,
        );
        let mut friction = [None; N];
        if let Some(f) = friction.get_mut(fc) {
            *f = Some((b, scale, spec.sigma0, spec.sigma1 + spec.sigma2));
        }
        StrictPlant {
            b_u: model.b_u_hat * self.deadzone_gain(spec, preset, &cfg.deadzone.initial),
            linear: model.linear,
            friction,
        }
    }

    /// The plant a baseline's loop analysis linearises (`bsmc analyze -p
    /// pid|ladrc`, [`crate::analyze_baseline`]): the joint while it moves,
    /// the loop that tracks. The order-`N` model of `spec` (the link's rigid
    /// body for `N = 2`) with gravity's slope at `q0` in its couplings (a
    /// baseline cancels no gravity: its integral or its ESO carries it),
    /// friction's viscous part `sigma2` (the bristles deflected: the
    /// presliding spring of the linearisation at rest would add a mode of
    /// ~10 s, an integrating loop hunting against stiction: a joint at
    /// rest, not one that tracks), and the drive's gain through the deadzone's
    /// slope on the side of the holding voltage, or where the link holds
    /// nothing (the holding voltage inside the deadzone, where a loop at
    /// rest is open) the mean of both sides'.
    pub(crate) fn baseline_plant<const N: usize>(&self, truth: bool) -> StrictPlant<N> {
        let spec = &self.analysed_spec(truth);
        let d = self.holding_output(spec);
        let slope = if d.abs() <= AT_REST_VOLTS {
            0.5 * (spec.m_r + spec.m_l)
        } else if d > 0.0 {
            spec.m_r
        } else {
            spec.m_l
        };
        let (b_u, mut linear, gravity, (fc, b, scale)) =
            if N == 2 || self.plant.kind == PlantKind::Link {
                let p = link_params_of(spec);
                let j = p.inertia_kg_m2(p.mass_kg);
                let g = spec.gravity_torque_peak_nm() / j;
                (p.torque_gain() / j, SMatrix::zeros(), g, (1, 1.0 / j, 1.0))
            } else {
                let m = strict_model::<N>(spec);
                let fr = (m.friction_channel, m.friction_gain, m.velocity_scale);
                (m.b_u_hat, m.linear, -m.gravity[1], fr)
            };
        // x_2' = .. - g cos(x_1): the slope g sin(q0)
        linear[(1, 0)] += gravity * self.q0_rad.sin();
        // x_c' = .. - b F, F = sigma2 v, v = scale x_c
        linear[(fc, fc)] -= b * spec.sigma2 * scale;
        StrictPlant {
            b_u: b_u * slope,
            linear,
            friction: [None; N],
        }
    }

    /// The constants of `[plant]` the controller's model (`[nominal]`)
    /// does not have, as `key plant/nominal` (empty: the controller knows
    /// the joint exactly).
    pub(crate) fn model_mismatch(&self) -> Vec<String> {
        let (p, n) = (self.plant, self.nominal_plant_spec());
        let mut keys: Vec<(&str, f64, f64)> = vec![
            ("m", p.m, n.m),
            ("L", p.L, n.L),
            ("g", p.g, n.g),
            ("n", p.n, n.n),
            ("k_t", p.k_t, n.k_t),
            ("R_m", p.R_m, n.R_m),
            ("m_r", p.m_r, n.m_r),
            ("m_l", p.m_l, n.m_l),
            ("d_r", p.d_r, n.d_r),
            ("d_l", p.d_l, n.d_l),
            ("sigma0", p.sigma0, n.sigma0),
            ("sigma1", p.sigma1, n.sigma1),
            ("sigma2", p.sigma2, n.sigma2),
            ("F_c", p.F_c, n.F_c),
            ("F_s", p.F_s, n.F_s),
            ("v_s", p.v_s, n.v_s),
        ];
        match p.kind {
            PlantKind::MotorLink => keys.push(("L_m", p.L_m, n.L_m)),
            PlantKind::FlexibleJoint => {
                keys.push(("k_s", p.k_s, n.k_s));
                keys.push(("J_m", p.J_m, n.J_m));
            }
            PlantKind::Link => {}
        }
        // the inertia and gravity torque when given directly (otherwise
        // they follow from `m`, `L`, `g` above)
        if p.J.is_some() || n.J.is_some() {
            keys.push(("J", p.link_inertia_kg_m2(), n.link_inertia_kg_m2()));
        }
        if p.tau_g.is_some() || n.tau_g.is_some() {
            keys.push((
                "tau_g",
                p.gravity_torque_peak_nm(),
                n.gravity_torque_peak_nm(),
            ));
        }
        keys.into_iter()
            .filter(|(_, a, b)| a != b)
            .map(|(k, a, b)| format!("{k} {a}/{b}"))
            .collect()
    }
}
