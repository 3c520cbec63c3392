//! The studies over many runs: `bsmc compare` (presets on one scenario),
//! `bsmc sweep` (a parameter grid) and `bsmc analyze` (the sampled loop's
//! stability and noise analysis).

use super::*;

pub(super) fn cmd_compare(a: CompareArgs) -> Result<(), BoxError> {
    let scenario = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let presets = match &a.presets {
        Some(list) => parse_presets(list)?,
        None => Preset::ALL.iter().map(|&p| p.into()).collect(),
    };
    let results: Result<Vec<Metrics>, _> = presets
        .par_iter()
        .map(|p| {
            bsmc_sim::run_law(
                &scenario,
                *p,
                RunOptions {
                    t_end: a.t_end,
                    record: false,
                },
            )
        })
        .collect();
    let results = results?;
    if a.json {
        let v = serde_json::json!({ "scenario": scenario.name, "results": results });
        outln!("{}", serde_json::to_string(&v)?);
    } else {
        print_table(&scenario.name, &results);
    }
    Ok(())
}

pub(super) fn cmd_sweep(a: SweepArgs) -> Result<(), BoxError> {
    let base = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let preset: Preset = a
        .preset
        .parse()
        .map_err(|e| format!("--preset {}: {e}", a.preset))?;
    let mut variants = Vec::new();
    for v in &a.values {
        let mut s = base.clone();
        s.set(&a.param, v).map_err(|e| match e {
            // the value came from --values, not from a --set
            bsmc_sim::SimError::BadSet { key, message } => {
                format!("--values {v:?} (for --param {key}): {message}")
            }
            other => other.to_string(),
        })?;
        variants.push((v.clone(), s));
    }
    // the first failing run stops the sweep (rayon starts no further run)
    // and is named: index, scenario, preset, value
    let results: Result<Vec<(String, Metrics)>, String> = variants
        .par_iter()
        .enumerate()
        .map(|(i, (v, s))| {
            run(
                s,
                preset,
                RunOptions {
                    t_end: a.t_end,
                    record: false,
                },
            )
            .map(|r| (v.clone(), r.metrics))
            .map_err(|e| {
                format!(
                    "runs[{i}] (scenario {}, preset {preset}, {} = {v}): {e}",
                    base.name, a.param
                )
            })
        })
        .collect();
    let results = results?;
    if a.json {
        let rows: Vec<_> = results
            .iter()
            .map(|(v, m)| serde_json::json!({ "value": v, "metrics": m }))
            .collect();
        let out = serde_json::json!({ "scenario": base.name, "preset": preset.name(), "param": a.param, "results": rows });
        outln!("{}", serde_json::to_string(&out)?);
    } else {
        outln!("sweep of {} on {} with {}", a.param, base.name, preset);
        outln!(
            "{:>14} {:>14} {:>14} {:>12} {:>9} {:>5}",
            a.param.rsplit('.').next().unwrap_or(&a.param),
            "rms_err_mrad",
            "max_err_mrad",
            "chatter_V",
            "diverged",
            "lost"
        );
        for (v, m) in &results {
            outln!(
                "{:>14} {:>14} {:>14} {:>12} {:>9} {:>5}",
                v,
                window_cell(m, m.rms_error_rad, mrad),
                window_cell(m, m.max_error_rad, mrad),
                window_cell(m, m.voltage_chatter_volts, |x| format!("{x:.4}")),
                m.diverged,
                lost_cell(m)
            );
        }
    }
    Ok(())
}

/// `bsmc analyze -p pid|ladrc` as text.
fn render_baseline(r: &bsmc_sim::BaselineAnalysis) -> String {
    let eig: Vec<String> = r
        .eigenvalues
        .iter()
        .take(6)
        .map(|&(re, im)| {
            if im == 0.0 {
                format!("{re:.4}")
            } else if im > 0.0 {
                format!("{re:.4}+{im:.4}i")
            } else {
                format!("{re:.4}-{:.4}i", -im)
            }
        })
        .collect();
    let mut s = format!(
        "scenario {}  baseline {}  T = {} ms  order {}\n\
         spectral radius      {:.6} ({})\n\
         eigenvalues          {}{}\n\
         drive gain           {:.4e} per V (the deadzone's slope; latency {} samples)\n",
        r.scenario,
        r.preset,
        r.dt_secs * 1e3,
        r.order,
        r.spectral_radius,
        r.verdict,
        eig.join(", "),
        if r.eigenvalues.len() > 6 { ", ..." } else { "" },
        r.drive_gain,
        r.latency_samples,
    );
    if let Some(t) = r.true_plant_radius {
        s += &format!("true plant           {t:.6}\n");
    }
    s += "the linear loop: unsaturated, at the operating point (docs/TUNE.md)\n";
    s
}

pub(super) fn cmd_analyze(a: AnalyzeArgs) -> Result<(), BoxError> {
    use bsmc::analyze::{analyze_scenario, draw_map, radius_grid, render, GridAxis};
    let scenario = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let law: bsmc_sim::LoopLaw = a
        .preset
        .parse()
        .map_err(|e| format!("--preset {}: {e}", a.preset))?;
    let preset = match law {
        bsmc_sim::LoopLaw::Preset(p) => p,
        bsmc_sim::LoopLaw::Baseline(b) => {
            if !a.grid.is_empty() {
                return Err(format!(
                    "--grid is for the presets; `analyze -p {b}` gives the baseline's radius"
                )
                .into());
            }
            let r = bsmc_sim::analyze_baseline(&scenario, b)?;
            if a.json {
                outln!("{}", serde_json::to_string(&r)?);
            } else {
                out!("{}", render_baseline(&r));
            }
            return Ok(());
        }
    };
    match a.grid.len() {
        0 => {
            let r = analyze_scenario(&scenario, preset)?;
            if a.json {
                outln!("{}", serde_json::to_string(&r)?);
            } else {
                out!("{}", render(&r));
            }
        }
        2 => {
            let x: GridAxis = a.grid[0].parse()?;
            let y: GridAxis = a.grid[1].parse()?;
            let grid = radius_grid(&scenario, preset, &x, &y)?;
            draw_map(&a.out, &scenario, preset, &x, &y, &grid)
                .map_err(|e| format!("--out {}: {e}", a.out.display()))?;
            let cells = grid.iter().flatten().count();
            let stable = grid
                .iter()
                .flatten()
                .filter(|r| r.is_some_and(|r| r < 1.0))
                .count();
            if a.json {
                let v = serde_json::json!({
                    "scenario": scenario.name, "preset": preset.name(),
                    "x": {"key": x.key, "values": x.values}, "y": {"key": y.key, "values": y.values},
                    "spectral_radius": grid, "figure": a.out.display().to_string(),
                });
                outln!("{}", serde_json::to_string(&v)?);
            } else {
                outln!(
                    "{stable} of {cells} grid points stable; map: {}",
                    a.out.display()
                );
            }
        }
        n => return Err(format!("--grid: give exactly two axes (x and y), got {n}").into()),
    }
    Ok(())
}
