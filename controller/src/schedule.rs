//! When the controller steps the network: on the scans' own clock, not on one of its own.
//!
//! The network was trained on frames 100 ms apart. A real LMS200 delivers 9.375-10.3 scans a
//! second at 38400 baud and up to 75 at 500 kBd, and a scan reaches the controller a line time
//! after it was measured, so a fixed 10 Hz tick would either miss scans (one tick in sixteen
//! at 9.375 scans/s finds none) or use a scan of random age. The rule here instead:
//!
//! - a fresh scan triggers a step as soon as it arrives, once its stamp is at least
//!   `min_frame_spacing_s` after the stamp of the scan used at the previous step (the newest
//!   scan waiting is the one used);
//! - a frame is missing only when no usable scan arrived within `frame_deadline_s` of the
//!   previous frame: the deadline then steps the network with the missing frame (or with a
//!   scan that arrived too close to the previous one, which is better than none);
//! - a missing frame stands for the frame one `period_s` after the previous one, so after a
//!   stall the deadlines come one period apart and the dropout policy's second missing frame
//!   (the stop) falls `period_s + frame_deadline_s` (250 ms by default) after the last scan.
//!
//! So at 9.375 and 10.3 scans/s every scan is used and none is missing; at 37.5 scans/s every
//! fourth (107 ms apart); at 75 scans/s every seventh or eighth (93-107 ms apart).
//!
//! [`FrameSchedule`] is the rule alone; [`ScheduledController`] puts it in front of the
//! [`ControllerCore`] with the scan waiting to be used, exactly as the daemon runs it, so the
//! deterministic timing tests drive the daemon's logic on a simulated clock.

use crate::config::ControllerConfig;
use crate::core::{ControllerCore, Missing, ScanRefusal, TickResult, check_scan, seconds_to_ns};
use mmae_ipc::LaserScan;

/// The least of every period and duration of the schedule, nanoseconds (1 ms): whatever
/// configuration it is given, the loop steps at most once a millisecond and never spins.
pub const MIN_PERIOD_NS: u64 = 1_000_000;

/// The timing parameters of the schedule, nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScheduleConfig {
    /// Least time between the stamps of two scans used at consecutive steps.
    pub min_frame_spacing_ns: u64,
    /// A frame is missing when no scan arrived this long after the previous frame.
    pub frame_deadline_ns: u64,
    /// The network's frame period: a missing frame stands for this long.
    pub period_ns: u64,
    /// Scans stamped further than this in the future are refused.
    pub max_future_ns: u64,
}

impl ScheduleConfig {
    /// The schedule of a controller configuration. [`ControllerConfig::validate`] refuses
    /// periods and durations below 1 ms; one that was never validated is still held to
    /// [`MIN_PERIOD_NS`] here (the frame deadline above the period), so the loop cannot spin.
    pub fn from_controller(config: &ControllerConfig) -> Self {
        let ns = |s: f64| seconds_to_ns(s).max(MIN_PERIOD_NS);
        let period_ns = ns(config.period_s);
        Self {
            min_frame_spacing_ns: ns(config.min_frame_spacing_s),
            frame_deadline_ns: ns(config.frame_deadline_s).max(period_ns.saturating_add(MIN_PERIOD_NS)),
            period_ns,
            max_future_ns: seconds_to_ns(config.max_future_stamp_s),
        }
    }
}

/// What the schedule says to do now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Due {
    /// Step the network with the scan waiting.
    Scan,
    /// Step the network with a missing frame: the deadline passed without a scan.
    Missing,
    /// Nothing to do before this time (the deadline) or the next scan.
    WaitUntil(u64),
    /// The scan waiting can never be used (its stamp is not after the previous frame's, or it
    /// lies in the future): drop it, and ask again.
    Refuse(Refusal),
}

/// Why a scan was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Stamped no later than the frame the network already has for its time.
    Late,
    /// Stamped more than the allowed margin in the future.
    FutureStamp,
}

/// The frame-timing rule; see the module documentation. Times are the controller's clock
/// (CLOCK_MONOTONIC on the robot, like the scans' stamps).
#[derive(Debug, Clone)]
pub struct FrameSchedule {
    config: ScheduleConfig,
    /// When the previous frame was entered (a missing frame: its nominal time).
    last_frame_ns: u64,
    /// Stamp of the previous frame's scan (a missing frame: its nominal stamp); `None` before
    /// the first scan.
    last_stamp_ns: Option<u64>,
}

impl FrameSchedule {
    /// A schedule starting at `now_ns`: the first deadline is one `frame_deadline` away.
    pub fn new(config: ScheduleConfig, now_ns: u64) -> Self {
        Self { config, last_frame_ns: now_ns, last_stamp_ns: None }
    }

    /// The parameters.
    pub fn config(&self) -> ScheduleConfig {
        self.config
    }

    /// When a missing frame is due if no scan comes.
    pub fn deadline_ns(&self) -> u64 {
        self.last_frame_ns.saturating_add(self.config.frame_deadline_ns)
    }

