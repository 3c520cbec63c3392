//! `bsmc excite` and `bsmc identify` (issue #16): the commissioning flow as
//! a user runs it, its outputs (report, JSON, TOML, figure) and its errors.

use std::path::PathBuf;
use std::process::Output;

#[path = "common/cli.rs"]
mod cli;
use cli::{bsmc, excite};

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("bsmc-identify-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn path(name: &str) -> String {
    dir().join(name).to_str().unwrap().to_string()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit status 1, one line on stderr naming every needle, no panic.
fn one_line_error(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing in: {err}");
    }
}

#[test]
fn excite_and_identify_have_help() {
    for cmd in [["excite", "--help"], ["identify", "--help"]] {
        let o = bsmc(&cmd);
        assert!(o.status.success(), "{cmd:?}");
        assert!(stdout(&o).contains("Usage"), "{cmd:?}");
    }
    let top = stdout(&bsmc(&["--help"]));
    assert!(top.contains("excite") && top.contains("identify"), "{top}");
}

/// excite at both operating points, identify from the run CSV and the MCAP
/// log, the TOML runs with `bsmc run`, the JSON carries the estimates.
#[test]
fn the_commissioning_flow_end_to_end() {
    let (vref, vrun, vlog) = (path("v.csv"), path("v-run.csv"), path("v.mcap"));
    let (href, hrun) = (path("h.csv"), path("h-run.csv"));
    let o = excite(
        "1.5708",
        "12",
        &vref,
        &["--run-csv", &vrun, "--mcap", &vlog],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("peak |V|"), "{}", stdout(&o));
    let text = std::fs::read_to_string(&vref).unwrap();
    assert!(text.contains("t,y_d,y_d_dot,y_d_ddot"));
    let o = excite(
        "0",
        "12",
        &href,
        &["--run-csv", &hrun, "--encoder-resolution", "1e-4", "--json"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["run"]["peak_voltage_volts"].as_f64().unwrap() <= 12.0);
    assert_eq!(v["run"]["preset"], "bc");
    // the reference file is a scenario reference
    let o = bsmc(&[
        "run",
        "--set",
        "reference.kind=\"csv\"",
        "--set",
        &format!("reference.file=\"{href}\""),
        "--t-end",
        "2",
        "--preset",
        "bc",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    let (toml, fig) = (path("ident.toml"), path("fit.svg"));
    let o = bsmc(&[
        "identify",
        &vrun,
        &hrun,
        "--scenario",
        "paper-sim-vertical",
        "--toml",
        &toml,
        "--figure",
        &fig,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = stdout(&o);
    for needle in ["b_u", "F_c", "d_r", "d_l", "a_g", "std err", "K_u"] {
        assert!(report.contains(needle), "{needle}: {report}");
    }
    assert!(std::fs::metadata(&fig).unwrap().len() > 1000);
    let o = bsmc(&["run", "--scenario", &toml, "--preset", "bsdfc", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let o = bsmc(&[
        "run",
        "--scenario",
        "paper-sim-vertical",
        "--preset",
        "bsdfc",
        "--json",
    ]);
    let m0: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (r, r0) = (
        m["rms_error_rad"].as_f64().unwrap(),
        m0["rms_error_rad"].as_f64().unwrap(),
    );
    assert!(r < 1.5 * r0, "{r} vs {r0}");

    // the MCAP log in place of the CSV, JSON out
    let o = bsmc(&["identify", &vlog, &hrun, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let est = |name: &str| {
        j["estimates"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["name"] == name)
            .unwrap()
            .clone()
    };
    let bu = est("b_u")["value"].as_f64().unwrap();
    assert!((bu / 7.1451 - 1.0).abs() < 0.05, "{bu}");
    let dr = est("d_r")["value"].as_f64().unwrap();
    assert!((dr - 0.3).abs() < 0.1, "{dr}");
    assert!(est("a_c")["std_error"].as_f64().unwrap() > 0.0);
    assert_eq!(j["covariance"].as_array().unwrap().len(), 7);
    // F_c in Nm with the paper's inertia
    let fc = est("a_c")["physical_value"].as_f64().unwrap();
    assert!((fc / 0.054 - 1.0).abs() < 0.15, "{fc}");
    // without a base the TOML's [plant] is the identified one
    let plain = path("plain.toml");
    let o = bsmc(&["identify", &vrun, &hrun, "--toml", &plain]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = bsmc(&["scenarios", "show", &plain]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("d_l = -0.3199"), "{}", stdout(&o));
    // the inertia and the gravity torque as they are (not a stand-in m, L)
    let shown = stdout(&o);
    let value = |key: &str| -> f64 {
        let line = shown.lines().find(|l| l.starts_with(key)).expect(key);
        line.split('=').nth(1).unwrap().trim().parse().unwrap()
    };
    // the paper's J = m L^2 / 3 (taken as known), tau_g = m g L = 14.433 Nm
    assert!((value("J =") / 0.2011597 - 1.0).abs() < 1e-6, "{shown}");
    assert!((value("tau_g =") / 14.4335 - 1.0).abs() < 5e-3, "{shown}");
    // the same run logged in JSON (`--log-encoding json`) gives the same
    // fit as in protobuf, and a killed log's `.partial` is read as MCAP and
    // named as a log to recover, not as CSV (#32 class 11)
    let (pb, js) = (path("v-pb.mcap"), path("v-js.mcap"));
    for (log, encoding) in [(&pb, "protobuf"), (&js, "json")] {
        let o = bsmc(&[
            "run",
            "--set",
            "reference.kind=\"csv\"",
            "--set",
            &format!("reference.file=\"{vref}\""),
            "--set",
            "q0_rad=1.5708",
            "--set",
            "controller.v_max_volts=12",
            "--set",
            "duration_secs=54",
            "--preset",
            "bc",
            "--mcap",
            log,
            "--log-encoding",
            encoding,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let fit_of = |log: &str| -> serde_json::Value {
        let o = bsmc(&["identify", log, &hrun, "--json"]);
        assert!(o.status.success(), "{log}: {}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    assert_eq!(fit_of(&pb)["estimates"], fit_of(&js)["estimates"]);
    let cut = path(".v-cut.mcap.partial");
    let bytes = std::fs::read(&pb).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    one_line_error(
        &bsmc(&["identify", &cut, &hrun]),
        &["cut short", "bsmc recover"],
    );
    // a minimum speed leaves the slow windows out
    let o = bsmc(&["identify", &vrun, &hrun, "--min-speed", "0.1", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let fast: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (n_fast, n_all) = (
        fast["windows_used"].as_u64().unwrap(),
        j["windows_used"].as_u64().unwrap(),
    );
    assert!(n_fast < n_all / 2, "{n_fast} of {n_all}");
}

#[test]
fn bad_input_is_one_line_naming_what_is_wrong() {
    let bad = dir().join("cols.csv");
    std::fs::write(&bad, "time,u,angle\n0,1,0\n0.002,1,0\n").unwrap();
    let p = bad.to_str().unwrap();
    one_line_error(
        &bsmc(&["identify", p]),
        &["no column `t`", "time, u, angle"],
    );
    // with the columns named, the run is too short
    let o = bsmc(&[
        "identify",
        p,
        "--time-column",
        "time",
        "--voltage-column",
        "u",
        "--angle-column",
        "angle",
    ]);
    one_line_error(&o, &["too short"]);
    // a run without motion
    let still = dir().join("still.csv");
    let mut text = String::from("t,voltage,y\n");
    for i in 0..3000 {
        text.push_str(&format!("{},0.1,0.5\n", i as f64 * 0.002));
    }
    std::fs::write(&still, text).unwrap();
    one_line_error(
        &bsmc(&["identify", still.to_str().unwrap()]),
        &["no motion"],
    );
    one_line_error(
        &bsmc(&["identify", &path("does-not-exist.csv")]),
        &["does-not-exist.csv"],
    );
    // a voltage limit that cannot hold the horizontal link
    one_line_error(
        &excite("0", "9", &path("x.csv"), &[]),
        &["--v-limit", "gravity needs"],
    );
    one_line_error(
        &bsmc(&["identify", still.to_str().unwrap(), "--inertia", "-1"]),
        &["--inertia"],
    );
    one_line_error(
        &bsmc(&["identify", still.to_str().unwrap(), "--min-speed", "-1"]),
        &["--min-speed -1", ">= 0"],
    );
    one_line_error(
        &bsmc(&["identify", still.to_str().unwrap(), "--min-speed", "100"]),
        &["no motion", "100 rad/s, the minimum speed"],
    );
    // an order-n base: refused before anything is written
    let never = path("order-n.csv");
    one_line_error(
        &excite("0", "12", &never, &["--scenario", "flexible-joint"]),
        &["plant.kind", "rigid link only"],
    );
    assert!(!std::path::Path::new(&never).exists());
    // a missing argument is the parser's (exit status 2)
    assert_eq!(bsmc(&["excite", "--q0", "0"]).status.code(), Some(2));
    assert_eq!(bsmc(&["identify"]).status.code(), Some(2));
}
