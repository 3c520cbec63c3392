//! `docs/SCENARIOS.md` is the key reference generated from the scenario
//! schema (`bsmc scenarios keys`): every key the loader accepts is in it with
//! its default, and nothing else. Regenerate after a schema change with
//!
//! ```sh
//! BSMC_BLESS=1 cargo test --release --test scenario_docs
//! ```

#[test]
fn scenarios_md_is_the_generated_key_reference() {
    let text = bsmc_sim::key_reference_markdown();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/SCENARIOS.md");
    if std::env::var_os("BSMC_BLESS").is_some() {
        std::fs::write(path, &text).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(path).expect("docs/SCENARIOS.md missing");
    assert!(
        committed == text,
        "docs/SCENARIOS.md is stale: regenerate with `BSMC_BLESS=1 cargo test --release --test scenario_docs`"
    );
}

#[test]
fn every_scalar_key_of_the_default_scenario_is_documented() {
    // independent of the generator: walk the serialized default scenario
    let text = bsmc_sim::key_reference_markdown();
    let root = toml::Value::try_from(bsmc_sim::Scenario::default()).unwrap();
    let mut keys = Vec::new();
    fn walk(prefix: &str, v: &toml::Value, keys: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&p, x, keys);
                }
            }
            _ => keys.push(prefix.to_string()),
        }
    }
    walk("", &root, &mut keys);
    assert!(keys.len() > 60, "{}", keys.len());
    for k in &keys {
        // a scalar is a row; an array of tables has its own section
        let documented =
            text.contains(&format!("| `{k}` |")) || text.contains(&format!("`[[{k}]]`"));
        assert!(documented, "`{k}` is not documented");
    }
    // and the fields of a fault entry, which the default scenario has none of
    for f in ["kind", "start_secs", "end_secs", "value", "period_secs"] {
        assert!(text.contains(&format!("| `faults.{f}` |")), "faults.{f}");
    }
}

#[test]
fn my_joint_sets_every_plant_key_and_runs() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/my-joint.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let written: toml::Table = toml::from_str(&text).unwrap();
    let plant = written["plant"].as_table().unwrap();
    let all = toml::Value::try_from(bsmc_sim::Scenario::default()).unwrap();
    for key in all["plant"].as_table().unwrap().keys() {
        assert!(
            plant.contains_key(key),
            "my-joint.toml does not set plant.{key}"
        );
    }
    let s = bsmc_sim::Scenario::load(path).unwrap();
    for p in bsmc_core::Preset::ALL {
        let m = bsmc_sim::run(&s, p, bsmc_sim::RunOptions::default())
            .unwrap()
            .metrics;
        assert!(!m.diverged && m.rms_error_rad.unwrap() < 1e-3, "{p}: {m:?}");
    }
}
