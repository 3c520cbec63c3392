//! The order-`n` controller from a joint's physical constants, run in your
//! own loop and logged to MCAP: a motor-driven link with armature
//! inductance (order 3) and a link driven through a spring (order 4), each
//! configured in one call from the link's constants
//! (`StrictConfig::motor_link`, `StrictConfig::flexible_joint`), against the
//! simulator's plants read by a 20-bit encoder (quantized to 2 pi / 2^20 =
//! 6.0 urad). The order-4 loop is logged step by step
//! (`StepRecords::strict`, with the plant's truth) to an MCAP file that
//! Foxglove and the official `mcap` reader open.
//!
//! ```sh
//! cargo run --release --example order_n_from_constants -- [OUT.mcap] [SECONDS]
//! ```
//!
//! It checks its own result: each loop tracks the 5 mrad sine to within a
//! tenth of its RMS after the fade-in, inside the 24 V limit, and exits
//! non-zero otherwise. On a real joint, replace the simulator's plant with
//! the encoder read and the drive write, and the loop with the joint's timer.

use std::path::PathBuf;

use bsmc_core::{DrivenLink, Preset, ReferenceN, StrictConfig, StrictSmc};
use bsmc_log::{AtomicFile, BackgroundLogger, LogOptions, PlantRecord, RunInfo, StepRecords};
use bsmc_sim::{FlexibleJoint, MotorLink, Scenario, Sensor, SensorSpec};

/// A 20-bit encoder: the angle rounded to 2 pi / 2^20, read in the same sample.
fn encoder() -> Sensor {
    Sensor::new(SensorSpec {
        resolution_rad: std::f64::consts::TAU / f64::from(1u32 << 20),
        ..SensorSpec::default()
    })
}

/// RMS tracking error (rad) after `settle` seconds, largest |V|.
struct Tracking {
    rms_error_rad: f64,
    rms_reference_rad: f64,
    max_volts: f64,
}

/// What the loop needs of the joint: its angle (and the truth the log
/// records beside it), and the drive.
trait Joint {
    fn angle_and_truth(&self) -> (f64, PlantRecord);
    fn apply(&mut self, volts: f64, period_secs: f64);
}

impl Joint for MotorLink {
    fn angle_and_truth(&self) -> (f64, PlantRecord) {
        let s = self.state();
        let truth = PlantRecord {
            q: s.q,
            v: s.v,
            z: s.z,
            friction: self.friction_torque(),
            current: Some(s.i),
            ..PlantRecord::default()
        };
        (s.q, truth)
    }
    fn apply(&mut self, volts: f64, period_secs: f64) {
        self.advance(volts, period_secs);
    }
}

impl Joint for FlexibleJoint {
    fn angle_and_truth(&self) -> (f64, PlantRecord) {
        let s = self.state();
        let truth = PlantRecord {
            q: s.q1,
            v: s.v1,
            z: s.z,
            friction: self.friction_torque(),
            q_drive: Some(s.q2),
            v_drive: Some(s.v2),
            ..PlantRecord::default()
        };
        (s.q1, truth)
    }
    fn apply(&mut self, volts: f64, period_secs: f64) {
        self.advance(volts, period_secs);
    }
}

/// One closed loop of `seconds`: read the encoder, step, (log), apply.
fn track<const N: usize>(
    mut ctl: StrictSmc<f64, N, 7>,
    plant: &mut impl Joint,
    reference: impl Fn(f64) -> ReferenceN<f64, N>,
    seconds: f64,
    mut log: Option<&mut BackgroundLogger<AtomicFile>>,
) -> Result<Tracking, Box<dyn std::error::Error>>
where
    bsmc_core::Order<N>: bsmc_core::SupportedOrder,
{
    let dt = ctl.config().dt_secs;
    let mut sensor = encoder();
    let (mut e2, mut r2, mut n, mut max_volts) = (0.0, 0.0, 0u64, 0.0f64);
    let steps = (seconds / dt).round() as u64;
    for k in 0..steps {
        let t = k as f64 * dt;
        let (q, truth) = plant.angle_and_truth();
        let y = sensor.read(q);
        let r = reference(t);
        let out = ctl.step(y, r);
        if let Some(log) = log.as_deref_mut() {
            let records = StepRecords::strict(y, &r, &out, &ctl).with_plant(truth);
            log.log_step_and_plant(t, &records)?;
        }
        plant.apply(out.voltage, dt);
        max_volts = max_volts.max(out.voltage.abs());
        if t >= 2.0 {
            e2 += (q - r.y_d).powi(2);
            r2 += r.y_d.powi(2);
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    Ok(Tracking {
        rms_error_rad: (e2 / n).sqrt(),
        rms_reference_rad: (r2 / n).sqrt(),
        max_volts,
    })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().map_or_else(
        || std::env::temp_dir().join("order4_own_loop.mcap"),
        PathBuf::from,
    );
    let seconds: f64 = args.next().map_or(Ok(8.0), |s| s.parse())?;

    // the Scorbot link's constants (J, tau_g, gear, k_t, R_m, deadzone, friction)
    let link = DrivenLink::<f64>::scorbot();
    // one call each: everything else derived from the constants
    let order3 = StrictConfig::<f64, 3, 7>::motor_link(&link, 2.0e-3, Preset::Bsdfc)?;
    let order4 = StrictConfig::<f64, 4, 7>::flexible_joint(&link, 100.0, 0.02, Preset::Bsdfc)?;

    // the simulator's plants and the faded-in sine of the shipped scenarios
    // (y_d and its first n derivatives), standing in for the joint
    let ml = Scenario::load("motor-link")?;
    let fj = Scenario::load("flexible-joint")?;

    let mut motor_link = ml.motor_link();
    let t3 = track(
        StrictSmc::new(order3)?,
        &mut motor_link,
        |t| ml.reference_n::<3>(t),
        seconds,
        None,
    )?;

    let mut log = BackgroundLogger::create(&path, LogOptions::new())?;
    log.write_run_info(
        &RunInfo::new(
            "flexible joint from constants, own loop",
            Preset::Bsdfc.name(),
        )
        .application(concat!(
            "order_n_from_constants ",
            env!("CARGO_PKG_VERSION")
        ))
        .strict_config(&order4)
        .with("sensor", "20-bit encoder (6.0 urad), no latency, no noise"),
    )?;
    let mut flexible = fj.flexible_joint();
    let t4 = track(
        StrictSmc::new(order4)?,
        &mut flexible,
        |t| fj.reference_n::<4>(t),
        seconds,
        Some(&mut log),
    )?;
    log.write_summary(&serde_json::json!({
        "rms_error_rad": t4.rms_error_rad,
        "max_voltage_abs": t4.max_volts,
    }))?;
    log.close()?;

    let mut ok = true;
    for (name, t) in [
        ("order 3 (motor-link)", &t3),
        ("order 4 (flexible joint)", &t4),
    ] {
        let tracks = t.rms_error_rad < 0.1 * t.rms_reference_rad && t.max_volts <= 24.0;
        println!(
            "{name}: RMS error {:.3e} rad ({:.2} % of the reference's), max |V| {:.2} V: {}",
            t.rms_error_rad,
            100.0 * t.rms_error_rad / t.rms_reference_rad,
            t.max_volts,
            if tracks { "tracks" } else { "DOES NOT TRACK" }
        );
        ok &= tracks;
    }
    println!(
        "order-4 log: {} ({} bytes)",
        path.display(),
        std::fs::metadata(&path)?.len()
    );
    if !ok {
        return Err("a loop built from constants did not track".into());
    }
    Ok(())
}
