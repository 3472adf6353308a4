//! Helpers shared by the integration tests.

#![allow(dead_code)]

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use iceoryx2::prelude::*;
use mmae_ipc::{LaserScan, Services};

/// Service names no other test, run or process uses: test name, process id, a counter, and the
/// clock, so a stale service left by a crashed earlier run with a reused pid is never opened.
pub fn unique_services(test: &str) -> Services {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    Services::new(&format!("mmae-ipc-test/{test}-{}-{n}-{nanos:08x}", std::process::id())).unwrap()
}

/// A node for one test.
pub fn node() -> Node<ipc::Service> {
    NodeBuilder::new().create::<ipc::Service>().unwrap()
}

/// A scan with every kind of beam: plain ranges, `INFINITY`, a quiet NaN, a NaN with payload
/// bits, and a negative zero, so a bit-exact comparison means something.
pub fn varied_scan(seq: u64) -> LaserScan {
    let mut scan = LaserScan::new_lms200(1_000_000_000 + seq * 13_333_333, seq);
    for (i, r) in scan.ranges_m.iter_mut().enumerate() {
        *r = 0.25 + (i as f32) * 0.0371 + seq as f32 * 0.001;
    }
    scan.ranges_m[0] = f32::INFINITY;
    scan.ranges_m[1] = f32::NAN;
    scan.ranges_m[2] = f32::from_bits(0x7fc0_1234);
    scan.ranges_m[3] = -0.0;
    scan.flags |= mmae_ipc::scan_flags::FROM_EMULATOR;
    scan.recount_invalid();
    scan
}
