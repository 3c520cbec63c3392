//! `bsmc tune`: a preset's gains searched by CMA-ES on a scenario, the
//! evaluations of each generation in parallel, the tuned scenario written
//! as TOML.

use super::*;
use bsmc_sim::{Objective, TuneParam, TuneSpec, Tuner};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Search a preset's gains (CMA-ES) for the lowest tracking error on a
/// scenario and write the tuned scenario as TOML.
///
/// Every candidate is screened by the sampled-loop analysis (spectral
/// radius at most `--max-radius`, predicted chatter for the scenario's
/// sensor within `--chatter-budget`) before it is simulated; a run that
/// loses tracking is rejected. The first evaluation is the scenario's own
/// gains, so the result is never worse than them. The same seed gives the
/// same file on any number of threads. Ctrl-C stops the search and writes
/// the best so far. The default gains and ranges per preset are in
/// docs/TUNE.md; `--param` replaces them.
#[derive(Args, Debug)]
pub(super) struct TuneArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Controller preset: bc, bsc, bsdc, bdfc or bsdfc, or a baseline: pid
    /// or ladrc (their gains in `[baseline]`; screened by the radius of
    /// their linear loop, `bsmc analyze -p pid`, and their run's chatter).
    #[arg(long, short = 'p', default_value = "bsdfc")]
    preset: String,
    /// Closed-loop evaluations, the scenario's own gains included.
    #[arg(long, default_value_t = 300)]
    evaluations: usize,
    /// The optimizer's seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Threads for the evaluations (default: every core).
    #[arg(long)]
    threads: Option<usize>,
    /// What to minimise: rms (the RMS tracking error), max (the peak
    /// error) or rms+chatter (both relative to the scenario's own gains,
    /// the chatter weighted by --chatter-weight).
    #[arg(long, default_value = "rms", value_parser = parse_objective)]
    objective: Objective,
    /// Weight of the chatter in `--objective rms+chatter`.
    #[arg(long, default_value_t = 1.0)]
    chatter_weight: f64,
    /// A gain to search, `KEY=LO:HI` (log scale when LO > 0), instead of
    /// the preset's default list. Repeatable.
    #[arg(long = "param", value_name = "KEY=LO:HI", value_parser = TuneParam::parse)]
    params: Vec<TuneParam>,
    /// Largest spectral radius of the analysed loop a candidate may have.
    #[arg(long, default_value_t = 0.999)]
    max_radius: f64,
    /// Largest chatter (V) the analysis may predict for the scenario's
    /// sensor (MODEL.md section 10's noise budget).
    #[arg(long, value_name = "VOLTS", default_value_t = 0.5)]
    chatter_budget: f64,
    /// CMA-ES population per generation (default 4 + 3 ln d).
    #[arg(long)]
    population: Option<usize>,
    /// Also run every candidate on N perturbed plants (inertia and payload
    /// +/- 20 %, friction +/- 50 %, deadzone +/- 30 %, spread by a Halton
    /// sequence; the controller's model kept) and score the worst case.
    #[arg(long, value_name = "N", default_value_t = 0)]
    robust: usize,
    /// Simulated duration of each evaluation (s), overriding the scenario's.
    #[arg(long, value_name = "SECS", value_parser = parse_t_end)]
    t_end: Option<f64>,
    /// Where to write the tuned scenario.
    #[arg(long, value_name = "FILE", default_value = "tuned.toml")]
    out: PathBuf,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

fn parse_objective(s: &str) -> Result<Objective, String> {
    s.parse()
}

