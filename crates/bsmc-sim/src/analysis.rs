//! Stability of the sampled loop before any run (`bsmc analyze`,
//! `bsmc.analyze` in Python): the report and the grid of spectral radii.
//!
//! Everything is computed by `bsmc_core::linear` (linearisation of the
//! sampled closed loop with a double-integrator plant, spectral radius,
//! bounded searches); this module only chooses what to report.

use bsmc_core::{
    analyze, largest_stable, ControllerConfig, DampingScale, Knob, LinearizationOptions, Preset,
    Verdict,
};
use serde::Serialize;

use crate::{Scenario, SimError};

/// One eigenvalue.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Eigen {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
    /// Modulus.
    pub modulus: f64,
}

/// How far a knob can move before the loop goes unstable.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Margin {
    /// Knob name.
    pub knob: &'static str,
    /// Value in use.
    pub current: f64,
    /// Largest stable value (null: unstable already; equal to the search's upper end: never unstable there).
    pub largest_stable: Option<f64>,
    /// `largest_stable / current` (< 1: the current value is past the limit).
    pub ratio: Option<f64>,
}

/// The answer of `bsmc analyze`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Analysis {
    /// Scenario name.
    pub scenario: String,
    /// Preset name.
    pub preset: String,
    /// Sample period (s).
    pub dt_secs: f64,
    /// Spectral radius of the linearised sampled loop.
    pub spectral_radius: f64,
    /// `stable`, `marginal` or `unstable` (marginal: within 1e-3 of 1).
    pub verdict: &'static str,
    /// Eigenvalues by decreasing modulus.
    pub eigenvalues: Vec<Eigen>,
    /// Time constant of the slowest mode, `-T / ln(radius)` (s; null unless stable).
    pub slowest_time_constant_secs: Option<f64>,
    /// The eigenvalue with the most negative real part.
    pub fastest_eigenvalue: Eigen,
    /// Damping scale `d2` in use.
    pub damping_scale: f64,
    /// What the MODEL.md section 8 rule gives.
    pub damping_scale_rule: f64,
    /// Spectral radius with the literal `d2 = 1`.
    pub literal_damping_radius: f64,
    /// Verdict with the literal `d2 = 1`.
    pub literal_damping_verdict: &'static str,
    /// Boundary-layer width `phi` in use.
    pub boundary_layer: f64,
    /// Margins of the sample period, the FWNN rate and the damping scale.
    pub margins: Vec<Margin>,
    /// The knob with the smallest margin ratio: the one that breaks the loop first.
    pub first_to_break: Option<&'static str>,
    /// One-line verdict for people.
    pub summary: String,
}

fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Stable => "stable",
        Verdict::Marginal => "marginal",
        Verdict::Unstable => "unstable",
    }
}

fn eigen(re: f64, im: f64) -> Eigen {
    Eigen {
        re,
        im,
        modulus: re.hypot(im),
    }
}

