//! Commissioning: `bsmc excite` (an identification experiment's input) and
//! `bsmc identify` (the joint's constants from its recordings).

use super::*;

pub(super) fn cmd_excite(a: ExciteArgs) -> Result<(), BoxError> {
    use bsmc_sim::{
        check_excitable, design_excitation, excitation_scenario, AccelModel, ExciteSpec,
    };
    // keys the excitation sets itself: a --set of one would be silently
    // overridden (#32 class 14)
    for kv in &a.scenario.set {
        let key = kv.split_once('=').map_or(kv.as_str(), |(k, _)| k).trim();
        let flag = match key {
            "q0_rad" => Some("--q0"),
            "controller.v_max_volts" => Some("--v-limit"),
            "duration_secs" => Some("the excitation's length"),
            "sensor.resolution_rad" | "plant.encoder_resolution_rad"
                if a.encoder_resolution.is_some() =>
            {
                Some("--encoder-resolution")
            }
            k if k.starts_with("reference.") => Some("--out (the excitation is the reference)"),
            k if k.starts_with("disturbances.") || k.starts_with("faults") => {
                Some("the experiment (it runs without disturbances or faults)")
            }
            _ => None,
        };
        if let Some(flag) = flag {
            return Err(format!("--set {key}: excite sets it from {flag}; drop the --set").into());
        }
    }
    let base = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let preset: Preset = a
        .preset
        .parse()
        .map_err(|e| format!("--preset {}: {e}", a.preset))?;
    if let Some(r) = a.encoder_resolution {
        if !(r.is_finite() && r >= 0.0) {
            return Err(format!("--encoder-resolution {r}: must be >= 0 rad").into());
        }
    }
    let spec = ExciteSpec {
        q0_rad: a.q0,
        v_limit_volts: a.v_limit,
        amplitude_rad: a.amplitude,
        dt_secs: base.controller.dt_secs,
        ..ExciteSpec::default()
    };
    // before anything is written
    check_excitable(&base)?;
    let ex =
        design_excitation(&spec, &AccelModel::of_scenario(&base, true)).map_err(|e| match e {
            // the sample period is the scenario's, not a flag
            bsmc_sim::IdentifyError::BadOption {
                option: "dt",
                message,
            } => format!("controller.dt_secs: {message}"),
            bsmc_sim::IdentifyError::BadOption { option, message } => {
                format!("--{}: {message}", option.replace('_', "-"))
            }
            other => other.to_string(),
        })?;
    for (p, what) in [(&a.run_csv, "--run-csv"), (&a.mcap, "--mcap")] {
        if let Some(p) = p {
            if same_file(p, &a.out) {
                return Err(format!(
                    "{what} {} and --out {} are the same file: give each output its own path",
                    p.display(),
                    a.out.display()
                )
                .into());
            }
        }
    }
    if let (Some(c), Some(m)) = (&a.run_csv, &a.mcap) {
        if same_file(c, m) {
            return Err(format!(
                "--run-csv {} and --mcap {} are the same file",
                c.display(),
                m.display()
            )
            .into());
        }
    }
    {
        let mut w = BufWriter::new(
            AtomicFile::create(&a.out).map_err(|e| format!("--out {}: {e}", a.out.display()))?,
        );
        let written = ex.write_csv(&mut w).and_then(|()| {
            w.into_inner()
                .map_err(std::io::IntoInnerError::into_error)?
                .commit()
        });
        written.map_err(|e| format!("--out {}: {e}", a.out.display()))?;
    }
    let out_str = a
        .out
        .to_str()
        .ok_or_else(|| format!("--out {}: not a UTF-8 path", a.out.display()))?;
    let scenario = excitation_scenario(&base, &ex, out_str, a.encoder_resolution)?;
    let opts = RunOptions {
        t_end: None,
        record: false,
    };
    let mut rec = Recording::try_for(&scenario, None)?;
    let metrics = match &a.mcap {
        Some(path) => {
            let log_err = |e: String| format!("--mcap {}: {e}", path.display());
            // a simulated excitation: no sync to disk on finish (it can be run again)
            let options = LogOptions::new()
                .start(LogStart::UnixNs(0))
                .flush_interval(Duration::MAX)
                .sync_on_finish(false);
            let mut log =
                bsmc_log::Logger::create(path, options).map_err(|e| log_err(e.to_string()))?;
            let m = bsmc_sim::run_logged(&scenario, preset, opts, &mut log, |s| rec.push(s))
                .map_err(|e| log_err(e.to_string()))?;
            log.close().map_err(|e| log_err(e.to_string()))?;
            m
        }
        None => run_with_stop(&scenario, preset, opts, |s| {
            rec.push(s);
            ControlFlow::Continue(())
        })?,
    };
    if let Some(path) = &a.run_csv {
        write_csv(path, &rec).map_err(|e| format!("--run-csv {}: {e}", path.display()))?;
    }
    let v_peak = rec.voltage.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let e_peak = rec.e.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if a.json {
        let v = serde_json::json!({
            "excitation": {
                "file": a.out.display().to_string(),
                "q0_rad": ex.spec.q0_rad,
                "v_limit_volts": ex.spec.v_limit_volts,
                "amplitude_rad": ex.spec.amplitude_rad,
                "duration_secs": ex.duration_secs(),
                "time_constant_secs": ex.time_constant_secs,
                "chirp_rad_s": [ex.chirp_rad_s.0, ex.chirp_rad_s.1],
                "budget_rad_s2": ex.budget_rad_s2,
                "segments": ex.segments,
            },
            "run": {
                "scenario": scenario.name,
                "preset": preset.name(),
                "peak_voltage_volts": v_peak,
                "peak_error_rad": e_peak,
                "metrics": metrics,
                "csv": a.run_csv.as_ref().map(|p| p.display().to_string()),
                "mcap": a.mcap.as_ref().map(|p| p.display().to_string()),
            }
        });
        outln!("{}", serde_json::to_string(&v)?);
    } else {
        outln!(
            "excitation  {} ({:.1} s, q0 = {} rad, amplitude {} rad): steps (prefilter tau = {:.3} s), \
             ramps at {} and {} rad/s, chirp {:.2} -> {:.2} rad/s",
            a.out.display(),
            ex.duration_secs(),
            ex.spec.q0_rad,
            ex.spec.amplitude_rad,
            ex.time_constant_secs,
            ex.spec.slow_rate_rad_s,
            ex.spec.fast_rate_rad_s,
            ex.chirp_rad_s.0,
            ex.chirp_rad_s.1
        );
        outln!(
            "simulated   {} with {}: peak |V| {:.2} V of {} V ({:.1} % of the samples saturated), peak |e| {:.2} mrad",
            base.name,
            preset,
            v_peak,
            ex.spec.v_limit_volts,
            100.0 * metrics.saturation_fraction.unwrap_or(0.0),
            1e3 * e_peak
        );
        for (p, what) in [(&a.run_csv, "run CSV"), (&a.mcap, "run MCAP")] {
            if let Some(p) = p {
                outln!("{what:<11} {}", p.display());
            }
        }
    }
    Ok(())
}

