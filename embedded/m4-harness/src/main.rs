//! The `f32` harness: the configuration a Cortex-M4F runs (single-precision
//! FPU). Its binary must contain no `__aeabi_d*` routine (software double
//! precision); `scripts/m4-count.sh` checks the symbols.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;

#[entry]
fn main() -> ! {
    let Some(p) = cortex_m::Peripherals::take() else {
        m4_harness::exit(false)
    };
    m4_harness::measure::<f32>("f32", p.SYST);
    m4_harness::exit(true)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    m4_harness::exit(false)
}
