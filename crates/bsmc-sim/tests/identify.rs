//! Identification of the simulator's own plant from its own excitation runs
//! (issue #16, acceptance 2), and the fit's unit checks.

use std::path::PathBuf;

use bsmc_core::Preset;
use bsmc_sim::{
    design_excitation, excitation_scenario, identify, residuals_and_jacobian, run, AccelModel,
    CsvColumns, ExciteSpec, Fit, IdentifyError, IdentifyOptions, RunData, RunOptions, Scenario,
    EXCITE_PRESET,
};

/// A fresh path in this process's scratch directory (tests run in parallel:
/// every call gets its own file).
fn scratch(name: &str) -> PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("bsmc-identify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{k}-{name}"))
}

/// `bsmc excite` on the simulator: the recorded run (t, voltage, y).
fn excite_run(q0: f64, v_limit: f64, encoder: Option<f64>, preset: Preset) -> RunData {
    excite_run_on(
        &Scenario::load("paper-sim").unwrap(),
        q0,
        v_limit,
        encoder,
        preset,
    )
}

/// [`excite_run`] on the plant of `base`.
fn excite_run_on(
    base: &Scenario,
    q0: f64,
    v_limit: f64,
    encoder: Option<f64>,
    preset: Preset,
) -> RunData {
    let spec = ExciteSpec {
        q0_rad: q0,
        v_limit_volts: v_limit,
        ..ExciteSpec::default()
    };
    let ex = design_excitation(&spec, &AccelModel::of_scenario(base, true)).unwrap();
    let path = scratch(&format!("ref-{q0}-{v_limit}-{encoder:?}-{preset}.csv"));
    ex.write_csv(std::fs::File::create(&path).unwrap()).unwrap();
    let s = excitation_scenario(base, &ex, path.to_str().unwrap(), encoder).unwrap();
    let r = run(
        &s,
        preset,
        RunOptions {
            t_end: None,
            record: true,
        },
    )
    .unwrap();
    assert!(!r.metrics.diverged, "{:?}", r.metrics);
    let rec = r.recording.unwrap();
    RunData::new(format!("q0={q0}"), rec.t, rec.voltage, rec.y).unwrap()
}

fn report(label: &str, fit: &Fit, truth: &AccelModel) {
    let t = truth.to_array();
    eprintln!(
        "{label}: windows {} cond {:.1}, angle noise {:.2e} rad, check {:?}",
        fit.windows_used, fit.condition_number, fit.angle_noise_rad, fit.model_check
    );
    for (i, e) in fit.estimates().iter().enumerate() {
        eprintln!(
            "  {:<4} {:>10.5} +- {:>8.5}  truth {:>10.5}  err {:+.2} % ({:.1} std err)",
            e.name,
            e.value,
            e.std_error,
            t[i],
            100.0 * (e.value - t[i]) / t[i],
            (e.value - t[i]) / e.std_error
        );
    }
    eprintln!(
        "  b_u  {:>10.5}  truth {:>10.5}  err {:+.2} %",
        fit.model.b_u(),
        truth.b_u(),
        100.0 * (fit.model.b_u() / truth.b_u() - 1.0)
    );
}

/// The acceptance bounds (issue #16): relative for b_u, a_c, a_g, absolute
/// (V) for the breakpoints; `factor` 2 with a quantized encoder.
fn check_bounds(fit: &Fit, truth: &AccelModel, factor: f64) {
    let m = &fit.model;
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let e_bu = rel(m.b_u(), truth.b_u());
    let e_ac = rel(m.a_c, truth.a_c);
    let e_ag = rel(m.a_g, truth.a_g);
    let (e_dr, e_dl) = ((m.d_r - truth.d_r).abs(), (m.d_l - truth.d_l).abs());
    assert!(e_bu < 0.05 * factor, "b_u off by {:.2} %", 100.0 * e_bu);
    assert!(e_ac < 0.15 * factor, "a_c off by {:.2} %", 100.0 * e_ac);
    assert!(e_ag < 0.05 * factor, "a_g off by {:.2} %", 100.0 * e_ag);
    assert!(e_dr < 0.1 * factor, "d_r off by {e_dr:.4} V");
    assert!(e_dl < 0.1 * factor, "d_l off by {e_dl:.4} V");
    // the slopes and the viscous term are not in the issue's list; they
    // come out as well
    assert!(rel(m.a_v, truth.a_v) < 0.05 * factor, "a_v {}", m.a_v);
    for e in fit.estimates() {
        assert!(e.std_error.is_finite() && e.std_error > 0.0, "{e:?}");
    }
}

