//! Fault injection: what the controller outputs,
//! which flag fires and how the loop recovers, for each kind of fault.
//! The behaviour asserted here is the documented behaviour (README,
//! "Reliability"). Scenario: the vertical link (`paper-sim-vertical`, where
//! the drive works around the deadzone) unless stated, preset BSDFC.

use bsmc_core::Preset;
use bsmc_sim::{run_with, Metrics, RunOptions, Sample, Scenario};

fn scenario(base: &str, extra: &str) -> Scenario {
    let text = match base {
        "vertical" => format!("q0_rad = 1.5707963267948966\n{extra}"),
        _ => extra.to_string(),
    };
    Scenario::from_toml(&text, "fault-test").unwrap()
}

fn simulate(s: &Scenario) -> (Metrics, Vec<Sample>) {
    let mut v = Vec::new();
    let m = run_with(s, Preset::Bsdfc, RunOptions::default(), |x| v.push(*x)).unwrap();
    (m, v)
}

/// RMS of the true error `q - y_d` over `[a, b)`.
fn rms(samples: &[Sample], a: f64, b: f64) -> f64 {
    let w: Vec<f64> = samples
        .iter()
        .filter(|x| x.t >= a && x.t < b)
        .map(|x| x.q - x.y_d)
        .collect();
    (w.iter().map(|e| e * e).sum::<f64>() / w.len() as f64).sqrt()
}

fn max_abs(samples: &[Sample], a: f64, b: f64) -> f64 {
    samples
        .iter()
        .filter(|x| x.t >= a && x.t < b)
        .map(|x| (x.q - x.y_d).abs())
        .fold(0.0, f64::max)
}

fn in_bounds(samples: &[Sample]) {
    for x in samples {
        assert!(x.voltage.is_finite() && x.voltage.abs() <= 24.0);
        assert!(x.theta2_norm <= 100.0 + 1e-9);
        assert!((0.5..=1.5).contains(&x.mr) && (0.5..=1.5).contains(&x.ml));
        assert!((0.0..=1.0).contains(&x.dmr) && (-1.0..=0.0).contains(&x.dml));
        assert!((0.05..=1.0).contains(&x.alpha));
    }
}

fn baseline(base: &str) -> Vec<Sample> {
    simulate(&scenario(base, "")).1
}

#[test]
fn encoder_dropout_holds_the_voltage_and_flags_every_sample() {
    let (m, v) = simulate(&scenario(
        "vertical",
        "[[faults]]\nkind = \"encoder-dropout\"\nstart_secs = 5.0\nend_secs = 5.2\n",
    ));
    let base = baseline("vertical");
    let before = v.iter().rfind(|x| x.t < 5.0).unwrap().voltage;
    let during: Vec<&Sample> = v
        .iter()
        .filter(|x| x.t >= 5.0 && x.t < 5.2 - 1e-9)
        .collect();
    assert_eq!(during.len(), 100);
    assert!(
        during.iter().all(|x| x.fault == 1.0 && x.voltage == before),
        "holds the last voltage"
    );
    assert!(
        v.iter().filter(|x| x.t >= 5.2).all(|x| x.fault == 0.0),
        "resumes at the first good sample"
    );
    assert_eq!(m.fault_steps, 100);
    assert!(!m.diverged);
    let (r, r0) = (rms(&v, 8.0, 20.0), rms(&base, 8.0, 20.0));
    eprintln!(
        "dropout: peak {:.3e} rad in [5, 6); rms [8, 20] {r:.3e} vs {r0:.3e}",
        max_abs(&v, 5.0, 6.0)
    );
    assert!(r < 1.5 * r0, "recovers: {r:e} vs {r0:e}");
    in_bounds(&v);
}

#[test]
fn encoder_spikes_are_rejected_by_the_innovation_gate() {
    let (m, v) = simulate(&scenario(
        "vertical",
        "[[faults]]\nkind = \"encoder-spike\"\nstart_secs = 5.0\nend_secs = 7.0\nvalue = 0.5\nperiod_secs = 0.1\n",
    ));
    let base = baseline("vertical");
    assert_eq!(m.fault_steps, 20, "one rejected sample per spike");
    assert_eq!(m.resync_steps, 0);
    let spikes: Vec<usize> = v
        .iter()
        .enumerate()
        .filter(|(_, x)| (x.y - x.q).abs() > 0.1)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(spikes.len(), 20);
    for i in spikes {
        assert_eq!(v[i].fault, 1.0);
        assert_eq!(
            v[i].voltage,
            v[i - 1].voltage,
            "a rejected sample holds the voltage"
        );
    }
    let (r, r0) = (rms(&v, 2.0, 20.0), rms(&base, 2.0, 20.0));
    eprintln!("spikes: rms [2, 20] {r:.3e} vs {r0:.3e}");
    assert!(r < 1.1 * r0, "spikes barely matter: {r:e} vs {r0:e}");
    in_bounds(&v);
}

