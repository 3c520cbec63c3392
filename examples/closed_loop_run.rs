//! One 20 s `paper-sim` closed loop with BSDFC (`bsmc_sim::run`, no
//! recording), the workload of `benches/closed_loop.rs`, as a plain program
//! for profilers:
//!
//! ```sh
//! cargo build --release --example closed_loop_run
//! valgrind --tool=callgrind target/release/examples/closed_loop_run
//! callgrind_annotate --inclusive=yes callgrind.out.*
//! ```
//!
//! Optional argument: the number of runs (default 1). Prints the wall time
//! per run and the run's metrics summary.

use std::process::ExitCode;
use std::time::Instant;

use bsmc_core::Preset;
use bsmc_sim::{run, RunOptions, Scenario};

fn main() -> ExitCode {
    let runs: u32 = match std::env::args().nth(1).map(|s| s.parse()) {
        None => 1,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("usage: closed_loop_run [RUNS]");
            return ExitCode::from(2);
        }
    };
    let scenario = match Scenario::load("paper-sim") {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let opts = RunOptions {
        t_end: None,
        record: false,
    };
    let start = Instant::now();
    let mut last = None;
    for _ in 0..runs {
        match run(&scenario, Preset::Bsdfc, opts) {
            Ok(r) => last = Some(r.metrics),
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::FAILURE;
            }
        }
    }
    let per_run = start.elapsed() / runs;
    if let Some(m) = last {
        println!(
            "{runs} run(s), {per_run:?} per run; steps {}, rms error {:.3e} rad, plant steps {} ({} rejected or split)",
            m.steps,
            m.rms_error_rad.unwrap_or(f64::NAN),
            m.plant_steps,
            m.substep_splits
        );
    }
    ExitCode::SUCCESS
}
