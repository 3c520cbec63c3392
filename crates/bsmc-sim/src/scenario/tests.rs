//! Unit tests of scenario parsing, overrides and error messages.

use super::*;

#[test]
fn every_shipped_scenario_parses() {
    for name in Scenario::shipped_names() {
        let s = Scenario::load(name).unwrap();
        assert_eq!(s.name, name);
    }
}

#[test]
fn unknown_key_names_key_and_line() {
    let e = Scenario::from_toml(
        "duration_secs = 3.0\n[gains]\nc1 = 3.0\nc3 = 4.0\n",
        "x.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("c3") && e.contains("line 4"), "{e}");
    let e = Scenario::from_toml("[gains]\nc1 = \"fast\"\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2") && e.contains("`gains.c1`"), "{e}");
}

#[test]
fn bad_value_names_key() {
    let e = Scenario::from_toml("[gains]\nc1 = -3.0\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("gains.c1"), "{e}");
    let e = Scenario::from_toml("[plant]\nv_s = 0.0\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("plant.v_s"), "{e}");
    // core field paths map to the keys the user wrote
    for (text, key) in [
        ("[adaptation]\nm_theta = 0.0\n", "adaptation.m_theta"),
        ("[adaptation]\neta_theta = -1.0\n", "adaptation.eta_theta"),
        (
            "[controller]\ndeadzone_gate_rad = -1e-3\n",
            "controller.deadzone_gate_rad",
        ),
        (
            "[controller]\nfriction_gate_rad = -1e-3\n",
            "controller.friction_gate_rad",
        ),
        // the controller's model is checked like the plant, under its own keys
        ("[nominal]\nF_c = -1.0\n", "nominal.F_c"),
        ("[nominal]\nsigma1 = -1.0\n", "nominal.sigma1"),
        ("[nominal]\nm = 0.0\n", "nominal.m"),
        ("[nominal]\nF_s = 0.02\n", "nominal.z_ba_fraction"),
        ("[plant]\nF_s = 0.02\n", "plant.z_ba_fraction"),
    ] {
        let e = Scenario::from_toml(text, "x.toml").unwrap_err().to_string();
        assert!(e.contains(key), "{text}: {e}");
    }
    let e = Scenario::from_toml("duration_secs = 1e9\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("duration_secs"), "{e}");
}

#[test]
fn set_overrides_and_rejects() {
    let mut s = Scenario::load("paper-sim").unwrap();
    s.set("gains.c1", "30").unwrap();
    assert_eq!(s.gains.c1, 30.0);
    s.set("plant.friction_model", "lugre").unwrap();
    assert_eq!(s.plant.friction_model, FrictionModel::Lugre);
    s.set("controller.damping_scale", "1").unwrap();
    assert_eq!(s.controller.damping_scale, DampingSpec::Value(1.0));
    s.set("controller.damping_scale", "rule").unwrap();
    assert_eq!(
        s.controller.damping_scale,
        DampingSpec::Rule(DampingRule::Rule)
    );
    s.set("controller.damping_scale", "per-preset-rule")
        .unwrap();
    assert_eq!(
        s.controller.damping_scale,
        DampingSpec::Rule(DampingRule::PerPresetRule)
    );
    s.set("controller.deadzone_gate_rad", "off").unwrap();
    assert_eq!(s.controller.deadzone_gate_rad, GateSpec::Off(OffWord::Off));
    s.set("controller.freeze_when_saturated", "none").unwrap();
    assert_eq!(s.controller.freeze_when_saturated, Freeze::None);
    // an optional key left unset can be set, and a bad one is named
    s.set("nominal.m", "4").unwrap();
    assert_eq!(s.nominal.m, Some(4.0));
    let e = s.set("nominal.mass", "4").unwrap_err().to_string();
    assert!(e.contains("nominal.mass") && e.contains("unknown"), "{e}");
    let e = s.set("nominal.F_c", "-1").unwrap_err().to_string();
    assert!(e.contains("nominal.F_c"), "{e}");
    for (k, v) in [
        ("gains.c9", "1"),
        ("gains.c1", "-1"),
        ("gains.c1", "abc"),
        ("gains", "1"),
        ("plant.v_s", "nan"),
    ] {
        let e = s.set(k, v).unwrap_err().to_string();
        assert!(e.contains(k), "{k}={v}: {e}");
    }
    assert_eq!(s.gains.c1, 30.0, "a failed set changes nothing");
}

#[test]
fn keys_that_depend_on_each_other_can_be_set_in_either_order() {
    let csv = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/pick-and-place.csv"
    );
    let file = format!("\"{csv}\"");
    let kind = ("reference.kind", "csv");
    let path = ("reference.file", file.as_str());
    let base = Scenario::load("paper-sim").unwrap();
    let mut a = base.clone();
    a.set_all(&[kind, path]).unwrap();
    let mut b = base.clone();
    b.set_all(&[path, kind]).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.reference.kind, ReferenceKind::Csv);
    assert!((a.reference_at(2.5).y_d - 0.15).abs() < 1e-9);
    // one at a time, the kind alone is an error, and nothing changes
    let mut c = base.clone();
    let e = c.set("reference.kind", "csv").unwrap_err().to_string();
    assert!(e.contains("reference.file"), "{e}");
    assert_eq!(c, base);
    let e = c
        .set_all(&[kind, ("reference.file", "\"no/such.csv\"")])
        .unwrap_err()
        .to_string();
    assert!(e.contains("no/such.csv"), "{e}");
    assert_eq!(c, base);
}
