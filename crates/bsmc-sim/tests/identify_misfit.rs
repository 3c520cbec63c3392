//! Identification on a plant whose friction it does not model (issue 33,
//! acceptance 4). The test plant is the paper's link in acceleration units
//! with a *soft* Coulomb friction, `a_c tanh(q'/v0)` (what MuJoCo's
//! `frictionloss` and many smooth simulators use), where `identify`
//! assumes `a_c sgn(q')`. It is driven through `bsmc excite`'s trajectories
//! at both operating points by an ideal tracking loop (the true model
//! inverted, PD on the true state, a zero-order hold of 2 ms, RK4). On the
//! simulator's own plant the model fits; on this one the fit must say that
//! it does not, and its stated uncertainty must cover the true constants.

use bsmc_sim::{
    design_excitation, identify, AccelModel, ExciteSpec, Fit, IdentifyOptions, RunData, Scenario,
};

const DT: f64 = 0.002;

/// The test plant's acceleration: the identified model's structure but
/// with the Coulomb term smoothed over `v0` (rad/s).
fn accel(m: &AccelModel, v0: f64, q: f64, v: f64, volts: f64) -> f64 {
    let drive = m.b_r * (volts - m.d_r).max(0.0) + m.b_l * (volts - m.d_l).min(0.0);
    drive - m.a_g * q.cos() - m.a_c * (v / v0).tanh() - m.a_v * v
}

/// The voltage that gives acceleration `a` at `(q, v)` on the test plant
/// (the deadzone inverted), clipped to +-12 V.
fn inverse(m: &AccelModel, v0: f64, q: f64, v: f64, a: f64) -> f64 {
    let need = a + m.a_g * q.cos() + m.a_c * (v / v0).tanh() + m.a_v * v;
    let volts = if need >= 0.0 {
        m.d_r + need / m.b_r
    } else {
        m.d_l + need / m.b_l
    };
    volts.clamp(-12.0, 12.0)
}

