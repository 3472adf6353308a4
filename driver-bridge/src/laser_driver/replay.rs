//! Replay of a recorded data set (`.mmds`) at real time, in place of the scanner.
//!
//! Frames are published as they come in the file, paced by their `stamp_s`: the first at once,
//! each later one when as much time has passed since the first as between their stamps. Each
//! scan is stamped with the monotonic time it is published at and flagged
//! [`scan_flags::FROM_REPLAY`]; geometry and `range_max_m` come from the file's sensor header.
//! With `looping` the file starts over one recording period after its last frame.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use mmae_daemon::Every;
use mmae_dataset::{DatasetReadError, DatasetReader, Header, SensorInfo};
use mmae_ipc::{Clock, LaserScan, NodeStatus, node_names, scan_flags, status_flags};

use super::outputs::Outputs;
use super::status::{Counters, Phase};

/// Replays one data set.
pub struct Replay<O: Outputs, C: Clock> {
    path: PathBuf,
    looping: bool,
    outputs: O,
    clock: C,
    sleep: Box<dyn FnMut(Duration)>,
    stop: Arc<AtomicBool>,
    counters: Counters,
    status: NodeStatus,
    status_every: Every,
    seq: u64,
}

impl<O: Outputs, C: Clock> Replay<O, C> {
    /// A replay of `path`; `sleep` waits (a test's moves its simulated clock).
    pub fn new(
        path: &Path,
        looping: bool,
        outputs: O,
        clock: C,
        sleep: Box<dyn FnMut(Duration)>,
        stop: Arc<AtomicBool>,
        status_period: Duration,
    ) -> Self {
        let now = clock.now_ns();
        Self {
            path: path.to_path_buf(),
            looping,
            outputs,
            clock,
            sleep,
            stop,
            counters: Counters::default(),
            status: NodeStatus::new(node_names::LASER_DRIVER, std::process::id(), now),
            status_every: Every::since(status_period.as_nanos().min(u128::from(u64::MAX)) as u64, 0),
            seq: 0,
        }
    }

    /// The outputs (for tests that record).
    pub fn outputs(&self) -> &O {
        &self.outputs
    }

    /// Replays until the file ends (or, looping, until `stop`). A file that cannot be opened is
    /// an error; damage later in it ends the pass, as the end of the file would.
    pub fn run(&mut self) -> Result<Counters, DatasetReadError> {
        let mut reader = DatasetReader::open_path(&self.path)?;
        self.check_header(reader.header());
        let sensor = reader.header().sensor.clone();
        let period_s = f64::from(reader.header().period_s);
        // Monotonic time at which stamp 0 of the current pass is due.
        let mut origin_ns: Option<u64> = None;
        let mut first_stamp_s = 0.0;
        let mut last_offset_s = 0.0;
        let mut passes = 0u64;
        self.publish_status(Phase::Streaming);
        loop {
            if self.stop.load(Ordering::Relaxed) {
                break;
            }
            let frame = match reader.next_frame() {
                Ok(Some(frame)) => frame,
                end => {
                    if let Err(e) = end {
                        tracing::warn!("replay: {e}; taking it as the end of the file");
                    }
                    passes += 1;
                    if !self.looping || self.counters.scans == 0 {
                        break;
                    }
                    tracing::info!("replay: pass {passes} done, starting over");
                    reader = DatasetReader::open_path(&self.path)?;
                    // The next pass starts one period after this one's last frame.
                    origin_ns = origin_ns.map(|o| o.saturating_add(seconds_ns(last_offset_s + period_s)));
                    continue;
                }
            };
            if reader.frames_read() == 1 && passes == 0 {
                first_stamp_s = frame.stamp_s;
            }
            let offset_s = (frame.stamp_s - first_stamp_s).max(0.0);
            last_offset_s = offset_s;
            let origin = *origin_ns.get_or_insert_with(|| self.clock.now_ns());
            if !self.wait_until(origin.saturating_add(seconds_ns(offset_s))) {
                break;
            }
            self.publish_frame(&sensor, &frame.ranges_m);
        }
        self.publish_status(Phase::Stopped);
        Ok(self.counters)
    }

    fn check_header(&self, header: &Header) {
        tracing::info!(
            "replaying {} (world {}, {} beams, range max {} m){}",
            self.path.display(),
            header.world,
            header.sensor.beams,
            header.sensor.range_max_m,
            if self.looping { ", looping" } else { "" }
        );
    }

    /// Waits until `due_ns`, reporting status meanwhile; `false` when stopped first.
    fn wait_until(&mut self, due_ns: u64) -> bool {
        loop {
            if self.stop.load(Ordering::Relaxed) {
                return false;
            }
            let now = self.clock.now_ns();
            if now >= due_ns {
                return true;
            }
            self.outputs.heartbeat();
            if self.status_every.is_due(now) {
                self.publish_status(Phase::Streaming);
            }
            (self.sleep)(Duration::from_nanos(due_ns - now).min(Duration::from_millis(50)));
        }
    }

    fn publish_frame(&mut self, sensor: &SensorInfo, ranges_m: &[f32; LaserScan::BEAMS]) {
        self.seq += 1;
        let mut scan = LaserScan::new_lms200(self.clock.now_ns(), self.seq);
        scan.angle_min_rad = sensor.angle_min_rad;
        scan.angle_increment_rad = sensor.angle_increment_rad;
        scan.range_max_m = sensor.range_max_m;
        scan.ranges_m = *ranges_m;
        scan.flags = scan_flags::FROM_REPLAY;
        scan.recount_invalid();
        self.counters.telegrams += 1;
        match self.outputs.scan(&scan) {
            Ok(()) => self.counters.scans += 1,
            Err(e) => {
                self.counters.publish_errors += 1;
                tracing::warn!("cannot publish a scan: {e}");
            }
        }
    }

    fn publish_status(&mut self, phase: Phase) {
        let now = self.clock.now_ns();
        self.counters.fill(&mut self.status, now, phase, false);
        // There is no device to be connected to.
        self.status.flags &= !status_flags::DEVICE_CONNECTED;
        let summary = format!("replay of {}: {}", self.path.display(), self.counters.summary(phase));
        if self.outputs.status(&self.status, &summary).is_err() {
            self.counters.publish_errors += 1;
        }
        self.status_every.mark(now);
    }
}

fn seconds_ns(seconds: f64) -> u64 {
    (seconds.max(0.0) * 1e9) as u64
}
