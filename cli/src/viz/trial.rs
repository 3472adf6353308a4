//! MCAP logs of simulated runs, on simulated time: a data set's frames (`mmae mcap export`) and
//! an evaluation trial's steps ([`TrialLog`], `mmae eval --mcap`), on the same topics as the live view, so one
//! Foxglove layout shows them all.
//!
//! Simulated time `t` seconds is logged at `t` nanoseconds after the Unix epoch: the same data
//! gives the same file, and Foxglove shows the run's own clock.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Result;
use foxglove::Context;
use mmae_sim::grid::Grid;
use mmae_sim::laser::{ANGLE_INCREMENT_RAD, ANGLE_MIN_RAD, BEAMS};

use super::json;
use super::mcap_file::{McapFile, OUTCOME_METADATA, TRIAL_METADATA};
use super::scene::{self, LaserMount, Path as PosePath, Pose2};
use super::topics::{self, Topics};

/// Poses the true path keeps: the last 50 m at 5 cm a step (a message of about 60 kB a second;
/// the pose topic has every step).
const PATH_CAPACITY: usize = 1_000;

/// Seconds of simulated time between copies of the laser's mount and the footprint.
const LATCHED_PERIOD_S: f64 = 1.0;

/// Simulated seconds as log nanoseconds; negative and non-finite times log at 0.
pub fn sim_ns(time_s: f64) -> u64 {
    if time_s.is_finite() && time_s > 0.0 { (time_s * 1e9).round().min(u64::MAX as f64) as u64 } else { 0 }
}

/// An MCAP log of a simulated run, written in time order.
pub struct SimLog {
    // The context must outlive the channels and the writer it feeds.
    topics: Topics,
    file: McapFile,
    _context: Arc<Context>,
    mount: LaserMount,
    truth_path: PosePath,
    next_latched_ns: u64,
    last_ns: u64,
}

impl SimLog {
    /// Starts the log at `path` (written through `path.partial`).
    pub fn create(path: &Path) -> Result<Self> {
        let context = Context::new();
        let topics = Topics::new(&context)?;
        let file = McapFile::create(&context, path)?;
        Ok(Self {
            topics,
            file,
            _context: context,
            mount: LaserMount::default(),
            truth_path: PosePath::new(scene::MAP, PATH_CAPACITY),
            next_latched_ns: 0,
            last_ns: 0,
        })
    }

    /// Adds a metadata record.
    pub fn metadata(&self, name: &str, values: BTreeMap<String, String>) -> Result<()> {
        self.file.metadata(name, values)
    }

    /// The log time of `time_s`, never before the last one (MCAP readers expect time order).
    fn at(&mut self, time_s: f64) -> u64 {
        self.last_ns = self.last_ns.max(sim_ns(time_s));
        if self.last_ns >= self.next_latched_ns {
            self.next_latched_ns = self.last_ns + (LATCHED_PERIOD_S * 1e9) as u64;
            let t = self.last_ns;
            self.topics.tf.log_with_time(&scene::laser_mount(&self.mount, t), t);
            self.topics.footprint.log_with_time(&scene::footprint(t), t);
        }
        self.last_ns
    }

    /// The world's map.
    pub fn map(&mut self, grid: &Grid, time_s: f64) {
        let t = self.at(time_s);
        self.topics.map.log_with_time(&scene::map_grid(grid, t), t);
    }

    /// A scan of `ranges_m` with beam 0 at `angle_min_rad`.
    pub fn scan(&mut self, time_s: f64, angle_min_rad: f32, angle_increment_rad: f32, ranges_m: &[f32]) {
        let t = self.at(time_s);
        self.topics.scan.log_with_time(&scene::laser_scan(angle_min_rad, angle_increment_rad, ranges_m, t), t);
    }

    /// The command of the step at `time_s`, with `time_s` itself in the message (bit for bit, for
    /// `mmae mcap import`).
    pub fn command(&mut self, time_s: f64, linear_mps: f32, angular_rps: f32) {
        let t = self.at(time_s);
        topics::log_json(&self.topics.cmd_vel, &json::dataset_command(linear_mps, angular_rps, time_s, t), t);
    }

    /// The robot's true pose in the map: the base's transform, the pose and the path.
    pub fn pose(&mut self, time_s: f64, pose: &mmae_sim::Pose) {
        let t = self.at(time_s);
        let pose = Pose2::from(*pose);
        self.topics.tf.log_with_time(&scene::transform(scene::MAP, scene::BASE_LINK, &pose, 0.0, t), t);
        self.topics.truth_pose.log_with_time(&scene::pose_in_frame(scene::MAP, &pose, t), t);
        self.truth_path.push(pose);
        if let Some(path) = self.truth_path.due(t) {
            self.topics.truth_path.log_with_time(&path, t);
        }
    }

    /// Finishes the file; returns its path.
    pub fn finish(self) -> Result<PathBuf> {
        self.file.finish()
    }
}

/// One control step of a simulated trial.
#[derive(Debug, Clone, Copy)]
pub struct TrialFrame<'a> {
    /// Simulated time of the step, seconds from the trial's start.
    pub time_s: f64,
    /// The robot's true pose in the world.
    pub pose: mmae_sim::Pose,
    /// The scan the policy saw at this step, if any (the simulator's 181 beams).
    pub scan: Option<&'a [f32; BEAMS]>,
    /// The command the robot was given, m/s.
    pub linear_mps: f64,
    /// The command the robot was given, rad/s.
    pub angular_rps: f64,
}