/// Identification of the simulator's plant from its own excitation runs,
/// the vertical (deadzone, friction, gain) and the horizontal (gravity)
/// operating point stacked, with an ideal encoder.
#[test]
fn identifies_the_simulated_plant_from_its_own_excitation() {
    let truth = AccelModel::of_plant(&Scenario::load("paper-sim").unwrap());
    let v = excite_run(std::f64::consts::FRAC_PI_2, 12.0, None, EXCITE_PRESET);
    let h = excite_run(0.0, 12.0, None, EXCITE_PRESET);
    let fit = identify(&[v, h], &IdentifyOptions::default()).unwrap();
    report("ideal encoder", &fit, &truth);
    check_bounds(&fit, &truth, 1.0);
    assert!(fit.runs.iter().all(|r| r.used > 100), "{:?}", fit.runs);
    // BC and BSC give equally conditioned data (scaled Jacobian 60 and 58);
    // the default, BC, has no switching term in the voltage
    assert!(fit.condition_number < 1e3, "{}", fit.condition_number);
}

/// The same with the angle quantized to 1e-4 rad: within twice the bounds.
#[test]
fn identifies_the_plant_with_a_quantized_encoder() {
    let truth = AccelModel::of_plant(&Scenario::load("paper-sim").unwrap());
    let v = excite_run(std::f64::consts::FRAC_PI_2, 12.0, Some(1e-4), EXCITE_PRESET);
    let h = excite_run(0.0, 12.0, Some(1e-4), EXCITE_PRESET);
    // the run really is quantized
    assert!(v
        .y
        .iter()
        .all(|y| ((y / 1e-4).round() * 1e-4 - y).abs() < 1e-12));
    let fit = identify(&[v, h], &IdentifyOptions::default()).unwrap();
    report("encoder 1e-4 rad", &fit, &truth);
    check_bounds(&fit, &truth, 2.0);
}

/// A controller configured from the identified TOML (`[nominal]` over the
/// base's `[plant]`) tracks the vertical paper reference within 1.5x of one
/// configured with the true constants (BSDFC, RMS error over the metrics
/// window).
#[test]
fn a_controller_from_the_identified_toml_tracks_like_the_true_one() {
    let v = excite_run(std::f64::consts::FRAC_PI_2, 12.0, Some(1e-4), EXCITE_PRESET);
    let h = excite_run(0.0, 12.0, Some(1e-4), EXCITE_PRESET);
    let fit = identify(&[v, h], &IdentifyOptions::default()).unwrap();
    let base = Scenario::load("paper-sim-vertical").unwrap();
    let j = base.link_params().inertia_kg_m2(base.plant.m);
    let text = fit.to_scenario_toml(Some(&base), j).unwrap();
    let path = scratch("identified.toml");
    std::fs::write(&path, &text).unwrap();
    let ident = Scenario::load(path.to_str().unwrap()).unwrap();
    assert_eq!(ident.plant, base.plant, "the base's plant stays the truth");
    assert!(ident.nominal.k_t.is_some() && ident.nominal.d_l.is_some());
    let opts = RunOptions {
        t_end: None,
        record: false,
    };
    let rms = |s: &Scenario| {
        run(s, Preset::Bsdfc, opts)
            .unwrap()
            .metrics
            .rms_error_rad
            .unwrap()
    };
    let (truth_rms, ident_rms) = (rms(&base), rms(&ident));
    eprintln!(
        "BSDFC paper-sim-vertical RMS: true constants {truth_rms:.4e}, identified {ident_rms:.4e}, ratio {:.3}",
        ident_rms / truth_rms
    );
    assert!(ident_rms < 1.5 * truth_rms, "the acceptance bound");
    // measured 1.000: the identified model is as good as the truth; a
    // model off by 2x in the gain and the deadzone tracks visibly worse
    // (1.42x, inside the issue's loose 1.5x)
    assert!(ident_rms < 1.05 * truth_rms);
    let mut off = base.clone();
    off.nominal.k_t = Some(base.plant.k_t * 0.5);
    off.nominal.d_r = Some(0.6);
    off.nominal.d_l = Some(-0.64);
    let off_rms = rms(&off);
    eprintln!("with a model 2x off: {off_rms:.4e}");
    assert!(
        off_rms > 1.2 * truth_rms,
        "the comparison can tell models apart"
    );
}

