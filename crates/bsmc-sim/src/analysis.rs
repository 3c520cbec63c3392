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

mod order_n;
mod render;
pub use order_n::analyze_order_n;
use render::num;
pub use render::render;

/// The noise gains of the linearised loop and what they predict for the
/// scenario's sensor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct NoiseGainReport {
    /// RMS voltage per RMS radian of white noise on `y` (V/rad).
    pub volts_per_rad: f64,
    /// RMS per-sample voltage change per RMS radian (V/rad).
    pub chatter_volts_per_rad: f64,
    /// RMS tracking error per RMS radian (rad/rad).
    pub error_per_rad: f64,
    /// The sensor's white-noise equivalent (rad): `sqrt(q^2/12 + sigma^2)`.
    pub sensor_noise_rad: f64,
    /// The latency in the linearised loop (samples).
    pub latency_samples: u32,
    /// Predicted chatter for the scenario's sensor (V), `chatter_volts_per_rad`
    /// times `sensor_noise_rad`: a screening estimate (coarse quantisation is
    /// not white).
    pub predicted_chatter_volts: f64,
    /// Predicted RMS voltage noise for the scenario's sensor (V).
    pub predicted_voltage_noise_volts: f64,
    /// Predicted RMS tracking error the sensor's noise causes (rad).
    pub predicted_error_rad: f64,
}

impl NoiseGainReport {
    fn of(g: &bsmc_core::NoiseGain, s: &Scenario, latency_samples: u32) -> Self {
        let sensor = s.sensor_spec();
        let q = sensor.resolution_rad;
        let noise = (q * q / 12.0 + sensor.noise_rad * sensor.noise_rad).sqrt();
        Self {
            volts_per_rad: g.volts_per_rad,
            chatter_volts_per_rad: g.chatter_volts_per_rad,
            error_per_rad: g.error_per_rad,
            sensor_noise_rad: noise,
            latency_samples,
            predicted_chatter_volts: g.chatter_volts_per_rad * noise,
            predicted_voltage_noise_volts: g.volts_per_rad * noise,
            predicted_error_rad: g.error_per_rad * noise,
        }
    }
}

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
    /// Order `n` of the plant (2 for the paper's link).
    pub order: usize,
    /// How the virtual controls' derivatives are obtained: `"exact"` (always
    /// for `n = 2`) or `"command-filtered"`.
    pub derivatives: &'static str,
    /// The damping scales `d_1 .. d_n` in use (`d_1 = 0`: step 1 has none).
    pub damping_scales: Vec<f64>,
    /// Spectral radius of the linearised sampled loop.
    pub spectral_radius: f64,
    /// Order `n` only: the same radius by a second, independent method (the
    /// growth rate of `||J^k||`, [`bsmc_core::radius_by_powers`]); null at
    /// `n = 2`.
    pub radius_by_powers: Option<f64>,
    /// Order `n` only: the Frobenius norm of the period map's Jacobian (how
    /// badly scaled the loop is; its eigenvalues are computed after balancing).
    pub jacobian_norm: Option<f64>,
    /// What white noise on the measured angle does to the loop, per RMS
    /// radian (MODEL.md section 10; the linearised loop with the sensor's
    /// latency): RMS voltage (V/rad), RMS per-sample voltage change (V/rad,
    /// what `voltage_chatter_volts` measures) and RMS tracking error
    /// (rad/rad); null unless the loop is stable.
    pub noise_gain: Option<NoiseGainReport>,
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
    /// The drive's gain at the operating point over the law's `b_u_hat`,
    /// in the analysed (nominal) plant: through the deadzone inverse 1 when
    /// the estimates are the model's; without it the deadzone's slope, or 0
    /// when the holding voltage is inside the deadzone (the loop is open for
    /// small errors there).
    pub drive_gain: f64,
    /// The voltage that holds the analysed plant at `q0` against gravity
    /// (V). Beyond `V_max` the drive cannot hold the link there: the
    /// verdict is `unstable` whatever the radius (the linearised loop knows
    /// no saturation).
    pub holding_volts: f64,
    /// The same loop against the scenario's true `[plant]`, when the
    /// controller's model (`[nominal]`) differs from it: a robustness line.
    pub joint: Option<JointCheck>,
}

