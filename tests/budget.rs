//! Run budgets through the real binary: a scenario whose steps or sub-steps
//! exceed the limits fails validation with one line naming the keys and the
//! limit, at once (the old code validated it and then ran, recording, for
//! hours).

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs the binary, killing it after `limit` (a budget error is immediate).
fn bsmc_within(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bsmc"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("bsmc {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn one_line_error(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected:\n{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} missing from {err:?}");
    }
}

#[test]
fn too_many_control_steps_is_a_one_line_error() {
    for cmd in ["run", "compare"] {
        let out = bsmc_within(
            &[
                cmd,
                "--scenario",
                "paper-sim",
                "--set",
                "controller.dt_secs=1e-7",
                "--set",
                "plant.substep_secs=1e-8",
            ],
            Duration::from_secs(10),
        );
        one_line_error(
            &out,
            &[
                "controller.dt_secs",
                "duration_secs",
                "200000000 control steps",
                "10000000",
            ],
        );
    }
}

#[test]
fn too_many_plant_substeps_is_a_one_line_error() {
    // 1.8e6 control steps of 10,000 sub-steps each
    let out = bsmc_within(
        &[
            "run",
            "--scenario",
            "paper-sim",
            "--t-end",
            "3600",
            "--set",
            "plant.substep_secs=2e-7",
        ],
        Duration::from_secs(10),
    );
    one_line_error(
        &out,
        &[
            "plant.substep_secs",
            "t_end",
            "plant sub-steps",
            "400000000",
        ],
    );
}

#[test]
fn too_long_a_recording_is_refused_before_it_runs() {
    // 8e6 steps are allowed unrecorded; `--csv` records them: 2.1 GiB > 2 GiB
    let csv = std::env::temp_dir().join(format!("bsmc-budget-{}.csv", std::process::id()));
    let out = bsmc_within(
        &[
            "run",
            "--scenario",
            "paper-sim",
            "--t-end",
            "800",
            "--set",
            "controller.dt_secs=1e-4",
            "--set",
            "plant.substep_secs=1e-4",
            "--csv",
            csv.to_str().unwrap(),
        ],
        Duration::from_secs(10),
    );
    one_line_error(&out, &["controller.dt_secs", "columns", "GiB"]);
    assert!(!csv.exists());
}

/// An order-`n` run recorded for `--csv` whose memory is refused (the
/// address space capped) exits 1 naming the allocation, before it runs
/// (#32 class 8): its own columns are reserved with the shared ones. On
/// bf61382 only the shared columns were reserved, and the order-`n` ones
/// growing mid-run aborted the process (SIGABRT). 2e6 steps: 560 MB shared,
/// 112 MB order-`n`; the cap (660 MB of address space) fits the first only.
#[cfg(target_os = "linux")]
#[test]
fn an_order_n_recording_refused_memory_is_an_error_not_an_abort() {
    let csv = std::env::temp_dir().join(format!("bsmc-budget-{}.csv", std::process::id()));
    let cmd = format!(
        "ulimit -v 660000; exec '{}' run -s flexible-joint --t-end 1000 --csv '{}'",
        env!("CARGO_BIN_EXE_bsmc"),
        csv.display()
    );
    let start = Instant::now();
    let o = Command::new("bash").args(["-c", &cmd]).output().unwrap();
    one_line_error(&o, &["cannot allocate", "control steps"]);
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "refused before it ran"
    );
    assert!(!csv.exists());
}
