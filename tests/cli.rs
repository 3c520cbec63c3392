//! The `bsmc` binary: the same command prints byte-identical JSON, every
//! command has help and works as documented, and bad input (scenario files,
//! `--set` values, arguments) fails with exactly one line on stderr naming
//! the key, never a panic or a backtrace.

use std::path::PathBuf;
use std::process::Output;

#[path = "common/cli.rs"]
mod cli;
use cli::bsmc;

fn tmp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bsmc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Non-zero exit, exactly one line on stderr mentioning every `needle`, no panic or backtrace.
fn assert_one_line_error(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "expected failure, got success; stderr: {err}"
    );
    assert_eq!(out.status.code(), Some(1), "exit code; stderr: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected:\n{err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("backtrace") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
    for n in needles {
        assert!(err.contains(n), "`{n}` missing in: {err}");
    }
}

#[test]
fn run_json_is_byte_identical_across_invocations() {
    let args = [
        "run",
        "--scenario",
        "paper-sim-disturbed",
        "--preset",
        "bsdfc",
        "--json",
    ];
    let (a, b) = (bsmc(&args), bsmc(&args));
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
    let v: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    assert_eq!(v["scenario"], "paper-sim-disturbed");
    assert!(v["rms_error_rad"].as_f64().unwrap() > 0.0);
    assert_eq!(
        String::from_utf8_lossy(&a.stdout)
            .trim_end()
            .lines()
            .count(),
        1,
        "one JSON object on one line"
    );
}

