//! The running stack as a Foxglove scene: each message the daemons (and the emulator) publish
//! on iceoryx2 becomes the Foxglove messages that show it, with the state that needs keeping
//! between them (the paths, where `odom` sits in the map, which map to draw, how each node is).

use std::collections::HashMap;

use foxglove::SinkId;
use foxglove::messages::log::Level;
use mmae_ipc::{GroundTruth, LaserScan, NodeStatus, Odometry, VelocityCommand, odom_flags};
use mmae_sim::World;

use super::scene::{self, LaserMount, Path, Pose2};
use super::topics::{self, Topics};
use super::{json, unix_now_ns};

/// Poses a path keeps: at 5 cm a step, the last 50 m of driving (a message of about 60 kB).
const PATH_CAPACITY: usize = 1_000;

/// Seconds between two copies of what does not change (the laser's mount, the footprint), so a
/// client that joins late or a log scrubbed to any time has them.
const LATCHED_PERIOD_S: f64 = 1.0;

/// CLOCK_MONOTONIC (the messages' stamps) to Unix time (Foxglove's and MCAP's), by the offset
/// between the two clocks when the viewer started.
#[derive(Debug, Clone, Copy)]
pub struct TimeBase {
    offset_ns: i128,
}

impl TimeBase {
    /// The offset now.
    pub fn now() -> Self {
        Self { offset_ns: i128::from(unix_now_ns()) - i128::from(mmae_ipc::monotonic_now_ns()) }
    }

    /// A monotonic stamp in Unix nanoseconds.
    pub fn unix_ns(&self, monotonic_ns: u64) -> u64 {
        (i128::from(monotonic_ns) + self.offset_ns).clamp(0, i128::from(u64::MAX)) as u64
    }
}

/// Ground-truth poses kept to place `odom` in the map at an odometry message's own time.
const TRUTH_HISTORY: usize = 64;

/// The map being drawn and where it came from.
struct Map {
    spec: String,
    grid: foxglove::messages::Grid,
}

/// What is known of one node, to say when it changes.
#[derive(Debug, Clone, PartialEq)]
struct NodeState {
    pid: u32,
    started_ns: u64,
    state: String,
    last_error: String,
}

/// The stack's scene, fed message by message.
pub struct LiveScene {
    topics: Topics,
    time: TimeBase,
    mount: LaserMount,
    odom_path: Path,
    truth_path: Path,
    /// The newest odometry pose not yet placed in the map, with its stamp.
    unplaced_odom: Option<(u64, Pose2)>,
    /// Recent true poses by stamp, oldest first.
    truth: std::collections::VecDeque<(u64, Pose2)>,
    map: Option<Map>,
    /// A world the ground truth named that could not be loaded (said once).
    unloadable_world: Option<String>,
    nodes: HashMap<String, NodeState>,
    next_latched_ns: u64,
}

impl LiveScene {
    /// A scene on `topics`, with the laser where `mount` says.
    pub fn new(topics: Topics, time: TimeBase, mount: LaserMount) -> Self {
        Self {
            topics,
            time,
            mount,
            odom_path: Path::new(scene::ODOM, PATH_CAPACITY),
            truth_path: Path::new(scene::MAP, PATH_CAPACITY),
            unplaced_odom: None,
            truth: Default::default(),
            map: None,
            unloadable_world: None,
            nodes: HashMap::new(),
            next_latched_ns: 0,
        }
    }

    /// The channels.
    pub fn topics(&self) -> &Topics {
        &self.topics
    }

    /// Draws `world`'s map (given on the command line; the emulator's ground truth names its own).
    pub fn set_world(&mut self, spec: &str, world: &World) {
        let grid = scene::map_grid(&world.grid, unix_now_ns());
        self.topics.map.log_with_time(&grid, unix_now_ns());
        self.map = Some(Map { spec: spec.to_owned(), grid });
    }

    /// A laser scan.
    pub fn scan(&mut self, scan: &LaserScan) {
        let t = self.time.unix_ns(scan.stamp_ns);
        self.topics.scan.log_with_time(&scene::ipc_scan(scan, t), t);
    }

    /// A velocity command: commanded (`mmae/cmd_vel`) or executed (`mmae/cmd_vel_executed`).
    pub fn command(&mut self, command: &VelocityCommand, executed: bool) {
        let t = self.time.unix_ns(command.stamp_ns);
        let channel = if executed { &self.topics.cmd_vel_executed } else { &self.topics.cmd_vel };
        topics::log_json(channel, &json::velocity_command(command, t), t);
    }

    /// An odometry message: the base in `odom`, the odometry's path and numbers.
    pub fn odometry(&mut self, odom: &Odometry) {
        let t = self.time.unix_ns(odom.stamp_ns);
        let pose = Pose2::new(odom.x_m, odom.y_m, odom.theta_rad);
        if odom.flags & odom_flags::POSE_RESET != 0 {
            self.odom_path.clear();
        }
        self.unplaced_odom = Some((odom.stamp_ns, pose));
        self.place_odom();
        self.topics.tf.log_with_time(&scene::transform(scene::ODOM, scene::BASE_LINK, &pose, 0.0, t), t);
        self.topics.odom_pose.log_with_time(&scene::pose_in_frame(scene::ODOM, &pose, t), t);
        self.odom_path.push(pose);
        if let Some(path) = self.odom_path.due(t) {
            self.topics.odom_path.log_with_time(&path, t);
        }
        topics::log_json(&self.topics.odom, &json::odometry(odom, t), t);
    }

