//! A 64-bit tick counter from SysTick (core clock, 24-bit reload, wraps
//! counted in the SysTick exception). Under QEMU this is virtual time, not a
//! timing of real hardware.

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::exception;
use firmware_sim::firmware::Clock;

/// Core clock of the mps2-an500 model (QEMU: 25 MHz SYSCLK).
pub const TICKS_PER_US: u64 = 25;
const RELOAD: u32 = 0x00FF_FFFF;

static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// The running SysTick counter.
pub struct SysTickClock {
    syst: cortex_m::peripheral::SYST,
}

impl SysTickClock {
    /// Take SysTick and start it; `None` if the peripherals were taken.
    pub fn start() -> Option<Self> {
        let mut syst = cortex_m::Peripherals::take()?.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();
        Some(Self { syst })
    }
}

impl Clock for SysTickClock {
    fn ticks(&mut self) -> u64 {
        loop {
            let w0 = WRAPS.load(Ordering::Relaxed);
            let cur = cortex_m::peripheral::SYST::get_current();
            let w1 = WRAPS.load(Ordering::Relaxed);
            if w0 == w1 {
                let _ = &self.syst;
                return u64::from(w0) * u64::from(RELOAD + 1) + u64::from(RELOAD - cur);
            }
        }
    }
}
