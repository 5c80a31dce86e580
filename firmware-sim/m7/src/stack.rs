//! Peak stack use by stack painting: fill the free stack with a pattern at
//! start-up, later find the lowest word that was overwritten.

const PAINT: u32 = 0xC0FF_EE55;

extern "C" {
    // cortex-m-rt's linker script: the stack grows down from `_stack_start`
    // to `_stack_end` (the end of .bss/.uninit).
    static _stack_start: u32;
    static _stack_end: u32;
}

fn bounds() -> (usize, usize) {
    // only the addresses of the linker symbols are taken, never their values
    (
        core::ptr::addr_of!(_stack_end) as usize,
        core::ptr::addr_of!(_stack_start) as usize,
    )
}

/// Paint from the bottom of the stack up to 256 bytes below the current
/// stack pointer (the caller's frame stays intact).
pub fn paint() {
    let (bottom, _) = bounds();
    let sp = cortex_m::register::msp::read() as usize;
    let mut p = bottom;
    while p + 4 <= sp.saturating_sub(256) {
        // SAFETY: [bottom, sp - 256) is unused stack RAM, word aligned.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// Bytes of stack used at most since [`paint`]; the stack size.
pub fn peak() -> (usize, usize) {
    let (bottom, top) = bounds();
    let mut p = bottom;
    while p < top {
        // SAFETY: reads stack RAM inside the linker-given bounds.
        if unsafe { core::ptr::read_volatile(p as *const u32) } != PAINT {
            break;
        }
        p += 4;
    }
    (top - p, top - bottom)
}
