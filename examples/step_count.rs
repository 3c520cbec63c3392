//! Runs N controller steps on the shared benchmark trajectory
//! (`benches/common/trajectory.rs`: the `paper-sim` reference and a
//! measurement lagging it by 4 ms), for counting instructions with
//! valgrind/callgrind: `scripts/callgrind-count.sh` runs it for two N and
//! divides the difference of the instruction counts by the difference of
//! the N, so start-up, set-up and the first N1 steps cancel.
//!
//! ```sh
//! cargo build --release --example step_count
//! valgrind --tool=callgrind --toggle-collect='*step_count*run_steps*' \
//!     target/release/examples/step_count bsdfc f64 2500
//! ```
//!
//! Arguments: preset (`bc`, `bsc`, `bsdc`, `bdfc`, `bsdfc`) or an order-`n`
//! case (`n2-exact`, `n2-filtered`, .., `n4-filtered`: `StrictSmc` on the
//! configurations of `benches/common/order_n_configs.rs`), scalar (`f64`
//! or `f32`), number of steps. Prints the sum of the voltages (so the work
//! is not optimised away) and the size of the controller.

use std::hint::black_box;
use std::process::ExitCode;

use bsmc_core::{
    BacksteppingSmc, ControllerConfig, Order, Preset, Real, StrictConfig, StrictSmc, SupportedOrder,
};

#[path = "../benches/common/trajectory.rs"]
mod trajectory;
use trajectory::Trajectory;
#[path = "../benches/common/order_n_configs.rs"]
mod configs;

/// The measured region of the order-`n` cases.
#[inline(never)]
fn run_steps_n<T: Real, const N: usize>(
    ctl: &mut StrictSmc<T, N, 7>,
    traj: &mut Trajectory<T>,
    n: u64,
) -> T
where
    Order<N>: SupportedOrder,
{
    let mut acc = T::zero();
    for _ in 0..n {
        let (y, r) = traj.next_sample_n::<N>();
        acc += ctl.step(y, r).voltage;
    }
    acc
}

fn run_n<T: Real, const N: usize>(cfg: StrictConfig<T, N, 7>, n: u64) -> Result<(T, usize), String>
where
    Order<N>: SupportedOrder,
{
    let mut ctl = StrictSmc::new(cfg).map_err(|e| e.to_string())?;
    let mut traj = Trajectory::<T>::new();
    Ok((
        black_box(run_steps_n(&mut ctl, &mut traj, n)),
        size_of::<StrictSmc<T, N, 7>>(),
    ))
}

/// An order-`n` case by name, in scalar `T`.
fn run_case<T: Real>(case: &str, n: u64) -> Result<(T, usize), String> {
    let filtered = case.ends_with("-filtered");
    match case.split('-').next() {
        Some("n2") => run_n(configs::n2::<T>(filtered), n),
        Some("n3") => run_n(configs::n3::<T>(filtered), n),
        Some("n4") => run_n(configs::n4::<T>(filtered), n),
        _ => Err(format!("unknown case {case}")),
    }
}

/// The measured region (callgrind's `--toggle-collect` names it).
#[inline(never)]
fn run_steps<T: Real>(ctl: &mut BacksteppingSmc<T, 7>, traj: &mut Trajectory<T>, n: u64) -> T {
    let mut acc = T::zero();
    for _ in 0..n {
        let (y, r) = traj.next_sample();
        acc += ctl.step(y, r).voltage;
    }
    acc
}

fn run<T: Real>(preset: Preset, n: u64) -> Result<T, String> {
    let cfg = ControllerConfig::<T, 7>::paper_simulation(preset);
    let mut ctl = BacksteppingSmc::new(cfg).map_err(|e| e.to_string())?;
    let mut traj = Trajectory::<T>::new();
    Ok(black_box(run_steps(&mut ctl, &mut traj, n)))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [preset, scalar, n] = args.as_slice() else {
        eprintln!("usage: step_count PRESET f64|f32 N");
        return ExitCode::from(2);
    };
    let Ok(n) = n.parse::<u64>() else {
        eprintln!("N must be a non-negative integer, got {n}");
        return ExitCode::from(2);
    };
    if configs::CASES.contains(&preset.as_str()) {
        let result = match scalar.as_str() {
            "f64" => run_case::<f64>(preset, n),
            "f32" => run_case::<f32>(preset, n).map(|(v, s)| (f64::from(v), s)),
            other => Err(format!("scalar must be f64 or f32, got {other}")),
        };
        return match result {
            Ok((sum, size)) => {
                println!("case={preset} scalar={scalar} steps={n} voltage_sum={sum:.6} size_of_controller={size}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                ExitCode::FAILURE
            }
        };
    }
    let Ok(preset) = preset.parse::<Preset>() else {
        eprintln!("unknown preset {preset}");
        return ExitCode::from(2);
    };
    let result = match scalar.as_str() {
        "f64" => run::<f64>(preset, n).map(|v| (v, size_of::<BacksteppingSmc<f64, 7>>())),
        "f32" => {
            run::<f32>(preset, n).map(|v| (f64::from(v), size_of::<BacksteppingSmc<f32, 7>>()))
        }
        other => Err(format!("scalar must be f64 or f32, got {other}")),
    };
    match result {
        Ok((sum, size)) => {
            println!("preset={preset} scalar={scalar} steps={n} voltage_sum={sum:.6} size_of_controller={size}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