pub(super) fn cmd_identify(a: IdentifyArgs) -> Result<(), BoxError> {
    use bsmc_sim::{identify, CsvColumns, IdentifyOptions, RunData};
    // no output over an input (a recording, the base scenario) or over
    // the other output: checked before anything is read or written
    let outputs = [
        (a.toml.as_deref(), "--toml"),
        (a.figure.as_deref(), "--figure"),
    ];
    for (out, flag) in outputs {
        let Some(out) = out else { continue };
        if let Some(input) = a.runs.iter().find(|r| same_file(r, out)) {
            return Err(format!(
                "{flag} {}: is the recording {} that identify reads: give the output another path",
                out.display(),
                input.display()
            )
            .into());
        }
        if let Some(s) = a
            .scenario
            .as_deref()
            .filter(|s| same_file(Path::new(s), out))
        {
            return Err(format!(
                "{flag} {}: is the base scenario {s} (-s): give the output another path",
                out.display()
            )
            .into());
        }
    }
    if let (Some(t), Some(f)) = (&a.toml, &a.figure) {
        if same_file(t, f) {
            return Err(format!(
                "--toml {} and --figure {} are the same file: give each output its own path",
                t.display(),
                f.display()
            )
            .into());
        }
    }
    let base = match &a.scenario {
        Some(s) => Some(load_scenario(s, &a.set)?),
        None => None,
    };
    let inertia = match a.inertia {
        Some(j) if j.is_finite() && j > 0.0 => j,
        Some(j) => {
            return Err(format!("--inertia {j}: must be a positive inertia (kg m^2)").into())
        }
        None => {
            let s = base.clone().unwrap_or_default();
            s.plant.link_inertia_kg_m2()
        }
    };
    let columns = CsvColumns {
        time: a.time_column.clone(),
        voltage: a.voltage_column.clone(),
        angle: a.angle_column.clone(),
    };
    let runs = a
        .runs
        .iter()
        .map(|p| RunData::load(p, &columns))
        .collect::<Result<Vec<_>, _>>()?;
    let options = IdentifyOptions {
        half_width_secs: a.half_width,
        stride_secs: 0.5 * a.half_width,
        gravity: !a.no_gravity,
        stick_velocity_rad_s: a.min_speed,
        ..IdentifyOptions::default()
    };
    let fit = identify(&runs, &options).map_err(|e| match e {
        bsmc_sim::IdentifyError::BadOption {
            option: "half_width_secs" | "stride_secs",
            message,
        } => format!("--half-width {}: {message}", a.half_width),
        bsmc_sim::IdentifyError::BadOption {
            option: "stick_velocity_rad_s",
            message,
        } => format!("--min-speed {}: {message}", a.min_speed),
        other => other.to_string(),
    })?;
    if let Some(path) = &a.toml {
        let text = fit.to_scenario_toml(base.as_ref(), inertia)?;
        bsmc_log::AtomicFile::write_all_to(path, text.as_bytes())
            .map_err(|e| format!("--toml {}: {e}", path.display()))?;
    }
    if let Some(path) = &a.figure {
        bsmc::identify::draw_fit(path, &fit)
            .map_err(|e| format!("--figure {}: {e}", path.display()))?;
    }
    if a.json {
        outln!("{}", serde_json::to_string(&fit.to_json(inertia))?);
    } else {
        out!("{}", fit.render_report(inertia));
        if let Some(note) = base.as_ref().and_then(bsmc_sim::order_n_note) {
            outln!("note        {note}");
        }
        if let Some(path) = &a.toml {
            outln!(
                "scenario    {} (bsmc run --scenario {}{})",
                path.display(),
                path.display(),
                if base.is_some() {
                    ": the identified model in [nominal]"
                } else {
                    ": the identified model as [plant]"
                }
            );
        }
        if let Some(path) = &a.figure {
            outln!("figure      {}", path.display());
        }
    }
    Ok(())
}
