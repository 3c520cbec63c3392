//! The controller configuration as JSON, for the `bsmc.config` metadata record.

use bsmc_core::{
    BoundaryLayer, ControllerConfig, DampingScale, DeadzoneConfig, Derivatives,
    FrictionObserverConfig, FuzzyWaveletNetwork, FwnnChannel, Real, StrictConfig, Switches,
};
use serde_json::{json, Value};

fn f<T: Into<f64>>(x: T) -> Value {
    json!(x.into())
}

fn pair<T: Into<f64>>(p: (T, T)) -> Value {
    json!([p.0.into(), p.1.into()])
}

fn network<T: Real + Into<f64>, const P: usize, const M: usize>(
    n: &FuzzyWaveletNetwork<T, P, M>,
) -> Value {
    Value::Array(
        n.rules
            .iter()
            .map(|rule| {
                Value::Array(
                    rule.iter()
                        .map(|m| {
                            json!({
                                "centre": f(m.centre),
                                "dilation": f(m.dilation),
                                "frequency": f(m.frequency),
                                "shape": format!("{:?}", m.shape),
                            })
                        })
                        .collect(),
                )
            })
            .collect(),
    )
}

fn channel<T: Real + Into<f64>, const P: usize, const M: usize>(c: &FwnnChannel<T, P, M>) -> Value {
    json!({
        "enabled": c.enabled,
        "rate": f(c.rate),
        "radius": f(c.radius),
        "rules": network(&c.network),
    })
}

fn switches(s: &Switches) -> Value {
    json!({
        "sliding_mode": s.sliding_mode,
        "deadzone_compensation": s.deadzone_compensation,
        "friction_compensation": s.friction_compensation,
    })
}

fn damping<T: Into<f64>>(d: DampingScale<T>) -> Value {
    match d {
        DampingScale::Rule => json!("rule"),
        DampingScale::PerPresetRule => json!("per-preset-rule"),
        DampingScale::Fixed(d) => f(d),
    }
}

fn boundary_layer<T: Into<f64>>(b: BoundaryLayer<T>) -> Value {
    match b {
        BoundaryLayer::Rule => json!("rule"),
        BoundaryLayer::Width(w) => f(w),
    }
}

fn deadzone<T: Real + Into<f64>>(dz: &DeadzoneConfig<T>) -> Value {
    json!({
        "initial": {
            "mr": f(dz.initial.mr), "ml": f(dz.initial.ml),
            "dmr": f(dz.initial.dmr), "dml": f(dz.initial.dml),
        },
        "bounds": {
            "mr": pair(dz.bounds.mr), "ml": pair(dz.bounds.ml),
            "dmr": pair(dz.bounds.dmr), "dml": pair(dz.bounds.dml),
        },
        "rates": {
            "eta_mr": f(dz.rates.eta_mr), "eta_ml": f(dz.rates.eta_ml),
            "eta_dr": f(dz.rates.eta_dr), "eta_dl": f(dz.rates.eta_dl),
        },
        "law": format!("{:?}", dz.law),
        "gate_rad": dz.gate_rad.map_or(json!("off"), f),
    })
}

fn friction_observer<T: Real + Into<f64>>(fr: &FrictionObserverConfig<T>) -> Value {
    json!({
        "stribeck": {
            "f_c": f(fr.stribeck.f_c), "f_s": f(fr.stribeck.f_s), "v_s": f(fr.stribeck.v_s),
        },
        "initial": {
            "sigma0": f(fr.initial.sigma0), "sigma3": f(fr.initial.sigma3),
            "sigma4": f(fr.initial.sigma4), "alpha": f(fr.initial.alpha),
            "z": f(fr.initial.z),
        },
        "sigma0_bounds": pair(fr.sigma0_bounds),
        "sigma3_bounds": pair(fr.sigma3_bounds),
        "sigma4_bounds": pair(fr.sigma4_bounds),
        "alpha_bounds": pair(fr.alpha_bounds),
        "rates": {
            "eta_0": f(fr.rates.eta_0), "eta_3": f(fr.rates.eta_3),
            "eta_4": f(fr.rates.eta_4), "eta_alpha": f(fr.rates.eta_alpha),
        },
        "gate_rad": f(fr.gate_rad),
    })
}

