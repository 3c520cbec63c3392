//! The tuned comparison of `bsmc reproduce` (issue 31): does BSDFC pay off
//! against what a joint runs today? PID, linear ADRC and BSDFC, each tuned
//! by the same search (`bsmc tune`: same budget, seed and objective) on the
//! scenario with its own sensor, plus BSDFC with the shipped gains; then
//! every tuned loop on perturbed plants the search never saw.

use bsmc_core::Preset;
use bsmc_sim::{
    run_law, Baseline, LoopLaw, Metrics, Perturbation, RunOptions, Scenario, Spread, TuneSpec,
    Tuner,
};
use rayon::prelude::*;
use serde::Serialize;

use crate::load_scenario;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The plants compared: the paper's link (horizontal and vertical) and the
/// two higher-order plants.
pub const PLANTS: [&str; 4] = [
    "paper-sim",
    "paper-sim-vertical",
    "motor-link",
    "flexible-joint",
];

/// Evaluations of each search (the scenario's own gains included).
pub const BUDGET: usize = 120;

/// The searches' seed.
pub const SEED: u64 = 1;

/// Held-out perturbed plants per tuned loop.
pub const HELD_OUT: usize = 8;

/// Where the held-out plants start in the Halton sequence (the tuner's
/// own `--robust` set starts at 0: the two share no plant).
pub const HELD_OUT_FIRST: u64 = 1000;

/// The controllers, in table order: the tuned ones, then the shipped BSDFC.
const LAWS: [(LoopLaw, bool); 4] = [
    (LoopLaw::Baseline(Baseline::Pid), true),
    (LoopLaw::Baseline(Baseline::Ladrc), true),
    (LoopLaw::Preset(Preset::Bsdfc), true),
    (LoopLaw::Preset(Preset::Bsdfc), false),
];

/// One controller on one plant.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Scenario name.
    pub scenario: String,
    /// The scenario's sensor, in words.
    pub sensor: String,
    /// `pid`, `ladrc` or `bsdfc`.
    pub controller: &'static str,
    /// Tuned by the search (`false`: the shipped gains).
    pub tuned: bool,
    /// Evaluations the search ran (0 for the shipped gains).
    pub evaluations: usize,
    /// The run on the scenario itself.
    pub metrics: Metrics,
    /// The worst RMS error over the held-out plants it tracked (rad).
    pub held_out_worst_rms_rad: Option<f64>,
    /// Held-out plants on which it lost tracking (of [`HELD_OUT`]).
    pub held_out_lost: usize,
}

fn sensor_words(s: &Scenario) -> String {
    let sp = s.sensor_spec();
    if sp.resolution_rad <= 0.0 && sp.noise_rad <= 0.0 && sp.latency_samples == 0 {
        return "ideal encoder".into();
    }
    let mut w = Vec::new();
    if sp.resolution_rad > 0.0 {
        let bits = (std::f64::consts::TAU / sp.resolution_rad).log2();
        w.push(format!("{bits:.0}-bit encoder"));
    }
    if sp.noise_rad > 0.0 {
        w.push(format!("noise {:.1e} rad", sp.noise_rad));
    }
    if sp.latency_samples > 0 {
        w.push(format!("{} sample(s) late", sp.latency_samples));
    }
    w.join(", ")
}

/// Runs the study: 12 searches of [`BUDGET`] evaluations on `pool`, then
/// every loop on its plant and the held-out plants. `done` is called after
/// each controller.
pub fn study(pool: &rayon::ThreadPool, done: impl Fn()) -> Result<Vec<Row>, BoxError> {
    let held_out = Perturbation::halton(HELD_OUT, HELD_OUT_FIRST, &Spread::default());
    let mut rows = Vec::new();
    for name in PLANTS {
        let base = load_scenario(name, &[])?;
        for (law, tuned) in LAWS {
            let (scenario, evaluations) = if tuned {
                let mut spec = TuneSpec::new(&base, law);
                spec.evaluations = BUDGET;
                spec.seed = SEED;
                let mut t = Tuner::new(base.clone(), spec)?;
                if !crate::tuning::run(&mut t, pool, |_| {})? {
                    return Err(Box::new(crate::interrupt::Interrupted(format!(
                        "in the tuned comparison ({name}, {law})"
                    ))));
                }
                (t.best_scenario()?, t.told().len())
            } else {
                (base.clone(), 0)
            };
            let opts = RunOptions::default();
            let metrics = run_law(&scenario, law, opts)?;
            let perturbed: Vec<Result<Metrics, BoxError>> = pool.install(|| {
                held_out
                    .par_iter()
                    .map(|p| Ok(run_law(&p.apply(&scenario)?, law, opts)?))
                    .collect()
            });
            let mut worst: Option<f64> = None;
            let mut lost = 0;
            for m in perturbed {
                match m?.ranked_rms_error_rad() {
                    Some(r) => worst = Some(worst.map_or(r, |w| w.max(r))),
                    None => lost += 1,
                }
            }
            rows.push(Row {
                scenario: name.to_string(),
                sensor: sensor_words(&base),
                controller: law.name(),
                tuned,
                evaluations,
                metrics,
                held_out_worst_rms_rad: worst,
                held_out_lost: lost,
            });
            done();
        }
    }
    Ok(rows)
}

