//! The time base of every `stamp_ns` field, and the injected clock of every loop that decides
//! by time (the controller's dropout policy, the bridge's watchdog, the driver's reconnect).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// A source of monotonic time in nanoseconds.
pub trait Clock {
    /// Now, in nanoseconds of a monotonic clock.
    fn now_ns(&self) -> u64;
}

/// `CLOCK_MONOTONIC`, the clock every `stamp_ns` uses.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_now_ns()
    }
}

/// A clock that only moves when told; clones share one time, so a test steps the clock that
/// the code under test reads.
#[derive(Debug, Clone, Default)]
pub struct SimClock {
    now: Arc<AtomicU64>,
}

impl SimClock {
    /// A clock standing at `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        Self { now: Arc::new(AtomicU64::new(start_ns)) }
    }

    /// Moves the clock to `t_ns`.
    pub fn set(&self, t_ns: u64) {
        self.now.store(t_ns, Ordering::SeqCst);
    }

    /// Moves the clock on by `dt_ns`.
    pub fn advance(&self, dt_ns: u64) {
        self.now.fetch_add(dt_ns, Ordering::SeqCst);
    }
}

impl Clock for SimClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::SeqCst)
    }
}

/// CLOCK_MONOTONIC now, in nanoseconds: the clock every `stamp_ns` in the messages uses.
///
/// Code that decides by time takes its clock as a parameter; this is what the production clock
/// reads. It never fails on Linux; if the call did fail it would return 0, which no real
/// stamp is.
pub fn monotonic_now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64).wrapping_mul(1_000_000_000).wrapping_add(ts.tv_nsec as u64)
}

#[cfg(test)]
mod tests {
    use super::{Clock, SimClock};

    #[test]
    fn sim_clock_clones_share_time() {
        let clock = SimClock::new(5);
        let other = clock.clone();
        clock.advance(10);
        assert_eq!(other.now_ns(), 15);
        other.set(100);
        assert_eq!(clock.now_ns(), 100);
    }

    #[test]
    fn monotonic_does_not_go_back() {
        let a = super::monotonic_now_ns();
        let b = super::monotonic_now_ns();
        assert!(a > 0 && b >= a);
    }
}
