//! Data contracts through the `bsmc` binary: a run that is not scored says
//! so (no RMS of 0 for a run that diverged before the metrics window or has
//! an empty one), identical runs write byte-identical MCAP files, and errors
//! name the key the user set.

use std::path::PathBuf;

use serde_json::Value;

#[path = "common/cli.rs"]
mod cli;
use cli::bsmc;

fn ok(args: &[&str]) -> String {
    let out = bsmc(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bsmc-data-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `divergence_rad = 1e-9`: the first control step after t = 0 exceeds it,
/// long before the window starts at 2 s.
const DIVERGE_EARLY: &[&str] = &["-s", "paper-sim", "--set", "divergence_rad=1e-9"];

#[test]
fn a_run_diverging_before_the_window_is_reported_diverged_with_no_rms() {
    let mut args = vec!["run"];
    args.extend_from_slice(DIVERGE_EARLY);
    args.push("--json");
    let m: Value = serde_json::from_str(&ok(&args)).unwrap();
    assert_eq!(m["diverged"], true, "{m}");
    assert!(m["diverged_at_secs"].as_f64().unwrap() < 2.0, "{m}");
    assert_eq!(m["window"], "diverged-before", "{m}");
    assert_eq!(m["window_steps"], 0, "{m}");
    for k in [
        "rms_error_rad",
        "max_error_rad",
        "voltage_chatter_volts",
        "rms_voltage_volts",
        "deadzone_error_rms_volts",
        "saturation_fraction",
    ] {
        assert!(m[k].is_null(), "{k} = {} (not scored)", m[k]);
    }

    // the table says why there is no number
    let table = ok(&args[..args.len() - 1]);
    let row = table.lines().find(|l| l.starts_with("bsdfc")).unwrap();
    assert!(row.contains("diverged"), "{table}");
    assert!(!row.contains("0.0000e0"), "{table}");
}

#[test]
fn an_empty_window_is_not_scored_and_a_full_one_is() {
    // metrics_start_secs = 2 s, the run ends at 1 s
    let m: Value =
        serde_json::from_str(&ok(&["run", "-s", "paper-sim", "--t-end", "1", "--json"])).unwrap();
    assert_eq!(m["window"], "empty", "{m}");
    assert!(
        m["rms_error_rad"].is_null() && m["max_error_rad"].is_null(),
        "{m}"
    );
    let table = ok(&["run", "-s", "paper-sim", "--t-end", "1"]);
    assert!(table.contains("empty"), "{table}");

    let m: Value =
        serde_json::from_str(&ok(&["run", "-s", "paper-sim", "--t-end", "3", "--json"])).unwrap();
    assert_eq!(m["window"], "full", "{m}");
    assert_eq!(m["window_steps"], 500, "{m}");
    assert!(m["rms_error_rad"].as_f64().unwrap() > 0.0, "{m}");
}

#[test]
fn compare_and_sweep_report_the_unscored_runs_as_such() {
    let mut args = vec!["compare", "--presets", "bc,bsdfc", "--json"];
    args.extend_from_slice(DIVERGE_EARLY);
    let v: Value = serde_json::from_str(&ok(&args)).unwrap();
    for r in v["results"].as_array().unwrap() {
        assert_eq!(r["window"], "diverged-before", "{r}");
        assert!(r["rms_error_rad"].is_null(), "{r}");
    }
    let v: Value = serde_json::from_str(&ok(&[
        "sweep",
        "-s",
        "paper-sim",
        "--param",
        "divergence_rad",
        "--values",
        "1e-9,0.5",
        "--t-end",
        "3",
        "--json",
    ]))
    .unwrap();
    let rows = v["results"].as_array().unwrap();
    assert!(rows[0]["metrics"]["rms_error_rad"].is_null(), "{v}");
    assert_eq!(rows[0]["metrics"]["window"], "diverged-before");
    assert!(rows[1]["metrics"]["rms_error_rad"].as_f64().unwrap() > 0.0);
}

/// Every compression: two identical runs with a fixed log start give
/// byte-identical files (the summary section's records in a fixed order).
#[test]
fn identical_runs_write_byte_identical_mcap_files() {
    let d = dir("identical");
    for codec in ["zstd", "lz4", "none"] {
        let mut files = Vec::new();
        for i in 0..2 {
            let p = d.join(format!("{codec}-{i}.mcap"));
            ok(&[
                "run",
                "-s",
                "paper-sim-disturbed",
                "--t-end",
                "2.5",
                "--mcap",
                p.to_str().unwrap(),
                "--mcap-compression",
                codec,
                "--log-start",
                "1700000000",
            ]);
            files.push(std::fs::read(&p).unwrap());
        }
        assert!(files[0].len() > 10_000, "{codec}: {} bytes", files[0].len());
        assert!(
            files[0] == files[1],
            "{codec}: {} vs {} bytes, first difference at byte {:?}",
            files[0].len(),
            files[1].len(),
            files[0].iter().zip(&files[1]).position(|(a, b)| a != b)
        );
    }
}

/// The MCAP summary metadata carries the same unscored metrics.
#[test]
fn the_mcap_summary_of_an_unscored_run_says_so() {
    let d = dir("summary");
    let p = d.join("diverged.mcap");
    let mut args = vec!["run", "--mcap", p.to_str().unwrap(), "--log-start", "0"];
    args.extend_from_slice(DIVERGE_EARLY);
    ok(&args);
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let mut found = false;
    for idx in &summary.metadata_indexes {
        let md = mcap::read::metadata(&bytes, idx).unwrap();
        if md.name == "bsmc.summary" {
            let m: Value = serde_json::from_str(&md.metadata["metrics"]).unwrap();
            assert_eq!(m["window"], "diverged-before");
            assert!(m["rms_error_rad"].is_null());
            found = true;
        }
    }
    assert!(found, "no bsmc.summary");
}

/// Every numeric scenario key (those `bsmc scenarios show` prints, and the
/// `nominal.*` twins of the plant's), set to 0, -1, NaN and 1e308: whenever
/// the value is refused, the one-line error names the key that was set,
/// including when the value only breaks something derived from it (the
/// nominal `b_hat` from `L`, the friction observer's bounds from `sigma*`).
#[test]
fn every_bad_value_is_reported_by_the_key_that_was_set() {
    let shown: toml::Table = toml::from_str(&ok(&["scenarios", "show", "paper-sim"])).unwrap();
    let mut keys = Vec::new();
    for (k, v) in &shown {
        match v {
            toml::Value::Float(_) | toml::Value::Integer(_) => keys.push(k.clone()),
            toml::Value::Table(t) => {
                for (k2, v2) in t {
                    if matches!(v2, toml::Value::Float(_) | toml::Value::Integer(_)) {
                        keys.push(format!("{k}.{k2}"));
                        if k == "plant" {
                            keys.push(format!("nominal.{k2}"));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    assert!(keys.len() > 60, "{} keys", keys.len());
    let (mut refused, mut wrong) = (0, Vec::new());
    for k in &keys {
        for v in ["0", "-1", "nan", "1e308"] {
            let set = format!("{k}={v}");
            let out = bsmc(&["scenarios", "show", "paper-sim", "--set", &set]);
            if out.status.success() {
                continue;
            }
            refused += 1;
            let err = String::from_utf8_lossy(&out.stderr);
            if err.trim_end().lines().count() != 1
                || !err.contains(&format!("`{k}`")) && !err.contains(&format!("--set {k}:"))
            {
                wrong.push(format!("{set}: {}", err.trim_end()));
            }
        }
    }
    assert!(refused > 150, "only {refused} refusals");
    assert!(
        wrong.is_empty(),
        "{} errors do not name the key set:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}

/// A `--set` value with a line break would smuggle in a second key (that was
/// half-applied: the first taken, the rest dropped); it is refused whole.
#[test]
fn a_set_value_with_a_line_break_is_refused() {
    for set in [
        "gains.c1=30\ngains.c2=1",
        "gains.c1=30\r\ngains.c2=1",
        "gains.c1=3\n0",
    ] {
        let out = bsmc(&["run", "-s", "paper-sim", "--t-end", "0.1", "--set", set]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{set:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{set:?}: {err}");
        assert!(
            err.contains("--set gains.c1") && err.contains("control character"),
            "{err}"
        );
    }
}

/// A sweep value that is refused names the run (its value) and no run starts.
#[test]
fn a_failing_sweep_value_names_the_run() {
    let out = bsmc(&[
        "sweep",
        "-s",
        "paper-sim",
        "--param",
        "gains.c1",
        "--values",
        "20,-1,30",
        "--t-end",
        "0.5",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("\"-1\"") && err.contains("gains.c1"), "{err}");
    assert!(out.stdout.is_empty(), "no results printed");
}

/// What rankings compare (`Metrics::ranked_rms_error_rad`, used by the
/// report's "lowest RMS" verdicts): a run not covering its whole window
/// without diverging has none, so it can never be ranked best.
#[test]
fn rankings_never_see_an_unscored_run() {
    use bsmc::{load_scenario, Preset};
    use bsmc_sim::{run, RunOptions};
    let metrics = |sets: &[&str], t_end: Option<f64>| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let s = load_scenario("paper-sim", &sets).unwrap();
        let opts = RunOptions {
            t_end,
            record: false,
        };
        run(&s, Preset::Bsdfc, opts).unwrap().metrics
    };
    let early = metrics(&["divergence_rad=1e-9"], None);
    assert_eq!(early.window, bsmc_sim::MetricsWindow::DivergedBefore);
    assert_eq!(early.ranked_rms_error_rad(), None);
    let empty = metrics(&[], Some(1.0));
    assert_eq!(empty.window, bsmc_sim::MetricsWindow::Empty);
    assert_eq!(empty.ranked_rms_error_rad(), None);
    let full = metrics(&[], Some(3.0));
    assert!(full.scored() && full.ranked_rms_error_rad() == full.rms_error_rad);
}

/// Every numeric key of the order-`n` scenarios (`motor-link`,
/// `flexible-joint`: `bsmc scenarios show`, the `[order_n]` lists entry by
/// entry), set to 0, -1 and NaN: whenever the value is refused the one-line
/// error names the key that was set, and the values no design can take
/// (NaN anywhere; the order-`n` plant's constants, periods, poles and
/// the smoothing widths at 0 or -1) are refused.
#[test]
fn every_bad_order_n_value_is_reported_by_the_key_that_was_set() {
    let (mut refused, mut wrong, mut accepted) = (0, Vec::new(), Vec::new());
    for scenario in ["motor-link", "flexible-joint"] {
        let shown: toml::Table = toml::from_str(&ok(&["scenarios", "show", scenario])).unwrap();
        // (key, how to set a value v)
        type Setter = Box<dyn Fn(&str) -> String>;
        let mut keys: Vec<(String, Setter)> = Vec::new();
        for (k, v) in &shown {
            let toml::Value::Table(t) = v else { continue };
            for (k2, v2) in t {
                let key = format!("{k}.{k2}");
                match v2 {
                    toml::Value::Float(_) | toml::Value::Integer(_) => {
                        let kk = key.clone();
                        keys.push((key, Box::new(move |v| format!("{kk}={v}"))));
                    }
                    toml::Value::Array(a)
                        if k == "order_n" && a.iter().all(|x| x.is_float() || x.is_integer()) =>
                    {
                        for i in 0..a.len() {
                            let (kk, a) = (key.clone(), a.clone());
                            keys.push((
                                format!("{key}[{i}]"),
                                Box::new(move |v| {
                                    let items: Vec<String> = a
                                        .iter()
                                        .enumerate()
                                        .map(
                                            |(j, x)| {
                                                if j == i {
                                                    v.to_string()
                                                } else {
                                                    x.to_string()
                                                }
                                            },
                                        )
                                        .collect();
                                    format!("{kk}=[{}]", items.join(", "))
                                }),
                            ));
                        }
                    }
                    _ => {}
                }
            }
        }
        assert!(keys.len() > 60, "{scenario}: {} keys", keys.len());
        for (k, set) in &keys {
            for v in ["0", "-1", "nan"] {
                let set = set(v);
                let out = bsmc(&["scenarios", "show", scenario, "--set", &set]);
                if out.status.success() {
                    accepted.push(format!("{scenario} {k}={v}"));
                    continue;
                }
                refused += 1;
                let err = String::from_utf8_lossy(&out.stderr);
                let base = k.split('[').next().unwrap();
                if err.trim_end().lines().count() != 1
                    || !err.contains(&format!("`{k}`"))
                        && !err.contains(&format!("`{base}`"))
                        && !err.contains(&format!("--set {base}"))
                {
                    wrong.push(format!("{scenario} {set}: {}", err.trim_end()));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} errors do not name the key set:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
    let must_refuse = |k: &str, v: &str| {
        v == "nan" && !k.starts_with("disturbances.")
            || (v == "0" || v == "-1")
                && [
                    "plant.L_m",
                    "plant.k_s",
                    "plant.J_m",
                    "controller.dt_secs",
                    "order_n.observer_pole_rad_s",
                    "order_n.filter_omega_n_t",
                    "order_n.filter_zeta",
                    "order_n.kalman_input_noise_volts",
                    "order_n.kappa",
                ]
                .iter()
                .any(|p| k.starts_with(p))
    };
    let silently: Vec<&String> = accepted
        .iter()
        .filter(|s| {
            let (_, kv) = s.split_once(' ').unwrap();
            let (k, v) = kv.rsplit_once('=').unwrap();
            must_refuse(k, v)
        })
        .collect();
    assert!(
        silently.is_empty(),
        "accepted values no design can take:\n{silently:#?}"
    );
    assert!(refused > 150, "only {refused} refusals");
}
