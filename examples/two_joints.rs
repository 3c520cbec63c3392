//! Two joints, two controllers, one loop, written as firmware writes it:
//! the controllers live in a fixed array, the tick function takes and
//! returns fixed-size arrays, and nothing in it allocates or can panic
//! (`bsmc-core` is `no_std`; only this file's simulated rig and its printing
//! use `std`). Each joint has its own constants and its own
//! [`ControllerConfig::for_joint`] configuration, in single precision as a
//! Cortex-M4F would run it.
//!
//! ```sh
//! cargo run --release --example two_joints
//! ```
//!
//! Prints each joint's RMS tracking error and exits non-zero if either
//! fails to track (the test script runs it).

use std::process::ExitCode;

use bsmc_core::{
    BacksteppingSmc, ConfigError, ControllerConfig, Deadzone, ElastoPlastic, Gains, JointSpec,
    NominalPlant, ObserverGains, Preset, Reference, WorkingRange,
};
use bsmc_sim::{LinkParams, Plant};

/// The loop period: 1 kHz.
const DT: f32 = 1e-3;
const JOINTS: usize = 2;

/// A joint's constants as its data sheet (or `bsmc identify`) gives them.
struct Joint {
    name: &'static str,
    params: LinkParams,
    q0: f64,
    amplitude: f64,
    frequency: f64,
}

fn joints() -> [Joint; JOINTS] {
    // a shoulder: the paper's link, vertical, a 0.2 rad sine
    let shoulder = Joint {
        name: "shoulder",
        params: LinkParams::default(),
        q0: std::f64::consts::FRAC_PI_2,
        amplitude: 0.2,
        frequency: 1.0,
    };
    // an elbow: lighter and shorter, a narrower deadzone, more friction
    let paper = LinkParams::default();
    let elbow = LinkParams {
        mass_kg: 1.2,
        length_m: 0.25,
        deadzone: Deadzone {
            m_r: 1.0,
            m_l: 1.0,
            d_r_volts: 0.15,
            d_l_volts: -0.18,
        },
        friction: ElastoPlastic {
            sigma2: 0.4,
            stribeck: bsmc_core::Stribeck {
                f_c: 0.03,
                f_s: 0.035,
                ..paper.friction.stribeck
            },
            ..paper.friction
        },
        ..paper
    };
    let elbow = Joint {
        name: "elbow",
        params: elbow,
        q0: std::f64::consts::FRAC_PI_2,
        amplitude: 0.3,
        frequency: 2.0,
    };
    [shoulder, elbow]
}

/// The controller's view of a joint: its nominal constants, the paper's
/// simulation gains, a 24 V drive, the joint's own working range; written
/// in `f64` and cast to the controller's `f32`.
fn spec(j: &Joint) -> JointSpec<f32> {
    let p = &j.params;
    let inertia = p.inertia_kg_m2(p.mass_kg);
    JointSpec {
        dt_secs: f64::from(DT),
        nominal: NominalPlant {
            b_hat: 1.0 / inertia,
            b_u_hat: p.torque_gain() / inertia,
            q0_rad: j.q0,
        },
        friction: p.friction,
        deadzone: p.deadzone,
        gains: Gains::paper_simulation(),
        observer: ObserverGains::paper_simulation(),
        v_max_volts: 24.0,
        range: WorkingRange::sine(j.amplitude, j.frequency),
        preset: Preset::Bsdfc,
    }
    .cast::<f32>()
}

/// One control tick for every joint: what the firmware's timer interrupt
/// calls. Fixed-size in and out, no allocation, no panicking path (`step`
/// never panics and always returns a finite voltage within `V_max`).
fn tick(
    controllers: &mut [BacksteppingSmc<f32, 7>; JOINTS],
    angles: [f32; JOINTS],
    references: [Reference<f32>; JOINTS],
) -> [f32; JOINTS] {
    let mut volts = [0.0; JOINTS];
    for (((ctl, y), r), v) in controllers
        .iter_mut()
        .zip(angles)
        .zip(references)
        .zip(volts.iter_mut())
    {
        *v = ctl.step(y, r).voltage;
    }
    volts
}

fn reference(j: &Joint, t: f64) -> Reference<f32> {
    let (a, w) = (j.amplitude, j.frequency);
    Reference {
        y_d: (j.q0 + a * (w * t).sin()) as f32,
        y_d_dot: (a * w * (w * t).cos()) as f32,
        y_d_ddot: (-a * w * w * (w * t).sin()) as f32,
    }
}

fn main() -> ExitCode {
    let joints = joints();
    let build = |j: &Joint| -> Result<BacksteppingSmc<f32, 7>, ConfigError> {
        BacksteppingSmc::new(ControllerConfig::for_joint(&spec(j))?)
    };
    let mut controllers = match (build(&joints[0]), build(&joints[1])) {
        (Ok(a), Ok(b)) => [a, b],
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("configuration: {e}");
            return ExitCode::FAILURE;
        }
    };
    // the rig: one simulated link per joint (std, f64)
    let mut rig = joints.each_ref().map(|j| Plant::new(j.params, j.q0, 1e-4));
    let steps = 10_000;
    let mut sq = [0.0f64; JOINTS];
    let mut n = 0usize;
    for k in 0..steps {
        let t = f64::from(k) * f64::from(DT);
        let angles = rig.each_ref().map(|p| p.measure() as f32);
        let refs = joints.each_ref().map(|j| reference(j, t));
        let volts = tick(&mut controllers, angles, refs);
        if t >= 2.0 {
            for ((s, y), r) in sq.iter_mut().zip(angles).zip(refs) {
                let e = f64::from(y - r.y_d);
                *s += e * e;
            }
            n += 1;
        }
        for (p, v) in rig.iter_mut().zip(volts) {
            p.advance(f64::from(v), f64::from(DT));
        }
    }
    let mut ok = true;
    for (j, s) in joints.iter().zip(sq) {
        let rms = (s / n as f64).sqrt();
        let share = rms / j.amplitude;
        println!(
            "{:>8}: {:.2} rad sine at {:.1} rad/s, RMS error {:.3} mrad ({:.2} % of the amplitude)",
            j.name,
            j.amplitude,
            j.frequency,
            rms * 1e3,
            share * 100.0
        );
        ok &= share < 0.05;
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        eprintln!("a joint did not track within 5 % of its amplitude");
        ExitCode::FAILURE
    }
}