/// Analyses a controller configuration.
pub fn analyze_config(scenario: &str, preset: Preset, cfg: &ControllerConfig<f64, 7>) -> Analysis {
    let opts = LinearizationOptions::default();
    let a = analyze(cfg, &opts);
    let mut lit = *cfg;
    lit.damping_scale = DampingScale::Fixed(1.0);
    let l = analyze(&lit, &opts);
    let mut margins = vec![
        margin(
            "sample_period_secs",
            cfg.dt_secs,
            largest_stable(cfg, &opts, Knob::SamplePeriod, 1e-5, 0.1, 200),
        ),
        margin(
            "damping_scale",
            cfg.damping_scale(),
            largest_stable(cfg, &opts, Knob::DampingScale, 1e-4, 1e3, 200),
        ),
    ];
    if cfg.fwnn2.enabled && cfg.fwnn2.rate > 0.0 {
        margins.push(margin(
            "fwnn_rate",
            cfg.fwnn2.rate,
            largest_stable(cfg, &opts, Knob::FwnnRate, 1e-2, 1e8, 200),
        ));
    }
    let first = margins
        .iter()
        .filter_map(|m| m.ratio.map(|r| (m.knob, r)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k);
    let verdict = verdict_name(a.verdict());
    let tc = (a.radius < 1.0).then(|| -cfg.dt_secs / a.radius.ln());
    let summary = match a.verdict() {
        Verdict::Stable => format!(
            "STABLE at T = {:.3} ms: spectral radius {:.4}, slowest mode decays in {:.3} s{}",
            cfg.dt_secs * 1e3,
            a.radius,
            tc.unwrap_or(f64::NAN),
            first
                .map(|k| format!("; {k} breaks it first"))
                .unwrap_or_default()
        ),
        Verdict::Marginal => format!(
            "MARGINAL at T = {:.3} ms: spectral radius {:.4} (within 1e-3 of 1)",
            cfg.dt_secs * 1e3,
            a.radius
        ),
        Verdict::Unstable => format!(
            "UNSTABLE at T = {:.3} ms: spectral radius {:.4}, fastest eigenvalue {:.3}",
            cfg.dt_secs * 1e3,
            a.radius,
            a.fastest().re
        ),
    };
    Analysis {
        scenario: scenario.to_string(),
        preset: preset.name().to_string(),
        dt_secs: cfg.dt_secs,
        spectral_radius: a.radius,
        verdict,
        eigenvalues: a
            .eigenvalues
            .iter()
            .take(a.dim)
            .map(|e| eigen(e.re, e.im))
            .collect(),
        slowest_time_constant_secs: tc,
        fastest_eigenvalue: eigen(a.fastest().re, a.fastest().im),
        damping_scale: cfg.damping_scale(),
        damping_scale_rule: cfg.damping_scale_rule(),
        literal_damping_radius: l.radius,
        literal_damping_verdict: verdict_name(l.verdict()),
        boundary_layer: cfg.phi(),
        margins,
        first_to_break: first,
        summary,
    }
}

fn margin(knob: &'static str, current: f64, largest: Option<f64>) -> Margin {
    Margin {
        knob,
        current,
        largest_stable: largest,
        ratio: largest
            .map(|l| {
                if current > 0.0 {
                    l / current
                } else {
                    f64::INFINITY
                }
            })
            .filter(|r| r.is_finite()),
    }
}

/// Analyses a scenario (with `--set` overrides already applied).
pub fn analyze_scenario(s: &Scenario, preset: Preset) -> Result<Analysis, SimError> {
    Ok(analyze_config(
        &s.name,
        preset,
        &s.controller_config(preset)?,
    ))
}

/// Human-readable report.
pub fn render(a: &Analysis) -> String {
    let mut out = String::new();
    out += &format!(
        "scenario {}  preset {}  T = {} ms\n",
        a.scenario,
        a.preset,
        a.dt_secs * 1e3
    );
    out += &format!(
        "spectral radius      {:.6} ({})\n",
        a.spectral_radius, a.verdict
    );
    let ev: Vec<String> = a
        .eigenvalues
        .iter()
        .map(|e| {
            if e.im.abs() > 1e-12 {
                format!("{:.4}{:+.4}i", e.re, e.im)
            } else {
                format!("{:.4}", e.re)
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
    out += &format!("fastest eigenvalue   {:.4} ({what})\n", fast.re);
    out += &format!(
        "damping scale d2     {:.4} in use, {:.4} by the rule; literal d2 = 1 gives radius {:.4} ({})\n",
        a.damping_scale, a.damping_scale_rule, a.literal_damping_radius, a.literal_damping_verdict
    );
    out += &format!("boundary layer phi   {:.4}\n", a.boundary_layer);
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

/// One axis of a stability map: `KEY=A:B:N`.
#[derive(Clone, Debug, PartialEq)]
pub struct GridAxis {
    /// Dotted scenario key.
    pub key: String,
    /// Values.
    pub values: Vec<f64>,
}

impl std::str::FromStr for GridAxis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--grid {s}: expected KEY=A:B:N (N >= 2 points from A to B)");
        let (key, range) = s.split_once('=').ok_or_else(bad)?;
        let parts: Vec<&str> = range.split(':').collect();
        let [a, b, n] = parts.as_slice() else {
            return Err(bad());
        };
        let (a, b): (f64, f64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if !(a.is_finite() && b.is_finite() && (2..=400).contains(&n)) {
            return Err(bad());
        }
        let values = (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect();
        Ok(GridAxis {
            key: key.trim().to_string(),
            values,
        })
    }
}

/// The spectral radius over a grid of two keys (rows: `y`, columns: `x`);
/// `None` where the configuration is invalid.
pub fn radius_grid(
    base: &Scenario,
    preset: Preset,
    x: &GridAxis,
    y: &GridAxis,
) -> Result<Vec<Vec<Option<f64>>>, SimError> {
    // validate the keys once, at the first grid point
    let mut probe = base.clone();
    probe.set(&x.key, &x.values[0].to_string())?;
    probe.set(&y.key, &y.values[0].to_string())?;
    let opts = LinearizationOptions::default();
    Ok(y.values
        .iter()
        .map(|yv| {
            x.values
                .iter()
                .map(|xv| {
                    let mut s = base.clone();
                    s.set(&x.key, &xv.to_string()).ok()?;
                    s.set(&y.key, &yv.to_string()).ok()?;
                    Some(analyze(&s.controller_config(preset).ok()?, &opts).radius)
                })
                .collect()
        })
        .collect())
}
