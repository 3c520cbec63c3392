//! The `f64` comparison: the same measurement in double precision, which a
//! Cortex-M4F runs in software (`__aeabi_d*` calls); for the trade-off only.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;

#[entry]
fn main() -> ! {
    let Some(p) = cortex_m::Peripherals::take() else {
        m4_harness::exit(false)
    };
    m4_harness::measure::<f64>("f64", p.SYST);
    m4_harness::exit(true)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    m4_harness::exit(false)
}
