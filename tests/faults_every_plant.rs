//! Faults, the applied-voltage report and the sensor model on all three
//! plants, through the CLI (issue 30, acceptance 2): `paper-sim` (the link,
//! n = 2), `motor-link` (n = 3) and `flexible-joint` (n = 4), BSDFC, 4 s,
//! each fault from 2.5 s (the metrics window starts at 2 s):
//! - `encoder-dropout` for 0.2 s: every sample of it rejected (0.2 s of
//!   periods, however fast the plant's loop), the loop keeps tracking after;
//! - `encoder-spike` of 0.5 rad every 0.25 s: each spike rejected by the
//!   innovation gate;
//! - `encoder-stuck` for 0.1 s, `actuator-limit` of 9 V for 0.1 s (the link needs ~10 V against gravity) and
//!   `friction-increase` x3: each run differs from the fault-free one,
//!   stays finite and does not diverge;
//! - `controller.report_applied = true` under the actuator limit: the
//!   controller told what the drive applied tracks differently (its
//!   observer is corrected to it);
//! - a 16-bit encoder with 20 urad of noise and a sample of latency
//!   (`[sensor]`): runs on every plant, its chatter above the ideal
//!   sensor's;
//! - the baselines' loop (PID, LADRC) takes the same faults and the report.

#[path = "common/cli.rs"]
mod cli;

use serde_json::Value;

fn run(scenario: &str, sets: &[&str]) -> Value {
    let mut args = vec![
        "run", "-s", scenario, "-p", "bsdfc", "--t-end", "4", "--json",
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    let out = cli::bsmc(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{scenario} {sets:?}: {err}");
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{scenario}: {e}"))
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

const PLANTS: [(&str, f64); 3] = [
    ("paper-sim", 2e-3),
    ("motor-link", 2e-4),
    ("flexible-joint", 5e-4),
];

#[test]
fn every_fault_kind_runs_on_every_plant() {
    for (scenario, dt) in PLANTS {
        let clean = run(scenario, &[]);
        assert_eq!(clean["fault_steps"], 0, "{scenario}");
        let dropout = run(
            scenario,
            &[r#"faults=[{kind = "encoder-dropout", start_secs = 2.5, end_secs = 2.7}]"#],
        );
        let expected = (0.2 / dt).round();
        let got = f(&dropout, "fault_steps");
        assert!(
            (got - expected).abs() <= 1.0,
            "{scenario}: {got} rejected samples for a 0.2 s dropout at {dt} s"
        );
        assert_eq!(dropout["diverged"], false, "{scenario}");
        let spikes = run(
            scenario,
            &[
                r#"faults=[{kind = "encoder-spike", start_secs = 2.5, value = 0.5, period_secs = 0.25}]"#,
            ],
        );
        assert!(
            f(&spikes, "fault_steps") >= 6.0,
            "{scenario}: six spikes, {} rejected",
            spikes["fault_steps"]
        );
        for fault in [
            r#"faults=[{kind = "encoder-stuck", start_secs = 2.5, end_secs = 2.6}]"#,
            r#"faults=[{kind = "actuator-limit", start_secs = 2.5, end_secs = 2.6, value = 9.0}]"#,
            r#"faults=[{kind = "friction-increase", start_secs = 2.5, value = 3.0}]"#,
        ] {
            let m = run(scenario, &[fault]);
            assert_eq!(m["diverged"], false, "{scenario} {fault}");
            let (e, e0) = (f(&m, "max_error_rad"), f(&clean, "max_error_rad"));
            assert!(e.is_finite() && e != e0, "{scenario} {fault}: {e} vs {e0}");
        }
    }
}

#[test]
fn the_applied_voltage_report_runs_on_every_plant() {
    let limit =
        r#"faults=[{kind = "actuator-limit", start_secs = 2.5, end_secs = 2.6, value = 9.0}]"#;
    for (scenario, _) in PLANTS {
        let unreported = run(scenario, &[limit]);
        let reported = run(scenario, &[limit, "controller.report_applied=true"]);
        let (a, b) = (
            f(&reported, "rms_error_rad"),
            f(&unreported, "rms_error_rad"),
        );
        assert!(a.is_finite() && a != b, "{scenario}: {a} vs {b}");
        assert_eq!(reported["diverged"], false, "{scenario}");
    }
}

#[test]
fn the_sensor_model_runs_on_every_plant() {
    for (scenario, _) in PLANTS {
        let ideal = run(
            scenario,
            &["sensor.resolution_rad=0", "plant.encoder_resolution_rad=0"],
        );
        let real = run(
            scenario,
            &[
                "sensor.resolution_rad=9.587379924285257e-5",
                "sensor.noise_rad=2e-5",
                "sensor.latency_samples=1",
            ],
        );
        let (c, c0) = (
            f(&real, "voltage_chatter_volts"),
            f(&ideal, "voltage_chatter_volts"),
        );
        assert!(
            c > c0,
            "{scenario}: chatter {c} with the 16-bit encoder, {c0} ideal"
        );
        assert_eq!(real["diverged"], false, "{scenario}");
    }
}

/// The baselines' loop injects the same faults and takes the report: a
/// dropout rejects each of its samples for PID and LADRC on every plant.
#[test]
fn the_baselines_take_the_faults_too() {
    for (scenario, dt) in PLANTS {
        for law in ["pid", "ladrc"] {
            let out = cli::bsmc(&[
                "run",
                "-s",
                scenario,
                "-p",
                law,
                "--t-end",
                "4",
                "--json",
                "--set",
                r#"faults=[{kind = "encoder-dropout", start_secs = 2.5, end_secs = 2.7}]"#,
                "--set",
                "controller.report_applied=true",
            ]);
            assert!(
                out.status.success(),
                "{scenario} {law}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let m: Value = serde_json::from_slice(&out.stdout).unwrap();
            let expected = (0.2 / dt).round();
            let got = f(&m, "fault_steps");
            assert!(
                (got - expected).abs() <= 1.0,
                "{scenario} {law}: {got} of {expected}"
            );
            assert_eq!(m["diverged"], false, "{scenario} {law}");
        }
    }
}
