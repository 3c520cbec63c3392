//! Inputs of the `bsmc` binary (issue 32, classes 6, 7, 12 and 15): input
//! files are read with a bound (a device or a FIFO is refused at once, not
//! read until memory runs out or waited on forever), no command writes an
//! output over a file it reads, a scenario's name cannot carry terminal
//! control sequences, and help or version text to a full device is an error.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

#[path = "common/cli.rs"]
mod cli;
use cli::{bsmc, excite};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bsmc-inputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Exit status 1, one line on stderr with every needle.
fn assert_failed(o: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing in: {err}");
    }
}

#[test]
fn devices_and_fifos_are_refused_as_inputs_at_once() {
    let d = dir("special");
    let fifo = d.join("fifo");
    let fifo_ok = Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    let fifo = fifo.to_str().unwrap().to_string();
    let out = d.join("out.mcap");
    let out = out.to_str().unwrap();
    let mut cases: Vec<Vec<String>> = vec![
        vec!["run".into(), "-s".into(), "/dev/zero".into()],
        vec![
            "run".into(),
            "--set".into(),
            "reference.kind=csv".into(),
            "--set".into(),
            "reference.file=/dev/zero".into(),
        ],
        vec!["identify".into(), "/dev/zero".into()],
        vec!["recover".into(), "/dev/zero".into(), out.into()],
    ];
    if fifo_ok {
        cases.push(vec![
            "run".into(),
            "--set".into(),
            "reference.kind=csv".into(),
            "--set".into(),
            format!("reference.file={fifo}"),
        ]);
        cases.push(vec!["run".into(), "-s".into(), fifo.clone()]);
        cases.push(vec!["identify".into(), fifo.clone()]);
    }
    for args in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let start = Instant::now();
        let o = bsmc(&args);
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{args:?} took {:?}",
            start.elapsed()
        );
        assert_failed(&o, &["not a regular file"]);
    }
    // recover left nothing behind
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "fifo")
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn identify_never_writes_over_what_it_reads() {
    let d = dir("identify");
    let run = d.join("run.csv");
    let run_s = run.to_str().unwrap();
    let o = bsmc(&["run", "--t-end", "2", "--csv", run_s]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = std::fs::read(&run).unwrap();
    let scen = d.join("base.toml");
    std::fs::write(&scen, "name = \"base\"\n").unwrap();
    let scen_s = scen.to_str().unwrap();
    let svg = d.join("fit.svg");
    let svg_s = svg.to_str().unwrap();
    for (args, needles) in [
        (
            vec!["identify", run_s, "--toml", run_s],
            vec!["--toml", "is the recording"],
        ),
        (
            vec!["identify", run_s, "--figure", run_s],
            vec!["--figure", "is the recording"],
        ),
        (
            vec!["identify", run_s, "-s", scen_s, "--toml", scen_s],
            vec!["--toml", "is the base scenario"],
        ),
        (
            vec!["identify", run_s, "--toml", svg_s, "--figure", svg_s],
            vec!["are the same file"],
        ),
    ] {
        let o = bsmc(&args);
        assert_failed(&o, &needles);
        assert_eq!(std::fs::read(&run).unwrap(), before, "{args:?}");
        assert_eq!(
            std::fs::read_to_string(&scen).unwrap(),
            "name = \"base\"\n",
            "{args:?}"
        );
        assert!(!svg.exists(), "{args:?}");
    }
}

#[test]
fn a_scenario_name_or_description_with_control_characters_is_refused() {
    let d = dir("names");
    for (text, key) in [
        ("name = \"a\\u001b[31mb\"\n", "name"),
        (
            "name = \"ok\"\ndescription = \"x\\u0007y\"\n",
            "description",
        ),
    ] {
        let f = d.join("s.toml");
        std::fs::write(&f, text).unwrap();
        let o = bsmc(&["run", "-s", f.to_str().unwrap(), "--t-end", "0.1"]);
        assert_failed(&o, &[&format!("`{key}`"), "control characters"]);
        assert!(!String::from_utf8_lossy(&o.stderr).contains('\u{1b}'));
    }
    // a multi-line description is fine
    let f = d.join("ok.toml");
    std::fs::write(&f, "name = \"ok\"\ndescription = \"\"\"two\nlines\"\"\"\n").unwrap();
    let o = bsmc(&["run", "-s", f.to_str().unwrap(), "--t-end", "0.1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Errors name the key the user typed (issue 32, class 13): a gain out of
/// the discretisation's range was reported as `gains.c` (no such key), and
/// `excite --q0 1e308` as a `--set q0_rad` with a 309-digit string.
#[test]
fn errors_name_the_key_the_user_typed() {
    for (key, value, named) in [
        ("gains.c1", "1e308", "`gains.c1`"),
        ("gains.c2", "1e308", "`gains.c2`"),
    ] {
        let o = bsmc(&["run", "--t-end", "0.1", "--set", &format!("{key}={value}")]);
        assert_failed(&o, &[named]);
        assert!(!String::from_utf8_lossy(&o.stderr).contains("`gains.c`"));
    }
    let o = bsmc(&[
        "run",
        "-s",
        "motor-link",
        "--t-end",
        "0.1",
        "--set",
        "order_n.c=[1,1e308,1]",
    ]);
    assert_failed(&o, &["`order_n.c`"]);
    for (flag, value) in [("--q0", "1e308"), ("--v-limit", "1e308")] {
        let mut args = vec!["excite", "--q0", "0", "--v-limit", "12", "--out"];
        let out = dir("errors-excite").join("x.csv");
        args.push(out.to_str().unwrap());
        let at = args.iter().position(|a| *a == flag).unwrap();
        args[at + 1] = value;
        let o = bsmc(&args);
        assert_failed(&o, &[flag]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.len() < 200, "{err}");
    }
}

/// Every accepted setting acts, or is refused by one rule (README,
/// "Scenario keys"; issue 32, class 14): a key the scenario's plant does not
/// read, and a `--set` that `excite` would override with its own flags.
#[test]
fn settings_a_plant_does_not_read_are_refused() {
    for (scenario, key, reads) in [
        ("motor-link", "gains.c1=30", "order_n.c"),
        (
            "flexible-joint",
            "gains.k1=150",
            "order_n.observer_pole_rad_s",
        ),
        ("motor-link", "adaptation.eta_theta=5", "order_n.eta_theta"),
    ] {
        let o = bsmc(&["run", "-s", scenario, "--t-end", "0.1", "--set", key]);
        assert_failed(&o, &[key.split('=').next().unwrap(), reads]);
    }
    let o = bsmc(&["run", "--t-end", "0.1", "--set", "order_n.eta_theta=3"]);
    assert_failed(&o, &["order_n.eta_theta", "order-n plants only"]);
    // a key both read: accepted
    let o = bsmc(&[
        "run",
        "-s",
        "motor-link",
        "--t-end",
        "0.1",
        "--set",
        "gains.K2=0.3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir("excite-set").join("x.csv");
    let out = out.to_str().unwrap();
    for set in [
        "q0_rad=1",
        "controller.v_max_volts=5",
        "reference.amplitude_rad=0.1",
    ] {
        let o = excite("0", "12", out, &["--set", set]);
        assert_failed(&o, &[set.split('=').next().unwrap(), "excite sets it"]);
    }
    // a sample period too short for a reference file names the limit
    let o = excite(
        "0",
        "12",
        out,
        &[
            "--set",
            "controller.dt_secs=2e-5",
            "--set",
            "plant.substep_secs=1e-5",
        ],
    );
    assert_failed(&o, &["controller.dt_secs", "at most 1000000"]);
}
