//! Exponential backoff between reconnect attempts, on an injected clock.
//!
//! A lost device is retried at once, then after `initial`, doubling up to `max`, so an unplugged
//! cable does not spin the CPU or flood the log, and a replugged one is found within `max`.

use std::time::Duration;

/// When the next attempt to open a device may be made.
#[derive(Debug, Clone)]
pub struct Backoff {
    initial: Duration,
    max: Duration,
    /// Delay that the next failure waits.
    delay: Duration,
    /// Consecutive failures since the last success.
    failures: u32,
    /// Monotonic time before which no attempt is made.
    not_before_ns: u64,
}

impl Backoff {
    /// A backoff that allows the first attempt at once.
    pub fn new(initial: Duration, max: Duration) -> Self {
        let initial = initial.min(max);
        Self { initial, max, delay: initial, failures: 0, not_before_ns: 0 }
    }

    /// Whether an attempt may be made at `now_ns`.
    pub fn ready(&self, now_ns: u64) -> bool {
        now_ns >= self.not_before_ns
    }

    /// Records a failed attempt at `now_ns`: the next waits the current delay, which then doubles.
    pub fn failed(&mut self, now_ns: u64) {
        self.failures = self.failures.saturating_add(1);
        self.not_before_ns = now_ns.saturating_add(self.delay.as_nanos().min(u64::MAX as u128) as u64);
        self.delay = (self.delay * 2).min(self.max);
    }

    /// Records a success: the next failure waits `initial` again.
    pub fn succeeded(&mut self) {
        self.failures = 0;
        self.delay = self.initial;
        self.not_before_ns = 0;
    }

    /// The delay the next failure will wait.
    pub fn next_delay(&self) -> Duration {
        self.delay
    }

    /// Time left before an attempt may be made at `now_ns` (zero when ready).
    pub fn remaining(&self, now_ns: u64) -> Duration {
        Duration::from_nanos(self.not_before_ns.saturating_sub(now_ns))
    }

    /// Consecutive failures since the last success.
    pub fn failures(&self) -> u32 {
        self.failures
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn doubles_to_the_cap_and_resets_on_success() {
        let mut b = Backoff::new(Duration::from_millis(100), Duration::from_millis(350));
        assert!(b.ready(0));
        b.failed(0);
        assert!(!b.ready(99 * MS) && b.ready(100 * MS));
        b.failed(100 * MS);
        assert!(!b.ready(299 * MS) && b.ready(300 * MS));
        b.failed(300 * MS);
        assert_eq!(b.remaining(300 * MS), Duration::from_millis(350));
        b.failed(650 * MS);
        assert_eq!(b.next_delay(), Duration::from_millis(350));
        assert_eq!(b.failures(), 4);
        b.succeeded();
        assert!(b.ready(650 * MS));
        assert_eq!(b.next_delay(), Duration::from_millis(100));
        assert_eq!(b.failures(), 0);
    }
}
