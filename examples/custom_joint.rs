//! Commissioning a joint that is not the Scorbot's, end to end in Rust:
//! **identify -> configure -> analyze -> control**.
//!
//! The "rig" here is the simulator with constants the program pretends not
//! to know (3x the Scorbot's inertia, half its drive gain, its own deadzone
//! and more friction), run at 1 kHz around the vertical point. On a real
//! joint the same steps read the encoder and write the drive instead.
//!
//! 1. *Excite*: a safe closed-loop experiment ([`design_excitation`]: steps,
//!    slow ramps and a chirp within a 12 V limit), tracked by a cautious
//!    controller configured from the data sheet's rough guess (the BC preset,
//!    no deadzone inverse, so the voltage sweeps slowly through the
//!    deadzone); record time, applied voltage and angle.
//! 2. *Identify* ([`identify`]): least squares with standard errors of the
//!    input gain, friction, gravity and the deadzone.
//! 3. *Configure* ([`ControllerConfig::for_joint`]) from the identified
//!    constants; *analyze* the sampled loop ([`analyze`]).
//! 4. *Control*: BSDFC tracks a 0.15 rad sine.
//!
//! ```sh
//! cargo run --release --example custom_joint
//! ```
//!
//! Exits non-zero if a step fails (identification off by more than 10 % in
//! `b_u`, 30 % in Coulomb friction or 0.2 V in a breakpoint, an unstable
//! configuration, or tracking worse than 3 % of the amplitude); the test
//! script runs it.

use std::process::ExitCode;

use bsmc_core::{
    analyze, BacksteppingSmc, ControllerConfig, Deadzone, Gains, JointSpec, LinearizationOptions,
    NominalPlant, ObserverGains, Preset, Reference, Verdict, WorkingRange,
};
use bsmc_sim::{
    design_excitation, identify, AccelModel, ExciteSpec, IdentifyOptions, LinkParams, Plant,
    RunData,
};

const DT: f64 = 1e-3;
const Q0: f64 = std::f64::consts::FRAC_PI_2;

/// The rig's truth (unknown to the program but for the final comparison).
fn rig() -> LinkParams {
    let paper = LinkParams::default();
    let mut friction = paper.friction;
    friction.stribeck.f_c *= 1.5;
    friction.stribeck.f_s *= 1.5;
    friction.sigma2 *= 1.5;
    LinkParams {
        mass_kg: 3.0 * paper.mass_kg,
        torque_constant_nm_per_a: 0.5 * paper.torque_constant_nm_per_a,
        deadzone: Deadzone {
            m_r: 1.0,
            m_l: 1.0,
            d_r_volts: 0.5,
            d_l_volts: -0.4,
        },
        friction,
        encoder_resolution_rad: 1e-4,
        ..paper
    }
}

/// The joint's inertia from its CAD model (kg m^2): identification gives
/// everything per unit inertia, so the physical values need one `J`.
fn inertia() -> f64 {
    let r = rig();
    r.inertia_kg_m2(r.mass_kg)
}

/// A spec from nominal constants in acceleration units (per unit inertia).
fn spec(model: &AccelModel, preset: Preset, range: WorkingRange<f64>) -> JointSpec<f64> {
    let j = inertia();
    let b_u = model.b_u();
    let mut friction = LinkParams::default().friction;
    friction.stribeck.f_c = j * model.a_c;
    friction.stribeck.f_s = j * model.a_c * (0.06 / 0.054);
    friction.sigma2 = j * model.a_v;
    // the breakaway deflection follows the identified F_c (MODEL.md section 8)
    friction.z_ba = 0.5 * friction.stribeck.f_c / friction.sigma0;
    JointSpec {
        dt_secs: DT,
        nominal: NominalPlant {
            b_hat: 1.0 / j,
            b_u_hat: b_u,
            q0_rad: Q0,
        },
        friction,
        deadzone: Deadzone {
            m_r: model.b_r / b_u,
            m_l: model.b_l / b_u,
            d_r_volts: model.d_r.max(0.0),
            d_l_volts: model.d_l.min(0.0),
        },
        gains: Gains::paper_simulation(),
        observer: ObserverGains::paper_simulation(),
        v_max_volts: 24.0,
        range,
        preset,
    }
}

/// Runs `ctl` on the rig along a reference, returning the record and the
/// RMS error after `score_from` seconds.
fn run(
    ctl: &mut BacksteppingSmc<f64, 7>,
    steps: usize,
    reference: impl Fn(f64) -> Reference<f64>,
    score_from: f64,
) -> (RunData, f64) {
    let mut plant = Plant::new(rig(), Q0, 1e-4);
    let mut rec = RunData {
        name: "rig".into(),
        t: Vec::with_capacity(steps),
        volts: Vec::with_capacity(steps),
        y: Vec::with_capacity(steps),
    };
    let (mut sq, mut n) = (0.0, 0usize);
    for k in 0..steps {
        let t = k as f64 * DT;
        let y = plant.measure();
        let r = reference(t);
        let v = ctl.step(y, r).voltage;
        if t >= score_from {
            sq += (y - r.y_d).powi(2);
            n += 1;
        }
        rec.t.push(t);
        rec.volts.push(v);
        rec.y.push(y);
        plant.advance(v, DT);
    }
    (rec, (sq / n.max(1) as f64).sqrt())
}

