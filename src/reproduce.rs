//! `bsmc reproduce`: every paper scenario with all five presets, the checks
//! the paper does not make, a Markdown report, a JSON file and SVG figures.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use bsmc_core::Preset;
use bsmc_log::{LogOptions, Logger};
use bsmc_sim::{run, Metrics, Recording, RunOptions, RunResult};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use crate::load_scenario;
pub use crate::results::{comparison_table, Entry, PAPER_SCENARIOS};
use bsmc_sim::run_logged;

/// Whether to draw a progress bar.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// On a terminal only (quiet when stderr is not a TTY).
    Auto,
    /// Never.
    Hidden,
}

/// What `bsmc reproduce` writes besides the report, the JSON and the figures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Options {
    /// Progress bar.
    pub progress: Progress,
    /// Keep every comparison run as an MCAP log in `out/logs/` (about 140 MB).
    pub logs: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            progress: Progress::Auto,
            logs: true,
        }
    }
}

impl Progress {
    /// [`Progress::Auto`].
    pub fn auto() -> Self {
        Progress::Auto
    }
}

struct Job {
    study: &'static str,
    variant: String,
    scenario: String,
    overrides: Vec<String>,
    preset: Preset,
    record: bool,
}

fn job(
    study: &'static str,
    variant: &str,
    scenario: &str,
    overrides: &[&str],
    preset: Preset,
    record: bool,
) -> Job {
    Job {
        study,
        variant: variant.to_string(),
        scenario: scenario.to_string(),
        overrides: overrides.iter().map(|s| s.to_string()).collect(),
        preset,
        record,
    }
}

fn jobs() -> Vec<Job> {
    let mut v = Vec::new();
    for s in PAPER_SCENARIOS {
        for p in Preset::ALL {
            v.push(job("comparison", "default", s, &[], p, true));
        }
    }
    // The same with a 16-bit encoder (MODEL.md section 10), beside the paper's rows.
    for s in PAPER_SCENARIOS {
        for p in Preset::ALL {
            let o = format!("sensor.resolution_rad={}", crate::report_n::BITS16);
            v.push(job("paper-16-bit", "16-bit", s, &[&o], p, false));
        }
    }
    // Printed vs corrected deadzone laws, from offset initial estimates.
    let offsets = [
        "initial.mr_offset=0.2",
        "initial.ml_offset=0.2",
        "initial.dmr_offset=0.1",
        "initial.dml_offset=-0.1",
    ];
    for s in ["paper-sim-vertical", "paper-experiment-vertical"] {
        for p in [Preset::Bsdc, Preset::Bsdfc] {
            for law in ["corrected", "printed"] {
                let mut o: Vec<&str> = offsets.to_vec();
                let l = format!("controller.deadzone_law={law}");
                o.push(&l);
                v.push(job("deadzone-laws", law, s, &o, p, true));
            }
        }
    }
    // Literal vs default discretisation with the experiment gains.
    let variants: [(&str, &[&str]); 4] = [
        ("default (d2 rule, sat(s/phi))", &[]),
        ("d2 = 1, sat(s/phi)", &["controller.damping_scale=1"]),
        ("d2 rule, sgn(s)", &["controller.boundary_layer=0"]),
        (
            "literal (d2 = 1, sgn(s))",
            &["controller.damping_scale=1", "controller.boundary_layer=0"],
        ),
    ];
    for (label, o) in variants {
        for p in [Preset::Bsc, Preset::Bsdfc] {
            v.push(job(
                "discretization",
                label,
                "paper-experiment",
                o,
                p,
                false,
            ));
        }
    }
    // What the deadzone gate costs under the payload change: the same
    // disturbed run with the ungated laws.
    for p in [Preset::Bdfc, Preset::Bsdfc] {
        v.push(job(
            "deadzone-gate",
            "ungated",
            "paper-sim-disturbed",
            &["controller.deadzone_gate_rad=off"],
            p,
            false,
        ));
    }
    // The order-n plants: every scenario, preset, derivative mode, form and sensor.
    for (variant, s, o, p, rec) in crate::report_n::jobs() {
        let o: Vec<&str> = o.iter().map(String::as_str).collect();
        v.push(job("order-n", &variant, &s, &o, p, rec));
    }
    // Which encoder each plant needs: bits per turn, every preset, q0 = pi/2.
    for (variant, s, o, p) in crate::report_encoder::jobs() {
        let o: Vec<&str> = o.iter().map(String::as_str).collect();
        v.push(job("encoder", &variant, &s, &o, p, false));
    }
    // Stribeck-velocity sensitivity (plant and nominal).
    for vs in ["1e-3", "1e-2", "1e-1"] {
        for s in ["paper-sim", "paper-sim-vertical"] {
            for p in Preset::ALL {
                let o = format!("plant.v_s={vs}");
                v.push(job("stribeck", &format!("v_s = {vs}"), s, &[&o], p, false));
            }
        }
    }
    v
}

