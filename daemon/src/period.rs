//! The daemons' timers on a monotonic clock in nanoseconds, one implementation for all:
//! [`Period`], a fixed-period deadline that counts the periods a late loop skipped, and
//! [`Every`], "at most once per interval" for status lines, watchdog pings and rate-limited logs.
//! Neither reads a clock or allocates: the caller passes `now_ns`, so tests drive them on a
//! simulated clock. The controller's frame deadlines (scan waiting, missing frames) are its own
//! rule, built on the scans' stamps (`mmae_controller::schedule`).

/// A fixed-period deadline: due at start, then every `period_ns`. A pass that comes late by whole
/// periods runs once, not once per missed period, and the skipped periods are counted as
/// overruns, so a stalled loop neither bursts to catch up nor hides that it was late.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Period {
    period_ns: u64,
    next_ns: u64,
    overruns: u64,
}

impl Period {
    /// A deadline first due at `now_ns`. A zero period is taken as 1 ns so that a due pass always
    /// moves the deadline forward (the daemons range-check their periods at load).
    pub fn new(period_ns: u64, now_ns: u64) -> Self {
        Self { period_ns: period_ns.max(1), next_ns: now_ns, overruns: 0 }
    }

    /// The period, nanoseconds.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// When the next pass is due.
    pub fn next_ns(&self) -> u64 {
        self.next_ns
    }

    /// Nanoseconds until the next pass is due (0 when it is).
    pub fn remaining_ns(&self, now_ns: u64) -> u64 {
        self.next_ns.saturating_sub(now_ns)
    }

    /// Whether a pass is due at `now_ns`; if so the deadline moves one period on, and past
    /// `now_ns` by whole periods, each of those counted as an overrun.
    pub fn poll(&mut self, now_ns: u64) -> bool {
        if now_ns < self.next_ns {
            return false;
        }
        self.next_ns = self.next_ns.saturating_add(self.period_ns);
        if self.next_ns <= now_ns {
            let skipped = (now_ns - self.next_ns) / self.period_ns + 1;
            self.overruns += skipped;
            self.next_ns = self.next_ns.saturating_add(skipped.saturating_mul(self.period_ns));
        }
        true
    }

    /// Starts the period again from `now_ns`: the next pass is due one period later (after work
    /// done out of turn, which the period then covers).
    pub fn restart(&mut self, now_ns: u64) {
        self.next_ns = now_ns.saturating_add(self.period_ns);
    }

    /// Periods skipped so far because a pass came too late.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }
}

/// At most once per interval: due when `every_ns` has passed since the last time it was
/// [`mark`](Every::mark)ed, when it never was, or when the clock went back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Every {
    every_ns: u64,
    last_ns: Option<u64>,
}

impl Every {
    /// An interval that is due at once.
    pub const fn new(every_ns: u64) -> Self {
        Self { every_ns, last_ns: None }
    }

    /// An interval last marked at `last_ns` (0: due once the clock passes `every_ns`).
    pub const fn since(every_ns: u64, last_ns: u64) -> Self {
        Self { every_ns, last_ns: Some(last_ns) }
    }

    /// Whether it is due at `now_ns`.
    pub fn is_due(&self, now_ns: u64) -> bool {
        match self.last_ns {
            None => true,
            Some(last) => now_ns < last || now_ns - last >= self.every_ns,
        }
    }

    /// Records that it was done at `now_ns`.
    pub fn mark(&mut self, now_ns: u64) {
        self.last_ns = Some(now_ns);
    }

    /// Whether it is due at `now_ns`, marking it done if so.
    pub fn take(&mut self, now_ns: u64) -> bool {
        let due = self.is_due(now_ns);
        if due {
            self.mark(now_ns);
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_period_is_due_at_start_then_every_period() {
        let mut p = Period::new(100 * MS, 1_000 * MS);
        assert!(p.poll(1_000 * MS));
        assert!(!p.poll(1_050 * MS));
        assert_eq!(p.remaining_ns(1_050 * MS), 50 * MS);
        assert!(p.poll(1_100 * MS));
        assert!(p.poll(1_230 * MS), "late but within one period");
        assert_eq!((p.next_ns(), p.overruns()), (1_300 * MS, 0));
    }

    #[test]
    fn a_stall_runs_once_and_counts_the_skipped_periods() {
        let mut p = Period::new(100 * MS, 0);
        assert!(p.poll(0));
        // Next due at 100 ms; the loop comes back at 450 ms: 100, 200, 300 and 400 were due,
        // one pass runs and the three others are overruns; the next is due at 500 ms.
        assert!(p.poll(450 * MS));
        assert_eq!((p.overruns(), p.next_ns()), (3, 500 * MS));
        assert!(!p.poll(499 * MS));
        // Due at 500 ms, back at 700 ms: one pass for the 500 ms deadline; those of 600 and
        // 700 ms have passed too and are overruns, the next is due at 800 ms.
        assert!(p.poll(700 * MS));
        assert_eq!((p.overruns(), p.next_ns()), (5, 800 * MS));
    }

    #[test]
    fn restart_moves_the_deadline_a_period_from_now_and_zero_periods_still_advance() {
        let mut p = Period::new(100 * MS, 0);
        p.poll(0);
        p.restart(30 * MS);
        assert!(!p.poll(100 * MS));
        assert!(p.poll(130 * MS));
        let mut z = Period::new(0, 5);
        assert!(z.poll(5));
        assert!(!z.poll(5));
        assert_eq!(z.period_ns(), 1);
    }

    #[test]
    fn every_is_due_at_once_then_once_per_interval_and_when_the_clock_goes_back() {
        let mut e = Every::new(250 * MS);
        assert!(e.take(1_000 * MS));
        assert!(!e.take(1_249 * MS));
        assert!(e.take(1_250 * MS));
        assert!(!e.is_due(1_400 * MS));
        assert!(e.is_due(900 * MS), "the clock went back");
        let since = Every::since(250 * MS, 0);
        assert!(!since.is_due(249 * MS));
        assert!(since.is_due(250 * MS));
    }
}
