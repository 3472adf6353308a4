//! Allocations of a whole controller cycle (drain scans, schedule, step, publish), with real iceoryx2
//! ports. The engine and the core allocate nothing; iceoryx2 0.10 allocates once per published
//! sample (see the mmae-ipc crate doc), and that is all a cycle may allocate.

use mmae_controller::clock::{Clock, SimClock};
use mmae_controller::config::ControllerConfig;
use mmae_controller::core::ControllerCore;
use mmae_controller::daemon::{Daemon, Ports};
use mmae_engine::{Engine, EngineConfig, Mode};
use mmae_ipc::{LaserScan, Services, open_scan, open_status, publish_scan};
use mmae_weights::{Model, ModelKind};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNTING.try_with(|c| {
            if c.get() {
                COUNT.with(|n| n.set(n.get() + 1));
            }
        });
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted<T>(f: impl FnOnce() -> T) -> (T, u64) {
    COUNT.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, COUNT.with(|n| n.get()))
}

#[test]
fn a_cycle_allocates_only_the_iceoryx2_sample_of_each_publish() {
    let services = Services::new(&format!("alloc-cycle-{}", std::process::id())).unwrap();
    let ports = Ports::open(&services).unwrap();
    let node = iceoryx2::prelude::NodeBuilder::new().create::<iceoryx2::prelude::ipc::Service>().unwrap();
    let scans = open_scan(&node, &services).unwrap().publisher().unwrap();
    let status = open_status(&node, &services).unwrap().subscriber().unwrap();
    let bytes = mmae_weights::to_bytes(&Model::random(ModelKind::Smae, false, (64, 8, 48), 3)).unwrap();
    let engine = Engine::load(&bytes, EngineConfig::new(Mode::Smae)).unwrap();
    let clock = SimClock::new(1_000_000_000);
    let mut daemon = Daemon::new(&ports, ControllerCore::new(engine, ControllerConfig::default()), clock.clone());
    let mut scan = LaserScan::new_lms200(0, 0);
    scan.range_max_m = 10.0;
    scan.ranges_m.fill(2.0);
    let mut per_cycle = Vec::new();
    let mut statuses = 0;
    for k in 0..200u64 {
        clock.advance(100_000_000);
        scan.seq = k + 1;
        scan.stamp_ns = clock.now_ns() - 5_000_000;
        publish_scan(&scans, &scan).unwrap();
        let (result, n) = counted(|| daemon.poll());
        assert_eq!(result.expect("a fresh scan 100 ms after the last steps at once").command.seq, k + 1);
        // Whether this cycle also published the once-a-second status.
        let with_status = status.receive().unwrap().is_some();
        if k >= 20 {
            per_cycle.push(n);
            statuses += with_status as u64;
        }
        while status.receive().unwrap().is_some() {}
    }
    println!("allocations per cycle: {per_cycle:?} ({statuses} of them with a status publish)");
    // One allocation per published sample: the command every cycle, the status once a second.
    assert!(statuses >= 17);
    assert_eq!(per_cycle.iter().sum::<u64>(), per_cycle.len() as u64 + statuses);
    assert!(per_cycle.iter().all(|&n| n == 1 || n == 2), "{per_cycle:?}");
    assert!(daemon.core().stats().fresh >= 195);
}