#[test]
fn spikes_without_the_gate_disturb_the_loop() {
    // The same spikes with the gate off reach the estimator: the gate is what helps.
    let s = scenario(
        "vertical",
        "[controller]\ninnovation_limit_rad = 0.0\n[[faults]]\nkind = \"encoder-spike\"\nstart_secs = 5.0\nend_secs = 7.0\nvalue = 0.5\nperiod_secs = 0.1\n",
    );
    let (m, v) = simulate(&s);
    let gated = simulate(&scenario(
        "vertical",
        "[[faults]]\nkind = \"encoder-spike\"\nstart_secs = 5.0\nend_secs = 7.0\nvalue = 0.5\nperiod_secs = 0.1\n",
    ))
    .1;
    assert_eq!(m.fault_steps, 0);
    let (open, gate) = (max_abs(&v, 5.0, 8.0), max_abs(&gated, 5.0, 8.0));
    eprintln!("spikes, gate off: peak {open:.3e} rad vs gated {gate:.3e}");
    assert!(open > 5.0 * gate);
}

#[test]
fn stuck_encoder_is_not_flagged_and_short_outages_recover() {
    // A frozen reading is indistinguishable from a link at rest: no flag
    // fires. The controller, seeing the reference move away from a link that
    // seems still, pushes; with no feedback the true error grows roughly
    // with the cube of the outage (the FWNN integrates the apparent error).
    let stuck = |secs: f64| {
        simulate(&scenario(
            "vertical",
            &format!(
                "[[faults]]\nkind = \"encoder-stuck\"\nstart_secs = 5.0\nend_secs = {}\n",
                5.0 + secs
            ),
        ))
    };
    let base = baseline("vertical");
    let mut last_peak = 0.0;
    for secs in [0.05, 0.1, 0.2] {
        let (m, v) = stuck(secs);
        assert!(!m.diverged && m.fault_steps == 0, "{secs} s: no flag");
        let frozen = v.iter().find(|x| x.t >= 5.0).unwrap().y;
        assert!(v
            .iter()
            .filter(|x| x.t >= 5.0 && x.t < 5.0 + secs - 1e-9)
            .all(|x| x.y == frozen));
        let peak = max_abs(&v, 5.0, 7.0);
        let (r, r0) = (rms(&v, 8.0, 20.0), rms(&base, 8.0, 20.0));
        eprintln!("stuck {secs} s: peak {peak:.3e} rad; rms [8, 20] {r:.3e} vs {r0:.3e}");
        assert!(peak > last_peak, "grows with the outage");
        last_peak = peak;
        assert!(r < 2.0 * r0, "recovers: {r:e} vs {r0:e}");
        in_bounds(&v);
    }
    // Half a second is long: the link runs away; when the reading returns
    // the innovation gate rejects 25 samples and re-synchronises the
    // observer. With the MODEL.md section 8 defaults as amended (deadzone
    // laws gated, no law moving while the drive saturates) the loop recovers;
    // before the amendment this run diverged.
    let (m, v) = stuck(0.5);
    let peak = max_abs(&v, 5.0, 7.0);
    let (r, r0) = (rms(&v, 10.0, 20.0), rms(&base, 10.0, 20.0));
    eprintln!(
        "stuck 0.5 s: diverged {}, peak {peak:.3e} rad, {} rejected, {} resync, rms [10, 20] {r:.3e} vs {r0:.3e}",
        m.diverged, m.fault_steps, m.resync_steps
    );
    assert!(!m.diverged && m.fault_steps >= 25 && m.resync_steps >= 1);
    assert!(peak > last_peak);
    // 0.46 rad away, the unexcited estimates come back off (measured 3.7x
    // the fault-free RMS): bounded, as for the other faults below
    assert!(r < 10.0 * r0, "recovers: {r:e} vs {r0:e}");
    in_bounds(&v);
}

