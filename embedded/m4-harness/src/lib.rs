//! The measurement code shared by the `f32` harness (`src/main.rs`, the one
//! the targets are about) and the `f64` comparison (`src/bin/f64.rs`).
//!
//! Counting instructions under QEMU: QEMU does not emulate the DWT cycle
//! counter, but with `-icount shift=0` its virtual clock advances exactly
//! 1 ns per executed instruction, and the SysTick timer (clocked from the
//! board's 25 MHz system clock when CLKSOURCE = processor clock) counts that
//! virtual time. So SysTick ticks are instructions / 40, deterministic to the
//! instruction. The harness does not assume the 40: it also times a spin loop
//! of exactly 2 instructions per iteration (`subs; bne`) for two iteration
//! counts and prints both, so the script derives instructions per tick from
//! the same clock. Every figure is a difference of two runs (N1 and N2
//! steps, each from a fresh controller), so the set-up, the timer reads and
//! the call cancel, and the start-up transient of the first N1 steps too.
//! On real hardware the same code counts core clock cycles.
//!
//! Output is one `key=value` line group per measurement, integers only (no
//! float formatting, which could pull in other code), parsed by
//! `scripts/m4-count.sh`.
#![no_std]

use core::hint::black_box;

use bsmc_core::{
    BacksteppingSmc, ControllerConfig, Order, Preset, Real, StrictConfig, StrictSmc, SupportedOrder,
};
use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_semihosting::{debug, hprintln};

#[path = "../../../benches/common/trajectory.rs"]
mod trajectory;
pub use trajectory::Trajectory;
#[path = "../../../benches/common/order_n_configs.rs"]
mod configs;

/// Steps of the shorter run.
pub const N1: u32 = 500;
/// Steps of the longer run.
pub const N2: u32 = 2500;
/// Iterations of the shorter and the longer calibration spin.
pub const SPIN: (u32, u32) = (100_000, 2_100_000);

