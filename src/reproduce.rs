//! `bsmc reproduce`: every paper scenario with all five presets, the checks
//! the paper does not make, a Markdown report, a JSON file and SVG figures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bsmc_core::{linearize, spectral_radius, LinearizationOptions, Preset};
use bsmc_log::{LogOptions, Logger};
use bsmc_sim::{run, Metrics, Recording, RunOptions, RunResult};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use plotters::prelude::*;
use rayon::prelude::*;
use serde::Serialize;

use crate::load_scenario;
use bsmc_sim::run_logged;

/// Whether to draw a progress bar.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// On a terminal only (quiet when stderr is not a TTY).
    Auto,
    /// Never.
    Hidden,
}

impl Progress {
    /// [`Progress::Auto`].
    pub fn auto() -> Self {
        Progress::Auto
    }
}

/// The paper scenarios, in report order.
pub const PAPER_SCENARIOS: [&str; 8] = [
    "paper-sim",
    "paper-sim-disturbed",
    "paper-sim-vertical",
    "paper-sim-vertical-disturbed",
    "paper-experiment",
    "paper-experiment-disturbed",
    "paper-experiment-vertical",
    "paper-experiment-vertical-disturbed",
];

/// One run of the report: what was run and its metrics.
#[derive(Clone, Debug, Serialize)]
pub struct Entry {
    /// Which study (`comparison`, `deadzone-laws`, `discretization`, `stribeck`).
    pub study: &'static str,
    /// Variant label within the study.
    pub variant: String,
    /// `--set` overrides applied on top of the scenario.
    pub overrides: Vec<String>,
    /// Metrics.
    pub metrics: Metrics,
    /// Final estimates of interest (deadzone), when recorded.
    pub final_deadzone: Option<[f64; 4]>,
    /// Spectral radius of the linearised sampled loop.
    pub spectral_radius: f64,
}

struct Job {
    study: &'static str,
    variant: String,
    scenario: &'static str,
    overrides: Vec<String>,
    preset: Preset,
    record: bool,
}

