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

mod render;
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

/// Analyses a scenario (with `--set` overrides already applied): the
/// paper's link with [`analyze_config`], an order-`n` plant with
/// [`analyze_order_n`].
pub fn analyze_scenario(s: &Scenario, preset: Preset) -> Result<Analysis, SimError> {
    match s.order() {
        3 => analyze_order_n::<3>(s, preset),
        4 => analyze_order_n::<4>(s, preset),
        _ => {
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
    }
}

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
                    if s.order() > 2 {
                        // the order-n analysis (its radius; None where a
                        // perturbed step is rejected or the config is invalid)
                        return analyze_scenario(&s, preset).ok().map(|a| a.spectral_radius);
                    }
                    let cfg = s.controller_config(preset).ok()?;
                    Some(analyze(&cfg, &s.link_linearization(false, preset, &cfg)).radius)
                })
                .collect()
        })
        .collect())
}
