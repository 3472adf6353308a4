//! What `mmae demo` watches the robot through: the emulator's JSON reports, or, on MobileSim or
//! AMRISim, the stack's own topics (the bridge's scans from the simulator's laser, its
//! ground truth from SIMSTAT, its odometry and the commands it executed).

use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Result;
use iceoryx2::prelude::{Node, ipc};
use mmae_ipc::{
    GroundTruth, LaserScan, Odometry, Services, Subscriber, VelocityCommand, create_node, odom_flags,
    open_cmd_vel_executed, open_ground_truth, open_odom, open_scan,
};
use serde_json::Value;

/// A ground truth older than this gives way to odometry.
const TRUTH_FRESH_NS: u64 = 500_000_000;

/// One thing the demo learns of the robot. Times are seconds on the source's clock.
#[derive(Debug, Clone, PartialEq)]
pub enum Seen {
    /// Nothing new within the wait.
    Nothing,
    /// A scan was sent to the stack.
    Scan,
    /// A command that moves the robot reached it.
    Moving {
        /// When.
        t_s: f64,
    },
    /// The robot touched an obstacle (bumpers or a stalled wheel on a simulator).
    Collision {
        /// When.
        t_s: f64,
        /// Distance driven since the source started, metres.
        distance_m: f64,
    },
    /// Where the robot is.
    State {
        /// When.
        t_s: f64,
        /// x, y (metres) and heading (degrees).
        pose: (f64, f64, f64),
        /// Linear (m/s) and angular (rad/s) velocity.
        velocity: (f64, f64),
        /// Distance driven since the source started, metres.
        distance_m: f64,
    },
    /// The source is gone.
    Ended(String),
}

/// Where the demo looks.
pub enum Watch {
    /// The emulator's reports.
    Emulator(mpsc::Receiver<Value>),
    /// A simulator's robot through the stack's topics.
    Simulator(Box<TopicWatch>),
}

impl Watch {
    /// The next thing seen, waiting at most `wait`.
    pub fn next(&mut self, wait: Duration) -> Seen {
        match self {
            Watch::Emulator(reports) => match reports.recv_timeout(wait) {
                Ok(report) => from_report(&report),
                Err(mpsc::RecvTimeoutError::Timeout) => Seen::Nothing,
                Err(mpsc::RecvTimeoutError::Disconnected) => Seen::Ended("the emulator stopped".into()),
            },
            Watch::Simulator(topics) => topics.next(wait),
        }
    }

    /// Name of the source, for the JSON summary.
    pub fn source(&self) -> &'static str {
        match self {
            Watch::Emulator(_) => "emulator",
            Watch::Simulator(_) => "mobilesim",
        }
    }
}

/// What one of the emulator's report lines says.
pub fn from_report(report: &Value) -> Seen {
    let t_s = report["t_s"].as_f64().unwrap_or(0.0);
    let f = |v: &Value| v.as_f64().unwrap_or(0.0);
    match (report["type"].as_str(), report["event"].as_str()) {
        (Some("event"), Some("scan")) => Seen::Scan,
        (Some("event"), Some("commanded")) if f(&report["linear_mps"]) != 0.0 || f(&report["angular_rps"]) != 0.0 => {
            Seen::Moving { t_s }
        }
        (Some("event"), Some("collision")) => Seen::Collision { t_s, distance_m: f(&report["distance_m"]) },
        (Some("status"), _) => {
            let pose = &report["pose"];
            Seen::State {
                t_s,
                pose: (f(&pose[0]), f(&pose[1]), f(&pose[2])),
                velocity: (f(&report["velocity"][0]), f(&report["velocity"][1])),
                distance_m: f(&report["distance_m"]),
            }
        }
        _ => Seen::Nothing,
    }
}

/// A simulator's robot, seen through the topics under one service prefix: the true pose from
/// the bridge's ground truth while it is fresh (the simulator answers SIM_STAT), else odometry;
/// a contact when a bumper is pressed or a wheel stalls.
pub struct TopicWatch {
    _node: Node<ipc::Service>,
    scans: Subscriber<LaserScan>,
    truth: Subscriber<GroundTruth>,
    odom: Subscriber<Odometry>,
    executed: Subscriber<VelocityCommand>,
    origin_ns: u64,
    last_truth_ns: Option<u64>,
    collisions_seen: u64,
    odom_distance_m: f64,
    last_odom: Option<(f64, f64)>,
    in_contact: bool,
}

