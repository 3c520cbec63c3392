#![allow(clippy::unwrap_used)]

use super::params::reflect;
use super::*;
use crate::{analyze_scenario, run, RunOptions};
use bsmc_core::Preset;

const MY_JOINT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/my-joint.toml");

fn tuner(name: &str, evaluations: usize, seed: u64) -> Tuner {
    let s = Scenario::load(name).unwrap();
    let mut spec = TuneSpec::new(&s, Preset::Bsdfc);
    spec.evaluations = evaluations;
    spec.seed = seed;
    Tuner::new(s, spec).unwrap()
}

/// Runs the tuner to its end, evaluating each batch in `order` (a
/// permutation function of the batch length).
fn drive(t: &mut Tuner, reverse: bool) {
    while let Some(batch) = t.ask() {
        let mut evals: Vec<Evaluation> = batch
            .iter()
            .map(|c| evaluate(t.base(), t.spec().preset, c, &t.spec().screen))
            .collect();
        if reverse {
            evals.reverse();
        }
        t.tell(evals).unwrap();
    }
}

#[test]
fn coordinates_round_trip_and_reflect_into_the_box() {
    let p = TuneParam::log("gains.c1", 2.5, 250.0);
    assert!((p.value(p.coordinate(25.0)) - 25.0).abs() < 1e-9);
    assert_eq!(p.value(0.0), 2.5);
    assert_eq!(p.value(1.0), 250.0);
    // reflected: 1.2 is 0.8, -0.3 is 0.3
    assert_eq!(p.value(1.2), p.value(0.8));
    assert_eq!(p.value(-0.3), p.value(0.3));
    assert_eq!(reflect(f64::NAN), 0.5);
    let lin = TuneParam::parse("order_n.damping_beyond_step2=0:1").unwrap();
    assert!(!lin.log);
    assert_eq!(lin.value(0.25), 0.25);
    assert!(TuneParam::parse("gains.c1=5").is_err());
    assert!(TuneParam::parse("gains.c1=9:5").is_err());
    assert!(TuneParam::parse("gains.c1=x:5").is_err());
}

#[test]
fn the_first_batch_is_the_shipped_gains_and_a_batch_is_told_whole() {
    let mut t = tuner("paper-sim", 10, 1);
    let first = t.ask().unwrap();
    assert_eq!(first.len(), 1);
    // the scenario as it is (no value rounded or clamped)
    assert!(first[0].assignments.is_empty());
    // asked again before telling: the same batch
    assert_eq!(t.ask().unwrap(), first);
    assert!(t.tell(vec![]).is_err());
    let e = evaluate(t.base(), Preset::Bsdfc, &first[0], &t.spec().screen);
    t.tell(vec![e]).unwrap();
    let second = t.ask().unwrap();
    assert_eq!(second[0].index, 1);
    assert!(t.tell(vec![]).is_err(), "a partial batch is refused");
}

#[test]
fn unknown_and_rule_keys_are_refused_before_the_search() {
    let s = Scenario::load("paper-sim").unwrap();
    let mut spec = TuneSpec::new(&s, Preset::Bsdfc);
    spec.params = vec![TuneParam::log("gains.nope", 1.0, 2.0)];
    let e = Tuner::new(s.clone(), spec.clone()).unwrap_err();
    assert!(e.to_string().contains("gains.nope"), "{e}");
    spec.params = vec![TuneParam::log("controller.boundary_layer", 1e-3, 1.0)];
    assert!(Tuner::new(s.clone(), spec.clone()).is_err(), "a rule word");
    spec.params = vec![TuneParam::log("gains.c1", 1.0, 2.0); 2];
    assert!(Tuner::new(s, spec).is_err(), "a key twice");
}