fn job(
    study: &'static str,
    variant: &str,
    scenario: &'static str,
    overrides: &[&str],
    preset: Preset,
    record: bool,
) -> Job {
    Job {
        study,
        variant: variant.to_string(),
        scenario,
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
    scenario: &'static str,
    recording: Option<Recording>,
}

fn execute(j: &Job, logs: &Path) -> Result<Done, BoxError> {
    let scenario = load_scenario(j.scenario, &j.overrides)?;
    let opts = RunOptions {
        t_end: None,
        record: j.record,
    };
    let res = if j.study == "comparison" {
        // every comparison run is also kept as an MCAP log (logs/<scenario>-<preset>.mcap)
        let path = logs.join(format!("{}-{}.mcap", j.scenario, j.preset.name()));
        let mut log = Logger::create(&path, LogOptions::new())?;
        let mut rec = Recording::default();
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
    let cfg = scenario.controller_config(j.preset)?;
    let radius = spectral_radius(&linearize(&cfg, &LinearizationOptions::default()));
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
        scenario: j.scenario,
        recording: if j.study == "comparison" {
            res.recording
        } else {
            None
        },
    })
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Runs everything and writes `out/REPORT.md`, `out/results.json` and
/// `out/figures/*.svg`. Returns a one-paragraph summary for the terminal.
pub fn reproduce(out: &Path, progress: Progress) -> Result<String, BoxError> {
    let started = Instant::now();
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| format!("{}: {e}", figures.display()))?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| format!("{}: {e}", logs.display()))?;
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
    let done: Result<Vec<Done>, BoxError> = jobs
        .par_iter()
        .map(|j| {
            let r = execute(j, &logs);
            bar.inc(1);
            r
        })
        .collect();
    let done = done?;
    bar.finish_and_clear();
    let sim_secs = started.elapsed().as_secs_f64();

    // Figures of the five-preset comparison.
    let mut figure_files = Vec::new();
    for s in PAPER_SCENARIOS {
        let runs: Vec<(&str, &Recording)> = done
            .iter()
            .filter(|d| d.scenario == s && d.entry.study == "comparison")
            .filter_map(|d| {
                d.recording
                    .as_ref()
                    .map(|r| (preset_label(&d.entry.metrics.preset), r))
            })
            .collect();
        let f = figures.join(format!("tracking-error-{s}.svg"));
        plot_lines(
            &f,
            &format!("{s}: tracking error e = y - y_d"),
            "e (mrad)",
            &runs
                .iter()
                .map(|(p, r)| {
                    (
                        p.to_string(),
                        &r.t,
                        r.e.iter().map(|x| x * 1e3).collect::<Vec<_>>(),
                    )
                })
                .collect::<Vec<_>>(),
        )?;
        figure_files.push(f);
        let f = figures.join(format!("voltage-{s}.svg"));
        plot_lines(
            &f,
            &format!("{s}: control voltage V"),
            "V (V)",
            &runs
                .iter()
                .map(|(p, r)| (p.to_string(), &r.t, r.voltage.clone()))
                .collect::<Vec<_>>(),
        )?;
        figure_files.push(f);
        if let Some((_, r)) = runs.iter().find(|(p, _)| *p == "BSDFC") {
            let f = figures.join(format!("friction-{s}.svg"));
            plot_lines(
                &f,
                &format!("{s}, BSDFC: true vs estimated friction"),
                "F_f (Nm)",
                &[
                    ("true F_f".to_string(), &r.t, r.friction.clone()),
                    (
                        "estimated F_f_hat".to_string(),
                        &r.t,
                        r.friction_hat.clone(),
                    ),
                ],
            )?;
            figure_files.push(f);
            let f = figures.join(format!("deadzone-{s}.svg"));
            plot_lines(
                &f,
                &format!("{s}, BSDFC: deadzone output D(V) vs desired V_d"),
                "volts",
                &[
                    ("V_d".to_string(), &r.t, r.v_d.clone()),
                    ("D(V)".to_string(), &r.t, r.d_v.clone()),
                ],
            )?;
            figure_files.push(f);
        }
    }

    let entries: Vec<&Entry> = done.iter().map(|d| &d.entry).collect();
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "entries": entries,
    }))?;
    write(&out.join("results.json"), &json)?;
    let report = report_markdown(&entries, sim_secs, &figure_files, out);
    write(&out.join("REPORT.md"), &report)?;
    Ok(format!(
        "{} runs in {:.1} s; report: {}, data: {}, figures: {}, logs: {}",
        done.len(),
        started.elapsed().as_secs_f64(),
        out.join("REPORT.md").display(),
        out.join("results.json").display(),
        figures.display(),
        logs.display()
    ))
}

fn write(path: &Path, text: &str) -> Result<(), BoxError> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()).into())
}

fn preset_label(name: &str) -> &'static str {
    match name {
        "bc" => "BC",
        "bsc" => "BSC",
        "bsdc" => "BSDC",
        "bdfc" => "BDFC",
        _ => "BSDFC",
    }
}

/// The five-preset tracking table of one scenario as Markdown.
pub fn comparison_table(entries: &[&Entry], scenario: &str) -> String {
    let mut t = String::from("| preset | RMS error (mrad) | max error (mrad) | voltage chatter (V) | D(V) - V_d RMS (V) | friction corr. | diverged |\n|---|---|---|---|---|---|---|\n");
    for e in entries
        .iter()
        .filter(|e| e.study == "comparison" && e.metrics.scenario == scenario)
    {
        let m = &e.metrics;
        let _ = writeln!(
            t,
            "| {} | {:.4} | {:.4} | {:.4} | {:.3} | {} | {} |",
            preset_label(&m.preset),
            m.rms_error_rad * 1e3,
            m.max_error_rad * 1e3,
            m.voltage_chatter_volts,
            m.deadzone_error_rms_volts,
            m.friction_correlation
                .map_or("-".into(), |c| format!("{c:.3}")),
            if m.diverged { "yes" } else { "no" }
        );
    }
    t
}

