//! The step checks its own period when told the sample's time
//! (`StepInput::timestamp_secs`): a controller stepped at 4x its period is
//! flagged (`Faults::timing`) from the second step on, one stepped at its
//! period with 10 % jitter never is, and the check changes nothing else.

use bsmc_core::{BacksteppingSmc, ControllerConfig, Preset, StepInput, PERIOD_TOLERANCE};

#[path = "common/sine.rs"]
mod sine;
use sine::{reference, y};

fn controller() -> BacksteppingSmc<f64, 7> {
    BacksteppingSmc::new(ControllerConfig::paper_simulation(Preset::Bsdfc)).expect("config")
}

const DT: f64 = 0.002;

/// Uniform in [-1, 1], deterministic (a 64-bit LCG).
fn jitter(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    (*state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

#[test]
fn four_times_the_period_is_flagged_from_the_second_step() {
    let mut ctl = controller();
    for k in 0..500 {
        let t = 4.0 * DT * k as f64;
        let out = ctl.step_with(y(k), reference(k), StepInput::at(t));
        assert_eq!(out.faults.timing, k > 0, "step {k}");
        assert!(out.faults.any() || k == 0);
    }
    // half the period (a loop that runs twice per tick) too
    let mut ctl = controller();
    for k in 0..100 {
        let out = ctl.step_with(y(k), reference(k), StepInput::at(0.5 * DT * k as f64));
        assert_eq!(out.faults.timing, k > 0, "step {k}");
    }
}

#[test]
fn ten_percent_jitter_is_not_flagged_and_the_law_is_unchanged() {
    let (mut timed, mut plain) = (controller(), controller());
    let mut rng = 7u64;
    let mut worst: f64 = 0.0;
    let mut t = 100.0; // any clock origin
    for k in 0..20_000 {
        let period = DT * (1.0 + 0.1 * jitter(&mut rng));
        t += period;
        worst = worst.max((period - DT).abs() / DT);
        let a = timed.step_with(y(k), reference(k), StepInput::at(t));
        let b = plain.step(y(k), reference(k));
        assert!(!a.faults.timing, "step {k}: period {period}");
        assert_eq!(a, b, "step {k}: a timestamp changes nothing but the flag");
    }
    assert!(worst > 0.09 && worst <= 0.1, "the jitter reached {worst}");
    const { assert!(PERIOD_TOLERANCE > 0.1) };
}

#[test]
fn one_missed_sample_a_clock_that_stops_and_a_bad_time_are_flagged_once() {
    let mut ctl = controller();
    let mut flags = Vec::new();
    let times = [
        0.0,
        DT,
        2.0 * DT,
        4.0 * DT,
        5.0 * DT,
        5.0 * DT,
        6.0 * DT,
        f64::NAN,
        7.0 * DT,
    ];
    for (k, t) in times.into_iter().enumerate() {
        flags.push(
            ctl.step_with(y(k), reference(k), StepInput::at(t))
                .faults
                .timing,
        );
    }
    // the missed sample (2T), the stopped clock (0), the NaN time; after the
    // NaN the last good time (6T) is the base: 7T - 6T = T passes
    assert_eq!(
        flags,
        [false, false, false, true, false, true, false, true, false]
    );
    // steps without a time are not checked and do not move the base
    let out = ctl.step(y(9), reference(9));
    assert!(!out.faults.timing);
    let out = ctl.step_with(y(10), reference(10), StepInput::at(8.0 * DT));
    assert!(!out.faults.timing);
    // reset forgets the last time
    ctl.reset();
    let out = ctl.step_with(y(0), reference(0), StepInput::at(1000.0));
    assert!(!out.faults.timing);
}

#[test]
fn the_flag_comes_with_any_other_input_and_in_f32() {
    let mut ctl = controller();
    let _ = ctl.step_with(
        y(0),
        reference(0),
        StepInput::applied(0.0).with_timestamp(0.0),
    );
    let out = ctl.step_with(
        y(1),
        reference(1),
        StepInput::applied(0.5).with_timestamp(3.0 * DT),
    );
    assert!(out.faults.timing && out.faults.drive_mismatch);
    // a rejected step (NaN measurement) still reports its timing
    let out = ctl.step_with(f64::NAN, reference(2), StepInput::at(6.0 * DT));
    assert!(out.faults.non_finite_input && out.faults.timing);

    let mut c32 = BacksteppingSmc::<f32, 7>::new(ControllerConfig::paper_simulation(Preset::Bsdfc))
        .expect("config");
    let r = sine::reference_f32(0);
    // the clock is f64 whatever the scalar: after a day of uptime (where an
    // f32 time resolves 7.8 ms) a 2 ms period is still resolved
    let day = 86_400.0;
    assert!(!c32.step_with(0.0, r, StepInput::at(day)).faults.timing);
    assert!(
        !c32.step_with(0.0, r, StepInput::at(day + 0.0021))
            .faults
            .timing
    );
    assert!(
        c32.step_with(0.0, r, StepInput::at(day + 0.0021 + 0.008))
            .faults
            .timing
    );
    for k in 1..=1000 {
        let t = day + 0.0101 + 0.002 * f64::from(k);
        assert!(
            !c32.step_with(0.0, r, StepInput::at(t)).faults.timing,
            "step {k}"
        );
    }
}

#[test]
fn a_warm_start_restore_or_import_starts_the_check_afresh() {
    let mut ctl = controller();
    for k in 0..10 {
        let _ = ctl.step_with(y(k), reference(k), StepInput::at(DT * k as f64));
    }
    // the controller was off for an hour
    let learned = *ctl.as_strict().state();
    ctl.warm_start(&learned).expect("warm start");
    assert!(
        !ctl.step_with(y(0), reference(0), StepInput::at(3600.0))
            .faults
            .timing
    );
    assert!(
        !ctl.step_with(y(1), reference(1), StepInput::at(3600.0 + DT))
            .faults
            .timing
    );
    let snap = ctl.snapshot();
    ctl.restore(&snap).expect("restore");
    assert!(
        !ctl.step_with(y(2), reference(2), StepInput::at(7200.0))
            .faults
            .timing
    );
}
