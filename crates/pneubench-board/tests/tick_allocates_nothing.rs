//! A control tick of the board allocates nothing: counted by a global allocator, on the
//! test's own thread only (the test harness's threads allocate when they please: a loaded
//! machine once showed 4 allocations that were not the loop's).
#![allow(unsafe_code)]

use pneubench_core::board::BoardLoop;
use pneubench_plant::SimulatedRig;
use pneubench_sim::{Config, Experiment};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread's allocations are counted.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: defers to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn board_tick_and_firmware_tick_do_not_allocate() {
    let config = Config::from_toml_str(
        "[plant]\npressure_sensor_noise_pa = 500\n[trajectory]\nkind = \"sine\"\n[run]\nduration_s = 1\n",
        "<test>",
    )
    .unwrap();
    let experiment = Experiment::from_config(&config, "<test>").unwrap();
    let mut rig: SimulatedRig = experiment.rig();
    let mut board: BoardLoop = experiment.board_loop(rig.counts_per_m());
    let trajectory = experiment.trajectory.as_core();
    board.start();
    let mut firmware = pneubench_firmware::Firmware::new([0; 6], board, 12_700_000);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    for _ in 0..2000 {
        let sample = board.tick(&trajectory, &mut rig);
        std::hint::black_box(sample);
        std::hint::black_box(firmware.tick(&mut rig));
        rig.advance();
    }
    COUNTING.with(|c| c.set(false));
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed) - before,
        0,
        "a tick allocated"
    );
}
