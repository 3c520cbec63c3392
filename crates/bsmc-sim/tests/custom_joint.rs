//! A joint that is not the paper's, configured only through
//! `ControllerConfig::for_joint` (issue #16, acceptance 1): 3x the
//! Scorbot's inertia, half its drive gain, another deadzone, more friction,
//! a 1 kHz loop and a 0.1 rad reference (20x the paper's 5 mrad). Every
//! preset tracks it, and the linearised-loop analysis calls each derived
//! configuration stable.

use bsmc_core::{
    analyze, BacksteppingSmc, ControllerConfig, Deadzone, Gains, JointSpec, LinearizationOptions,
    NominalPlant, ObserverGains, Preset, Reference, Verdict, WorkingRange,
};
use bsmc_sim::{LinkParams, Plant};

const DT: f64 = 1e-3;
const AMPLITUDE: f64 = 0.1;
const FREQUENCY: f64 = 1.2566;
const Q0: f64 = std::f64::consts::FRAC_PI_2;

/// The test joint: the paper's link with 3x the mass (so 3x the inertia),
/// half the torque constant, a wider, asymmetric deadzone and 1.5x the
/// friction.
fn joint() -> LinkParams {
    let mut p = LinkParams::default();
    p.mass_kg *= 3.0;
    p.torque_constant_nm_per_a *= 0.5;
    p.deadzone = Deadzone {
        m_r: 0.9,
        m_l: 1.1,
        d_r_volts: 0.5,
        d_l_volts: -0.4,
    };
    p.friction.stribeck.f_c *= 1.5;
    p.friction.stribeck.f_s *= 1.5;
    p.friction.sigma2 *= 1.5;
    p
}

/// What the user writes: the joint's own constants, the paper's gains.
fn spec(preset: Preset) -> JointSpec<f64> {
    let p = joint();
    let j = p.inertia_kg_m2(p.mass_kg);
    JointSpec {
        dt_secs: DT,
        nominal: NominalPlant {
            b_hat: 1.0 / j,
            b_u_hat: p.torque_gain() / j,
            q0_rad: Q0,
        },
        friction: p.friction,
        deadzone: p.deadzone,
        gains: Gains::paper_simulation(),
        observer: ObserverGains::paper_simulation(),
        v_max_volts: 24.0,
        range: WorkingRange::sine(AMPLITUDE, FREQUENCY),
        preset,
    }
}

fn reference(t: f64) -> Reference<f64> {
    let w = FREQUENCY;
    Reference {
        y_d: Q0 + AMPLITUDE * (w * t).sin(),
        y_d_dot: AMPLITUDE * w * (w * t).cos(),
        y_d_ddot: -AMPLITUDE * w * w * (w * t).sin(),
    }
}

/// RMS tracking error over `[2, 10]` s and the largest `|e|` there.
fn track(cfg: ControllerConfig<f64, 7>) -> (f64, f64) {
    let mut ctl = BacksteppingSmc::new(cfg).unwrap();
    let mut plant = Plant::new(joint(), Q0, 1e-4);
    let (mut sum, mut n, mut peak) = (0.0, 0usize, 0.0f64);
    for k in 0..10_000 {
        let t = k as f64 * DT;
        let y = plant.measure();
        let r = reference(t);
        if t >= 2.0 {
            let e = y - r.y_d;
            sum += e * e;
            n += 1;
            peak = peak.max(e.abs());
        }
        let out = ctl.step(y, r);
        assert!(out.voltage.is_finite() && out.voltage.abs() <= 24.0);
        plant.advance(out.voltage, DT);
    }
    ((sum / n as f64).sqrt(), peak)
}

#[test]
fn every_preset_tracks_a_joint_of_its_own_and_the_analysis_calls_it_stable() {
    for preset in Preset::ALL {
        let cfg = ControllerConfig::<f64, 7>::for_joint(&spec(preset)).unwrap();
        let a = analyze(&cfg, &LinearizationOptions::default());
        assert_eq!(
            a.verdict(),
            Verdict::Stable,
            "{preset}: radius {}",
            a.radius
        );
        let (rms, peak) = track(cfg);
        println!(
            "{preset}: rms {:.3} mrad, peak {:.3} mrad, eta_theta {:.0}, radius {:.4}",
            rms * 1e3,
            peak * 1e3,
            cfg.fwnn2.rate,
            a.radius
        );
        // within 2.5 % of the amplitude in RMS, 10 % at the worst instant
        assert!(rms < 0.025 * AMPLITUDE, "{preset}: rms {rms}");
        assert!(peak < 0.1 * AMPLITUDE, "{preset}: peak {peak}");
    }
}