#[test]
fn an_unstable_candidate_is_rejected_by_the_analysis_not_simulated() {
    let s = Scenario::load("paper-sim").unwrap();
    // an observer far too slow for the loop
    let c = Candidate {
        index: 1,
        assignments: vec![("gains.k1".into(), 0.5), ("gains.k2".into(), 0.01)],
    };
    let e = evaluate(&s, Preset::Bsdfc, &c, &Screen::default());
    match e.outcome {
        Err(Rejection::Unstable { radius, .. }) => {
            assert!(radius.is_none_or(|r| r > 0.999), "{radius:?}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_baselines_unstable_candidate_is_rejected_by_its_loops_analysis() {
    // three samples late and forty times the shipped bandwidth: the PID's
    // linear loop grows (radius 1.7); refused before its run
    let mut s = Scenario::load("paper-sim").unwrap();
    s.set_all(&[("sensor.latency_samples", "3")]).unwrap();
    let c = Candidate {
        index: 1,
        assignments: vec![("baseline.pid_omega_rad_s".into(), 400.0)],
    };
    let e = evaluate(&s, crate::Baseline::Pid, &c, &Screen::default());
    match e.outcome {
        Err(Rejection::Unstable { radius, verdict }) => {
            assert!(radius.is_some_and(|r| r > 1.0), "{radius:?}");
            assert_eq!(verdict, "unstable");
        }
        other => panic!("{other:?}"),
    }
    // the shipped gains pass the screen, with their radius
    let ok = evaluate(
        &Scenario::load("paper-sim").unwrap(),
        crate::Baseline::Pid,
        &Candidate {
            index: 0,
            assignments: vec![],
        },
        &Screen::default(),
    );
    let radius = ok.outcome.expect("shipped PID").radius.unwrap();
    assert!(radius > 0.99 && radius < 0.999, "{radius}");
}

#[test]
fn the_same_seed_gives_the_same_result_whatever_the_evaluation_order() {
    let mut a = tuner(MY_JOINT, 25, 7);
    let mut b = tuner(MY_JOINT, 25, 7);
    drive(&mut a, false);
    drive(&mut b, true);
    assert_eq!(a.told(), b.told());
    assert_eq!(a.best(), b.best());
    let mut c = tuner(MY_JOINT, 25, 8);
    drive(&mut c, false);
    assert_ne!(a.told()[1], c.told()[1], "another seed, other candidates");
}

#[test]
fn tuning_lowers_the_rms_error_of_my_joint_and_keeps_it_stable() {
    let mut t = tuner(MY_JOINT, 60, 1);
    drive(&mut t, false);
    let (_, shipped) = t.shipped().unwrap();
    let (best_c, best) = t.best().unwrap();
    let s0 = shipped.outcome.as_ref().unwrap();
    let s1 = best.outcome.as_ref().unwrap();
    assert!(best_c.index > 0, "no candidate beat the shipped gains");
    assert!(
        s1.rms_error_rad < s0.rms_error_rad,
        "{} !< {}",
        s1.rms_error_rad,
        s0.rms_error_rad
    );
    // the tuned scenario re-runs to the same number and is stable
    let tuned = t.best_scenario().unwrap();
    let a = analyze_scenario(&tuned, Preset::Bsdfc).unwrap();
    assert_eq!(a.verdict, "stable");
    let m = run(&tuned, Preset::Bsdfc, RunOptions::default())
        .unwrap()
        .metrics;
    assert_eq!(m.rms_error_rad, Some(s1.rms_error_rad));
}

#[test]
fn a_perturbed_plant_moves_the_truth_and_keeps_the_controllers_model() {
    let s = Scenario::load(MY_JOINT).unwrap();
    let p = Perturbation {
        inertia: 1.1,
        payload: 1.2,
        friction: 0.5,
        deadzone: 1.3,
    };
    let t = p.apply(&s).unwrap();
    let (c0, c1) = (
        s.controller_config(Preset::Bsdfc).unwrap(),
        t.controller_config(Preset::Bsdfc).unwrap(),
    );
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
    assert!(close(c0.nominal.b_u_hat, c1.nominal.b_u_hat));
    assert!(close(c0.nominal.b_hat, c1.nominal.b_hat));
    let (l0, l1) = (s.link_params(), t.link_params());
    assert!(close(l1.mass_kg, 1.2 * l0.mass_kg));
    assert!(close(
        l1.inertia_kg_m2(l1.mass_kg),
        1.2 * 1.1 * l0.inertia_kg_m2(l0.mass_kg)
    ));
    assert!(close(
        l1.friction.stribeck.f_c,
        0.5 * l0.friction.stribeck.f_c
    ));
    assert!(close(l1.deadzone.d_r_volts, 1.3 * l0.deadzone.d_r_volts));
    // the order-n plants keep their model too
    let m = Scenario::load("flexible-joint").unwrap();
    let mt = p.apply(&m).unwrap();
    let (a, b) = (
        m.strict_config::<4>(Preset::Bsdfc).unwrap(),
        mt.strict_config::<4>(Preset::Bsdfc).unwrap(),
    );
    assert!(close(a.nominal.b_u_hat, b.nominal.b_u_hat));
}

#[test]
fn halton_plants_are_deterministic_inside_the_spread_and_held_out_sets_differ() {
    let sp = Spread::default();
    let a = Perturbation::halton(8, 0, &sp);
    assert_eq!(a, Perturbation::halton(8, 0, &sp));
    for p in &a {
        assert!((p.inertia - 1.0).abs() <= sp.inertia);
        assert!((p.payload - 1.0).abs() <= sp.payload);
        assert!((p.friction - 1.0).abs() <= sp.friction);
        assert!((p.deadzone - 1.0).abs() <= sp.deadzone);
    }
    let held_out = Perturbation::halton(8, 1000, &sp);
    assert!(a.iter().all(|p| !held_out.contains(p)));
}

#[test]
fn the_robust_score_is_the_worst_over_the_plants() {
    let s = Scenario::load(MY_JOINT).unwrap();
    let c = Candidate {
        index: 1,
        assignments: vec![("gains.c1".into(), 40.0)],
    };
    let plain = evaluate(&s, Preset::Bsdfc, &c, &Screen::default());
    let screen = Screen {
        robust: Perturbation::halton(3, 0, &Spread::default()),
        ..Screen::default()
    };
    let robust = evaluate(&s, Preset::Bsdfc, &c, &screen);
    let (p, r) = (plain.outcome.unwrap(), robust.outcome.unwrap());
    assert_eq!(r.nominal_rms_error_rad, p.rms_error_rad);
    // each plant alone: they differ from the scenario's own, and the robust
    // score is the worst of all
    let mut worst = p.rms_error_rad;
    for q in &screen.robust {
        let t = q.apply(&s).unwrap();
        let e = evaluate(&t, Preset::Bsdfc, &c, &Screen::default());
        let rms = e.outcome.unwrap().rms_error_rad;
        assert_ne!(rms, p.rms_error_rad, "{q:?}");
        worst = worst.max(rms);
    }
    assert_eq!(r.rms_error_rad, worst);
    assert!(r.max_error_rad >= p.max_error_rad);
}

#[test]
fn a_range_without_the_scenarios_value_is_widened_to_hold_it() {
    // the experiment's K1 = 70 lies beyond the default 0.5 .. 50
    let s = Scenario::load("paper-experiment").unwrap();
    let mut spec = TuneSpec::new(&s, Preset::Bsdfc);
    spec.evaluations = 2;
    let t = Tuner::new(s, spec).unwrap();
    let k1 = t
        .spec()
        .params
        .iter()
        .find(|p| p.key == "gains.K1")
        .unwrap();
    assert_eq!((k1.lo, k1.hi), (0.5, 70.0));
}

#[test]
fn a_run_too_short_for_the_metrics_window_is_refused_up_front() {
    let s = Scenario::load("paper-sim").unwrap();
    let mut spec = TuneSpec::new(&s, Preset::Bsdfc);
    spec.screen.t_end = Some(s.metrics_start_secs);
    assert!(Tuner::new(s.clone(), spec.clone()).is_err());
    spec.screen.t_end = Some(-1.0);
    assert!(Tuner::new(s, spec).is_err());
}