fn report_markdown(entries: &[&Entry], secs: f64, figures: &[PathBuf], out: &Path) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# bsmc reproduction report\n");
    let _ = writeln!(r, "Produced by `bsmc reproduce --out {}` (bsmc {}). {} closed-loop runs, simulated in {:.1} s wall-clock on {} threads. Metrics over [2 s, end]; errors in mrad.\n", out.display(), env!("CARGO_PKG_VERSION"), entries.len(), secs, rayon::current_num_threads());
    let _ = writeln!(r, "## Five-controller comparison\n");
    for s in PAPER_SCENARIOS {
        let _ = writeln!(r, "### {s}\n\n{}", comparison_table(entries, s));
        let best = entries
            .iter()
            .filter(|e| e.study == "comparison" && e.metrics.scenario == s)
            .min_by(|a, b| a.metrics.rms_error_rad.total_cmp(&b.metrics.rms_error_rad));
        if let Some(b) = best {
            let _ = writeln!(
                r,
                "Lowest RMS error: **{}**.\n",
                preset_label(&b.metrics.preset)
            );
        }
        let peaks = |p: &str| {
            entries
                .iter()
                .find(|e| {
                    e.study == "comparison" && e.metrics.scenario == s && e.metrics.preset == p
                })
                .map(|e| e.metrics.disturbance_peaks.clone())
                .unwrap_or_default()
        };
        let (a, b) = (peaks("bsdfc"), peaks("bdfc"));
        if !a.is_empty() {
            let _ = writeln!(r, "Peak error within 1 s after each disturbance event (mrad):\n\n| event | t (s) | BSDFC | BDFC |\n|---|---|---|---|");
            for (x, y) in a.iter().zip(b.iter()) {
                let _ = writeln!(
                    r,
                    "| {} | {} | {:.4} | {:.4} |",
                    x.kind,
                    x.time_secs,
                    x.peak_error_rad * 1e3,
                    y.peak_error_rad * 1e3
                );
            }
            let wins = a
                .iter()
                .zip(b.iter())
                .filter(|(x, y)| x.peak_error_rad < y.peak_error_rad)
                .count();
            let _ = writeln!(
                r,
                "\nBSDFC has the smaller peak after {wins} of {} events.\n",
                a.len()
            );
        }
    }
    let _ = writeln!(r, "## Claims of the paper, measured\n");
    let mut best_count = 0;
    let mut lines = String::new();
    for s in PAPER_SCENARIOS {
        let rows: Vec<&&Entry> = entries
            .iter()
            .filter(|e| e.study == "comparison" && e.metrics.scenario == s)
            .collect();
        if let Some(b) = rows
            .iter()
            .min_by(|a, b| a.metrics.rms_error_rad.total_cmp(&b.metrics.rms_error_rad))
        {
            if b.metrics.preset == "bsdfc" {
                best_count += 1;
            }
            let _ = writeln!(
                lines,
                "- {s}: lowest RMS error {}",
                preset_label(&b.metrics.preset)
            );
        }
    }
    let _ = writeln!(r, "* \"BSDFC tracks best\": BSDFC has the lowest RMS error in {best_count} of {} scenarios.\n{lines}", PAPER_SCENARIOS.len());

    let _ = writeln!(r, "## Printed vs corrected deadzone laws\n\nInitial estimates offset (mr +0.2, ml +0.2, dmr +0.1 V, dml -0.1 V); truth mr = ml = 1, dmr = 0.30 V, dml = -0.32 V.\n\n| scenario | preset | law | RMS error (mrad) | final mr | final ml | final dmr | final dml |\n|---|---|---|---|---|---|---|---|");
    for e in entries.iter().filter(|e| e.study == "deadzone-laws") {
        let d = e.final_deadzone.unwrap_or([f64::NAN; 4]);
        let _ = writeln!(
            r,
            "| {} | {} | {} | {:.4} | {:.3} | {:.3} | {:.3} | {:.3} |",
            e.metrics.scenario,
            preset_label(&e.metrics.preset),
            e.variant,
            e.metrics.rms_error_rad * 1e3,
            d[0],
            d[1],
            d[2],
            d[3]
        );
    }
    let _ = writeln!(r, "\n## Literal vs default discretisation (experiment gains, paper-experiment)\n\n| variant | preset | spectral radius | RMS error (mrad) | voltage chatter (V) | saturated | diverged |\n|---|---|---|---|---|---|---|");
    for e in entries.iter().filter(|e| e.study == "discretization") {
        let m = &e.metrics;
        let _ = writeln!(
            r,
            "| {} | {} | {:.3} | {:.4} | {:.3} | {:.1} % | {} |",
            e.variant,
            preset_label(&m.preset),
            e.spectral_radius,
            m.rms_error_rad * 1e3,
            m.voltage_chatter_volts,
            m.saturation_fraction * 100.0,
            if m.diverged { "yes" } else { "no" }
        );
    }
    let _ = writeln!(r, "\nThe spectral radius is that of the linearised sampled loop (frictionless double integrator, `sgn` left out when phi = 0).\n\n## Stribeck-velocity sensitivity (RMS error, mrad)\n\n| scenario | v_s (rad/s) | BC | BSC | BSDC | BDFC | BSDFC |\n|---|---|---|---|---|---|---|");
    for s in ["paper-sim", "paper-sim-vertical"] {
        for vs in ["1e-3", "1e-2", "1e-1"] {
            let label = format!("v_s = {vs}");
            let mut row = format!("| {s} | {vs} |");
            for p in Preset::ALL {
                if let Some(e) = entries.iter().find(|e| {
                    e.study == "stribeck"
                        && e.variant == label
                        && e.metrics.scenario == s
                        && e.metrics.preset == p.name()
                }) {
                    let _ = write!(
                        row,
                        " {:.4}{} |",
                        e.metrics.rms_error_rad * 1e3,
                        if e.metrics.diverged {
                            " (diverged)"
                        } else {
                            ""
                        }
                    );
                }
            }
            let _ = writeln!(r, "{row}");
        }
    }
    let _ = writeln!(r, "\n## Figures\n");
    for f in figures {
        let rel = f.strip_prefix(out).unwrap_or(f);
        let _ = writeln!(r, "![{}]({})", rel.display(), rel.display());
    }
    r
}