/// The plant without a base: the identified values go into `[plant]`, and
/// the scenario loads and runs.
#[test]
fn without_a_base_the_identified_values_are_the_plant() {
    let (runs, truth) = synthetic_runs();
    let fit = identify(&runs, &IdentifyOptions::default()).unwrap();
    let j = Scenario::default()
        .link_params()
        .inertia_kg_m2(Scenario::default().plant.m);
    let s = fit.to_scenario(None, j).unwrap();
    let back = Scenario::from_toml(&s.to_toml().unwrap(), "identified").unwrap();
    let m = AccelModel::of_plant(&back);
    for (a, b) in m.to_array().iter().zip(truth.to_array()) {
        assert!((a / b - 1.0).abs() < 2e-3, "{m:?} vs {truth:?}");
    }
    assert!(fit.to_scenario(None, -1.0).is_err());
    // over an order-n base the TOML says what it did not identify
    let motor = Scenario::load("motor-link").unwrap();
    let text = fit.to_scenario_toml(Some(&motor), j).unwrap();
    assert!(
        text.contains("# NOTE: the model identified is the rigid link's") && text.contains("`L_m`")
    );
    let paper = fit.to_scenario_toml(Some(&Scenario::default()), j).unwrap();
    assert!(!paper.contains("# NOTE"));
}

/// A uniform rod (`plant.tau_g = m g L / 2`, half the paper's gravity
/// torque) identified from its own excitation runs: the TOML carries its
/// inertia and gravity torque directly (`J`, `tau_g`), not a mass and
/// length of another body (issue #33 point 5), and the rod's own `m` and
/// `L` stay.
#[test]
fn a_uniform_rod_is_identified_as_its_inertia_and_gravity_torque() {
    let mut rod = Scenario::load("paper-sim").unwrap();
    let p = rod.plant;
    let tau_g = p.m * p.g * p.L / 2.0;
    rod.set("plant.tau_g", &tau_g.to_string()).unwrap();
    let j = rod.plant.link_inertia_kg_m2();
    let v = excite_run_on(
        &rod,
        std::f64::consts::FRAC_PI_2,
        12.0,
        Some(1e-4),
        EXCITE_PRESET,
    );
    let h = excite_run_on(&rod, 0.0, 12.0, Some(1e-4), EXCITE_PRESET);
    let fit = identify(&[v, h], &IdentifyOptions::default()).unwrap();
    let truth = AccelModel::of_plant(&rod);
    assert!(
        (truth.a_g - 1.5 * p.g / p.L).abs() < 1e-9,
        "a_g = 3 g / (2 L) for a rod"
    );
    let s = fit.to_scenario(None, j).unwrap();
    let back = Scenario::from_toml(&s.to_toml().unwrap(), "identified").unwrap();
    assert_eq!(
        (back.plant.m, back.plant.L),
        (p.m, p.L),
        "the geometry stays"
    );
    assert_eq!(back.plant.J, Some(j));
    let got = back.plant.tau_g.unwrap();
    eprintln!("rod: tau_g {got:.4} Nm identified, {tau_g:.4} Nm true");
    assert!((got / tau_g - 1.0).abs() < 0.02, "tau_g {got} vs {tau_g}");
    assert!((back.plant.gravity_torque_peak_nm() / tau_g - 1.0).abs() < 0.02);
    // with a base: `[nominal]` gets J and tau_g, the base's plant stays
    let based = fit.to_scenario(Some(&rod), j).unwrap();
    assert_eq!(based.plant, rod.plant);
    assert_eq!(based.nominal.J, Some(j));
    assert!((based.nominal.tau_g.unwrap() / tau_g - 1.0).abs() < 0.02);
    assert_eq!(based.nominal.m, None, "no stand-in mass");
}