/// One excitation run of the test plant at `q0`.
fn soft_run(truth: &AccelModel, v0: f64, q0: f64) -> RunData {
    let base = Scenario::load("paper-sim").expect("shipped");
    let spec = ExciteSpec {
        q0_rad: q0,
        v_limit_volts: 12.0,
        ..ExciteSpec::default()
    };
    let ex = design_excitation(&spec, &AccelModel::of_scenario(&base, true)).expect("design");
    let at = |t: f64| -> (f64, f64, f64) {
        // the excitation's samples are DT apart from 0
        let k = ((t / DT).round() as usize).min(ex.t.len() - 1);
        (q0 + ex.y_d[k], ex.y_d_dot[k], ex.y_d_ddot[k])
    };
    let (mut q, mut v) = (q0, 0.0);
    let steps = ex.t.len();
    let (mut ts, mut vs, mut ys) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..steps {
        let t = k as f64 * DT;
        let (yd, vd, ad) = at(t);
        let a = ad + 900.0 * (yd - q) + 60.0 * (vd - v);
        let volts = inverse(truth, v0, q, v, a);
        ts.push(t);
        vs.push(volts);
        ys.push(q);
        // RK4 over the period, 20 sub-steps, the voltage held
        let h = DT / 20.0;
        for _ in 0..20 {
            let f = |q: f64, v: f64| (v, accel(truth, v0, q, v, volts));
            let (k1q, k1v) = f(q, v);
            let (k2q, k2v) = f(q + 0.5 * h * k1q, v + 0.5 * h * k1v);
            let (k3q, k3v) = f(q + 0.5 * h * k2q, v + 0.5 * h * k2v);
            let (k4q, k4v) = f(q + h * k3q, v + h * k3v);
            q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
    }
    RunData::new(format!("soft q0={q0}"), ts, vs, ys).expect("run")
}

fn fit_of(v0: f64) -> (Fit, AccelModel) {
    fit_with(v0, &IdentifyOptions::default())
}

fn fit_with(v0: f64, options: &IdentifyOptions) -> (Fit, AccelModel) {
    let truth = AccelModel::of_plant(&Scenario::load("paper-sim").expect("shipped"));
    let runs = [
        soft_run(&truth, v0, std::f64::consts::FRAC_PI_2),
        soft_run(&truth, v0, 0.0),
    ];
    (identify(&runs, options).expect("fit"), truth)
}

fn print(label: &str, fit: &Fit, truth: &AccelModel) {
    let t = truth.to_array();
    eprintln!("{label}: check {:?}", fit.model_check);
    for (i, e) in fit.estimates().iter().enumerate() {
        eprintln!(
            "  {:<4} {:>10.5} +- {:>8.5} (as if white {:>8.5})  truth {:>10.5}  {:+.2} std err",
            e.name,
            e.value,
            e.std_error,
            fit.white_noise_std_errors[i],
            t[i],
            (e.value - t[i]) / e.std_error
        );
    }
}

#[test]
fn a_friction_law_the_model_lacks_is_reported_and_its_errors_cover_the_truth() {
    // smoothed over 0.02 and 0.05 rad/s (the excitation's slow ramps run at
    // 0.04 rad/s): the white-noise errors are 20-230x too small
    for v0 in [0.02, 0.05] {
        let (fit, truth) = fit_of(v0);
        print(&format!("soft friction, v0 = {v0} rad/s"), &fit, &truth);
        let check = fit.model_check.as_ref().expect("checked");
        assert!(!check.fits, "{check:?}");
        let t = truth.to_array();
        let mut outside_white = 0;
        for (i, e) in fit.estimates().iter().enumerate() {
            assert!(
                (e.value - t[i]).abs() <= 2.0 * e.std_error,
                "v0 {v0}: {}: {} +- {} does not cover {} (2 std err)",
                e.name,
                e.value,
                e.std_error,
                t[i]
            );
            outside_white +=
                usize::from((e.value - t[i]).abs() > 2.0 * fit.white_noise_std_errors[i]);
        }
        // the white-noise errors alone would not have covered the truth
        assert!(outside_white >= 3, "v0 {v0}: {outside_white}");
        // the report and the TOML say so
        let text = fit.render_report(1.0);
        assert!(text.contains("does not fit"), "{text}");
        let base = Scenario::load("paper-sim").expect("shipped");
        let toml = fit.to_scenario_toml(Some(&base), 0.05).expect("toml");
        assert!(toml.contains("# WARNING: the model does not fit"), "{toml}");
    }
}

#[test]
fn with_a_sharp_friction_the_same_loop_fits() {
    // v0 -> 0: tanh(v / v0) is sgn(v) away from rest: the model's structure
    let (fit, truth) = fit_of(1e-6);
    print("sharp friction", &fit, &truth);
    let check = fit.model_check.as_ref().expect("checked");
    assert!(check.fits, "{check:?}");
    // the standard errors are the white-noise ones
    assert_eq!(fit.std_errors, fit.white_noise_std_errors);
    assert!(fit.render_report(1.0).contains("model  fits"));
}

/// A minimum speed above the friction's soft band fits only the sliding
/// regime, where `tanh(q'/v0)` is `sgn(q')`: the model fits again and the
/// constants come out (`--min-speed`, `min_speed=`; IDENTIFY.md section 8).
#[test]
fn a_minimum_speed_above_the_soft_band_fits_the_sliding_regime() {
    for v0 in [0.02, 0.05] {
        let options = IdentifyOptions {
            stick_velocity_rad_s: 0.3,
            ..IdentifyOptions::default()
        };
        let (all, _) = fit_of(v0);
        let (fit, truth) = fit_with(v0, &options);
        print(
            &format!("soft friction, v0 = {v0} rad/s, min speed 0.3 rad/s"),
            &fit,
            &truth,
        );
        eprintln!(
            "windows {} of the default {}",
            fit.windows_used, all.windows_used
        );
        assert!(
            fit.windows_used < all.windows_used / 4,
            "the slow windows are out"
        );
        let check = fit.model_check.as_ref().expect("checked");
        assert!(check.fits, "v0 {v0}: {check:?}");
        let t = truth.to_array();
        let a_c_all = (all.model.a_c / truth.a_c - 1.0).abs();
        for (i, e) in fit.estimates().iter().enumerate() {
            let off = if i >= 5 {
                (e.value - t[i]).abs() // breakpoints (V)
            } else {
                (e.value / t[i] - 1.0).abs()
            };
            assert!(off < 1e-3, "v0 {v0}: {} = {} vs {}", e.name, e.value, t[i]);
        }
        let a_c = (fit.model.a_c / truth.a_c - 1.0).abs();
        eprintln!(
            "a_c off by {:.4} % (default min speed: {:.2} %)",
            100.0 * a_c,
            100.0 * a_c_all
        );
        assert!(a_c < a_c_all / 10.0);
    }
}