#[test]
fn compare_json_has_the_documented_shape() {
    let out = bsmc(&[
        "compare",
        "--scenario",
        "paper-sim",
        "--presets",
        "bc,bsdfc",
        "--t-end",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["scenario"], "paper-sim");
    let r = v["results"].as_array().unwrap();
    assert_eq!(r.len(), 2);
    assert_eq!(r[0]["preset"], "bc");
    assert_eq!(r[1]["preset"], "bsdfc");
    for k in ["rms_error_rad", "max_error_rad", "diverged"] {
        assert!(r[0].get(k).is_some(), "{k}");
    }
}

#[test]
fn sweep_runs_every_value() {
    let out = bsmc(&[
        "sweep",
        "--scenario",
        "paper-sim",
        "--preset",
        "bsc",
        "--param",
        "gains.c1",
        "--values",
        "10,25,40",
        "--t-end",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["results"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[2]["value"], "40");
}

#[test]
fn scenarios_lists_all_shipped() {
    let out = bsmc(&["scenarios"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for s in [
        "paper-sim",
        "paper-sim-disturbed",
        "paper-experiment",
        "paper-experiment-disturbed",
        "paper-sim-vertical",
        "paper-sim-vertical-disturbed",
        "paper-experiment-vertical",
        "paper-experiment-vertical-disturbed",
    ] {
        assert!(
            text.lines().any(|l| l.split_whitespace().next() == Some(s)),
            "{s} missing"
        );
    }
}

#[test]
fn every_command_has_help() {
    for cmd in [
        vec!["--help"],
        vec!["run", "--help"],
        vec!["compare", "--help"],
        vec!["sweep", "--help"],
        vec!["reproduce", "--help"],
        vec!["scenarios", "--help"],
    ] {
        let out = bsmc(&cmd);
        assert!(out.status.success(), "{cmd:?}");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("Usage"),
            "{cmd:?}"
        );
    }
}

#[test]
fn bad_scenario_files_fail_with_one_line_naming_the_key() {
    let cases = [
        (
            "unknown.toml",
            "[gains]\nc1 = 3.0\nc7 = 1.0\n",
            vec!["c7", "line 3"],
        ),
        (
            "malformed.toml",
            "[gains\nc1 = 3\n",
            vec!["malformed.toml", "line 1"],
        ),
        (
            "wrongtype.toml",
            "duration_secs = \"long\"\n",
            vec!["duration_secs", "line 1"],
        ),
        ("negative.toml", "[gains]\nK1 = -5.0\n", vec!["gains.K1"]),
        (
            "absurd.toml",
            "duration_secs = 1e12\n",
            vec!["duration_secs"],
        ),
        ("hurwitz.toml", "[gains]\nk2 = -1.0\n", vec!["gains.k"]),
        (
            "bounds.toml",
            "[initial]\nmr_offset = 5.0\n",
            vec!["initial.mr_offset"],
        ),
        (
            "pulse.toml",
            "[[disturbances.voltage_pulses]]\nstart_secs = 2.0\nend_secs = 1.0\nvolts = 1.0\n",
            vec!["voltage_pulses[0]"],
        ),
    ];
    for (name, text, needles) in cases {
        let p = tmp(name, text);
        let out = bsmc(&["run", "--scenario", p.to_str().unwrap(), "--t-end", "0.1"]);
        assert_one_line_error(&out, &needles);
    }
}

#[test]
fn bad_set_values_fail_with_one_line_naming_the_key() {
    for (kv, key) in [
        ("gains.c1=-3", "gains.c1"),
        ("gains.c1=fast", "gains.c1"),
        ("gains.nope=1", "gains.nope"),
        ("plant.v_s=0", "plant.v_s"),
        ("plant.friction_model=coulomb", "plant.friction_model"),
        ("controller.damping_scale=-1", "controller.damping_scale"),
        ("controller.dt_secs=nan", "controller.dt_secs"),
        ("nokey", "nokey"),
    ] {
        let out = bsmc(&[
            "run",
            "--scenario",
            "paper-sim",
            "--t-end",
            "0.1",
            "--set",
            kv,
        ]);
        assert_one_line_error(&out, &[key]);
    }
}

#[test]
fn bad_arguments_fail_cleanly() {
    let out = bsmc(&["run", "--scenario", "no-such-scenario"]);
    assert_one_line_error(&out, &["no-such-scenario"]);
    let out = bsmc(&["run", "--scenario", "/nonexistent/dir/x.toml"]);
    assert_one_line_error(&out, &["/nonexistent/dir/x.toml"]);
    let out = bsmc(&["run", "--preset", "lqr"]);
    assert_one_line_error(&out, &["lqr", "pid", "ladrc"]);
    let out = bsmc(&["run", "--t-end", "1", "--csv", "/nonexistent/dir/out.csv"]);
    assert_one_line_error(&out, &["/nonexistent/dir/out.csv"]);
}

/// An argument error: exit status 2 and clap's whole message, which says
/// what is wrong and names what the user typed (the first line starts with
/// `error:`, the usage follows).
fn assert_argument_error(args: &[&str], expect: &[&str]) {
    let out = bsmc(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for e in expect {
        assert!(err.contains(e), "{args:?}: expected {e:?} in\n{err}");
    }
}

#[test]
fn argument_errors_name_what_the_user_typed() {
    // a bare `bsmc` lists the commands
    let out = bsmc(&[]);
    let text =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(2));
    for c in [
        "scenarios",
        "run",
        "compare",
        "sweep",
        "reproduce",
        "analyze",
        "tune",
    ] {
        assert!(
            text.contains(&format!("  {c} ")),
            "{c} missing from\n{text}"
        );
    }
    // a missing required argument is named
    assert_argument_error(&["sweep", "--param", "gains.c1"], &["--values"]);
    // a misspelled flag gets a suggestion
    assert_argument_error(
        &["run", "--scenari", "paper-sim"],
        &["--scenari", "--scenario"],
    );
    // a negative or bad duration names --t-end (was "unexpected argument")
    assert_argument_error(&["run", "--t-end", "-5"], &["--t-end", "-5"]);
    assert_argument_error(&["run", "--t-end=-1"], &["--t-end", "-1"]);
    assert_argument_error(&["run", "--t-end", "soon"], &["--t-end", "soon"]);
    // an unknown codec names the flag and the choices (was "option compression")
    assert_argument_error(
        &["run", "--mcap", "x.mcap", "--mcap-compression", "gzip"],
        &["--mcap-compression", "gzip", "zstd"],
    );
    // a bad sweep value names --values, not --set
    let out = bsmc(&[
        "sweep", "--param", "gains.c1", "--values", "1,,2", "--t-end", "0.1",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("--values") && !err.contains("--set"), "{err}");
    // an unknown --set key lists the valid keys, as the same mistake in a file does
    let out = bsmc(&["run", "--set", "gains.c9=1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("gains.c9") && err.contains("`gains.c1`") && err.contains("`gains.K2`"),
        "{err}"
    );
    let out = bsmc(&["run", "--set", "gainz.c1=1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`gains.*`") && err.contains("`controller.*`"),
        "{err}"
    );
}

#[test]
fn scenarios_show_round_trips() {
    // the printed TOML, run as a scenario file, gives bit-identical results
    for (name, sets) in [
        ("paper-sim", vec![]),
        ("paper-sim-vertical-disturbed", vec!["--set", "gains.c1=30"]),
    ] {
        let mut args = vec!["scenarios", "show", name];
        args.extend(sets.iter().copied());
        let out = bsmc(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let path =
            std::env::temp_dir().join(format!("bsmc-show-{}-{name}.toml", std::process::id()));
        std::fs::write(&path, &out.stdout).unwrap();
        let mut direct = vec!["run", "--scenario", name, "--json", "--t-end", "3"];
        direct.extend(sets.iter().copied());
        let a = bsmc(&direct);
        let b = bsmc(&[
            "run",
            "--scenario",
            path.to_str().unwrap(),
            "--json",
            "--t-end",
            "3",
        ]);
        assert!(a.status.success() && b.status.success());
        assert_eq!(a.stdout, b.stdout, "{name}: results differ after show");
        let _ = std::fs::remove_file(&path);
    }
}

/// Every numeric field of the scenario schema, set to NaN and to an absurd
/// value through the real binary, fails with one line naming that key.
#[test]
fn every_numeric_field_rejects_nan_through_the_binary() {
    let root = toml::Value::try_from(bsmc_sim::Scenario::default()).unwrap();
    let mut keys = Vec::new();
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, x, out);
                }
            }
            toml::Value::Float(_) => out.push(prefix.to_string()),
            _ => {}
        }
    }
    walk("", &root, &mut keys);
    assert!(keys.len() > 50, "{keys:?}");
    let mut tried = 0;
    for key in &keys {
        for bad in ["nan", "inf"] {
            let out = bsmc(&[
                "run",
                "--scenario",
                "paper-sim",
                "--t-end",
                "0.01",
                "--set",
                &format!("{key}={bad}"),
            ]);
            assert_one_line_error(&out, &[key]);
            tried += 1;
        }
    }
    eprintln!(
        "{tried} invalid values of {} numeric keys rejected",
        keys.len()
    );
}

#[test]
fn analyze_reports_verdicts_and_draws_a_map() {
    let out = bsmc(&[
        "analyze",
        "--scenario",
        "paper-experiment",
        "--set",
        "controller.damping_scale=1",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["verdict"], "unstable");
    assert!((v["fastest_eigenvalue"]["re"].as_f64().unwrap() + 7.0).abs() < 0.5);
    let out = bsmc(&["analyze", "--scenario", "paper-sim"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("verdict: STABLE"), "{text}");
    // the fastest eigenvalue's sign is described as it is
    let fast = |args: &[&str]| {
        let out = bsmc(args);
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        text.lines()
            .find(|l| l.starts_with("fastest eigenvalue"))
            .unwrap()
            .to_string()
    };
    let line = fast(&["analyze", "--scenario", "paper-experiment"]);
    assert!(line.contains("(positive:"), "{line}");
    let line = fast(&[
        "analyze",
        "--scenario",
        "paper-experiment",
        "--set",
        "controller.damping_scale=1",
    ]);
    assert!(
        line.contains("-7.") && line.contains("(negative:"),
        "{line}"
    );
    let svg = std::env::temp_dir().join(format!("bsmc-map-{}.svg", std::process::id()));
    let out = bsmc(&[
        "analyze",
        "--scenario",
        "paper-sim",
        "--grid",
        "gains.c1=5:80:6",
        "--grid",
        "controller.dt_secs=0.001:0.004:5",
        "--out",
        svg.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["spectral_radius"].as_array().unwrap().len(), 5);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    let out = bsmc(&["analyze", "--grid", "gains.c1=1:2:3"]);
    assert_one_line_error(&out, &["--grid"]);
    let out = bsmc(&[
        "analyze",
        "--grid",
        "gains.nope=1:2:3",
        "--grid",
        "gains.c1=1:2:3",
    ]);
    assert_one_line_error(&out, &["gains.nope"]);
}