/// The analysis of the controller against the scenario's true plant (the
/// `[plant]` constants where `[nominal]` replaces them in the controller).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointCheck {
    /// The constants that differ, `key plant/nominal`.
    pub differs: Vec<String>,
    /// The true drive gain over the law's `b_u_hat` (1: the model is exact).
    pub drive_gain: f64,
    /// The voltage that holds the true plant at `q0` (V; see
    /// [`Analysis::holding_volts`]).
    pub holding_volts: f64,
    /// Spectral radius of the loop with the true plant.
    pub spectral_radius: f64,
    /// Its verdict.
    pub verdict: &'static str,
}

pub(crate) fn verdict_name(v: Verdict) -> &'static str {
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

/// Analyses a controller configuration on its own frictionless nominal
/// model with an exact drive (`LinearizationOptions::default()`).
pub fn analyze_config(scenario: &str, preset: Preset, cfg: &ControllerConfig<f64, 7>) -> Analysis {
    analyze_config_with(scenario, preset, cfg, &LinearizationOptions::default())
}

/// [`analyze_config`] on the plant `opts` describes (friction, drive gain).
fn analyze_config_with(
    scenario: &str,
    preset: Preset,
    cfg: &ControllerConfig<f64, 7>,
    opts: &LinearizationOptions<f64>,
) -> Analysis {
    let opts = *opts;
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
            "UNSTABLE at T = {:.3} ms: spectral radius {}, fastest eigenvalue {}",
            cfg.dt_secs * 1e3,
            num(a.radius, 4),
            num(a.fastest().re, 3)
        ),
    };
    Analysis {
        scenario: scenario.to_string(),
        preset: preset.name().to_string(),
        dt_secs: cfg.dt_secs,
        order: 2,
        derivatives: "exact",
        damping_scales: vec![0.0, cfg.damping_scale()],
        spectral_radius: a.radius,
        radius_by_powers: None,
        jacobian_norm: None,
        noise_gain: None,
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
        drive_gain: opts.plant_gain,
        holding_volts: 0.0,
        joint: None,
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

/// The spectral radius `bsmc reproduce` reports with each run: the loop on
/// the controller's own nominal model, for the link its linearisation
/// with an exact drive and no friction (`LinearizationOptions::default()`,
/// as [`analyze_config`]), for an order-`n` plant [`analyze_order_n`]'s.
pub fn nominal_radius(s: &Scenario, preset: Preset) -> Result<f64, SimError> {
    (s.order_ops().nominal_radius)(s, preset)
}

/// [`nominal_radius`] of the link.
pub(crate) fn link_nominal_radius(s: &Scenario, preset: Preset) -> Result<f64, SimError> {
    let cfg = s.controller_config(preset)?;
    let lin = bsmc_core::linearize(&cfg, &LinearizationOptions::default());
    Ok(bsmc_core::spectral_radius(&lin))
}

/// The radius [`radius_grid`] maps for the link: the sampled loop on the
/// scenario's nominal joint (its friction, its drive's gain).
pub(crate) fn link_design_radius(s: &Scenario, preset: Preset) -> Result<f64, SimError> {
    let cfg = s.controller_config(preset)?;
    Ok(analyze(&cfg, &s.link_linearization(false, preset, &cfg)).radius)
}

/// The radius of an order-`n` plant's analysis ([`analyze_order_n`]).
pub(crate) fn order_n_radius<const N: usize>(s: &Scenario, preset: Preset) -> Result<f64, SimError>
where
    bsmc_core::Order<N>: bsmc_core::SupportedOrder,
{
    Ok(analyze_order_n::<N>(s, preset)?.spectral_radius)
}

/// Analyses a scenario (with `--set` overrides already applied): the
/// paper's link with [`analyze_config`] on its nominal joint, an order-`n`
/// plant with [`analyze_order_n`] (at the scenario's order,
/// [`Scenario::at_order`]).
pub fn analyze_scenario(s: &Scenario, preset: Preset) -> Result<Analysis, SimError> {
    (s.order_ops().analyze)(s, preset)
}

/// [`analyze_scenario`] of the link.
pub(crate) fn analyze_link(s: &Scenario, preset: Preset) -> Result<Analysis, SimError> {
    let cfg = s.controller_config(preset)?;
    let opts = s.link_linearization(false, preset, &cfg);
    let mut a = analyze_config_with(&s.name, preset, &cfg, &opts);
    let differs = s.model_mismatch();
    if !differs.is_empty() {
        let truth = s.link_linearization(true, preset, &cfg);
        let r = analyze(&cfg, &truth).radius;
        let hold = s.holding_volts(true);
        a.joint = Some(JointCheck {
            differs,
            drive_gain: truth.plant_gain,
            holding_volts: hold,
            spectral_radius: r,
            verdict: held_verdict(Verdict::of_radius(r), hold, cfg.v_max_volts),
        });
    }
    hold_check(&mut a, s.holding_volts(false), cfg.v_max_volts);
    // the noise gain through the order-n analysis of the same law
    // (N = 2) on the same plant's drive gain (none for a loop open
    // inside the deadzone); the radius stays the n = 2 analysis' own
    let latency = s.sensor_spec().latency_samples;
    let strict = cfg.to_strict();
    let mut plant = bsmc_core::StrictPlant::nominal(&strict);
    plant.b_u *= opts.plant_gain;
    a.noise_gain = bsmc_core::analyze_strict_against(&strict, &plant, latency, true)
        .ok()
        .and_then(|x| x.noise)
        .map(|g| NoiseGainReport::of(&g, s, latency));
    Ok(a)
}

/// The verdict name, `unstable` when the drive cannot hold the link at the
/// operating point (`|V_hold| > V_max`) whatever the radius.
fn held_verdict(v: Verdict, hold: f64, v_max: f64) -> &'static str {
    if hold.abs() > v_max {
        verdict_name(Verdict::Unstable)
    } else {
        verdict_name(v)
    }
}