/// Ends the emulation (semihosting `SYS_EXIT`) with success or failure;
/// without a debugger attached (real hardware) it parks the core.
pub fn exit(success: bool) -> ! {
    debug::exit(if success {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}

/// SysTick as a free-running 24-bit down counter on the processor clock.
#[allow(missing_debug_implementations)]
pub struct Clock {
    syst: SYST,
}

impl Clock {
    /// Starts SysTick.
    pub fn new(mut syst: SYST) -> Self {
        syst.disable_interrupt();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        Self { syst }
    }

    /// Ticks taken by `f`. Exits with failure if the counter wrapped (a
    /// measurement longer than 2^24 ticks, about 670 M instructions).
    #[inline(never)]
    pub fn ticks<R>(&mut self, f: impl FnOnce() -> R) -> u32 {
        self.syst.clear_current();
        // Clears COUNTFLAG (it is read-to-clear).
        let _ = self.syst.has_wrapped();
        let start = SYST::get_current();
        let r = f();
        let end = SYST::get_current();
        black_box(r);
        if self.syst.has_wrapped() {
            hprintln!("error=SysTick wrapped during a measurement");
            exit(false);
        }
        start.wrapping_sub(end) & 0x00FF_FFFF
    }
}

/// Exactly `2 n` instructions (`n >= 1`).
#[inline(never)]
pub fn spin(n: u32) {
    // SAFETY: register-only loop, no memory access, no stack use.
    #[allow(unsafe_code)]
    unsafe {
        core::arch::asm!(
            "1:",
            "subs {0}, {0}, #1",
            "bne 1b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}

/// `n` controller steps on the shared trajectory; returns the sum of the
/// voltages so nothing is optimised away.
#[inline(never)]
pub fn run_steps<T: Real>(ctl: &mut BacksteppingSmc<T, 7>, traj: &mut Trajectory<T>, n: u32) -> T {
    let mut acc = T::zero();
    for _ in 0..n {
        let (y, r) = traj.next_sample();
        acc += ctl.step(y, r).voltage;
    }
    acc
}

fn controller<T: Real>(preset: Preset) -> BacksteppingSmc<T, 7> {
    match BacksteppingSmc::new(ControllerConfig::<T, 7>::paper_simulation(preset)) {
        Ok(c) => c,
        Err(_) => {
            hprintln!("error=paper_simulation config rejected");
            exit(false)
        }
    }
}

/// Ticks of `n` steps from a fresh controller.
fn ticks_for<T: Real>(clock: &mut Clock, preset: Preset, n: u32) -> u32 {
    let mut ctl = controller::<T>(preset);
    let mut traj = Trajectory::<T>::new();
    clock.ticks(|| run_steps(&mut ctl, &mut traj, n))
}

/// The shortest and the longest single step over `n` steps from a fresh
/// controller, in ticks (each to +-1 tick), and the index of the longest.
/// Each step is timed as `run_steps(.., 1)`, the same code as the averages
/// (so inlining is the same), which adds the call and the timer reads: a few
/// tens of instructions, which the script reports.
fn step_extremes<T: Real>(preset: Preset, n: u32) -> (u32, u32, u32) {
    let mut ctl = controller::<T>(preset);
    let mut traj = Trajectory::<T>::new();
    let (mut lo, mut hi, mut at) = (u32::MAX, 0, 0);
    for k in 0..n {
        let t0 = SYST::get_current();
        let v = run_steps(&mut ctl, &mut traj, 1);
        let t1 = SYST::get_current();
        black_box(v);
        // The counter's period is exactly 2^24 ticks, so the modular difference is exact.
        let d = t0.wrapping_sub(t1) & 0x00FF_FFFF;
        lo = lo.min(d);
        if d > hi {
            hi = d;
            at = k;
        }
    }
    (lo, hi, at)
}

/// Bytes of stack one step uses below its caller's stack pointer.
fn stack_bytes<T: Real>(preset: Preset) -> u32 {
    let mut ctl = controller::<T>(preset);
    let mut traj = Trajectory::<T>::new();
    run_steps(&mut ctl, &mut traj, 10);
    painted_stack(|| {
        black_box(run_steps(&mut ctl, &mut traj, 1));
    })
}

/// `n` order-`n` controller steps on the shared trajectory.
#[inline(never)]
pub fn run_steps_n<T: Real, const N: usize>(
    ctl: &mut StrictSmc<T, N, 7>,
    traj: &mut Trajectory<T>,
    n: u32,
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

fn strict<T: Real, const N: usize>(cfg: StrictConfig<T, N, 7>) -> StrictSmc<T, N, 7>
where
    Order<N>: SupportedOrder,
{
    match StrictSmc::new(cfg) {
        Ok(c) => c,
        Err(_) => {
            hprintln!("error=order-n config rejected");
            exit(false)
        }
    }
}

/// Ticks of `N1` and `N2` order-`n` steps (each from a fresh controller),
/// printed as a `steps` line named `case`, and the stack one step uses.
fn measure_case<T: Real, const N: usize>(clock: &mut Clock, case: &str, cfg: StrictConfig<T, N, 7>)
where
    Order<N>: SupportedOrder,
{
    let mut ticks = [0u32; 2];
    // fewer steps than the presets' N1, N2: an exact n = 4 step in software
    // double precision takes ~0.5 M instructions, and SysTick wraps at 2^24 ticks
    let (n1, n2) = (N1 / 5, N2 / 5);
    for (t, n) in ticks.iter_mut().zip([n1, n2]) {
        let mut ctl = strict(cfg);
        let mut traj = Trajectory::<T>::new();
        *t = clock.ticks(|| run_steps_n(&mut ctl, &mut traj, n));
    }
    hprintln!(
        "steps preset={} n1={} ticks1={} n2={} ticks2={}",
        case,
        n1,
        ticks[0],
        n2,
        ticks[1]
    );
    let mut ctl = strict(cfg);
    let mut traj = Trajectory::<T>::new();
    run_steps_n(&mut ctl, &mut traj, 10);
    let bytes = painted_stack(|| {
        black_box(run_steps_n(&mut ctl, &mut traj, 1));
    });
    hprintln!("stack preset={} bytes={}", case, bytes);
}

/// Bytes of stack `f` uses below the caller's stack pointer (stack
/// painting: fill 64 KiB below SP with a pattern, run `f`, find the lowest
/// overwritten word).
fn painted_stack(f: impl FnOnce()) -> u32 {
    const PAINT: u32 = 0xA5A5_A5A5;
    const DEPTH: u32 = 64 * 1024;
    let sp = cortex_m::register::msp::read();
    let top = sp - 64;
    let bottom = top - DEPTH;
    #[allow(unsafe_code)]
    // SAFETY: the 64 KiB below the stack pointer are free stack (the stack
    // of this 4 MiB RAM grows down from its end; nothing else lives there).
    unsafe {
        let mut a = bottom;
        while a < top {
            (a as *mut u32).write_volatile(PAINT);
            a += 4;
        }
    }
    f();
    #[allow(unsafe_code)]
    // SAFETY: as above; reads of the painted region only.
    let lowest = unsafe {
        let mut a = bottom;
        while a < top && (a as *const u32).read_volatile() == PAINT {
            a += 4;
        }
        a
    };
    sp - lowest
}

/// A baseline (issue #31) as the harness steps it.
trait Baseline<T: Real, const N: usize> {
    fn step_once(&mut self, y: T, r: bsmc_core::ReferenceN<T, N>) -> T;
}

impl<T: Real, const N: usize> Baseline<T, N> for bsmc_core::Pid<T, N> {
    fn step_once(&mut self, y: T, r: bsmc_core::ReferenceN<T, N>) -> T {
        self.step(y, r).voltage
    }
}

impl<T: Real, const N: usize> Baseline<T, N> for bsmc_core::Ladrc<T, N> {
    fn step_once(&mut self, y: T, r: bsmc_core::ReferenceN<T, N>) -> T {
        self.step(y, r).voltage
    }
}

/// `n` baseline steps on the shared trajectory.
#[inline(never)]
pub fn run_baseline<T: Real, const N: usize, B: Baseline<T, N>>(
    ctl: &mut B,
    traj: &mut Trajectory<T>,
    n: u32,
) -> T {
    let mut acc = T::zero();
    for _ in 0..n {
        let (y, r) = traj.next_sample_n::<N>();
        acc += ctl.step_once(y, r);
    }
    acc
}

/// Ticks of `N1` and `N2` steps of the baseline `make()` builds (each from
/// a fresh one), printed as a `steps` line named `case`, and its stack.
fn measure_baseline<T: Real, const N: usize, B: Baseline<T, N>>(
    clock: &mut Clock,
    case: &str,
    make: impl Fn() -> Option<B>,
) {
    let fresh = || match make() {
        Some(b) => b,
        None => {
            hprintln!("error=baseline config rejected");
            exit(false)
        }
    };
    let mut ticks = [0u32; 2];
    for (t, n) in ticks.iter_mut().zip([N1, N2]) {
        let mut ctl = fresh();
        let mut traj = Trajectory::<T>::new();
        *t = clock.ticks(|| run_baseline(&mut ctl, &mut traj, n));
    }
    hprintln!(
        "steps preset={} n1={} ticks1={} n2={} ticks2={}",
        case,
        N1,
        ticks[0],
        N2,
        ticks[1]
    );
    let mut ctl = fresh();
    let mut traj = Trajectory::<T>::new();
    run_baseline(&mut ctl, &mut traj, 10);
    let bytes = painted_stack(|| {
        black_box(run_baseline(&mut ctl, &mut traj, 1));
    });
    hprintln!("stack preset={} bytes={}", case, bytes);
}

/// The baselines' configurations for the harness: the paper's link
/// (`b0 = K_u / J`), 2 ms, 12 V.
fn pid<T: Real, const N: usize>() -> Option<bsmc_core::Pid<T, N>> {
    let c = |x: f64| -> T { nalgebra::convert(x) };
    bsmc_core::Pid::new(bsmc_core::PidConfig {
        dt_secs: c(0.002),
        v_max_volts: c(12.0),
        kp: c(60.0),
        ki: c(200.0),
        kd: c(3.0),
        derivative_filter_secs: c(0.004),
        feed_forward_gain: Some(c(22.0)),
        fault_output: bsmc_core::FaultOutput::HoldLast,
    })
    .ok()
}

fn ladrc<T: Real, const N: usize>() -> Option<bsmc_core::Ladrc<T, N>> {
    let c = |x: f64| -> T { nalgebra::convert(x) };
    bsmc_core::Ladrc::new(bsmc_core::LadrcConfig {
        dt_secs: c(0.002),
        v_max_volts: c(12.0),
        omega_c: c(20.0),
        omega_o: c(100.0),
        b0: c(22.0),
        fault_output: bsmc_core::FaultOutput::HoldLast,
    })
    .ok()
}

/// Runs every measurement for scalar `T` and prints it.
pub fn measure<T: Real>(scalar: &str, syst: SYST) {
    let mut clock = Clock::new(syst);
    hprintln!("harness scalar={}", scalar);
    hprintln!(
        "size_of controller={} state={} config={}",
        core::mem::size_of::<BacksteppingSmc<T, 7>>(),
        core::mem::size_of::<bsmc_core::ControllerState<T, 7>>(),
        core::mem::size_of::<ControllerConfig<T, 7>>()
    );
    let ta = clock.ticks(|| spin(SPIN.0));
    let tb = clock.ticks(|| spin(SPIN.1));
    hprintln!(
        "calibration spin_a={} ticks_a={} spin_b={} ticks_b={}",
        SPIN.0,
        ta,
        SPIN.1,
        tb
    );
    for preset in Preset::ALL {
        let t1 = ticks_for::<T>(&mut clock, preset, N1);
        let t2 = ticks_for::<T>(&mut clock, preset, N2);
        hprintln!(
            "steps preset={} n1={} ticks1={} n2={} ticks2={}",
            preset.name(),
            N1,
            t1,
            N2,
            t2
        );
    }
    for preset in Preset::ALL {
        let (lo, hi, at) = step_extremes::<T>(preset, N2);
        hprintln!(
            "extremes preset={} n={} min_ticks={} max_ticks={} max_at_step={}",
            preset.name(),
            N2,
            lo,
            hi,
            at
        );
    }
    hprintln!(
        "stack preset=bsdfc bytes={}",
        stack_bytes::<T>(Preset::Bsdfc)
    );
    // the order-n controller, n = 2, 3, 4, exact and command-filtered
    for filtered in [false, true] {
        measure_case::<T, 2>(
            &mut clock,
            configs::CASES[usize::from(filtered)],
            configs::n2::<T>(filtered),
        );
        measure_case::<T, 3>(
            &mut clock,
            configs::CASES[2 + usize::from(filtered)],
            configs::n3::<T>(filtered),
        );
        measure_case::<T, 4>(
            &mut clock,
            configs::CASES[4 + usize::from(filtered)],
            configs::n4::<T>(filtered),
        );
    }
    // the baselines (issue #31)
    measure_baseline::<T, 2, _>(&mut clock, "pid-n2", pid::<T, 2>);
    measure_baseline::<T, 2, _>(&mut clock, "ladrc-n2", ladrc::<T, 2>);
    measure_baseline::<T, 4, _>(&mut clock, "ladrc-n4", ladrc::<T, 4>);
    hprintln!("done");
}
