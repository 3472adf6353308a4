//! After load, pushing scans, pushing missing frames, stepping (masked or not) and resetting
//! allocate nothing,
//! in every mode, with and without the confidence measure, in f32 and f16, with both kernels.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::{drive, kernels};
use mmae_engine::{Confidence, Engine, EngineConfig, Mode, Precision};
use mmae_weights::Model;

/// Counts the allocations of the current thread while counting is on.
struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with` because the allocator also runs while thread-locals are torn down.
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    COUNT.with(Cell::get)
}

const CALLS: usize = 10_000;

#[test]
fn the_counter_sees_allocations() {
    let n = allocations(|| drop(std::hint::black_box(vec![1u8; 64])));
    assert_eq!(n, 2, "one allocation and one deallocation");
}

#[test]
fn push_step_and_reset_allocate_nothing() {
    // The sizes do not change what allocates; smaller hidden layers keep the test quick.
    let mmae = Model::random(mmae_weights::ModelKind::Mmae, false, (256, 30, 384), 1);
    let smae = Model::random(mmae_weights::ModelKind::Smae, true, (256, 30, 384), 2);
    let frames = drive(512, 0.15, 9);
    let mut bad = [1.0f32; 181];
    bad[17] = f32::NAN;
    for mode in Mode::ALL {
        let model = if mode == Mode::Smae { &smae } else { &mmae };
        for kernel in kernels() {
            for precision in [Precision::F32, Precision::F16] {
                for confidence in [None, Some(Confidence { threshold: 0.5, min_linear_scale: 0.2 })] {
                    let mut config = EngineConfig::new(mode).with_kernel(kernel).with_precision(precision);
                    config.confidence = confidence;
                    let mut engine = Engine::from_model(model, config).unwrap();
                    let mut sink = 0.0f32;
                    let n = allocations(|| {
                        for call in 0..CALLS {
                            match call % 3 {
                                0 => match &frames[(call / 3) % frames.len()] {
                                    Some(s) => engine.push_scan(s).unwrap(),
                                    None => engine.push_missing(),
                                },
                                // Every seventh step masks the middle three slots, as in the paper's Table 4.
                                1 if call % 7 == 1 => {
                                    let out = engine.step_masked([false, true, true, true, false]);
                                    sink += out.linear_mps;
                                }
                                1 => {
                                    let out = engine.step();
                                    sink += out.linear_mps + out.confidence.unwrap_or(0.0);
                                }
                                _ if call % 999 == 2 => engine.reset(),
                                _ if call % 501 == 2 => assert!(engine.push_scan(&bad).is_err()),
                                _ => engine.push_missing(),
                            }
                        }
                    });
                    std::hint::black_box(sink);
                    assert_eq!(n, 0, "{mode} {kernel:?} {precision:?} confidence {}", confidence.is_some());
                }
            }
        }
    }
}