    /// What to do at `now_ns` with `waiting`, the newest scan received and not used yet.
    pub fn due(&self, now_ns: u64, waiting: Option<&LaserScan>) -> Due {
        if let Some(scan) = waiting {
            if scan.stamp_ns > now_ns.saturating_add(self.config.max_future_ns) {
                return Due::Refuse(Refusal::FutureStamp);
            }
            match self.last_stamp_ns {
                Some(last) if scan.stamp_ns <= last => return Due::Refuse(Refusal::Late),
                Some(last) if scan.stamp_ns < last.saturating_add(self.config.min_frame_spacing_ns) => {}
                _ => return Due::Scan,
            }
        }
        let deadline = self.deadline_ns();
        match (now_ns >= deadline, waiting.is_some()) {
            (true, true) => Due::Scan,
            (true, false) => Due::Missing,
            (false, _) => Due::WaitUntil(deadline),
        }
    }

    /// Records a step with a scan stamped `stamp_ns`, taken at `now_ns`.
    pub fn stepped_with_scan(&mut self, now_ns: u64, stamp_ns: u64) {
        self.last_frame_ns = now_ns;
        self.last_stamp_ns = Some(stamp_ns);
    }

    /// Records a step with a missing frame at `now_ns`. The frame stands for the one a period
    /// after the previous; after a long stall of the caller (a suspended process), for the one
    /// that leaves the next deadline a period from now, so missed deadlines are not made up in
    /// a burst.
    pub fn stepped_missing(&mut self, now_ns: u64) {
        let c = self.config;
        let nominal = self.last_frame_ns.saturating_add(c.period_ns);
        let earliest = now_ns.saturating_add(c.period_ns).saturating_sub(c.frame_deadline_ns);
        let frame = nominal.max(earliest);
        let shift = frame - self.last_frame_ns;
        self.last_frame_ns = frame;
        self.last_stamp_ns = self.last_stamp_ns.map(|s| s.saturating_add(shift));
    }
}

/// Counters of the schedule.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScheduleStats {
    /// Scans received.
    pub scans_received: u64,
    /// Scans replaced by a newer one before they were used.
    pub scans_skipped: u64,
    /// Scans refused for a stamp no later than the previous frame's.
    pub scans_late: u64,
    /// Scans refused for a stamp in the future.
    pub scans_future: u64,
    /// Scans refused on arrival by [`check_scan`] (not valid, or not the model's beams).
    pub scans_malformed: u64,
    /// Steps with a scan.
    pub frames_used: u64,
    /// Steps with a missing frame.
    pub frames_missing: u64,
}

/// The controller as the daemon runs it: the newest scan waiting, the schedule and the core.
/// No I/O and no clock of its own: scans and the time are handed in.
pub struct ScheduledController {
    core: ControllerCore,
    schedule: FrameSchedule,
    waiting: Option<LaserScan>,
    stats: ScheduleStats,
    last_refusal: Option<ScanRefusal>,
}

impl ScheduledController {
    /// The core with the schedule of its configuration, starting at `now_ns`.
    pub fn new(core: ControllerCore, now_ns: u64) -> Self {
        let config = ScheduleConfig::from_controller(core.config());
        Self {
            core,
            schedule: FrameSchedule::new(config, now_ns),
            waiting: None,
            stats: ScheduleStats::default(),
            last_refusal: None,
        }
    }

    /// A scan received: refused at once if [`check_scan`] fails (counted in
    /// [`ScheduleStats::scans_malformed`]; a scan waiting stays), else it replaces any scan
    /// waiting (the newest is used).
    pub fn on_scan(&mut self, scan: &LaserScan) {
        self.stats.scans_received += 1;
        if let Err(refusal) = check_scan(scan) {
            self.stats.scans_malformed += 1;
            self.last_refusal = Some(refusal);
            return;
        }
        if self.waiting.is_some() {
            self.stats.scans_skipped += 1;
        }
        self.waiting = Some(*scan);
    }

    /// Why the last scan refused (on arrival, for its stamp, or by the core) was refused.
    pub fn last_refusal(&self) -> Option<ScanRefusal> {
        self.last_refusal
    }

    /// Steps the network if a step is due at `now_ns`; the result to publish.
    pub fn poll(&mut self, now_ns: u64) -> Option<TickResult> {
        loop {
            match self.schedule.due(now_ns, self.waiting.as_ref()) {
                Due::WaitUntil(_) => return None,
                Due::Refuse(why) => {
                    match why {
                        Refusal::Late => self.stats.scans_late += 1,
                        Refusal::FutureStamp => {
                            self.stats.scans_future += 1;
                            if let Some(scan) = &self.waiting {
                                let limit_ns = self.schedule.config().max_future_ns;
                                self.last_refusal = crate::core::check_stamp(scan, now_ns, limit_ns).err();
                            }
                        }
                    }
                    self.waiting = None;
                }
                Due::Scan => {
                    let scan = self.waiting.take()?;
                    self.schedule.stepped_with_scan(now_ns, scan.stamp_ns);
                    self.stats.frames_used += 1;
                    let result = self.core.tick(now_ns, Some(&scan));
                    // Checked on arrival and for its stamp above, so the core refuses none;
                    // kept in step all the same.
                    if matches!(result.missing, Some(Missing::Malformed | Missing::FutureStamp)) {
                        self.last_refusal = self.core.last_refusal();
                    }
                    return Some(result);
                }
                Due::Missing => {
                    self.schedule.stepped_missing(now_ns);
                    self.stats.frames_missing += 1;
                    return Some(self.core.tick(now_ns, None));
                }
            }
        }
    }

