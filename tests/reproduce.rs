//! `bsmc reproduce` (without its MCAP logs, ~3 s in release): the report
//! defines every column it uses, states every claim as a measured verdict,
//! captions every figure, keeps the figures small and marks the disturbances;
//! and the committed copy in docs/ carries the same claims and verdicts.

use std::path::Path;

use bsmc::reproduce::{reproduce, Options, Progress};

fn claims_and_verdicts(report: &str) -> Vec<String> {
    report
        .lines()
        .filter(|l| l.contains("**Claim**") || l.contains("**Verdict: "))
        .map(|l| {
            // the verdict word, not the numbers after it
            l.split(" — ").next().unwrap_or(l).trim().to_string()
        })
        .collect()
}

#[test]
fn the_report_defines_its_columns_judges_every_claim_and_captions_every_figure() {
    let out = std::env::temp_dir().join(format!("bsmc-reproduce-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    reproduce(
        &out,
        Options {
            progress: Progress::Hidden,
            logs: false,
        },
    )
    .unwrap();
    assert!(!out.join("logs").exists(), "no logs without Options::logs");
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();

    // every column of the comparison table is defined in the Columns section
    let columns = report
        .split("## Columns")
        .nth(1)
        .and_then(|s| s.split("\n## ").next())
        .expect("a Columns section");
    let header = report
        .lines()
        .find(|l| l.starts_with("| preset | sensor | RMS error"))
        .unwrap();
    for col in header.split('|').map(str::trim).filter(|c| !c.is_empty()) {
        if col == "preset" {
            continue;
        }
        let name = col.split(" (").next().unwrap();
        assert!(
            columns.contains(&format!("| {name} |")),
            "column {name:?} not defined"
        );
    }
    for name in [
        "saturated",
        "spectral radius",
        "final mr, ml, dmr, dml",
        "friction NRMSE",
    ] {
        assert!(
            columns.contains(&format!("| {name} |")),
            "{name:?} not defined"
        );
    }
    assert!(columns.contains("[2 s") || columns.contains("2 s in every paper scenario"));

    // the verdicts: the paper's figures and the README's statements
    let verdicts = report
        .split("## Verdicts")
        .nth(1)
        .and_then(|s| s.split("\n## ").next())
        .expect("a Verdicts section");
    let n = verdicts.matches("**Verdict: ").count();
    assert!(n >= 15, "{n} verdicts");
    for fig in [
        "Fig. 3(a)",
        "Fig. 4(a)",
        "Fig. 4(b)",
        "Fig. 4(c)",
        "Fig. 5",
        "Fig. 6(a)",
        "Fig. 8",
    ] {
        assert!(verdicts.contains(fig), "no verdict on {fig}");
    }
    assert!(verdicts.contains("(README)"));
    for l in verdicts.lines().filter(|l| l.contains("**Verdict: ")) {
        assert!(
            [
                "REPRODUCED",
                "PARTLY REPRODUCED",
                "NOT REPRODUCED",
                "CONFIRMED",
                "DIFFERS"
            ]
            .iter()
            .any(|w| l.contains(&format!("**Verdict: {w}**"))),
            "{l}"
        );
    }
    assert!(report.contains("## Against the paper"));
    // the paper's scenarios with a 16-bit encoder beside the ideal rows
    // (issue 29), and the encoder study with one sentence per plant
    assert_eq!(
        report
            .lines()
            .filter(|l| l.starts_with("| BSDFC | 16-bit |"))
            .count(),
        8
    );
    let encoder = &report[report.find("## Which encoder?").expect("encoder section")..];
    for plant in [
        "link (n = 2",
        "motor-link (n = 3)",
        "flexible joint (n = 4)",
    ] {
        assert!(
            encoder.contains(&format!("- The {plant}")),
            "{plant}: no encoder sentence"
        );
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["verdicts"].as_array().unwrap().len(), n);

    // every figure exists, is small, and has a caption right under it
    let lines: Vec<&str> = report.lines().collect();
    let mut figures = 0;
    for (i, l) in lines.iter().enumerate() {
        if let Some(rest) = l.strip_prefix("![") {
            let rel = rest.split("](").nth(1).unwrap().trim_end_matches(')');
            let path = out.join(rel);
            let size = std::fs::metadata(&path).unwrap().len();
            assert!(size < 400_000, "{rel}: {size} bytes");
            let caption = lines[i + 2];
            assert!(
                caption.starts_with('*') && caption.len() > 200,
                "{rel}: caption {caption:?}"
            );
            figures += 1;
        }
    }
    // 32 of the paper scenarios, 2 of the order-n plants, the encoder figure
    assert_eq!(figures, 35);
    // the order-n section: both plants, both modes, every preset, the step
    // cost per mode, and a verdict per plant and mode on the paper's claim
    let order_n = &report[report
        .find("## Order n: motor-link and flexible-joint")
        .unwrap()..];
    for plant in ["motor-link (n = 3", "flexible-joint (n = 4"] {
        assert!(order_n.contains(&format!("### {plant}")), "{plant}");
    }
    for mode in ["exact", "command-filtered"] {
        assert_eq!(
            order_n.matches(&format!("| BSDFC | {mode} |")).count(),
            2,
            "{mode}"
        );
    }
    assert!(order_n.contains("### Step cost per derivative mode"));
    assert_eq!(
        report
            .matches("**Claim** (paper's claim at order n")
            .count(),
        4
    );
    // the deadzone figure of the horizontal link explains why its curves coincide
    let dz = lines
        .iter()
        .position(|l| l.contains("(figures/deadzone-paper-sim.svg)"))
        .unwrap();
    assert!(lines[dz + 2].contains("never enters the deadzone"));
    // disturbance events are marked and the legend names them
    let svg = std::fs::read_to_string(out.join("figures/tracking-error-paper-sim-disturbed.svg"))
        .unwrap();
    for text in [
        "+0.5 V",
        "+1.795 kg",
        "voltage pulse",
        "payload change",
        "BSDFC",
    ] {
        assert!(svg.contains(text), "{text} missing");
    }

    // the committed report (scripts/figures.sh) makes the same claims with the same verdicts
    let committed =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/REPORT.md"))
            .unwrap();
    assert_eq!(
        claims_and_verdicts(&committed),
        claims_and_verdicts(&report),
        "docs/REPORT.md is out of date: run scripts/figures.sh"
    );
    let _ = std::fs::remove_dir_all(&out);
}
