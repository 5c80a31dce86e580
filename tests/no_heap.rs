//! No heap in the firmware loop: a counting global allocator (this test's
//! own binary, so nothing else runs under it) fails the test on any
//! allocation between the end of start-up and the end of the loop.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

mod common;

struct Counting;

static ARMED: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static BYTES: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only counts on the side.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ARMED.load(Ordering::SeqCst) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
            BYTES.fetch_add(layout.size(), Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ARMED.load(Ordering::SeqCst) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
            BYTES.fetch_add(new_size, Ordering::SeqCst);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_loop_never_allocates() {
    let replay = common::synthetic_replay(320, 240, 20);
    // the shipped int8 and f32 blobs (int8 and folded f32 forward paths)
    for kind in ["int8", "f32"] {
        let blob = common::shipped_blob(kind);
        // start-up: may allocate (model, storage, buffers)
        let mut fw =
            firmware_sim::host::HostFirmware::start(&replay, &blob, vo_core::Config::default())
                .unwrap();
        assert_eq!(fw.model().kind(), kind);
        // the counter sees allocations from any thread; the test harness's
        // other threads are idle while this single test runs
        ARMED.store(true, Ordering::SeqCst);
        let result = fw.run();
        ARMED.store(false, Ordering::SeqCst);
        let (totals, memory) = result.unwrap();
        let (n, bytes) = (ALLOCS.load(Ordering::SeqCst), BYTES.load(Ordering::SeqCst));
        assert_eq!(n, 0, "{kind}: {n} allocations ({bytes} bytes) in the loop");
        // the loop did real work: tracking and agent decisions
        assert_eq!(totals.frames, 20);
        assert!(totals.agent_steps > 0, "{kind}: {totals:?}");
        println!(
            "{kind}: static memory: {memory:?} = {} bytes",
            memory.total()
        );
    }

    // the counter does count: an allocation while armed is seen
    ARMED.store(true, Ordering::SeqCst);
    let v = std::hint::black_box(vec![1u8; 64]);
    ARMED.store(false, Ordering::SeqCst);
    drop(v);
    assert_eq!(ALLOCS.load(Ordering::SeqCst), 1);
}