    /// The emulator's ground truth: the true pose and path in `map`, where `odom` sits in the
    /// map (so the scan lands on the walls it sees), and the map itself when the world changes.
    pub fn ground_truth(&mut self, truth: &GroundTruth) {
        let t = self.time.unix_ns(truth.stamp_ns);
        let pose = Pose2::new(truth.x_m, truth.y_m, truth.theta_rad);
        self.load_world(truth.world_spec());
        if self.truth.back().is_some_and(|(stamp, _)| *stamp > truth.stamp_ns) {
            self.truth.clear(); // the emulator restarted
        }
        if self.truth.len() == TRUTH_HISTORY {
            self.truth.pop_front();
        }
        self.truth.push_back((truth.stamp_ns, pose));
        self.place_odom();
        self.topics.truth_pose.log_with_time(&scene::pose_in_frame(scene::MAP, &pose, t), t);
        self.truth_path.push(pose);
        if let Some(path) = self.truth_path.due(t) {
            self.topics.truth_path.log_with_time(&path, t);
        }
        topics::log_json(&self.topics.truth, &json::ground_truth(truth, t), t);
    }

    /// `map`→`odom` at the newest odometry message's time, once the true poses on both sides
    /// of it are in: the true pose then, interpolated, less the odometry's. Both come at 10-20 Hz
    /// from different processes; pairing each with the other's newest instead would tilt the
    /// scan off the walls by the turn between them.
    fn place_odom(&mut self) {
        let Some((stamp, odom)) = self.unplaced_odom else { return };
        let Some(i) = self.truth.iter().position(|(t, _)| *t >= stamp) else { return };
        let (t1, p1) = self.truth[i];
        let truth = match i.checked_sub(1).map(|j| self.truth[j]) {
            Some((t0, p0)) if t1 > t0 => {
                let f = (stamp - t0) as f64 / (t1 - t0) as f64;
                let turn = mmae_sim::geometry::wrap_angle(p1.theta - p0.theta);
                Pose2::new(p0.x + f * (p1.x - p0.x), p0.y + f * (p1.y - p0.y), p0.theta + f * turn)
            }
            // Older than every true pose kept: the nearest will do.
            _ => p1,
        };
        self.unplaced_odom = None;
        let t = self.time.unix_ns(stamp);
        let map_to_odom = truth.compose(&odom.inverse());
        self.topics.tf.log_with_time(&scene::transform(scene::MAP, scene::ODOM, &map_to_odom, 0.0, t), t);
    }

    fn load_world(&mut self, spec: &str) {
        if spec.is_empty()
            || self.map.as_ref().is_some_and(|m| m.spec == spec)
            || self.unloadable_world.as_deref() == Some(spec)
        {
            return;
        }
        match World::resolve(spec) {
            Ok(world) => {
                self.say(Level::Info, format!("drawing the map of the emulator's world {spec:?}"));
                self.truth_path.clear();
                self.set_world(spec, &world);
            }
            Err(e) => {
                self.say(Level::Warning, format!("cannot load the emulator's world {spec:?}, so no map: {e}"));
                self.unloadable_world = Some(spec.to_owned());
            }
        }
    }

    /// A node's health report; a node that starts, restarts or changes state is said.
    pub fn status(&mut self, status: &NodeStatus) {
        let t = self.time.unix_ns(status.stamp_ns);
        topics::log_json(&self.topics.status, &json::node_status(status, t), t);
        let now = NodeState {
            pid: status.pid,
            started_ns: status.started_ns,
            state: status.state().map(|s| s.name().to_string()).unwrap_or_else(|e| e.to_string()),
            last_error: status.last_error().to_string(),
        };
        let name = status.node_name().to_string();
        let change = match self.nodes.get(&name) {
            None => Some(format!("node {name} (pid {}) is {}", now.pid, now.state)),
            Some(was) if was.pid != now.pid || was.started_ns != now.started_ns => {
                Some(format!("node {name} restarted (pid {}, was {}): {}", now.pid, was.pid, now.state))
            }
            Some(was) if was.state != now.state => Some(format!("node {name} is {} (was {})", now.state, was.state)),
            _ => None,
        };
        if let Some(mut line) = change {
            if !now.last_error.is_empty() {
                line.push_str(&format!(": {}", now.last_error));
            }
            let level = match now.state.as_str() {
                "fault" => Level::Error,
                "degraded" => Level::Warning,
                _ => Level::Info,
            };
            self.say(level, line);
        }
        self.nodes.insert(name, now);
    }

    /// Prints a line and puts it on the log topic.
    pub fn say(&self, level: Level, line: String) {
        eprintln!("view: {line}");
        topics::log_line(&self.topics, level, line, unix_now_ns());
    }

    /// Re-logs, now and then, what changes seldom or never: the laser's mount and the footprint.
    pub fn tick(&mut self) {
        let now = unix_now_ns();
        if now < self.next_latched_ns {
            return;
        }
        self.next_latched_ns = now + (LATCHED_PERIOD_S * 1e9) as u64;
        self.send_latched(now, None);
    }

    /// What a client that just subscribed to `channel` must have at once: the map (sent only when
    /// it changes) or the latched messages.
    pub fn resend(&self, channel: foxglove::ChannelId, sink: SinkId) {
        let now = unix_now_ns();
        if channel == self.topics.map.id() {
            if let Some(map) = &self.map {
                self.topics.map.log_with_meta_to_sink(
                    &map.grid,
                    foxglove::PartialMetadata::with_log_time(now),
                    Some(sink),
                );
            }
        } else if channel == self.topics.tf.id() || channel == self.topics.footprint.id() {
            self.send_latched(now, Some(sink));
        }
    }

    fn send_latched(&self, now: u64, sink: Option<SinkId>) {
        let meta = foxglove::PartialMetadata::with_log_time(now);
        self.topics.tf.log_with_meta_to_sink(&scene::laser_mount(&self.mount, now), meta, sink);
        self.topics.footprint.log_with_meta_to_sink(&scene::footprint(now), meta, sink);
    }
}