/// Every field of a [`ControllerConfig`] as a JSON object (field names as in
/// the struct, SI units), plus the resolved `damping_scale_value` and `phi`.
///
/// This is what [`RunInfo::controller_config`](crate::RunInfo::controller_config)
/// stores in the `bsmc.config` metadata record under `controller`.
pub fn controller_config_json<T: Real + Into<f64>, const M: usize>(
    c: &ControllerConfig<T, M>,
) -> Value {
    let g = &c.gains;
    let dz = &c.deadzone;
    let fr = &c.friction;
    json!({
        "dt_secs": f(c.dt_secs),
        "rules": M,
        "switches": switches(&c.switches),
        "gains": {
            "c1": f(g.c1), "c2": f(g.c2), "gamma1": f(g.gamma1),
            "big_k1": f(g.big_k1), "big_k2": f(g.big_k2),
            "rho1": f(g.rho1), "kappa1": f(g.kappa1),
            "rho2": f(g.rho2), "kappa2": f(g.kappa2),
            "k1": f(c.observer.k1), "k2": f(c.observer.k2),
        },
        "damping_scale": damping(c.damping_scale),
        "damping_scale_value": f(c.damping_scale()),
        "boundary_layer": boundary_layer(c.boundary_layer),
        "phi": f(c.phi()),
        "v_max_volts": f(c.v_max_volts),
        "nominal": {
            "b_hat": f(c.nominal.b_hat),
            "b_u_hat": f(c.nominal.b_u_hat),
            "q0_rad": f(c.nominal.q0_rad),
        },
        "observer_drive": format!("{:?}", c.observer_drive),
        "fault_output": format!("{:?}", c.fault_output),
        "fwnn1": channel(&c.fwnn1),
        "fwnn2": channel(&c.fwnn2),
        "deadzone": deadzone(dz),
        "saturation_freeze": format!("{:?}", c.saturation_freeze),
        "gate_settle_samples": c.gate_settle_samples,
        "friction": friction_observer(fr),
    })
}

/// Every field of an order-`n` [`StrictConfig`] as a JSON object (field
/// names as in the struct, SI units; matrices as lists of rows, per-step
/// arrays indexed by step `1 .. n` from 0).
///
/// This is what [`RunInfo::strict_config`](crate::RunInfo::strict_config)
/// stores in the `bsmc.config` metadata record under `controller`.
pub fn strict_config_json<T: Real + Into<f64>, const N: usize, const M: usize>(
    c: &StrictConfig<T, N, M>,
) -> Value {
    let list = |v: &[T]| Value::Array(v.iter().map(|x| f(*x)).collect());
    let g = &c.gains;
    let n = &c.nominal;
    json!({
        "order": N,
        "dt_secs": f(c.dt_secs),
        "rules": M,
        "switches": switches(&c.switches),
        "gains": {
            "c": list(&g.c), "gamma": list(&g.gamma),
            "rho": list(&g.rho), "kappa": list(&g.kappa),
            "big_k1": f(g.big_k1), "big_k2": f(g.big_k2),
        },
        "observer_gains": list(c.observer_gains.as_slice()),
        "observer_discretization": format!("{:?}", c.observer_discretization),
        "derivatives": match c.derivatives {
            Derivatives::Exact => json!("exact"),
            Derivatives::CommandFiltered { omega_n, zeta } => json!({
                "command_filtered": { "omega_n": f(omega_n), "zeta": f(zeta) }
            }),
        },
        "damping_scale": damping(c.damping_scale),
        "boundary_layer": boundary_layer(c.boundary_layer),
        "v_max_volts": f(c.v_max_volts),
        "nominal": {
            "b_u_hat": f(n.b_u_hat),
            "linear": Value::Array((0..N).map(|i| list(&(0..N).map(|j| n.linear[(i, j)]).collect::<Vec<T>>())).collect()),
            "gravity": list(n.gravity.as_slice()),
            "q0_rad": f(n.q0_rad),
        },
        "observer_drive": format!("{:?}", c.observer_drive),
        "fault_output": format!("{:?}", c.fault_output),
        "fwnn": Value::Array(c.fwnn.iter().map(channel).collect()),
        "deadzone": deadzone(&c.deadzone),
        "friction": Value::Array(c.friction.iter().map(|ch| match ch {
            None => Value::Null,
            Some(ch) => json!({
                "observer": friction_observer(&ch.observer),
                "b_hat": f(ch.b_hat),
                "velocity_scale": f(ch.velocity_scale),
                "innovation_gain": f(ch.innovation_gain),
            }),
        }).collect()),
        "saturation_freeze": format!("{:?}", c.saturation_freeze),
        "gate_settle_samples": c.gate_settle_samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use bsmc_core::Preset;

    #[test]
    fn paper_config_serializes_every_section() {
        let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        let v = controller_config_json(&cfg);
        assert_eq!(v["dt_secs"], 0.002);
        assert_eq!(v["rules"], 7);
        assert_eq!(v["switches"]["friction_compensation"], true);
        assert_eq!(v["fwnn2"]["rules"].as_array().map(Vec::len), Some(7));
        assert_eq!(v["fwnn2"]["rules"][0].as_array().map(Vec::len), Some(2));
        assert!(v["phi"].as_f64().is_some_and(|p| p > 0.0));
        let cfg32 = ControllerConfig::<f32, 7>::paper_simulation(Preset::Bc);
        assert_eq!(
            controller_config_json(&cfg32)["switches"]["sliding_mode"],
            false
        );
    }
}
