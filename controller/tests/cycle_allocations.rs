//! Allocations of the controller's loop: `Daemon::cycle` whole (drain the scans, schedule, step,
//! publish, wait on the iceoryx2 WaitSet, ping systemd's watchdog, the once-a-second status on
//! iceoryx2 and as `STATUS=`), with real iceoryx2 ports and `NOTIFY_SOCKET` pointing at a bound
//! socket. The engine and the core allocate nothing; iceoryx2 0.10 allocates once per published
//! sample (see the mmae-ipc crate doc), and that is all a cycle may allocate.
//!
//! This file holds one test: it sets `NOTIFY_SOCKET`, which no other thread may read meanwhile.

use iceoryx2::prelude::*;
use mmae_controller::clock::{Clock, SimClock};
use mmae_controller::config::ControllerConfig;
use mmae_controller::core::ControllerCore;
use mmae_controller::daemon::{Cycle, Daemon, Ports};
use mmae_engine::{Engine, EngineConfig, Mode};
use mmae_daemon::Notifier;
use mmae_ipc::{LaserScan, Services, open_cmd_vel, open_scan, open_status, publish_scan};
use mmae_weights::{Model, ModelKind};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::os::unix::net::UnixDatagram;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded unchanged to the system allocator (alloc_zeroed and realloc
// go through `alloc` by default, so they are counted too).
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

const MS: u64 = 1_000_000;
const WARM_UP: u64 = 100;
const CYCLES: u64 = 10_000;

#[test]
fn ten_thousand_cycles_allocate_only_the_iceoryx2_sample_of_each_publish() {
    // systemd's side of the notify socket.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notify");
    let systemd = UnixDatagram::bind(&path).unwrap();
    systemd.set_nonblocking(true).unwrap();
    // SAFETY: the only test of this binary, before it starts any thread that reads the
    // environment.
    unsafe { std::env::set_var("NOTIFY_SOCKET", &path) };
    let notifier = Notifier::from_env();
    assert!(notifier.is_enabled());

    let services = Services::new(&format!("alloc-cycle-{}", std::process::id())).unwrap();
    let ports = Ports::open(&services).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let scans = open_scan(&node, &services).unwrap().publisher().unwrap();
    let commands = open_cmd_vel(&node, &services).unwrap().subscriber().unwrap();
    let status = open_status(&node, &services).unwrap().subscriber().unwrap();
    let bytes = mmae_weights::to_bytes(&Model::random(ModelKind::Smae, false, (64, 8, 48), 3)).unwrap();
    let engine = Engine::load(&bytes, EngineConfig::new(Mode::Smae)).unwrap();
    let clock = SimClock::new(1_000 * MS);
    let mut daemon =
        Daemon::new(&ports, ControllerCore::new(engine, ControllerConfig::default()), clock.clone(), notifier);
    let waitset =
        WaitSetBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let _guard = waitset.attach_notification(&ports.scans).unwrap();

    let mut scan = LaserScan::new_lms200(0, 0);
    scan.range_max_m = 10.0;
    scan.ranges_m.fill(2.0);
    scan.recount_invalid();
    let mut malformed = scan;
    malformed.ranges_m[0] = f32::NAN; // invalid_beams no longer matches: refused on arrival

    let (mut allocations, mut samples, mut watchdogs, mut status_lines) = (0u64, 0u64, 0u64, 0u64);
    let (mut ticked, mut waited) = (0u64, 0u64);
    let mut buf = [0u8; 1024];
    let mut start_ns = 0;
    for k in 0..WARM_UP + CYCLES {
        if k == WARM_UP {
            start_ns = clock.now_ns();
        }
        // A pass of the loop, by the time and what arrives (the same every run):
        match k % 20 {
            // no scan for 200 ms: the deadline steps with a missing frame;
            9 => clock.advance(200 * MS),
            // 149 ms after a step, nothing due: the WaitSet waits out the last millisecond of
            // the deadline (real time) with nothing to show for it, or with a malformed scan;
            19 => {
                clock.advance(149 * MS);
                if k % 40 == 39 {
                    malformed.seq = k + 1;
                    malformed.stamp_ns = clock.now_ns() - 5 * MS;
                    publish_scan(&scans, &malformed).unwrap();
                }
            }
            // a scan 100 ms after the last, 5 ms old: steps at once.
            _ => {
                clock.advance(100 * MS);
                scan.seq = k + 1;
                scan.stamp_ns = clock.now_ns() - 5 * MS;
                publish_scan(&scans, &scan).unwrap();
            }
        }
        let (cycle, n) = counted(|| daemon.cycle(&waitset).unwrap());
        // What that cycle published, and what systemd received.
        let mut published = 0;
        while commands.receive().unwrap().is_some() {
            published += 1;
        }
        while status.receive().unwrap().is_some() {
            published += 1;
        }
        let (mut pings, mut lines) = (0, 0);
        while let Ok(len) = systemd.recv(&mut buf) {
            match &buf[..len] {
                b"WATCHDOG=1" => pings += 1,
                m if m.starts_with(b"STATUS=") => lines += 1,
                m => panic!("unexpected notification {:?}", String::from_utf8_lossy(m)),
            }
        }
        if k < WARM_UP {
            continue;
        }
        assert!(n <= published, "cycle {k} ({cycle:?}) allocated {n} times for {published} samples");
        allocations += n;
        samples += published;
        watchdogs += pings;
        status_lines += lines;
        match cycle {
            Cycle::Ticked(_) => ticked += 1,
            Cycle::Waited => waited += 1,
        }
    }
    let seconds = (clock.now_ns() - start_ns) as f64 / 1e9;
    println!(
        "{CYCLES} cycles ({ticked} steps, {waited} waits; {seconds:.1} s simulated): {allocations} allocations \
         for {samples} samples published; {watchdogs} watchdog pings, {status_lines} STATUS= lines"
    );
    assert!(allocations <= samples, "{allocations} allocations for {samples} samples");
    assert_eq!(waited, CYCLES / 20, "every twentieth cycle waits");
    assert_eq!(ticked, CYCLES - CYCLES / 20);
    assert_eq!(daemon.schedule_stats().scans_malformed, (WARM_UP + CYCLES) / 40);
    // Pings at most every 250 ms of the loop's clock; as a cycle passes at least every 200 ms,
    // at least every 450 ms.
    let most = (seconds / 0.25) as u64 + 1;
    let least = (seconds / 0.45) as u64 - 1;
    assert!((least..=most).contains(&watchdogs), "{watchdogs} pings in {seconds} s");
    // STATUS= once a second, so 1 to 1.2 s apart.
    let (most, least) = (seconds as u64 + 1, (seconds / 1.2) as u64 - 1);
    assert!((least..=most).contains(&status_lines), "{status_lines} STATUS= lines in {seconds} s");
    assert_eq!(daemon.notifier_mut().failures(), 0);
}