/// Noise-free runs of the model itself (ZOH voltage, fine RK4), a PD loop
/// with gravity feed-forward around `q0`, three operating points.
fn synthetic_runs() -> (Vec<RunData>, AccelModel) {
    let truth = AccelModel {
        b_r: 6.0,
        b_l: 8.0,
        a_g: 40.0,
        a_c: 0.5,
        a_v: 4.0,
        d_r: 0.4,
        d_l: -0.25,
    };
    let runs = [0.0, 1.0, std::f64::consts::FRAC_PI_2]
        .iter()
        .map(|&q0| synthetic_run(&truth, q0, 30.0, 1e-3))
        .collect();
    (runs, truth)
}

fn synthetic_run(m: &AccelModel, q0: f64, dur: f64, dt: f64) -> RunData {
    let (mut q, mut v) = (q0, 0.0);
    let n = (dur / dt) as usize;
    let (mut ts, mut vs, mut ys) = (Vec::new(), Vec::new(), Vec::new());
    let sub = 20;
    let h = dt / sub as f64;
    for k in 0..n {
        let t = k as f64 * dt;
        let r = q0 + 0.25 * (1.3 * t).sin() + 0.08 * (3.7 * t).sin();
        let rd = 0.25 * 1.3 * (1.3 * t).cos() + 0.08 * 3.7 * (3.7 * t).cos();
        let volts =
            (30.0 * (r - q) + 3.0 * (rd - v) + m.a_g * q.cos() / m.b_u()).clamp(-15.0, 15.0);
        ts.push(t);
        vs.push(volts);
        ys.push(q);
        for _ in 0..sub {
            let f = |q: f64, v: f64| (v, m.acceleration(q, v, volts));
            let (k1q, k1v) = f(q, v);
            let (k2q, k2v) = f(q + 0.5 * h * k1q, v + 0.5 * h * k1v);
            let (k3q, k3v) = f(q + 0.5 * h * k2q, v + 0.5 * h * k2v);
            let (k4q, k4v) = f(q + h * k3q, v + h * k3v);
            q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
    }
    RunData::new(format!("synthetic q0={q0}"), ts, vs, ys).unwrap()
}

/// On noise-free data generated from the model itself the least squares
/// recover the parameters (up to the quadrature and the sign switches'
/// timing).
#[test]
fn recovers_exact_parameters_from_noise_free_model_data() {
    let (runs, truth) = synthetic_runs();
    let fit = identify(&runs, &IdentifyOptions::default()).unwrap();
    report("synthetic", &fit, &truth);
    for (i, (e, t)) in fit
        .model
        .to_array()
        .iter()
        .zip(truth.to_array())
        .enumerate()
    {
        assert!(
            (e - t).abs() < 1e-4 * t.abs(),
            "{}: {e} vs {t}",
            bsmc_sim::PARAM_NAMES[i]
        );
    }
    // noise-free: the residual is tiny against the signal
    for r in &fit.runs {
        assert!(r.residual_rms < 1e-3 * r.measured_rms, "{r:?}");
    }
    // the derived gain and slopes
    let bu = fit.derived("b_u").unwrap();
    assert!((bu.value - 7.0).abs() < 7e-3, "{bu:?}");
    assert!((fit.derived("m_l").unwrap().value - 8.0 / 7.0).abs() < 2e-3);
}

/// The Jacobian column of `d_r` against a central difference of the residuals.
#[test]
fn jacobian_column_of_d_r_matches_finite_differences() {
    let (runs, truth) = synthetic_runs();
    let o = IdentifyOptions::default();
    let p = AccelModel { d_r: 0.37, ..truth };
    let (_, jac) = residuals_and_jacobian(&runs, &o, &p).unwrap();
    let eps = 1e-4;
    let (rp, _) = residuals_and_jacobian(
        &runs,
        &o,
        &AccelModel {
            d_r: p.d_r + eps,
            ..p
        },
    )
    .unwrap();
    let (rm, _) = residuals_and_jacobian(
        &runs,
        &o,
        &AccelModel {
            d_r: p.d_r - eps,
            ..p
        },
    )
    .unwrap();
    let col = 5; // d_r in PARAM_NAMES order (gravity estimated)
    let (mut num, mut den, mut nonzero) = (0.0, 0.0, 0usize);
    for i in 0..jac.len() {
        let fd = (rp[i] - rm[i]) / (2.0 * eps);
        num += (fd - jac[i][col]).powi(2);
        den += fd.powi(2);
        nonzero += usize::from(jac[i][col] != 0.0);
    }
    assert!(nonzero > 100, "d_r acts in {nonzero} windows");
    assert!(
        (num / den).sqrt() < 1e-2,
        "relative mismatch {}",
        (num / den).sqrt()
    );
    // and a wrong column would not pass: the b_r column differs
    let other: f64 = (0..jac.len())
        .map(|i| (jac[i][0] - jac[i][col]).powi(2))
        .sum();
    assert!(other.sqrt() > 0.1 * den.sqrt());
}

#[test]
fn bad_input_gives_typed_errors() {
    let cols = CsvColumns::default();
    // missing column, named with the ones present
    let e = RunData::from_csv_text("run.csv", "t,volts,y\n0,1,2\n", &cols).unwrap_err();
    assert!(
        matches!(&e, IdentifyError::MissingColumn { column, .. } if column == "voltage"),
        "{e}"
    );
    assert!(e.to_string().contains("t, volts, y"), "{e}");
    // not a number
    let e = RunData::from_csv_text("run.csv", "t,voltage,y\n0,x,2\n", &cols).unwrap_err();
    assert!(matches!(e, IdentifyError::Read { .. }), "{e}");
    assert!(e.to_string().contains("row 1"), "{e}");
    // time going backwards, NaN, lengths
    let e = RunData::new("r", vec![0.0, 1.0, 0.5], vec![0.0; 3], vec![0.0; 3]).unwrap_err();
    assert!(
        matches!(e, IdentifyError::TimeNotIncreasing { row: 2, .. }),
        "{e}"
    );
    let e = RunData::new("r", vec![0.0, 1.0], vec![0.0, f64::NAN], vec![0.0; 2]).unwrap_err();
    assert!(
        matches!(
            e,
            IdentifyError::NonFinite {
                column: "volts",
                row: 1,
                ..
            }
        ),
        "{e}"
    );
    let e = RunData::new("r", vec![0.0, 1.0], vec![0.0], vec![0.0; 2]).unwrap_err();
    assert!(matches!(e, IdentifyError::LengthMismatch { .. }), "{e}");
    // too short a run
    let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.002).collect();
    let short = RunData::new("short", t.clone(), vec![1.0; 50], vec![0.0; 50]).unwrap();
    let e = identify(&[short], &IdentifyOptions::default()).unwrap_err();
    assert!(matches!(e, IdentifyError::TooShort { .. }), "{e}");
    // no motion: the link at rest for 10 s
    let t: Vec<f64> = (0..5000).map(|i| i as f64 * 0.002).collect();
    let rest = RunData::new("rest", t, vec![0.1; 5000], vec![0.3; 5000]).unwrap();
    let e = identify(&[rest], &IdentifyOptions::default()).unwrap_err();
    assert!(
        matches!(e, IdentifyError::NoMotion { usable: 0, .. }),
        "{e}"
    );
    // the horizontal run alone never reverses the drive: no left deadzone
    let (runs, _) = synthetic_runs();
    let horizontal = synthetic_run(
        &AccelModel {
            a_g: 60.0,
            ..AccelModel::of_plant(&Scenario::default())
        },
        0.0,
        20.0,
        2e-3,
    );
    assert!(horizontal.volts.iter().all(|v| *v > 0.0));
    let e = identify(&[horizontal], &IdentifyOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            IdentifyError::NotIdentifiable {
                parameter: "d_l",
                ..
            }
        ),
        "{e}"
    );
    let refuses_half_width = |o: &IdentifyOptions| {
        let e = identify(&runs, o).unwrap_err();
        assert!(
            matches!(
                e,
                IdentifyError::BadOption {
                    option: "half_width_secs",
                    ..
                }
            ),
            "{e}"
        );
    };
    // bad options
    let o = IdentifyOptions {
        half_width_secs: -1.0,
        ..IdentifyOptions::default()
    };
    refuses_half_width(&o);
    assert!(matches!(
        identify(&[], &IdentifyOptions::default()),
        Err(IdentifyError::BadOption { .. })
    ));
    // windows narrower than 10 samples
    let o = IdentifyOptions {
        half_width_secs: 0.003,
        ..IdentifyOptions::default()
    };
    refuses_half_width(&o);
    // the public fields bypass RunData::new: identify checks them again
    let mut nan = runs[0].clone();
    nan.y[10] = f64::NAN;
    let e = identify(&[nan], &IdentifyOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            IdentifyError::NonFinite {
                column: "y",
                row: 10,
                ..
            }
        ),
        "{e}"
    );
}

