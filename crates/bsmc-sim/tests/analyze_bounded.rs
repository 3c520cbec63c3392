//! `bsmc analyze` answers or refuses, in bounded time, whatever a numeric
//! key is set to (issue 32, class 2: `gains.c1 = 1e300` hung it in
//! nalgebra's Schur decomposition, `gains.rho2 = 1e300` in its balancing).
//! Every numeric key of the schema (docs/SCENARIOS.md) at 1e300, -1e300, 0
//! and NaN, on the paper's link and both order-n plants.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use bsmc_core::Preset;
use bsmc_sim::{analyze_scenario, key_reference_markdown, Scenario};

/// Every key whose type is a number or an integer (not inside an array of
/// tables: those have no single dotted path).
fn numeric_keys() -> Vec<String> {
    key_reference_markdown()
        .lines()
        .filter_map(|line| {
            let mut cells = line.split('|').map(str::trim);
            let (_, key, ty) = (cells.next()?, cells.next()?, cells.next()?);
            let key = key.strip_prefix('`')?.strip_suffix('`')?;
            let numeric = ty.starts_with("number") || ty.starts_with("integer");
            (numeric && !key.contains('[')).then(|| key.to_string())
        })
        .collect()
}

/// The longest a case may take before the test calls it a hang (the bound
/// the issue asks of a user's wait is 1 s; this leaves a loaded machine room).
const HANG: Duration = Duration::from_secs(20);

#[test]
fn every_numeric_key_at_any_extreme_is_answered_or_refused() {
    let keys = numeric_keys();
    assert!(
        keys.len() > 100,
        "{} keys: the table's format changed?",
        keys.len()
    );
    let scenarios = ["paper-sim", "motor-link", "flexible-joint-vertical"];
    let values = ["1e300", "-1e300", "0", "nan"];
    let mut cases: Vec<(&'static str, String, &'static str)> = Vec::new();
    for s in scenarios {
        for k in &keys {
            for v in values {
                cases.push((s, k.clone(), v));
            }
        }
    }
    let n = cases.len();
    let (tx, rx) = mpsc::channel();
    let chunks: Vec<Vec<(&'static str, String, &'static str)>> = {
        let mut c = vec![Vec::new(), Vec::new()];
        for (i, case) in cases.into_iter().enumerate() {
            c[i % 2].push(case);
        }
        c
    };
    for chunk in chunks {
        let tx = tx.clone();
        std::thread::spawn(move || {
            let base: Vec<Scenario> = ["paper-sim", "motor-link", "flexible-joint-vertical"]
                .iter()
                .map(|s| Scenario::load(s).unwrap())
                .collect();
            for (s, key, value) in chunk {
                let i = ["paper-sim", "motor-link", "flexible-joint-vertical"]
                    .iter()
                    .position(|x| *x == s)
                    .unwrap();
                let mut sc = base[i].clone();
                let _ = tx.send(Err(format!("{s} {key}={value}")));
                let t0 = Instant::now();
                let answered = match sc.set(&key, value) {
                    Err(_) => "refused by --set",
                    Ok(()) => match analyze_scenario(&sc, Preset::Bsdfc) {
                        Ok(_) => "analysed",
                        Err(_) => "refused",
                    },
                };
                let _ = tx.send(Ok((t0.elapsed(), answered)));
            }
        });
    }
    drop(tx);
    // the case each thread is on, and the slowest answer
    let (mut done, mut slowest, mut analysed) = (0, Duration::ZERO, 0);
    let mut current = String::new();
    loop {
        match rx.recv_timeout(HANG) {
            Ok(Err(case)) => current = case,
            Ok(Ok((t, what))) => {
                done += 1;
                slowest = slowest.max(t);
                analysed += usize::from(what == "analysed");
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                panic!("no answer in {HANG:?} (a hang?) near `{current}`")
            }
        }
    }
    eprintln!(
        "{done} of {n} cases answered ({analysed} analysed, the rest refused), the slowest in {slowest:?}"
    );
    assert_eq!(done, n);
    // the loop is analysed, not only refused, in at least a quarter of the
    // cases (measured 429 of 1356 before the J and tau_g keys)
    assert!(analysed * 4 >= n, "{analysed} of {n} analysed");
    // and the two settings that hung are answered with an analysis
    for key in ["gains.c1", "gains.rho2"] {
        let mut s = Scenario::load("paper-sim").unwrap();
        s.set(key, "1e300").unwrap();
        let a = analyze_scenario(&s, Preset::Bsdfc).expect("analysed");
        assert!(a.spectral_radius > 1.0, "{key}: {}", a.spectral_radius);
    }
}