/// Microradians to 3 significant digits.
fn urad(x: Option<f64>) -> String {
    match x {
        Some(v) if v.is_finite() => {
            let u = v * 1e6;
            let digits = (2 - u.abs().max(1e-300).log10().floor() as i32).clamp(0, 6) as usize;
            format!("{u:.digits$}")
        }
        _ => "-".into(),
    }
}

/// The verdict on one plant, computed from its rows: BSDFC pays off when,
/// tuned, it keeps tracking with a lower RMS error than every tuned
/// baseline that keeps tracking, and loses tracking on no more held-out
/// plants than the best of them.
pub fn verdict(rows: &[&Row]) -> String {
    let tuned = |c: &str| rows.iter().find(|r| r.tuned && r.controller == c);
    let scenario = rows.first().map_or("?", |r| r.scenario.as_str());
    let sensor = rows.first().map_or("?".into(), |r| r.sensor.clone());
    let Some(b) = tuned("bsdfc") else {
        return format!("**{scenario}**: no tuned BSDFC row");
    };
    let best = ["pid", "ladrc"]
        .iter()
        .filter_map(|c| tuned(c))
        .filter(|r| r.metrics.ranked())
        .min_by(|x, y| {
            let (a, b) = (x.metrics.rms_error_rad, y.metrics.rms_error_rad);
            a.partial_cmp(&b).unwrap_or(std::cmp::Ordering::Equal)
        });
    let brms = b.metrics.ranked_rms_error_rad();
    match (brms, best) {
        (None, _) => {
            format!("**{scenario}** ({sensor}): BSDFC does not pay off: tuned, it loses tracking")
        }
        (Some(r), None) => format!(
            "**{scenario}** ({sensor}): BSDFC pays off: tuned, it tracks with {} urad RMS, and \
             neither tuned baseline keeps tracking",
            urad(Some(r))
        ),
        (Some(r), Some(x)) => {
            let xr = x.metrics.rms_error_rad.unwrap_or(f64::NAN);
            let ratio = xr / r;
            let held = format!(
                "on the {HELD_OUT} held-out plants BSDFC loses tracking on {} and {} on {} \
                 (worst RMS {} against {} urad)",
                b.held_out_lost,
                x.controller.to_uppercase(),
                x.held_out_lost,
                urad(b.held_out_worst_rms_rad),
                urad(x.held_out_worst_rms_rad)
            );
            if r < xr && b.held_out_lost <= x.held_out_lost {
                format!(
                    "**{scenario}** ({sensor}): BSDFC pays off: tuned, its RMS error is {} urad, \
                     {ratio:.1}x below the best tuned baseline ({}, {} urad); {held}",
                    urad(Some(r)),
                    x.controller.to_uppercase(),
                    urad(Some(xr))
                )
            } else {
                format!(
                    "**{scenario}** ({sensor}): BSDFC does not pay off: tuned, its RMS error is \
                     {} urad against the best tuned baseline's ({}, {} urad); {held}",
                    urad(Some(r)),
                    x.controller.to_uppercase(),
                    urad(Some(xr))
                )
            }
        }
    }
}

/// The report's section.
pub fn markdown(rows: &[Row]) -> String {
    let mut m = String::new();
    m.push_str("\n## Does it pay off? PID, linear ADRC and BSDFC, each tuned\n\n");
    m.push_str(&format!(
        "Each controller tuned by the same search (`bsmc tune`, docs/TUNE.md: CMA-ES, {BUDGET} \
         evaluations, seed {SEED}, the RMS tracking error; every candidate screened by the \
         analysis of its loop, the baselines' linear one by `bsmc analyze -p pid|ladrc`, and \
         by its run's chatter), on the scenario with its own sensor; BSDFC \
         with the shipped gains beside them. Then each loop on {HELD_OUT} perturbed plants the \
         search never saw (Halton points {}..{} of inertia and payload +/-20 %, friction +/-50 \
         %, deadzone +/-30 %, the controller's model kept): the worst RMS error over those it \
         tracked, and on how many it lost tracking. PID runs as the double integrator's PID on \
         every plant; LADRC is of the plant's order (docs/TUNE.md).\n\n",
        HELD_OUT_FIRST + 1,
        HELD_OUT_FIRST + HELD_OUT as u64
    ));
    m.push_str(
        "| plant (sensor) | controller | RMS error (urad) | max error (urad) | chatter (V) | \
         lost tracking | held-out worst RMS (urad) | held-out lost |\n",
    );
    m.push_str("| --- | --- | ---: | ---: | ---: | --- | ---: | ---: |\n");
    for r in rows {
        let lost = match r.metrics.lost_tracking {
            Some(true) => "yes",
            Some(false) => "no",
            None => "-",
        };
        m.push_str(&format!(
            "| {} ({}) | {} {} | {} | {} | {} | {} | {} | {} of {HELD_OUT} |\n",
            r.scenario,
            r.sensor,
            r.controller.to_uppercase(),
            if r.tuned { "tuned" } else { "shipped" },
            urad(r.metrics.rms_error_rad),
            urad(r.metrics.max_error_rad),
            r.metrics
                .voltage_chatter_volts
                .map_or("-".into(), |v| format!("{v:.4}")),
            lost,
            urad(r.held_out_worst_rms_rad),
            r.held_out_lost
        ));
    }
    m.push_str("\nThe verdicts, computed from the table:\n\n");
    for name in PLANTS {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.scenario == name).collect();
        m.push_str(&format!("- {}\n", verdict(&rs)));
    }
    m
}
