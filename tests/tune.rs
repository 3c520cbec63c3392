//! `bsmc tune` (issue 31): the tuned gains beat the shipped ones on the
//! user's joint and the two higher-order plants, stable by the analysis,
//! the file re-runs to the number it reports, and the same seed gives the
//! same bytes on 1 and 2 threads.

#[path = "common/cli.rs"]
mod cli;
#[path = "common/process.rs"]
mod process;
use cli::bsmc;

use std::path::Path;

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn tune(scenario: &str, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "tune",
        "-s",
        scenario,
        "-p",
        "bsdfc",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    json(&bsmc(&args))
}

/// Tunes `scenario` with `evaluations`, then checks the tuned file: RMS
/// error below the shipped gains', stable by `bsmc analyze`, and `bsmc run`
/// of it gives the RMS error the tuner reported.
fn tuned_beats_shipped(scenario: &str, evaluations: &str) {
    let dir = tempfile_dir(scenario);
    let out = dir.join("tuned.toml");
    let s = tune(scenario, &out, &["--evaluations", evaluations]);
    let shipped = s["shipped"]["rms_error_rad"].as_f64().unwrap();
    let tuned = s["tuned"]["rms_error_rad"].as_f64().unwrap();
    assert!(s["best_index"].as_u64().unwrap() > 0, "{s}");
    assert!(
        tuned < shipped,
        "{scenario}: tuned {tuned} !< shipped {shipped}"
    );
    let path = out.to_str().unwrap();
    let a = json(&bsmc(&["analyze", "-s", path, "-p", "bsdfc", "--json"]));
    assert_eq!(a["verdict"], "stable", "{a}");
    assert!(a["spectral_radius"].as_f64().unwrap() <= 0.999);
    let r = json(&bsmc(&["run", "-s", path, "-p", "bsdfc", "--json"]));
    assert_eq!(r["rms_error_rad"].as_f64().unwrap(), tuned);
    assert_eq!(r["lost_tracking"], false);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn tempfile_dir(tag: &str) -> std::path::PathBuf {
    let tag: String = tag
        .chars()
        .map(|c| if c.is_alphanumeric() { c } else { '_' })
        .collect();
    let d = std::env::temp_dir().join(format!("bsmc-tune-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn tuning_my_joint_beats_its_derived_gains() {
    tuned_beats_shipped(
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/my-joint.toml"),
        "300",
    );
}

#[test]
fn tuning_the_motor_link_beats_its_shipped_gains() {
    // 40 evaluations (four generations): the README's transcript runs 300
    tuned_beats_shipped("motor-link", "40");
}

#[test]
fn tuning_the_flexible_joint_beats_its_shipped_gains() {
    tuned_beats_shipped("flexible-joint", "40");
}

#[test]
fn the_same_seed_gives_the_same_file_on_one_and_two_threads() {
    let dir = tempfile_dir("threads");
    let (one, two) = (dir.join("one.toml"), dir.join("two.toml"));
    let a = tune("paper-sim", &one, &["--threads", "1", "--seed", "3"]);
    let b = tune("paper-sim", &two, &["--threads", "2", "--seed", "3"]);
    assert_eq!(a, b);
    assert_eq!(std::fs::read(&one).unwrap(), std::fs::read(&two).unwrap());
    let c = tune("paper-sim", &dir.join("other.toml"), &["--seed", "4"]);
    assert_ne!(a["keys"], c["keys"], "another seed, another search");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_tune_inputs_are_refused_with_the_key() {
    let dir = tempfile_dir("bad");
    let out = dir.join("x.toml");
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["--param", "gains.nope=1:2"], "gains.nope"),
        (vec!["--param", "gains.c1=9:2"], "lo < hi"),
        (
            vec!["--param", "controller.boundary_layer=1e-3:1"],
            "rule word",
        ),
        (vec!["--objective", "fast"], "unknown objective"),
        (vec!["--evaluations", "1"], "at least 2"),
    ] {
        let mut a = vec!["tune", "-s", "paper-sim", "--out", o];
        a.extend_from_slice(&args);
        let r = bsmc(&a);
        assert!(!r.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "nothing written on an error");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ctrl_c_writes_the_best_so_far_and_exits_130() {
    use std::process::{Command, Stdio};
    use std::time::Duration;
    let dir = tempfile_dir("sigint");
    let out = dir.join("tuned.toml");
    // motor-link: about 90 ms per evaluation, 300 of them take tens of seconds
    let child = Command::new(env!("CARGO_BIN_EXE_bsmc"))
        .args(["tune", "-s", "motor-link", "--json", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    process::signal(&child, "-INT");
    let o = process::wait_for(child, Duration::from_secs(60));
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("the best so far is in"), "{err}");
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["interrupted"], true);
    let n = s["evaluations"].as_u64().unwrap();
    assert!((1..300).contains(&n), "{n}");
    let toml = std::fs::read_to_string(&out).unwrap();
    assert!(
        toml.lines().next().unwrap().contains("interrupted"),
        "{toml}"
    );
    // the file is a scenario the other commands take
    let a = json(&bsmc(&["analyze", "-s", out.to_str().unwrap(), "--json"]));
    assert_eq!(a["verdict"], "stable");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_baselines_run_compare_and_tune_beside_the_presets() {
    let c = json(&bsmc(&[
        "compare",
        "-s",
        "paper-sim",
        "--presets",
        "pid,ladrc,bsdfc",
        "--t-end",
        "6",
        "--json",
    ]));
    let names: Vec<&str> = c["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["preset"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["pid", "ladrc", "bsdfc"]);
    let r = json(&bsmc(&[
        "run",
        "-s",
        "paper-sim",
        "-p",
        "ladrc",
        "--t-end",
        "6",
        "--json",
    ]));
    assert_eq!(r, c["results"][1]);
    // tuned, each beats its default gains, stable by the analysis of its
    // linear loop (`analyze -p pid|ladrc`)
    let dir = tempfile_dir("baselines");
    for (law, scenario) in [("pid", "paper-sim"), ("ladrc", "motor-link")] {
        let out = dir.join(format!("{law}.toml"));
        let s = json(&bsmc(&[
            "tune",
            "-s",
            scenario,
            "-p",
            law,
            "--evaluations",
            "40",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]));
        assert!(s["best_index"].as_u64().unwrap() > 0, "{s}");
        let radius = s["tuned"]["radius"].as_f64().unwrap();
        assert!(radius < 0.999, "{s}");
        let a = json(&bsmc(&[
            "analyze",
            "-s",
            out.to_str().unwrap(),
            "-p",
            law,
            "--json",
        ]));
        assert_eq!(a["spectral_radius"].as_f64().unwrap(), radius);
        let tuned = s["tuned"]["rms_error_rad"].as_f64().unwrap();
        // the default LADRC loses tracking on the motor-link: no number to beat
        if let Some(shipped) = s["shipped"]["rms_error_rad"].as_f64() {
            assert!(tuned < shipped, "{law}: {tuned} !< {shipped}");
        }
        let r = json(&bsmc(&[
            "run",
            "-s",
            out.to_str().unwrap(),
            "-p",
            law,
            "--json",
        ]));
        assert_eq!(r["rms_error_rad"].as_f64().unwrap(), tuned);
        assert_eq!(r["lost_tracking"], false);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The MCAP log of a baseline's run: one message per step per channel, its
/// own configuration in `bsmc.config`, the printed metrics in `bsmc.summary`,
/// and the voltages of its `--csv`.
#[test]
fn a_baseline_run_logs_to_mcap_with_its_own_configuration() {
    let dir = tempfile_dir("baseline-logs");
    for (law, scenario, order) in [("pid", "paper-sim", 2), ("ladrc", "flexible-joint", 4)] {
        let log = dir.join(format!("{law}.mcap"));
        let csv = dir.join(format!("{law}.csv"));
        let metrics = json(&bsmc(&[
            "run",
            "-s",
            scenario,
            "-p",
            law,
            "--t-end",
            "0.5",
            "--json",
            "--mcap",
            log.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
        ]));
        let steps = metrics["steps"].as_u64().unwrap();
        let bytes = std::fs::read(&log).unwrap();
        let summary = mcap::read::Summary::read(&bytes)
            .unwrap()
            .expect("finished");
        assert_eq!(summary.stats.unwrap().message_count, 5 * steps);
        let meta: std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>> =
            summary
                .metadata_indexes
                .iter()
                .map(|ix| {
                    let m = mcap::read::metadata(&bytes, ix).unwrap();
                    (m.name, m.metadata)
                })
                .collect();
        assert_eq!(meta["bsmc.run"]["preset"], law);
        let cfg: serde_json::Value =
            serde_json::from_str(&meta["bsmc.config"]["controller"]).unwrap();
        assert_eq!(cfg["law"], law, "{cfg}");
        if law == "ladrc" {
            // the flexible joint's own [baseline]: order 4, omega_c 20 rad/s
            assert_eq!(cfg["order"], order);
            assert_eq!(cfg["omega_c"], 20.0);
        } else {
            assert!(cfg["kp"].as_f64().unwrap() > 0.0, "{cfg}");
        }
        let logged: serde_json::Value =
            serde_json::from_str(&meta["bsmc.summary"]["metrics"]).unwrap();
        assert_eq!(logged, metrics);
        // the control channel's voltages are the run's
        let text = std::fs::read_to_string(&csv).unwrap();
        let mut lines = text.lines();
        let col = lines
            .next()
            .unwrap()
            .split(',')
            .position(|c| c == "voltage")
            .unwrap();
        let want: Vec<f64> = lines
            .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
            .collect();
        let got: Vec<f64> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .filter(|m| m.channel.topic == bsmc_log::topics::CONTROL)
            .map(|m| {
                let r = bsmc_log::AnyRecord::decode(&m.channel.topic, "protobuf", &m.data)
                    .unwrap()
                    .to_json();
                r["voltage"].as_f64().unwrap()
            })
            .collect();
        assert_eq!(got.len() as u64, steps);
        assert_eq!(want.len() as u64, steps);
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-12 * w.abs().max(1.0), "{g} vs {w}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `bsmc analyze -p pid|ladrc`: the baseline's linear loop, stable as
/// shipped on the order-n plants, unstable with a late sensor and fast
/// gains; no stability map for a baseline.
#[test]
fn analyze_takes_the_baselines() {
    for (law, scenario, order) in [("ladrc", "motor-link", 3), ("pid", "flexible-joint", 4)] {
        let a = json(&bsmc(&["analyze", "-s", scenario, "-p", law, "--json"]));
        assert_eq!(a["preset"], law);
        assert_eq!(a["order"], order);
        assert_eq!(a["verdict"], "stable", "{a}");
        let r = a["spectral_radius"].as_f64().unwrap();
        assert!(r > 0.9 && r < 1.0, "{a}");
        // eigenvalues: plant, law (PID 3 states, LADRC n + 1), largest first
        let eig = a["eigenvalues"].as_array().unwrap();
        let law_states = if law == "pid" { 3 } else { order + 1 };
        assert_eq!(eig.len(), order + law_states);
        let modulus = |e: &serde_json::Value| e[0].as_f64().unwrap().hypot(e[1].as_f64().unwrap());
        assert!((modulus(&eig[0]) - r).abs() < 1e-12);
    }
    let a = json(&bsmc(&[
        "analyze",
        "-p",
        "pid",
        "--set",
        "baseline.pid_omega_rad_s=400",
        "--set",
        "sensor.latency_samples=3",
        "--json",
    ]));
    assert_eq!(a["verdict"], "unstable", "{a}");
    let out = bsmc(&[
        "analyze",
        "-p",
        "ladrc",
        "--grid",
        "controller.dt_secs=0.001:0.004:3",
        "--grid",
        "baseline.omega_c_rad_s=5:20:3",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--grid is for the presets"));
}