#[test]
fn actuator_limit_below_the_need_then_recovery() {
    // Vertical link: 0.25 V is below the 0.3 V deadzone, so for 1 s the
    // drive delivers no torque at all; the controller does not know.
    let (m, v) = simulate(&scenario(
        "vertical",
        "[[faults]]\nkind = \"actuator-limit\"\nstart_secs = 5.0\nend_secs = 6.0\nvalue = 0.25\n",
    ));
    let base = baseline("vertical");
    assert!(
        !m.diverged && m.fault_steps == 0,
        "no flag: the controller cannot see the drive's limit"
    );
    let (r, r0) = (rms(&v, 9.0, 20.0), rms(&base, 9.0, 20.0));
    let quiet = rms(&v, 6.5, 8.5);
    eprintln!(
        "actuator limit (vertical): peak {:.3e} rad; rms [6.5, 8.5] {quiet:.3e}, [9, 20] {r:.3e} vs fault-free {r0:.3e}",
        max_abs(&v, 5.0, 9.0)
    );
    // The missing torque looks like a deadzone and friction mismatch to the
    // adaptive laws: their estimates drift (inside their bounds) while the
    // fault lasts and, without excitation to correct them, stay off after
    // it: tracking converges right after the fault but is then several times
    // worse than fault-free for the rest of the run. Documented; the remedy
    // is to give the controller the drive's real limit (controller.v_max_volts),
    // so the saturation freeze of the deadzone laws applies, or to reset().
    assert!(quiet < 5.0 * r0, "converges after the fault: {quiet:e}");
    assert!(r < 10.0 * r0, "bounded degradation: {r:e} vs {r0:e}");
    in_bounds(&v);
    // Horizontal link: holding it takes ~10 V; a 9 V limit for 0.1 s lets it sag.
    let (m, v) = simulate(&scenario(
        "horizontal",
        "[[faults]]\nkind = \"actuator-limit\"\nstart_secs = 5.0\nend_secs = 5.1\nvalue = 9.0\n",
    ));
    let base = baseline("horizontal");
    assert!(!m.diverged);
    let (r, r0) = (rms(&v, 9.0, 20.0), rms(&base, 9.0, 20.0));
    eprintln!(
        "actuator limit (horizontal): peak {:.3e} rad; rms [9, 20] {r:.3e} vs {r0:.3e}",
        max_abs(&v, 5.0, 9.0)
    );
    // As on the vertical link: the sag and the swing back, once the gates
    // reopen, look like a friction and deadzone mismatch (alpha_hat drops
    // from 0.92 to ~0.3, mr_hat ends 4.5 % high), and nothing excites them
    // back: the loop converges but stays several times worse than fault-free.
    assert!(r < 10.0 * r0, "bounded degradation: {r:e} vs {r0:e}");
    in_bounds(&v);
}

#[test]
fn sudden_friction_increase_is_absorbed() {
    let (m, v) = simulate(&scenario(
        "vertical",
        "[[faults]]\nkind = \"friction-increase\"\nstart_secs = 10.0\nvalue = 3.0\n",
    ));
    let base = baseline("vertical");
    assert!(!m.diverged && m.fault_steps == 0);
    let peak = max_abs(&v, 10.0, 12.0);
    let (r, r0) = (rms(&v, 15.0, 20.0), rms(&base, 15.0, 20.0));
    eprintln!("friction x3: peak {peak:.3e} rad; rms [15, 20] {r:.3e} vs {r0:.3e}");
    // sigma estimates are bounded to [0.5, 2] x nominal, so a 3x increase is
    // only partly followed (the FWNN takes part of the rest)
    assert!(r < 5.0 * r0, "adapts: {r:e} vs {r0:e}");
    in_bounds(&v);
}

#[test]
fn fault_entries_are_validated() {
    for (text, key) in [
        ("[[faults]]\nkind = \"encoder-spike\"\nstart_secs = 1.0\nperiod_secs = 0.0\n", "faults[0]"),
        ("[[faults]]\nkind = \"actuator-limit\"\nstart_secs = 1.0\nvalue = -1.0\n", "faults[0]"),
        ("[[faults]]\nkind = \"friction-increase\"\nstart_secs = 2.0\nend_secs = 1.0\nvalue = 2.0\n", "faults[0]"),
        ("[[faults]]\nkind = \"encoder-melted\"\nstart_secs = 1.0\n", "faults.kind"),
    ] {
        let e = Scenario::from_toml(text, "x.toml").unwrap_err().to_string();
        assert!(e.contains(key), "{e}");
    }
}