/// Records the holding voltage and, beyond `V_max`, makes the verdict
/// `unstable` with the reason first in the summary.
fn hold_check(a: &mut Analysis, hold: f64, v_max: f64) {
    a.holding_volts = hold;
    if hold.abs() > v_max {
        a.verdict = verdict_name(Verdict::Unstable);
        a.summary = format!(
            "UNSTABLE: the drive cannot hold the link at q0 (it takes {hold:.2} V against \
             gravity, V_max is {v_max:.1} V); the linearised loop alone: {}",
            a.summary
        );
    }
}

/// The largest value `>= current` (up to `current * factor`) at which
/// `radius(v) < 1`, by growing `v` by 1.25x until the loop is unstable and
/// bisecting: `None` if it is unstable at `current` already.
fn search_largest_stable(
    current: f64,
    factor: f64,
    radius: impl Fn(f64) -> Option<f64>,
) -> Option<f64> {
    let stable = |v: f64| radius(v).is_some_and(|r| r < 1.0);
    if !(current > 0.0 && stable(current)) {
        return None;
    }
    let hi = current * factor;
    let (mut ok, mut bad) = (current, None);
    let mut v = current;
    while v < hi {
        v = (v * 1.25).min(hi);
        if stable(v) {
            ok = v;
        } else {
            bad = Some(v);
            break;
        }
    }
    let mut bad = bad?;
    for _ in 0..30 {
        let mid = 0.5 * (ok + bad);
        if stable(mid) {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    Some(ok)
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
    Ok(y.values
        .iter()
        .map(|yv| {
            x.values
                .iter()
                .map(|xv| {
                    let mut s = base.clone();
                    s.set(&x.key, &xv.to_string()).ok()?;
                    s.set(&y.key, &yv.to_string()).ok()?;
                    // None where the configuration is invalid (or, at order
                    // n, a perturbed step is rejected)
                    (s.order_ops().design_radius)(&s, preset).ok()
                })
                .collect()
        })
        .collect())
}
