//! Your own control loop, logged with `bsmc-log`: the controller from
//! `bsmc-core`, a trivial plant standing in for the robot, every 2 ms step on
//! the five MCAP channels, the run's metadata first and a summary last.
//!
//! ```sh
//! cargo run --release --example own_loop_logging -- [OUT.mcap] [SECONDS]
//! ```
//!
//! Open the file in Foxglove and plot e.g. `/bsmc/control.voltage`,
//! `/bsmc/control.terms.fwnn` and `/bsmc/plant.q` against `/bsmc/reference.y_d`.
//!
//! On a real robot, replace `ToyLink` with the encoder read and the drive
//! write, and the sleep-free loop with the robot's 2 ms timer. The
//! `BackgroundLogger` keeps JSON encoding, compression and disk writes off
//! the control thread; a `SIGKILL` loses at most the last 0.5 s of log.

use std::path::PathBuf;

use bsmc_core::{BacksteppingSmc, ControllerConfig, Preset, Reference};
use bsmc_log::{BackgroundLogger, LogOptions, PlantRecord, RunInfo};

/// A link with viscous friction and a symmetric deadzone: `q'' = b_u D(V) - c v`.
struct ToyLink {
    q: f64,
    v: f64,
    b_u: f64,
}

impl ToyLink {
    const DEADZONE_VOLTS: f64 = 0.3;
    const DAMPING_PER_SEC: f64 = 2.0;

    fn deadzone(v: f64) -> f64 {
        v.signum() * (v.abs() - Self::DEADZONE_VOLTS).max(0.0)
    }

    /// Holds `volts` for `dt` seconds (semi-implicit Euler in 10 sub-steps).
    fn advance(&mut self, volts: f64, dt: f64) {
        let h = dt / 10.0;
        for _ in 0..10 {
            let a = self.b_u * Self::deadzone(volts) - Self::DAMPING_PER_SEC * self.v;
            self.v += a * h;
            self.q += self.v * h;
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .map_or_else(|| std::env::temp_dir().join("own_loop.mcap"), PathBuf::from);
    let seconds: f64 = args.next().map_or(Ok(10.0), |s| s.parse())?;

    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let mut controller = BacksteppingSmc::new(cfg)?;
    let mut link = ToyLink {
        q: 0.0,
        v: 0.0,
        b_u: cfg.nominal.b_u_hat,
    };

    let mut log = BackgroundLogger::create(&path, LogOptions::new())?;
    log.write_run_info(
        &RunInfo::new("toy-link sine tracking", Preset::Bsdfc.name())
            .application(concat!("own_loop_logging ", env!("CARGO_PKG_VERSION")))
            .controller_config(&cfg)
            .with("plant", "q'' = b_u D(V) - 2 v, deadzone 0.3 V"),
    )?;

    let dt = cfg.dt_secs;
    let steps = (seconds / dt).round() as u64;
    let (mut sum_e2, mut max_e) = (0.0f64, 0.0f64);
    for k in 0..steps {
        let t = k as f64 * dt;
        // 1. read the sensor, evaluate the reference
        let y = link.q;
        let w = 1.2566;
        let reference = Reference {
            y_d: 0.005 * (w * t).sin(),
            y_d_dot: 0.005 * w * (w * t).cos(),
            y_d_ddot: -0.005 * w * w * (w * t).sin(),
        };
        // 2. one controller step
        let out = controller.step(y, reference);
        // 3. log it: reference, measurement, output with its terms and faults, estimates
        log.log_step(t, y, &reference, &out, &controller.estimates())?;
        // optional: the truth, when the rig has it
        log.log(
            t,
            &PlantRecord {
                q: link.q,
                v: link.v,
                d_v: ToyLink::deadzone(out.voltage),
                ..Default::default()
            },
        )?;
        // 4. apply the voltage until the next instant
        link.advance(out.voltage, dt);
        let e = y - reference.y_d;
        sum_e2 += e * e;
        max_e = max_e.max(e.abs());
    }

    let rms = (sum_e2 / steps.max(1) as f64).sqrt();
    log.write_summary(&serde_json::json!({
        "steps": steps,
        "rms_error_rad": rms,
        "max_error_rad": max_e,
    }))?;
    log.close()?;
    println!(
        "{} steps ({seconds} s): RMS error {:.3e} rad, log {} ({} bytes)",
        steps,
        rms,
        path.display(),
        std::fs::metadata(&path)?.len()
    );
    Ok(())
}
