//! `bsmc analyze`'s report for people.

use bsmc_core::Verdict;

use super::{verdict_name, Analysis};

/// Human-readable report.
pub fn render(a: &Analysis) -> String {
    let mut out = String::new();
    out += &format!(
        "scenario {}  preset {}  T = {} ms\n",
        a.scenario,
        a.preset,
        a.dt_secs * 1e3
    );
    let d: Vec<String> = a
        .damping_scales
        .iter()
        .map(|d| format!("{d:.3e}"))
        .collect();
    out += &format!(
        "order n = {}, derivatives {}, damping scales d_1..d_n {}\n",
        a.order,
        a.derivatives,
        d.join(", ")
    );
    // the radius' own verdict (the overall one may add the holding voltage)
    let radius_verdict = if a.spectral_radius.is_nan() {
        Verdict::Unstable
    } else {
        Verdict::of_radius(a.spectral_radius)
    };
    out += &format!(
        "spectral radius      {:.6} ({})\n",
        a.spectral_radius,
        verdict_name(radius_verdict)
    );
    if let (Some(p), Some(norm)) = (a.radius_by_powers, a.jacobian_norm) {
        out += &format!(
            "cross-check          {p:.6} by the growth of ||J^k|| (Jacobian norm {norm:.2e}; eigenvalues after balancing)\n"
        );
    }
    if let Some(g) = &a.noise_gain {
        out += &format!(
            "noise gain           {:.3e} V/rad RMS voltage, {:.3e} V/rad chatter, {:.3e} rad/rad tracking error (white noise on y, latency {} samples)\n",
            g.volts_per_rad, g.chatter_volts_per_rad, g.error_per_rad, g.latency_samples
        );
        if g.sensor_noise_rad > 0.0 {
            out += &format!(
                "predicted for the sensor ({:.3e} rad RMS): chatter {:.3} V, voltage noise {:.3} V RMS, tracking error {:.3e} rad RMS (a screening estimate)\n",
                g.sensor_noise_rad,
                g.predicted_chatter_volts,
                g.predicted_voltage_noise_volts,
                g.predicted_error_rad
            );
        }
    }
    let ev: Vec<String> = a
        .eigenvalues
        .iter()
        .map(|e| {
            if e.im.abs() > 1e-12 {
                let im = num(e.im.abs(), 4);
                format!(
                    "{}{}{im}i",
                    num(e.re, 4),
                    if e.im < 0.0 { "-" } else { "+" }
                )
            } else {
                num(e.re, 4)
            }
        })
        .collect();
    out += &format!("eigenvalues          {}\n", ev.join(", "));
    if let Some(tc) = a.slowest_time_constant_secs {
        out += &format!("slowest mode         decays with time constant {tc:.3} s\n");
    }
    let fast = &a.fastest_eigenvalue;
    let what = if fast.im.abs() > 1e-12 {
        "complex: the fast mode oscillates"
    } else if fast.re < 0.0 {
        "negative: the fast mode alternates sign each sample"
    } else {
        "positive: the fast mode does not alternate"
    };
    out += &format!("fastest eigenvalue   {} ({what})\n", num(fast.re, 4));
    let literal = if a.literal_damping_radius < 1e6 {
        format!("{:.4}", a.literal_damping_radius)
    } else {
        format!("{:.3e}", a.literal_damping_radius)
    };
    out += &format!(
        "damping scale d2     {:.4} in use, {:.4} by the rule; literal d_i = 1 (i >= 2) gives radius {literal} ({})\n",
        a.damping_scale,
        a.damping_scale_rule,
        a.literal_damping_verdict
    );
    out += &format!("boundary layer phi   {:.4}\n", a.boundary_layer);
    out += &format!(
        "drive gain at q0     {:.4} of the law's b_u_hat, {:.2} V holds the link there{}\n",
        a.drive_gain,
        a.holding_volts,
        if a.drive_gain == 0.0 {
            " (the holding voltage is inside the uncompensated deadzone: open for small errors)"
        } else {
            ""
        }
    );
    if let Some(j) = &a.joint {
        out += &format!(
            "the joint itself     spectral radius {:.6} ({}), drive gain {:.4}, holding {:.2} V: the loop with [plant] where the controller's model differs ({})\n",
            j.spectral_radius,
            j.verdict,
            j.drive_gain,
            j.holding_volts,
            j.differs.join(", ")
        );
    }
    for m in &a.margins {
        let l = m
            .largest_stable
            .map_or("none (unstable already)".to_string(), |v| format!("{v:.6}"));
        let r = m
            .ratio
            .map_or(String::new(), |r| format!("  ({r:.2}x the value in use)"));
        out += &format!("largest stable {:<18} {l}{r}\n", m.knob);
    }
    out += &format!("verdict: {}\n", a.summary);
    out
}

/// `x` with `decimals` decimals, or in scientific notation beyond 1e6 in
/// magnitude (a loop of absurd gains has eigenvalues of 300 digits).
pub(crate) fn num(x: f64, decimals: usize) -> String {
    if x.is_finite() && x.abs() >= 1e6 {
        format!("{x:.3e}")
    } else {
        format!("{x:.decimals$}")
    }
}