impl TopicWatch {
    /// Subscribes to the topics under `services`; times count from now.
    pub fn open(services: &Services) -> Result<Self> {
        let node = create_node(None)?;
        Ok(Self {
            scans: open_scan(&node, services)?.subscriber()?,
            truth: open_ground_truth(&node, services)?.subscriber()?,
            odom: open_odom(&node, services)?.subscriber()?,
            executed: open_cmd_vel_executed(&node, services)?.subscriber()?,
            _node: node,
            origin_ns: mmae_ipc::monotonic_now_ns(),
            last_truth_ns: None,
            collisions_seen: 0,
            odom_distance_m: 0.0,
            last_odom: None,
            in_contact: false,
        })
    }

    fn t_s(&self, stamp_ns: u64) -> f64 {
        stamp_ns.saturating_sub(self.origin_ns) as f64 * 1e-9
    }

    fn next(&mut self, wait: Duration) -> Seen {
        let deadline = Instant::now() + wait;
        loop {
            let seen = self.poll();
            if seen != Seen::Nothing || Instant::now() >= deadline {
                return seen;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn poll(&mut self) -> Seen {
        if let Ok(Some(_)) = self.scans.receive() {
            return Seen::Scan;
        }
        if let Ok(Some(c)) = self.executed.receive()
            && (c.linear_mps != 0.0 || c.angular_rps != 0.0)
        {
            return Seen::Moving { t_s: self.t_s(c.stamp_ns) };
        }
        if let Ok(Some(truth)) = self.truth.receive() {
            let truth = *truth;
            self.last_truth_ns = Some(truth.stamp_ns);
            let t_s = self.t_s(truth.stamp_ns);
            // The bridge counts contacts from its start, which the demo sees (a restarted
            // bridge counts from 0 again).
            let before = std::mem::replace(&mut self.collisions_seen, truth.collisions);
            if truth.collisions > before {
                return Seen::Collision { t_s, distance_m: truth.distance_m };
            }
            return Seen::State {
                t_s,
                pose: (truth.x_m, truth.y_m, truth.theta_rad.to_degrees()),
                velocity: (f64::from(truth.linear_mps), f64::from(truth.angular_rps)),
                distance_m: truth.distance_m,
            };
        }
        if let Ok(Some(odom)) = self.odom.receive() {
            let odom = *odom;
            let t_s = self.t_s(odom.stamp_ns);
            if let Some((x, y)) = self.last_odom.filter(|_| odom.flags & odom_flags::POSE_RESET == 0) {
                self.odom_distance_m += (odom.x_m - x).hypot(odom.y_m - y);
            }
            self.last_odom = Some((odom.x_m, odom.y_m));
            let contact_bits =
                odom_flags::STALL_LEFT | odom_flags::STALL_RIGHT | odom_flags::BUMPER_FRONT | odom_flags::BUMPER_REAR;
            let contact = odom.flags & contact_bits != 0;
            let new_contact = contact && !self.in_contact;
            self.in_contact = contact;
            let truth_fresh = self.last_truth_ns.is_some_and(|t| odom.stamp_ns.saturating_sub(t) < TRUTH_FRESH_NS);
            if new_contact && !truth_fresh {
                return Seen::Collision { t_s, distance_m: self.odom_distance_m };
            }
            if !truth_fresh {
                return Seen::State {
                    t_s,
                    pose: (odom.x_m, odom.y_m, odom.theta_rad.to_degrees()),
                    velocity: (f64::from(odom.linear_mps), f64::from(odom.angular_rps)),
                    distance_m: self.odom_distance_m,
                };
            }
        }
        Seen::Nothing
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_emulators_reports_read_as_what_they_say() {
        assert_eq!(from_report(&json!({"type": "event", "event": "scan"})), Seen::Scan);
        let still = json!({"type": "event", "event": "commanded", "t_s": 1.0, "linear_mps": 0.0, "angular_rps": 0.0});
        assert_eq!(from_report(&still), Seen::Nothing);
        let go = json!({"type": "event", "event": "commanded", "t_s": 1.5, "linear_mps": 0.2, "angular_rps": 0.0});
        assert_eq!(from_report(&go), Seen::Moving { t_s: 1.5 });
        let hit = json!({"type": "event", "event": "collision", "t_s": 9.0, "distance_m": 3.5});
        assert_eq!(from_report(&hit), Seen::Collision { t_s: 9.0, distance_m: 3.5 });
        let status =
            json!({"type": "status", "t_s": 2.0, "pose": [1.0, 2.0, 90.0], "velocity": [0.3, 0.1], "distance_m": 0.5});
        assert_eq!(
            from_report(&status),
            Seen::State { t_s: 2.0, pose: (1.0, 2.0, 90.0), velocity: (0.3, 0.1), distance_m: 0.5 }
        );
    }
}