struct Done {
    entry: Entry,
    scenario: String,
    recording: Option<Recording>,
}

fn execute(j: &Job, logs: Option<&Path>) -> Result<Done, BoxError> {
    let scenario = load_scenario(&j.scenario, &j.overrides)?;
    let opts = RunOptions {
        t_end: None,
        record: j.record,
    };
    let res = if let (true, Some(logs)) = (j.study == "comparison", logs) {
        // every comparison run is also kept as an MCAP log (logs/<scenario>-<preset>.mcap)
        let path = logs.join(format!("{}-{}.mcap", j.scenario, j.preset.name()));
        // a simulated run: no sync to disk on finish (reproduce makes it again)
        let options = LogOptions::new().sync_on_finish(false);
        let mut log = Logger::create(&path, options)?; // names the path
        let mut rec = Recording::try_for(&scenario, None)?;
        let metrics = run_logged(&scenario, j.preset, opts, &mut log, |s| rec.push(s))
            .map_err(|e| format!("{}: {e}", path.display()))?;
        log.close()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        RunResult {
            metrics,
            recording: j.record.then_some(rec),
        }
    } else {
        run(&scenario, j.preset, opts)?
    };
    let radius = bsmc_sim::nominal_radius(&scenario, j.preset)?;
    let final_deadzone = res
        .recording
        .as_ref()
        .and_then(|r| Some([*r.mr.last()?, *r.ml.last()?, *r.dmr.last()?, *r.dml.last()?]));
    Ok(Done {
        entry: Entry {
            study: j.study,
            variant: j.variant.clone(),
            overrides: j.overrides.clone(),
            metrics: res.metrics,
            final_deadzone,
            spectral_radius: radius,
        },
        scenario: j.scenario.clone(),
        recording: if j.study == "comparison" || j.study == "order-n" {
            res.recording
        } else {
            None
        },
    })
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Runs everything and writes `out/REPORT.md`, `out/results.json`,
/// `out/figures/*.svg` and (with [`Options::logs`]) `out/logs/*.mcap`.
/// Returns a one-paragraph summary for the terminal.
///
/// While it runs, `out/INCOMPLETE` says so: it is written first (and an
/// earlier REPORT.md and results.json removed, since figures/ and logs/ are
/// about to be replaced), and removed last, after REPORT.md. A run that
/// fails or is interrupted ([`crate::interrupt`]: the runs not started are
/// skipped, those running finish) leaves INCOMPLETE saying what happened
/// and no REPORT.md. Every file is written atomically (a temporary renamed
/// into place), so none is half-written.
pub fn reproduce(out: &Path, options: Options) -> Result<String, BoxError> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let marker = out.join(INCOMPLETE);
    write(
        &marker,
        &format!(
            "bsmc reproduce {} is writing this directory and has not finished: \
             REPORT.md and results.json are written last, figures/ and logs/ may \
             mix its files with an earlier run's.\n",
            env!("CARGO_PKG_VERSION")
        ),
    )?;
    for stale in ["REPORT.md", "results.json"] {
        let p = out.join(stale);
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("{}: {e}", p.display()).into()),
        }
    }
    match reproduce_into(out, options) {
        Ok(summary) => {
            std::fs::remove_file(&marker).map_err(|e| format!("{}: {e}", marker.display()))?;
            Ok(summary)
        }
        Err(e) => {
            let what = if e.is::<crate::interrupt::Interrupted>() {
                "was interrupted"
            } else {
                "failed"
            };
            // best effort: the error itself is what the caller reports
            let _ = write(
                &marker,
                &format!(
                    "bsmc reproduce {} {what}; this directory is incomplete \
                     (no REPORT.md; figures/ and logs/ may mix its files with an earlier run's):\n{e}\n",
                    env!("CARGO_PKG_VERSION")
                ),
            );
            Err(e)
        }
    }
}