fn main() -> ExitCode {
    match commission() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("custom_joint: {e}");
            ExitCode::FAILURE
        }
    }
}

fn commission() -> Result<(), Box<dyn std::error::Error>> {
    // 0. the data sheet's guess: the paper's link scaled by the CAD inertia,
    // input gain 30 % optimistic, the paper's deadzone and friction
    let truth = {
        let r = rig();
        let j = inertia();
        AccelModel {
            b_r: r.deadzone.m_r * r.torque_gain() / j,
            b_l: r.deadzone.m_l * r.torque_gain() / j,
            a_g: r.mass_kg * r.length_m * r.gravity_m_s2 / j,
            a_c: r.friction.stribeck.f_c / j,
            a_v: r.friction.sigma2 / j,
            d_r: r.deadzone.d_r_volts,
            d_l: r.deadzone.d_l_volts,
        }
    };
    let guess = AccelModel {
        b_r: 1.3 * truth.b_r,
        b_l: 1.3 * truth.b_l,
        a_c: 0.054 / inertia(),
        a_v: 2.3 / inertia(),
        d_r: 0.3,
        d_l: -0.32,
        ..truth
    };

    // 1. excite: a closed-loop experiment within 12 V
    let excite = ExciteSpec {
        q0_rad: Q0,
        v_limit_volts: 12.0,
        amplitude_rad: 0.2,
        dt_secs: DT,
        ..ExciteSpec::default()
    };
    let ex = design_excitation(&excite, &guess)?;
    let mut cautious = spec(&guess, Preset::Bc, WorkingRange::sine(0.2, 1.0));
    cautious.v_max_volts = excite.v_limit_volts;
    let mut ctl = BacksteppingSmc::new(ControllerConfig::for_joint(&cautious)?)?;
    let at = |t: f64| {
        let k = ((t / DT).round() as usize).min(ex.t.len() - 1);
        Reference {
            y_d: Q0 + ex.y_d[k],
            y_d_dot: ex.y_d_dot[k],
            y_d_ddot: ex.y_d_ddot[k],
        }
    };
    let (record, _) = run(&mut ctl, ex.t.len(), at, 0.0);
    println!(
        "1. excited {:.0} s within {} V ({} samples, encoder 1e-4 rad)",
        ex.duration_secs(),
        excite.v_limit_volts,
        record.t.len()
    );

    // 2. identify
    let fit = identify(&[record], &IdentifyOptions::default())?;
    let m = fit.model;
    println!("2. identified (estimate +- standard error, truth):");
    for (e, t) in fit.estimates().iter().zip(truth.to_array()) {
        println!(
            "   {:>4} = {:>9.4} +- {:.1e} {:<10} (truth {:.4})",
            e.name, e.value, e.std_error, e.unit, t
        );
    }
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let within = rel(m.b_u(), truth.b_u()) < 0.10
        && rel(m.a_c, truth.a_c) < 0.30
        && (m.d_r - truth.d_r).abs() < 0.2
        && (m.d_l - truth.d_l).abs() < 0.2;
    if !within {
        return Err(
            "the identified constants are off by more than 10 % (b_u), 30 % (F_c) or 0.2 V".into(),
        );
    }

    // 3. configure from what was identified, and analyze
    let (amplitude, frequency) = (0.15, 1.2566);
    let range = WorkingRange::sine(amplitude, frequency);
    let cfg = ControllerConfig::for_joint(&spec(&m, Preset::Bsdfc, range))?;
    let a = analyze(&cfg, &LinearizationOptions::default());
    println!(
        "3. configured: eta_theta {:.0}, d2 {:.3}, phi {:.4}; analysis {:?} (spectral radius {:.4})",
        cfg.fwnn2.rate,
        cfg.damping_scale(),
        cfg.phi(),
        a.verdict(),
        a.radius
    );
    if a.verdict() != Verdict::Stable {
        return Err("the derived configuration is not stable".into());
    }

    // 4. control
    let sine = |t: f64| {
        let w = frequency;
        Reference {
            y_d: Q0 + amplitude * (w * t).sin(),
            y_d_dot: amplitude * w * (w * t).cos(),
            y_d_ddot: -amplitude * w * w * (w * t).sin(),
        }
    };
    let mut ctl = BacksteppingSmc::new(cfg)?;
    let (_, rms) = run(&mut ctl, 10_000, sine, 2.0);
    println!(
        "4. BSDFC tracks the {amplitude} rad sine: RMS error {:.3} mrad ({:.2} % of the amplitude)",
        rms * 1e3,
        100.0 * rms / amplitude
    );
    if rms > 0.03 * amplitude {
        return Err("tracking worse than 3 % of the amplitude".into());
    }
    Ok(())
}