/// A run read back from `bsmc run --csv`'s columns and from an MCAP log
/// gives the samples of the recording.
#[test]
fn reads_runs_from_csv_and_mcap() {
    let mut s = Scenario::load("paper-sim-vertical").unwrap();
    s.duration_secs = 1.0;
    let opts = RunOptions {
        t_end: None,
        record: true,
    };
    let path = scratch("run.mcap");
    let mut log = bsmc_log::Logger::create(&path, bsmc_log::LogOptions::new()).unwrap();
    let mut rec = bsmc_sim::Recording::with_capacity(500);
    bsmc_sim::run_logged(&s, Preset::Bsdfc, opts, &mut log, |x| rec.push(x)).unwrap();
    log.close().unwrap();
    let m = RunData::load(&path, &CsvColumns::default()).unwrap();
    assert_eq!(m.t.len(), 500);
    assert_eq!(m.y, rec.y);
    assert_eq!(m.volts, rec.voltage);
    assert!((m.t[499] - rec.t[499]).abs() < 1e-9);
    let mut csv = String::from("t,voltage,y\n");
    for i in 0..rec.t.len() {
        csv.push_str(&format!("{},{},{}\n", rec.t[i], rec.voltage[i], rec.y[i]));
    }
    let c = RunData::from_csv_text("run.csv", &csv, &CsvColumns::default()).unwrap();
    assert_eq!((c.t, c.volts, c.y), (rec.t, rec.voltage, rec.y));
    // not a log
    let bad = scratch("bad.mcap");
    std::fs::write(&bad, b"not mcap").unwrap();
    assert!(matches!(
        RunData::load(&bad, &CsvColumns::default()),
        Err(IdentifyError::Read { .. })
    ));
}