type Series<'a> = (String, &'a Vec<f64>, Vec<f64>);

fn plot_lines(
    path: &Path,
    title: &str,
    ylabel: &str,
    series: &[Series<'_>],
) -> Result<(), BoxError> {
    let root = SVGBackend::new(path, (960, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (mut xmax, mut ymin, mut ymax) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for (_, t, y) in series {
        xmax = xmax.max(t.last().copied().unwrap_or(0.0));
        for v in y.iter().filter(|v| v.is_finite()) {
            ymin = ymin.min(*v);
            ymax = ymax.max(*v);
        }
    }
    if !(ymin.is_finite() && ymax.is_finite()) {
        ymin = -1.0;
        ymax = 1.0;
    }
    let pad = ((ymax - ymin) * 0.05).max(1e-12);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..xmax.max(1e-9), (ymin - pad)..(ymax + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(ylabel)
        .draw()
        .map_err(|e| e.to_string())?;
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
    ];
    for (i, (name, t, y)) in series.iter().enumerate() {
        let color = colors[i % colors.len()];
        // at most ~2500 points per line keeps the SVG small
        let stride = (t.len() / 2500).max(1);
        let pts: Vec<(f64, f64)> = t
            .iter()
            .zip(y.iter())
            .step_by(stride)
            .map(|(a, b)| (*a, *b))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