/// The estimates at the end of a run.
fn estimates_at_end(v: &[Sample]) -> [f64; 6] {
    let x = v.last().unwrap();
    [x.mr, x.ml, x.dmr, x.dml, x.alpha, x.sigma0]
}

#[test]
fn a_drive_that_reports_what_it_applied_keeps_the_estimates_uncorrupted() {
    // The horizontal link through a drive that clips at 9 V for 0.1 s (the
    // controller's V_max is 24 V): unreported, the missing torque is learnt
    // as deadzone and friction error (the test above); reported through
    // `step_with` (`controller.report_applied`), the observer is corrected
    // to the applied voltage and the laws hold while the drive clips.
    let fault =
        "[[faults]]\nkind = \"actuator-limit\"\nstart_secs = 5.0\nend_secs = 5.1\nvalue = 9.0\n";
    let base = baseline("horizontal");
    let (_, blind) = simulate(&scenario("horizontal", fault));
    let (m, told) = simulate(&scenario(
        "horizontal",
        &format!("[controller]\nreport_applied = true\n{fault}"),
    ));
    assert!(!m.diverged);
    let clipped = told.iter().filter(|x| x.t >= 5.0 && x.t < 5.1).count();
    assert!(clipped > 0);
    let (e0, e_blind, e_told) = (
        estimates_at_end(&base),
        estimates_at_end(&blind),
        estimates_at_end(&told),
    );
    let names = ["mr", "ml", "dmr", "dml", "alpha", "sigma0"];
    let off = |e: &[f64; 6]| -> Vec<f64> {
        e.iter()
            .zip(e0.iter())
            .map(|(a, b)| (a - b).abs() / b.abs().max(1e-3))
            .collect()
    };
    let (d_blind, d_told) = (off(&e_blind), off(&e_told));
    for (i, n) in names.iter().enumerate() {
        eprintln!(
            "{n}: fault-free {:.4}, unreported {:.4} ({:.1} %), reported {:.4} ({:.2} %)",
            e0[i],
            e_blind[i],
            100.0 * d_blind[i],
            e_told[i],
            100.0 * d_told[i]
        );
    }
    let (r0, r_blind, r_told) = (
        rms(&base, 9.0, 20.0),
        rms(&blind, 9.0, 20.0),
        rms(&told, 9.0, 20.0),
    );
    eprintln!("rms [9, 20]: fault-free {r0:.3e}, unreported {r_blind:.3e}, reported {r_told:.3e}");
    // While the drive clips, the reported run's laws hold: from the step
    // after the first clipped period (when the report first differs) to the
    // end of the fault, no estimate changes by a bit; the unreported run's
    // drift (alpha_hat 0.92 -> 0.88 within the fault).
    let during = |v: &[Sample]| -> Vec<[f64; 6]> {
        v.iter()
            .filter(|x| x.t > 5.001 && x.t < 5.1 - 1e-9)
            .map(|x| [x.mr, x.ml, x.dmr, x.dml, x.alpha, x.sigma0])
            .collect()
    };
    let held = during(&told);
    assert!(
        held.len() > 40 && held.iter().all(|e| *e == held[0]),
        "held"
    );
    let drifted = during(&blind);
    assert!(
        drifted.iter().any(|e| *e != drifted[0]),
        "unreported drifts"
    );
    // At the end: the deadzone and sigma0 estimates within 1 % of the
    // fault-free run's, against 4-14 % off unreported; each estimate that
    // moved at all is at least twice as close reported. alpha_hat still
    // comes down (0.92 -> 0.67, against 0.30 unreported): it adapts during
    // the 33 mrad sag's recovery after the fault, a real transient that the
    // report does not remove (the same sag from a push would do the same).
    for i in [0, 2, 5] {
        assert!(d_told[i] < 0.01, "{}: {:.3} %", names[i], 100.0 * d_told[i]);
        assert!(
            d_blind[i] > 0.03,
            "{}: unreported {:.3} %",
            names[i],
            100.0 * d_blind[i]
        );
    }
    for i in [0, 2, 4, 5] {
        assert!(2.0 * d_told[i] < d_blind[i], "{}", names[i]);
    }
    // and it tracks better afterwards (measured 2.7x the fault-free RMS
    // against 8x unreported)
    assert!(r_told < 0.5 * r_blind, "{r_told:e} vs {r_blind:e}");
    in_bounds(&told);
}