pub(super) fn cmd_tune(a: TuneArgs) -> Result<(), BoxError> {
    let scenario = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let preset: bsmc_sim::LoopLaw = a
        .preset
        .parse()
        .map_err(|e| format!("--preset {}: {e}", a.preset))?;
    let mut spec = TuneSpec::new(&scenario, preset);
    if !a.params.is_empty() {
        spec.params = a.params.clone();
    }
    spec.objective = a.objective;
    spec.chatter_weight = a.chatter_weight;
    spec.evaluations = a.evaluations;
    spec.seed = a.seed;
    spec.population = a.population;
    spec.screen.max_radius = a.max_radius;
    spec.screen.chatter_budget_volts = a.chatter_budget;
    spec.screen.t_end = a.t_end;
    spec.screen.robust = bsmc_sim::Perturbation::halton(a.robust, 0, &bsmc_sim::Spread::default());
    let mut tuner = Tuner::new(scenario, spec).map_err(|e| format!("tune: {e}"))?;
    // a search is not run for a file that cannot be written
    let dir = match a.out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(format!("--out {}: no directory {}", a.out.display(), dir.display()).into());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .map_err(|e| format!("--threads: {e}"))?;
    let bar =
        ProgressBar::with_draw_target(Some(a.evaluations as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} evaluations {elapsed} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    interrupt::defer();
    let start = Instant::now();
    let completed = bsmc::tuning::run(&mut tuner, &pool, |n| bar.inc(n as u64))
        .map_err(|e| format!("tune: {e}"))?;
    if let Some(best) = tuner.best() {
        bar.set_message(format!("best: evaluation {}", best.0.index));
    }
    bar.finish_and_clear();
    let elapsed = start.elapsed();
    let interrupted = !completed;
    let summary = tuner.summary(interrupted);
    if summary.evaluations == 0 {
        return Err(Box::new(Interrupted(
            "tune: interrupted before the first evaluation; nothing written".into(),
        )));
    }
    let toml = tuner.tuned_toml(interrupted)?;
    AtomicFile::write_all_to(&a.out, toml.as_bytes())
        .map_err(|e| format!("--out {}: {e}", a.out.display()))?;
    if a.json {
        outln!("{}", serde_json::to_string(&summary)?);
    } else {
        print_summary(&summary, &a.out, elapsed);
    }
    if interrupted {
        return Err(Box::new(Interrupted(format!(
            "tune: stopped after {} evaluations; the best so far is in {}",
            summary.evaluations,
            a.out.display()
        ))));
    }
    Ok(())
}

fn print_summary(s: &bsmc_sim::TuneSummary, out: &Path, elapsed: Duration) {
    outln!(
        "tune {} on {}: {} evaluations in {:.1} s ({:.0} ms each), objective {}, seed {}",
        s.preset,
        s.scenario,
        s.evaluations,
        elapsed.as_secs_f64(),
        1e3 * elapsed.as_secs_f64() / s.evaluations.max(1) as f64,
        s.objective,
        s.seed
    );
    outln!(
        "rejected: {} by the analysis, {} over the chatter budget, {} lost tracking, {} invalid",
        s.rejected_unstable,
        s.rejected_chatter,
        s.rejected_lost_tracking,
        s.rejected_invalid
    );
    if s.robust_plants > 0 {
        outln!(
            "scores: the worst case over the scenario's plant and {} perturbed plants",
            s.robust_plants
        );
    }
    if let Some(c) = &s.converged {
        outln!("converged: {c}");
    }
    outln!("{:<32} {:>12} {:>12}", "key", "shipped", "tuned");
    for k in &s.keys {
        outln!("{:<32} {:>12} {:>12}", k.key, k.shipped, k.tuned);
    }
    let row = |name: &str, f: fn(&bsmc_sim::Scores) -> String| {
        let v = |x: &Option<bsmc_sim::Scores>| x.as_ref().map_or("rejected".into(), f);
        outln!("{:<32} {:>12} {:>12}", name, v(&s.shipped), v(&s.tuned));
    };
    row("rms_error_rad", |x| format!("{:.4e}", x.rms_error_rad));
    if s.robust_plants > 0 {
        row("rms_error_rad (own plant)", |x| {
            format!("{:.4e}", x.nominal_rms_error_rad)
        });
    }
    row("max_error_rad", |x| format!("{:.4e}", x.max_error_rad));
    row("voltage_chatter_volts", |x| {
        format!("{:.4}", x.chatter_volts)
    });
    row("spectral_radius", |x| {
        x.radius.map_or("-".into(), |r| format!("{r:.6}"))
    });
    row("predicted_chatter_volts", |x| {
        x.predicted_chatter_volts
            .map_or("-".into(), |c| format!("{c:.4}"))
    });
    if let Some(r) = &s.shipped_rejection {
        outln!("the scenario's own gains were rejected: {r}");
    }
    if s.best_index == 0 {
        outln!(
            "no candidate beat the scenario's own gains; {} holds them",
            out.display()
        );
    } else if s.shipped.is_none() {
        outln!(
            "wrote {} (evaluation {}; the scenario's own gains were rejected: compare the \
             numbers above)",
            out.display(),
            s.best_index
        );
    } else {
        outln!(
            "wrote {} (evaluation {}, objective {:.4} of the scenario's own)",
            out.display(),
            s.best_index,
            s.best_score
        );
    }
}