    /// When the next step is due if no scan arrives (the daemon waits until then).
    pub fn next_deadline_ns(&self) -> u64 {
        self.schedule.deadline_ns()
    }

    /// The core.
    pub fn core(&self) -> &ControllerCore {
        &self.core
    }

    /// The core, to publish a stop on shutdown.
    pub fn core_mut(&mut self) -> &mut ControllerCore {
        &mut self.core
    }

    /// The schedule's counters.
    pub fn stats(&self) -> &ScheduleStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn config() -> ScheduleConfig {
        ScheduleConfig {
            min_frame_spacing_ns: 90 * MS,
            frame_deadline_ns: 150 * MS,
            period_ns: 100 * MS,
            max_future_ns: 50 * MS,
        }
    }

    fn scan(stamp_ms: u64) -> LaserScan {
        LaserScan::new_lms200(stamp_ms * MS, stamp_ms)
    }

    #[test]
    fn the_first_scan_steps_at_once_and_a_close_one_waits_for_the_deadline() {
        let mut s = FrameSchedule::new(config(), 1000 * MS);
        assert_eq!(s.due(1010 * MS, None), Due::WaitUntil(1150 * MS));
        assert_eq!(s.due(1010 * MS, Some(&scan(1000))), Due::Scan);
        s.stepped_with_scan(1010 * MS, 1000 * MS);
        // 50 ms after the previous frame's stamp: too close, held until the deadline.
        assert_eq!(s.due(1060 * MS, Some(&scan(1050))), Due::WaitUntil(1160 * MS));
        assert_eq!(s.due(1160 * MS, Some(&scan(1050))), Due::Scan);
        // 90 ms after: at once.
        assert_eq!(s.due(1100 * MS, Some(&scan(1090))), Due::Scan);
        assert_eq!(s.due(1100 * MS, Some(&scan(1000))), Due::Refuse(Refusal::Late));
        assert_eq!(s.due(1100 * MS, Some(&scan(1151))), Due::Refuse(Refusal::FutureStamp));
        assert_eq!(s.due(1160 * MS, None), Due::Missing);
    }

    #[test]
    fn periods_too_short_to_be_validated_are_held_to_a_millisecond() {
        let tiny = ControllerConfig {
            period_s: 1e-10,
            min_frame_spacing_s: 0.0,
            frame_deadline_s: 2e-10,
            max_future_stamp_s: 0.0,
            ..ControllerConfig::default()
        };
        let c = ScheduleConfig::from_controller(&tiny);
        assert_eq!((c.period_ns, c.min_frame_spacing_ns, c.frame_deadline_ns), (MS, MS, 2 * MS));
        assert_eq!(c.max_future_ns, 0);
        // Missing frames a millisecond apart at most, however long the caller stalled.
        let mut s = FrameSchedule::new(c, 0);
        let mut now = 0;
        for _ in 0..10 {
            now = s.deadline_ns().max(now);
            assert_eq!(s.due(now, None), Due::Missing);
            s.stepped_missing(now);
            assert!(s.deadline_ns() >= now + MS, "{} at {now}", s.deadline_ns());
        }
        assert_eq!(ScheduleConfig::from_controller(&ControllerConfig::default()), config());
    }

    #[test]
    fn missing_frames_stand_one_period_apart_and_a_stall_is_not_made_up() {
        let mut s = FrameSchedule::new(config(), 0);
        s.stepped_with_scan(100 * MS, 90 * MS);
        assert_eq!(s.deadline_ns(), 250 * MS);
        s.stepped_missing(250 * MS);
        // The missing frame stands for 200 ms: next deadline 350 ms, a scan must be stamped
        // 90 ms after its nominal stamp (190 ms).
        assert_eq!(s.deadline_ns(), 350 * MS);
        assert_eq!(s.due(300 * MS, Some(&scan(185))), Due::Refuse(Refusal::Late));
        assert_eq!(s.due(300 * MS, Some(&scan(250))), Due::WaitUntil(350 * MS));
        assert_eq!(s.due(300 * MS, Some(&scan(280))), Due::Scan);
        // Suspended for five seconds: one missing frame, the next deadline a period later.
        s.stepped_missing(5_000 * MS);
        assert_eq!(s.deadline_ns(), 5_100 * MS);
    }
}