/// Removes the `.NAME.partial` files in `dir` that no process is writing.
fn clear_killed_temporaries(dir: &Path) -> Result<(), BoxError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(()); // no such directory: nothing left
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let path = entry.path();
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file
            && name.starts_with('.')
            && name.ends_with(".partial")
            && !bsmc_log::is_being_written(&path)
        {
            std::fs::remove_file(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        }
    }
    Ok(())
}

/// The marker of a directory `bsmc reproduce` has not finished.
pub const INCOMPLETE: &str = "INCOMPLETE";

fn reproduce_into(out: &Path, options: Options) -> Result<String, BoxError> {
    let started = Instant::now();
    let progress = options.progress;
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| format!("{}: {e}", figures.display()))?;
    let logs = out.join("logs");
    if options.logs {
        std::fs::create_dir_all(&logs).map_err(|e| format!("{}: {e}", logs.display()))?;
    }
    // the temporaries a killed reproduce left here are its own, and made
    // again (a writer would set a log's aside, to keep it)
    for dir in [&figures, &logs] {
        clear_killed_temporaries(dir)?;
    }
    let jobs = jobs();
    let bar = ProgressBar::with_draw_target(
        Some(jobs.len() as u64),
        match progress {
            Progress::Auto => ProgressDrawTarget::stderr(),
            Progress::Hidden => ProgressDrawTarget::hidden(),
        },
    );
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let finished = AtomicUsize::new(0);
    let done: Result<Vec<Done>, BoxError> = jobs
        .par_iter()
        .map(|j| {
            // between runs: an interrupt skips every run not yet started
            if crate::interrupt::requested() {
                return Err(Box::new(crate::interrupt::Interrupted(format!(
                    "after {} of {} runs; {} marked incomplete",
                    finished.load(Ordering::SeqCst),
                    jobs.len(),
                    out.join(INCOMPLETE).display()
                ))) as BoxError);
            }
            let r = execute(j, options.logs.then_some(logs.as_path()));
            finished.fetch_add(1, Ordering::SeqCst);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let done = done?;
    if crate::interrupt::requested() {
        return Err(Box::new(crate::interrupt::Interrupted(format!(
            "after all {} runs, before the figures and the report; {} marked incomplete",
            done.len(),
            out.join(INCOMPLETE).display()
        ))));
    }
    let sim_secs = started.elapsed().as_secs_f64();

    // Figures of the five-preset comparison.
    let mut figure_files = Vec::new();
    for s in PAPER_SCENARIOS {
        let runs: Vec<(&Metrics, &Recording)> = done
            .iter()
            .filter(|d| d.scenario == s && d.entry.study == "comparison")
            .filter_map(|d| d.recording.as_ref().map(|r| (&d.entry.metrics, r)))
            .collect();
        let scenario = load_scenario(s, &[])?;
        figure_files.extend(crate::report::scenario_figures(&figures, &scenario, &runs)?);
    }

    // The order-n section: figures, the step cost per mode (timed after
    // every run, on an otherwise idle loop), its verdicts.
    let order_n_runs: Vec<(&Metrics, &str, &Recording)> = done
        .iter()
        .filter(|d| d.entry.study == "order-n")
        .filter_map(|d| {
            d.recording
                .as_ref()
                .map(|r| (&d.entry.metrics, d.entry.variant.as_str(), r))
        })
        .collect();
    let order_n_figures = crate::report_n::figures(&figures, &order_n_runs)?;
    let mut costs = Vec::new();
    for (plant, _) in crate::report_n::PLANTS {
        for mode in crate::report_n::MODES {
            let name = format!("{plant}-vertical");
            let o = format!("order_n.derivatives={mode}");
            let s = load_scenario(&name, &[o])?;
            let shipped = crate::report_n::shipped(mode);
            let rec = order_n_runs
                .iter()
                .find(|(m, md, _)| m.scenario == name && *md == shipped && m.preset == "bsdfc")
                .map(|(_, _, r)| *r)
                .ok_or_else(|| format!("{name} {mode}: no BSDFC recording to time"))?;
            costs.push(crate::report_n::StepCost {
                plant,
                mode,
                ns: crate::report_n::step_cost_ns(&s, Preset::Bsdfc, rec)?,
            });
        }
    }

    let entries: Vec<&Entry> = done.iter().map(|d| &d.entry).collect();
    let mut verdicts = crate::report::verdicts(&entries);
    verdicts.extend(crate::report_n::verdicts(&entries));
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "entries": entries,
        "verdicts": verdicts,
    }))?;
    write(&out.join("results.json"), &json)?;
    let mut report = crate::report::markdown(&entries, &verdicts, sim_secs, &figure_files, out);
    report.push_str(&crate::report_n::markdown(
        &entries,
        &costs,
        &order_n_figures,
        out,
    ));
    let encoder_figure = crate::report_encoder::figure(&figures, &entries)?;
    report.push_str(&crate::report_encoder::markdown(
        &entries,
        &encoder_figure,
        out,
    ));
    // the tuned comparison: its searches run on every core, after the runs
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .map_err(|e| format!("the tuned comparison's threads: {e}"))?;
    let searches = (crate::report_tuned::PLANTS.len() * 4) as u64;
    let bar = ProgressBar::with_draw_target(
        Some(searches),
        match progress {
            Progress::Auto => ProgressDrawTarget::stderr(),
            Progress::Hidden => ProgressDrawTarget::hidden(),
        },
    );
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} tuned loops {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let tuned = crate::report_tuned::study(&pool, || bar.inc(1)).map_err(|e| -> BoxError {
        if e.is::<crate::interrupt::Interrupted>() {
            Box::new(crate::interrupt::Interrupted(format!(
                "{e}; {} marked incomplete",
                out.join(INCOMPLETE).display()
            )))
        } else {
            e
        }
    })?;
    bar.finish_and_clear();
    write(
        &out.join("tuned.json"),
        &serde_json::to_string_pretty(&tuned)?,
    )?;
    report.push_str(&crate::report_tuned::markdown(&tuned));
    write(&out.join("REPORT.md"), &report)?;
    Ok(format!(
        "{} runs in {:.1} s; report: {}, data: {}, figures: {}, logs: {}",
        done.len(),
        started.elapsed().as_secs_f64(),
        out.join("REPORT.md").display(),
        out.join("results.json").display(),
        figures.display(),
        if options.logs {
            logs.display().to_string()
        } else {
            "none (--no-logs)".into()
        }
    ))
}

/// Writes `text` atomically (a temporary renamed into place when complete).
fn write(path: &Path, text: &str) -> Result<(), BoxError> {
    bsmc_log::AtomicFile::write_all_to(path, text.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()).into())
}
