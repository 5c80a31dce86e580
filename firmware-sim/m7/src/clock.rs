//! A 64-bit tick counter from SysTick (core clock, 24-bit reload, wraps
//! counted in the SysTick exception).
//!
//! Under QEMU this is virtual time. Run with `-icount shift=0` (as
//! `run.sh` and the tests do), virtual time advances exactly 1 ns per
//! executed instruction, and SysTick, clocked at the model's 25 MHz, ticks
//! once per 40 ns: one tick is 40 instructions, deterministically (the same
//! image and input give the same counts on any host). Without `-icount` the
//! ticks follow the host's wall clock and count nothing useful;
//! [`calibrate`] shows which case a run is in.

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::exception;
use firmware_sim::firmware::Clock;

/// Instructions per SysTick tick under `-icount shift=0` (1 ns per
/// instruction, 25 MHz SysTick: 40 ns per tick). Each reading is exact to
/// one tick, so a stage's count is exact to +-40 instructions.
pub const INSN_PER_TICK: u64 = 40;
/// Iterations of the calibration loop (two instructions each).
const CALIBRATION_ITERS: u32 = 1_000_000;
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
        // the counter reads 0 until its first tick loads the reload value:
        // wait for that, so no reading precedes the counter's start
        while cortex_m::peripheral::SYST::get_current() == 0 {}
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

/// Count a loop of known length (`subs` + `bne`, 2 x 1,000,000
/// instructions) with `clock`: `(instructions executed, instructions
/// counted)`. Under `-icount shift=0` the two agree to within the tick size
/// and the handful of instructions of the clock reads.
pub fn calibrate(clock: &mut SysTickClock) -> (u64, u64) {
    let t0 = clock.ticks();
    let mut n = CALIBRATION_ITERS;
    // SAFETY: a register-only countdown loop, no stack. Not `nomem`: the
    // compiler must not move it across the (volatile) clock reads.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, #1",
            "bne 2b",
            inout(reg) n,
            options(nostack)
        );
    }
    let t1 = clock.ticks();
    let _ = n;
    (
        2 * u64::from(CALIBRATION_ITERS),
        t1.saturating_sub(t0) * INSN_PER_TICK,
    )
}