/// One trial's MCAP log, written step by step as the trial runs: the world's map at time 0,
/// then per step the true pose (and with it the base's frame and the path), the command and
/// the scan, on the live view's topics. The command goes before the scan of its step, as in an
/// exported data set, so `mmae mcap import` pairs them.
pub struct TrialLog {
    log: SimLog,
    steps: u64,
    scans: u64,
}

impl TrialLog {
    /// Starts the log at `path` (through `path.partial`) with the map of `grid` and the trial's
    /// settings as the metadata record [`TRIAL_METADATA`].
    pub fn create(path: &Path, grid: &Grid, settings: BTreeMap<String, String>) -> Result<Self> {
        let mut log = SimLog::create(path)?;
        log.metadata(TRIAL_METADATA, settings)?;
        log.map(grid, 0.0);
        Ok(Self { log, steps: 0, scans: 0 })
    }

    /// Logs one step.
    pub fn step(&mut self, frame: &TrialFrame<'_>) {
        self.log.pose(frame.time_s, &frame.pose);
        self.log.command(frame.time_s, frame.linear_mps as f32, frame.angular_rps as f32);
        if let Some(scan) = frame.scan {
            self.log.scan(frame.time_s, ANGLE_MIN_RAD as f32, ANGLE_INCREMENT_RAD as f32, scan);
            self.scans += 1;
        }
        self.steps += 1;
    }

    /// Steps and scans logged so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.steps, self.scans)
    }

    /// Logs where the robot ended at `time_s` (the end of the trial), adds `outcome` as the
    /// metadata record [`OUTCOME_METADATA`] and finishes the file; returns its path.
    pub fn finish(
        mut self,
        time_s: f64,
        final_pose: &mmae_sim::Pose,
        outcome: BTreeMap<String, String>,
    ) -> Result<PathBuf> {
        self.log.pose(time_s, final_pose);
        self.log.metadata(OUTCOME_METADATA, outcome)?;
        self.log.finish()
    }
}

/// Writes one trial as an MCAP log at `path` ([`TrialLog`]), without an outcome record; returns
/// the path written.
#[cfg(test)]
pub fn write_trial<'a>(
    path: &Path,
    grid: &Grid,
    metadata: BTreeMap<String, String>,
    frames: impl IntoIterator<Item = TrialFrame<'a>>,
) -> Result<PathBuf> {
    let mut log = TrialLog::create(path, grid, metadata)?;
    for frame in frames {
        log.step(&frame);
    }
    log.log.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;
    use foxglove::messages::{FrameTransform, Grid as FoxGrid, LaserScan};
    use mmae_sim::World;
    use mmae_sim::laser::{Laser, LaserConfig};

    #[test]
    fn a_trial_log_holds_the_map_and_every_step_pose_scan_and_command() {
        let world = World::resolve("short").unwrap();
        let laser = Laser::new(LaserConfig::default());
        let start = world.start_poses[0];
        let steps: Vec<(mmae_sim::Pose, [f32; BEAMS])> = (0..25)
            .map(|i| {
                let pose = mmae_sim::Pose::new(start.x + 0.03 * i as f64, start.y, start.theta + 0.01 * i as f64);
                let mut scan = [0.0; BEAMS];
                laser.scan(&world.grid, &pose, &mut scan);
                (pose, scan)
            })
            .collect();
        let frames = steps.iter().enumerate().map(|(i, (pose, scan))| TrialFrame {
            time_s: 0.1 * i as f64,
            pose: *pose,
            scan: Some(scan),
            linear_mps: 0.3,
            angular_rps: -0.01 * i as f64,
        });
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trial-3.mcap");
        let metadata = BTreeMap::from([("model".to_string(), "smae".to_string())]);
        assert_eq!(write_trial(&path, &world.grid, metadata, frames).unwrap(), path);
        assert!(!dir.path().join("trial-3.mcap.partial").exists());

        let bytes = std::fs::read(&path).unwrap();
        let (mut scans, mut commands, mut base, mut maps) = (Vec::new(), Vec::new(), Vec::new(), 0);
        for message in mcap::MessageStream::new(&bytes).unwrap() {
            let m = message.unwrap();
            match m.channel.topic.as_str() {
                topics::SCAN => scans.push((m.log_time, LaserScan::decode(&m.data[..]).unwrap())),
                topics::CMD_VEL => commands.push(serde_json::from_slice::<serde_json::Value>(&m.data).unwrap()),
                topics::TF => {
                    let tf = FrameTransform::decode(&m.data[..]).unwrap();
                    if tf.child_frame_id == scene::BASE_LINK {
                        base.push(tf);
                    }
                }
                topics::MAP => {
                    let grid = FoxGrid::decode(&m.data[..]).unwrap();
                    assert_eq!(grid.column_count as usize, world.grid.width());
                    maps += 1;
                }
                _ => {}
            }
        }
        assert_eq!(maps, 1);
        assert_eq!((scans.len(), commands.len(), base.len()), (25, 25, 25));
        for (i, ((log_time, scan), (pose, ranges))) in scans.iter().zip(&steps).enumerate() {
            assert_eq!(*log_time, sim_ns(0.1 * i as f64));
            let got: Vec<f32> = scan.ranges.iter().map(|&r| r as f32).collect();
            assert_eq!(&got[..], &ranges[..], "step {i}");
            let p = base[i].translation.unwrap();
            assert_eq!((p.x, p.y), (pose.x, pose.y));
        }
        assert_eq!(commands[4]["angular_rps"].as_f64().unwrap() as f32, -0.04f32);
        assert_eq!(commands[4]["stamp_s"].as_f64().unwrap(), 0.1 * 4.0);
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let record = &summary.metadata_indexes[0];
        assert_eq!(mcap::read::metadata(&bytes, record).unwrap().metadata["model"], "smae");
    }
}
