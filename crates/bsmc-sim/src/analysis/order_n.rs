//! The order-`n` analysis of a scenario (MODEL.md section 9).

use super::*;

/// The order-`n` analysis of MODEL.md section 9 for an order-`N` scenario
/// ([`bsmc_core::analyze_strict`]: a central-difference Jacobian of one
/// sampled period on the nominal linear model), with the damping scale of
/// every step, the radius the literal `d_i = 1` gives, and the margins of
/// the sample period and the observer poles (bounded searches, each
/// configuration re-placed and re-discretised).
pub fn analyze_order_n<const N: usize>(s: &Scenario, preset: Preset) -> Result<Analysis, SimError>
where
    bsmc_core::Order<N>: bsmc_core::SupportedOrder,
{
    let cfg = s.strict_config::<N>(preset)?;
    let latency = s.sensor_spec().latency_samples;
    let plant = s.strict_plant::<N>(false, preset, &cfg);
    let a = bsmc_core::analyze_strict_against(&cfg, &plant, latency, true)?;
    let mut literal = cfg;
    literal.damping_scale = DampingScale::Fixed(1.0);
    // d_i = 1 at every step: without the section 10 factor beyond step 2
    literal.damping_beyond_step2 = 1.0;
    let l = bsmc_core::analyze_strict_against(&literal, &plant, 0, false)?;
    let differs = s.model_mismatch();
    let joint = if differs.is_empty() {
        None
    } else {
        let truth = s.strict_plant::<N>(true, preset, &cfg);
        // NaN when a perturbed step is rejected: no stable loop
        let r = bsmc_core::analyze_strict_against(&cfg, &truth, latency, false)
            .map_or(f64::NAN, |x| x.spectral_radius);
        let hold = s.holding_volts(true);
        Some(JointCheck {
            differs,
            drive_gain: truth.b_u / cfg.nominal.b_u_hat,
            holding_volts: hold,
            spectral_radius: r,
            verdict: held_verdict(
                if r.is_nan() {
                    Verdict::Unstable
                } else {
                    Verdict::of_radius(r)
                },
                hold,
                cfg.v_max_volts,
            ),
        })
    };
    let mut rule = cfg;
    rule.damping_scale = DampingScale::Rule;
    let d_rule = bsmc_core::StrictSmc::new(rule)?.damping_scales()[1];
    let radius_with = |key: &str, v: f64| -> Option<f64> {
        let mut t = s.clone();
        let value = v.to_string();
        // the plant's sub-step must not exceed the period being tried
        let substep = s.plant.substep_secs.min(v).to_string();
        let mut pairs = vec![(key, value.as_str())];
        if key == "controller.dt_secs" {
            pairs.insert(0, ("plant.substep_secs", substep.as_str()));
        }
        t.set_all(&pairs).ok()?;
        let c = t.strict_config::<N>(preset).ok()?;
        let p = t.strict_plant::<N>(false, preset, &c);
        Some(
            bsmc_core::analyze_strict_against(&c, &p, 0, false)
                .ok()?
                .spectral_radius,
        )
    };
    let margins = vec![
        margin(
            "sample_period_secs",
            cfg.dt_secs,
            search_largest_stable(cfg.dt_secs, 1e3, |v| radius_with("controller.dt_secs", v)),
        ),
        // the observer's knob: its poles, or the Kalman gains' input noise
        if s.order_n.observer == crate::ObserverGainsSpec::Kalman {
            margin(
                "kalman_input_noise_volts",
                s.order_n.kalman_input_noise_volts,
                search_largest_stable(s.order_n.kalman_input_noise_volts, 1e6, |v| {
                    radius_with("order_n.kalman_input_noise_volts", v)
                }),
            )
        } else {
            margin(
                "observer_pole_rad_s",
                s.order_n.observer_pole_rad_s,
                search_largest_stable(s.order_n.observer_pole_rad_s, 1e3, |v| {
                    radius_with("order_n.observer_pole_rad_s", v)
                }),
            )
        },
    ];
    let first = margins
        .iter()
        .filter_map(|m| m.ratio.map(|r| (m.knob, r)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k);
    // a NaN radius (a broken Jacobian) is no stable loop
    let verdict_of = |r: f64| {
        if r.is_nan() {
            Verdict::Unstable
        } else {
            Verdict::of_radius(r)
        }
    };
    let radius = a.spectral_radius;
    let verdict = verdict_of(radius);
    let eigenvalues: Vec<Eigen> = a
        .eigenvalues
        .iter()
        .map(|&(re, im)| eigen(re, im))
        .collect();
    let fastest = eigenvalues
        .iter()
        .copied()
        .min_by(|x, y| x.re.total_cmp(&y.re))
        .unwrap_or(eigen(0.0, 0.0));
    let tc = (radius < 1.0).then(|| -cfg.dt_secs / radius.ln());
    let mode = s.order_n.derivatives.name();
    let summary = match verdict {
        Verdict::Stable => format!(
            "STABLE at T = {:.3} ms ({mode}, n = {N}): spectral radius {radius:.4}, slowest mode decays in {:.3} s{}",
            cfg.dt_secs * 1e3,
            tc.unwrap_or(f64::NAN),
            first
                .map(|k| format!("; {k} breaks it first"))
                .unwrap_or_default()
        ),
        Verdict::Marginal => format!(
            "MARGINAL at T = {:.3} ms ({mode}, n = {N}): spectral radius {radius:.4} (within 1e-3 of 1)",
            cfg.dt_secs * 1e3
        ),
        Verdict::Unstable => format!(
            "UNSTABLE at T = {:.3} ms ({mode}, n = {N}): spectral radius {}, fastest eigenvalue {}",
            cfg.dt_secs * 1e3,
            num(radius, 4),
            num(fastest.re, 3)
        ),
    };
    let mut out = Analysis {
        scenario: s.name.clone(),
        preset: preset.name().to_string(),
        dt_secs: cfg.dt_secs,
        order: N,
        derivatives: mode,
        damping_scales: a.damping_scales.clone(),
        spectral_radius: radius,
        radius_by_powers: Some(a.radius_by_powers),
        jacobian_norm: Some(a.jacobian_norm),
        noise_gain: a.noise.map(|g| NoiseGainReport::of(&g, s, latency)),
        verdict: verdict_name(verdict),
        eigenvalues,
        slowest_time_constant_secs: tc,
        fastest_eigenvalue: fastest,
        damping_scale: a.damping_scales.get(1).copied().unwrap_or(0.0),
        damping_scale_rule: d_rule,
        literal_damping_radius: l.spectral_radius,
        literal_damping_verdict: verdict_name(verdict_of(l.spectral_radius)),
        boundary_layer: match cfg.boundary_layer {
            bsmc_core::BoundaryLayer::Rule => 4.0 * cfg.gains.big_k2 * cfg.dt_secs,
            bsmc_core::BoundaryLayer::Width(w) => w,
        },
        margins,
        first_to_break: first,
        summary,
        drive_gain: plant.b_u / cfg.nominal.b_u_hat,
        holding_volts: 0.0,
        joint,
    };
    hold_check(&mut out, s.holding_volts(false), cfg.v_max_volts);
    Ok(out)
}
