//! Heap allocations per publish-and-receive cycle, counted by a global allocator.
//!
//! Counting is per thread, so other test threads cannot disturb the numbers.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use iceoryx2::prelude::*;
use mmae_ipc::{LaserScan, open_scan, publish_scan};

struct Counting;

thread_local! {
    // Const-initialised and without destructors: reading them never allocates.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
    static LAST_SIZE: Cell<usize> = const { Cell::new(0) };
}

fn count_alloc(size: usize) {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
    let _ = LAST_SIZE.try_with(|c| c.set(size));
}

fn count_free() {
    let _ = FREES.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_alloc(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_alloc(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_alloc(new_size);
        count_free();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count_free();
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations and frees on this thread so far.
fn counts() -> (u64, u64) {
    (ALLOCS.with(Cell::get), FREES.with(Cell::get))
}

/// Totals of one step over all cycles.
#[derive(Default, Debug, Clone, Copy)]
struct Step {
    allocs: u64,
    frees: u64,
}

impl Step {
    fn measure<R>(&mut self, f: impl FnOnce() -> R) -> R {
        let before = counts();
        let r = f();
        let after = counts();
        self.allocs += after.0 - before.0;
        self.frees += after.1 - before.1;
        r
    }
}

const WARM_UP: usize = 20;
const CYCLES: u64 = 500;

#[test]
fn allocations_per_publish_and_receive_cycle() {
    let node = common::node();
    let services = common::unique_services("allocations");
    let topic = open_scan(&node, &services).unwrap();
    let subscriber = topic.subscriber().unwrap();
    let publisher = topic.publisher().unwrap();
    let scan = common::varied_scan(1);

    // The first sends set up connections; only the steady state counts.
    for _ in 0..WARM_UP {
        publish_scan(&publisher, &scan).unwrap();
        subscriber.take_events().unwrap();
        while subscriber.receive().unwrap().is_some() {}
    }

    // Each step of the cycle on its own.
    let (mut loan, mut write_send, mut notify, mut take_events, mut receive, mut drop_sample) = Default::default();
    let mut loan_size = 0;
    for _ in 0..CYCLES {
        let sample = Step::measure(&mut loan, || publisher.raw().loan_uninit().unwrap());
        loan_size = LAST_SIZE.with(Cell::get);
        Step::measure(&mut write_send, || sample.write_payload(scan).send().unwrap());
        Step::measure(&mut notify, || publisher.notifier().notify().unwrap());
        let events = Step::measure(&mut take_events, || subscriber.take_events().unwrap());
        assert_eq!(events.samples, 1);
        let received = Step::measure(&mut receive, || subscriber.receive().unwrap().unwrap());
        assert_eq!(received.seq, scan.seq);
        Step::measure(&mut drop_sample, || drop(received));
    }

    // The whole cycle through the crate's helpers.
    let mut cycle = Step::default();
    for _ in 0..CYCLES {
        cycle.measure(|| {
            publish_scan(&publisher, &scan).unwrap();
            subscriber.take_events().unwrap();
            let sample = subscriber.receive().unwrap().unwrap();
            drop(sample);
        });
    }

    // The blackboard pattern, the allocation-free alternative the crate docs mention.
    let bb_name = ServiceName::new(&format!("{}/blackboard", services.scan().data)).unwrap();
    let blackboard =
        node.service_builder(&bb_name).blackboard_creator::<u32>().add::<LaserScan>(0, scan).create().unwrap();
    let writer = blackboard.writer_builder().create().unwrap();
    let entry = writer.entry::<LaserScan>(&0).unwrap();
    entry.update_with_copy(scan);
    let mut blackboard_update = Step::default();
    for _ in 0..CYCLES {
        blackboard_update.measure(|| entry.update_with_copy(scan));
    }

    let per = |s: Step| (s.allocs as f64 / CYCLES as f64, s.frees as f64 / CYCLES as f64);
    let rows = [
        ("loan_uninit", loan),
        ("write_payload + send", write_send),
        ("notify", notify),
        ("take_events (listener try_wait)", take_events),
        ("receive", receive),
        ("drop received sample", drop_sample),
        ("whole cycle (publish_scan, take_events, receive, drop)", cycle),
        ("blackboard update_with_copy", blackboard_update),
    ];
    println!("allocations per cycle over {CYCLES} cycles (allocs, frees):");
    for (name, step) in rows {
        let (a, f) = per(step);
        println!("  {name:<56} {a:>5.2} {f:>5.2}");
    }
    println!("  size of the loan's allocation: {loan_size} bytes");

    assert_eq!(per(loan), (1.0, 0.0), "loan_uninit allocates exactly once");
    assert_eq!(per(write_send), (0.0, 1.0), "send allocates nothing and frees the loan's box");
    assert_eq!(per(notify), (0.0, 0.0));
    assert_eq!(per(take_events), (0.0, 0.0));
    assert_eq!(per(receive), (0.0, 0.0));
    assert_eq!(per(drop_sample), (0.0, 0.0));
    assert_eq!(per(cycle), (1.0, 1.0), "one allocation per message, freed again: no growth");
    assert_eq!(per(blackboard_update), (0.0, 0.0));
}