#[test]
fn the_derived_defaults_follow_the_joint() {
    let cfg = ControllerConfig::<f64, 7>::for_joint(&spec(Preset::Bsdfc)).unwrap();
    let paper = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    // a 1 kHz loop: the settle wait and the rejection count keep their durations
    assert_eq!(cfg.gate_settle_samples, 20);
    assert_eq!(cfg.gate.max_rejections, 50);
    // a 20x larger range: the gates open 20x wider, the rules sit over it
    assert!((cfg.friction.gate_rad - 0.02).abs() < 1e-12);
    assert_eq!(cfg.deadzone.gate_rad, Some(cfg.friction.gate_rad));
    let centres: Vec<f64> = cfg
        .fwnn2
        .network
        .rules
        .iter()
        .map(|r| r[0].centre)
        .collect();
    assert!((centres[0] + AMPLITUDE).abs() < 1e-12 && (centres[6] - AMPLITUDE).abs() < 1e-12);
    // the deadzone starts at the nominal one, its bounds around it
    assert_eq!(cfg.deadzone.initial.mr, 0.9);
    assert!((cfg.deadzone.initial.dml - 1.1 * -0.4).abs() < 1e-12);
    assert!(cfg.deadzone.bounds.mr.0 < 0.9 && cfg.deadzone.bounds.mr.1 > 0.9);
    // larger regressors: the friction laws slow down, the loop's own ceiling sets eta_theta
    assert!(cfg.friction.rates.eta_4 < paper.friction.rates.eta_4);
    let ceiling = bsmc_core::largest_stable(
        &cfg,
        &LinearizationOptions::default(),
        bsmc_core::Knob::FwnnRate,
        1e-6,
        1e9,
        200,
    )
    .unwrap();
    assert!((cfg.fwnn2.rate / ceiling - bsmc_core::FWNN_CEILING_FRACTION).abs() < 1e-6);
}

#[test]
fn the_paper_presets_are_uses_of_it_and_bad_joints_are_refused() {
    // for the Scorbot itself the derived rate lands next to the paper's tuned 1000
    let derived =
        ControllerConfig::<f64, 7>::for_joint(&JointSpec::paper_simulation(Preset::Bsdfc)).unwrap();
    let paper = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    println!("eta_theta derived for the Scorbot: {}", derived.fwnn2.rate);
    // every field other than the network, radius and rates is the same
    let mut same = derived;
    same.fwnn1 = paper.fwnn1;
    same.fwnn2 = paper.fwnn2;
    same.deadzone.rates = paper.deadzone.rates;
    same.friction.rates = paper.friction.rates;
    assert_eq!(same, paper);
    // named errors
    let mut bad = spec(Preset::Bsdfc);
    bad.range.position_rad = 0.0;
    let e = ControllerConfig::<f64, 7>::for_joint(&bad).unwrap_err();
    assert_eq!(e.field(), "range.position_rad");
    let mut bad = spec(Preset::Bsdfc);
    bad.nominal.b_u_hat = f64::NAN;
    assert_eq!(
        ControllerConfig::<f64, 7>::for_joint(&bad)
            .unwrap_err()
            .field(),
        "nominal.b_u_hat"
    );
    // no bristle damping: a valid friction model (sigma3 = 0, alpha's law idle)
    let mut nodamp = spec(Preset::Bsdfc);
    nodamp.friction.sigma1 = 0.0;
    let cfg = ControllerConfig::<f64, 7>::for_joint(&nodamp).unwrap();
    assert_eq!(cfg.friction.rates.eta_alpha, 0.0);
    // gains far too fast for the period: no stable rate exists
    let mut bad = spec(Preset::Bsdfc);
    bad.dt_secs = 0.05;
    bad.observer = ObserverGains { k1: 10.0, k2: 20.0 };
    let e = ControllerConfig::<f64, 7>::for_joint(&bad).unwrap_err();
    assert_eq!(e, bsmc_core::ConfigError::LoopUnstable, "{e}");
}

#[test]
fn the_paper_rates_sit_either_side_of_the_fraction() {
    let opts = LinearizationOptions::default();
    let fraction = |cfg: &ControllerConfig<f64, 7>| {
        let c = bsmc_core::largest_stable(cfg, &opts, bsmc_core::Knob::FwnnRate, 1e-6, 1e9, 200)
            .unwrap();
        println!(
            "ceiling {c:.0}, rate {}, fraction {:.3}",
            cfg.fwnn2.rate,
            cfg.fwnn2.rate / c
        );
        cfg.fwnn2.rate / c
    };
    let sim = fraction(&ControllerConfig::paper_simulation(Preset::Bsdfc));
    let exp = fraction(&ControllerConfig::paper_experiment(Preset::Bsdfc));
    assert!((0.2..0.22).contains(&sim), "{sim}");
    assert!((0.29..0.31).contains(&exp), "{exp}");
    assert!(sim < bsmc_core::FWNN_CEILING_FRACTION && bsmc_core::FWNN_CEILING_FRACTION < exp);
}