/// The excitation stays within its design: starts and ends at rest, the
/// amplitude bounded, and an impossible voltage limit is refused.
#[test]
fn excitation_is_sized_to_the_voltage_limit() {
    let base = Scenario::load("paper-sim").unwrap();
    let nominal = AccelModel::of_scenario(&base, true);
    let spec = ExciteSpec {
        q0_rad: 0.0,
        v_limit_volts: 12.0,
        ..ExciteSpec::default()
    };
    let ex = design_excitation(&spec, &nominal).unwrap();
    let n = ex.t.len();
    assert!(ex.y_d[0] == 0.0 && ex.y_d[n - 1].abs() < 1e-6 && ex.y_d_dot[n - 1].abs() < 1e-6);
    assert!(ex.y_d.iter().all(|y| y.abs() <= 0.2 * 1.01 + 0.1));
    // the nominal model's voltage along the reference stays below the limit
    let m = &nominal;
    for i in 0..n {
        let (q, v, a) = (ex.y_d[i], ex.y_d_dot[i], ex.y_d_ddot[i]);
        let need = a + m.a_g * q.cos() + m.a_c * v.signum() + m.a_v * v;
        let volts = need / m.b_u() + m.d_r.abs().max(m.d_l.abs());
        assert!(volts.abs() < 12.0, "t = {}: {volts} V", ex.t[i]);
    }
    let kinds: Vec<_> = ex.segments.iter().map(|s| s.kind).collect();
    for k in ["steps", "slow-ramps", "fast-ramps", "chirp"] {
        assert!(kinds.contains(&k), "{kinds:?}");
    }
    // 9 V cannot hold the horizontal link (gravity needs 9.8 V)
    let e = design_excitation(
        &ExciteSpec {
            v_limit_volts: 9.0,
            ..spec
        },
        &nominal,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            IdentifyError::BadOption {
                option: "v_limit",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("gravity needs"), "{e}");
}

/// The standard errors mean what they say: on model data with white noise
/// of 2e-4 rad on the angle (the same trajectories, 12 noise draws), the
/// spread of the estimates across draws matches the mean reported standard
/// error within a factor of 2 for the gain, the friction and the
/// breakpoints (measured: 0.61 to 0.96 with these 12 draws, 0.81 to 1.11
/// with 40).
#[test]
fn standard_errors_match_the_spread_under_measurement_noise() {
    let truth = synthetic_runs().1;
    let runs: Vec<RunData> = [1.0, std::f64::consts::FRAC_PI_2]
        .iter()
        .map(|&q0| synthetic_run(&truth, q0, 20.0, 1e-3))
        .collect();
    // a small deterministic generator (xorshift) and Box-Muller
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut gauss = move || {
        let (u1, u2) = (uniform().max(1e-300), uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    };
    let sigma = 2e-4; // rad
    let names = ["b_r", "a_c", "a_v", "d_r", "d_l"];
    let idx = |n: &str| bsmc_sim::PARAM_NAMES.iter().position(|p| *p == n).unwrap();
    let draws = 12;
    let mut est = vec![Vec::new(); names.len()];
    let mut se = vec![0.0; names.len()];
    for _ in 0..draws {
        let noisy: Vec<RunData> = runs
            .iter()
            .map(|r| {
                let y = r.y.iter().map(|y| y + sigma * gauss()).collect();
                RunData::new(r.name.clone(), r.t.clone(), r.volts.clone(), y).unwrap()
            })
            .collect();
        let fit = identify(&noisy, &IdentifyOptions::default()).unwrap();
        let p = fit.model.to_array();
        for (k, n) in names.iter().enumerate() {
            est[k].push(p[idx(n)]);
            se[k] += fit.std_errors[idx(n)] / draws as f64;
        }
    }
    for (k, n) in names.iter().enumerate() {
        let m = est[k].iter().sum::<f64>() / draws as f64;
        let sd = (est[k].iter().map(|x| (x - m).powi(2)).sum::<f64>() / (draws - 1) as f64).sqrt();
        eprintln!(
            "{n}: spread {sd:.3e}, mean reported std error {:.3e}, ratio {:.2}",
            se[k],
            sd / se[k]
        );
        assert!(
            sd / se[k] > 0.5 && sd / se[k] < 2.0,
            "{n}: spread {sd:e} vs std error {:e}",
            se[k]
        );
    }
}
