//! Progress of a run on a bar: control steps as its position (so its ETA is in simulated time
//! still to run), and trials done and simulated hours as its message.

use indicatif::ProgressBar;
use mmae_sim::robot::CONTROL_PERIOD_S;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Counts a run's control steps and trials on a bar (a hidden bar counts for nobody).
pub struct Progress {
    bar: ProgressBar,
    trials: usize,
    done: AtomicUsize,
}

impl Progress {
    /// Progress of `trials` trials of `total_ticks` control steps at their caps on `bar`.
    pub fn new(bar: ProgressBar, trials: usize, total_ticks: u64) -> Self {
        bar.set_length(total_ticks);
        let progress = Self { bar, trials, done: AtomicUsize::new(0) };
        progress.show();
        progress
    }

    /// A progress nobody sees.
    pub fn hidden() -> Self {
        Self::new(ProgressBar::hidden(), 0, 0)
    }

    /// `ticks` more control steps run (or skipped by a trial that ended before its cap).
    pub fn ticks(&self, ticks: u64) {
        self.bar.inc(ticks);
    }

    /// One more trial done.
    pub fn trial_done(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
        self.show();
    }

    fn show(&self) {
        if self.bar.is_hidden() {
            return;
        }
        let hours = |ticks: u64| ticks as f64 * CONTROL_PERIOD_S / 3600.0;
        self.bar.set_message(format!(
            "{}/{} trials, {:.1}/{:.1} simulated h",
            self.done.load(Ordering::Relaxed),
            self.trials,
            hours(self.bar.position()),
            hours(self.bar.length().unwrap_or(0)),
        ));
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
