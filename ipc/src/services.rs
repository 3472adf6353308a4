//! Service names and QoS, in one place.
//!
//! Every topic is two iceoryx2 services with related names: a publish-subscribe service that
//! carries the messages (`mmae/scan`) and an event service beside it (`mmae/scan/event`) whose
//! listener wakes a WaitSet when a message was sent; iceoryx2's publish-subscribe has no
//! notification of its own.

use core::fmt;

use iceoryx2::prelude::ServiceName;
use iceoryx2::service::service_name::ServiceNameError;

/// Publish-subscribe service of [`LaserScan`](crate::LaserScan): laser driver to controller.
pub const SCAN: &str = "mmae/scan";
/// Event service paired with [`SCAN`].
pub const SCAN_EVENT: &str = "mmae/scan/event";
/// Publish-subscribe service of [`VelocityCommand`](crate::VelocityCommand): controller (or
/// teleop) to motor bridge.
pub const CMD_VEL: &str = "mmae/cmd_vel";
/// Event service paired with [`CMD_VEL`].
pub const CMD_VEL_EVENT: &str = "mmae/cmd_vel/event";
/// Publish-subscribe service of [`VelocityCommand`](crate::VelocityCommand) too: what the motor
/// bridge actually sent to the robot each cycle, after its limits and watchdog (a stop when
/// commands went stale). Recorders of demonstrations subscribe here. Same QoS as [`CMD_VEL`].
pub const CMD_VEL_EXECUTED: &str = "mmae/cmd_vel_executed";
/// Event service paired with [`CMD_VEL_EXECUTED`].
pub const CMD_VEL_EXECUTED_EVENT: &str = "mmae/cmd_vel_executed/event";
/// Publish-subscribe service of [`Odometry`](crate::Odometry): motor bridge to anyone.
pub const ODOM: &str = "mmae/odom";
/// Event service paired with [`ODOM`].
pub const ODOM_EVENT: &str = "mmae/odom/event";
/// Publish-subscribe service of [`NodeStatus`](crate::NodeStatus): every daemon to monitors.
/// One service for all nodes; [`NodeStatus::node`](crate::NodeStatus::node) says who reports.
pub const STATUS: &str = "mmae/status";
/// Event service paired with [`STATUS`].
pub const STATUS_EVENT: &str = "mmae/status/event";
/// Publish-subscribe service of [`GroundTruth`](crate::GroundTruth): the device emulator's true
/// pose of the simulated robot, to viewers and tests. Absent on a real robot.
pub const GROUND_TRUTH: &str = "mmae/ground_truth";
/// Event service paired with [`GROUND_TRUTH`].
pub const GROUND_TRUTH_EVENT: &str = "mmae/ground_truth/event";
/// What turns a publish-subscribe service name into its event service name.
pub const EVENT_SUFFIX: &str = "/event";

/// Quality of service of one publish-subscribe service, and through it of its event service.
///
/// iceoryx2 stores these when the first process creates a service; every later `open_or_create`
/// must ask for the same, or it fails (a smaller existing value) or, for values iceoryx2 accepts
/// when larger, is refused by this crate's exact check. So every process and client, Rust or C,
/// uses these numbers (`MMAE_QOS_*` in `include/mmae_ipc.h`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Qos {
    /// Samples a publisher keeps for subscribers that connect later.
    pub history_size: usize,
    /// Samples a subscriber's queue holds; with safe overflow the oldest is replaced when full.
    pub subscriber_max_buffer_size: usize,
    /// Samples a subscriber may hold at once.
    pub subscriber_max_borrowed_samples: usize,
    /// Samples a publisher may have loaned at once (a port setting, not checked by iceoryx2).
    pub publisher_max_loaned_samples: usize,
    /// Publishers the service admits.
    pub max_publishers: usize,
    /// Subscribers the service admits.
    pub max_subscribers: usize,
    /// Nodes (processes, roughly) that may open the service.
    pub max_nodes: usize,
    /// A full subscriber queue drops its oldest sample instead of blocking the publisher.
    pub enable_safe_overflow: bool,
}

impl Qos {
    /// Scans: history 1 so a late subscriber (a restarted controller, a viewer) starts from the
    /// newest scan; buffer 8, about 100 ms at the LMS200's 75 Hz, so a consumer that wakes at
    /// 10 Hz still sees every scan; 2 publishers (driver, and a replay tool or a second driver
    /// instance taking over); overflow drops the oldest, a slow reader never stalls the driver.
    pub const SCAN: Qos = Qos {
        history_size: 1,
        subscriber_max_buffer_size: 8,
        subscriber_max_borrowed_samples: 2,
        publisher_max_loaned_samples: 2,
        max_publishers: 2,
        max_subscribers: 8,
        max_nodes: 16,
        enable_safe_overflow: true,
    };

    /// Velocity commands: history 0, so a restarted motor bridge never acts on an old command;
    /// buffer 4; 2 publishers (controller and teleop).
    pub const CMD_VEL: Qos = Qos {
        history_size: 0,
        subscriber_max_buffer_size: 4,
        subscriber_max_borrowed_samples: 2,
        publisher_max_loaned_samples: 2,
        max_publishers: 2,
        max_subscribers: 8,
        max_nodes: 16,
        enable_safe_overflow: true,
    };

    /// Odometry: history 1 (latest pose for late subscribers); buffer 8, nearly a second of SIPs
    /// at 10 Hz; 2 publishers (bridge, and a replay tool).
    pub const ODOM: Qos = Qos {
        history_size: 1,
        subscriber_max_buffer_size: 8,
        subscriber_max_borrowed_samples: 2,
        publisher_max_loaned_samples: 2,
        max_publishers: 2,
        max_subscribers: 8,
        max_nodes: 16,
        enable_safe_overflow: true,
    };

    /// Node status: one publisher per node, up to 8 nodes; history 1 per publisher, so a monitor
    /// that starts late gets the last report of every node; buffer 16, two reports per node.
    pub const STATUS: Qos = Qos {
        history_size: 1,
        subscriber_max_buffer_size: 16,
        subscriber_max_borrowed_samples: 2,
        publisher_max_loaned_samples: 2,
        max_publishers: 8,
        max_subscribers: 8,
        max_nodes: 16,
        enable_safe_overflow: true,
    };

    /// Ground truth: as odometry, history 1 (a viewer that starts late gets the pose and the
    /// world at once); buffer 8, 0.4 s at the emulator's 20 Hz; 2 publishers (emulator, and a
    /// replay tool).
    pub const GROUND_TRUTH: Qos = Qos::ODOM;

    /// Notifiers of the paired event service: one per publisher.
    pub const fn event_max_notifiers(&self) -> usize {
        self.max_publishers
    }

    /// Listeners of the paired event service: one per subscriber.
    pub const fn event_max_listeners(&self) -> usize {
        self.max_subscribers
    }
}

/// Names of the two services of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TopicNames {
    /// The publish-subscribe service.
    pub data: ServiceName,
    /// The event service beside it (`data` + [`EVENT_SUFFIX`]).
    pub event: ServiceName,
}

/// The service names of one robot: the constants above, optionally under a prefix, so tests and
/// multi-robot setups keep apart (`Services::new("test-1234")` gives `test-1234/mmae/scan`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Services {
    prefix: String,
    scan: TopicNames,
    cmd_vel: TopicNames,
    cmd_vel_executed: TopicNames,
    odom: TopicNames,
    status: TopicNames,
    ground_truth: TopicNames,
}

impl Services {
    /// Names under `prefix`; an empty prefix gives the plain names. A trailing `/` is ignored.
    pub fn new(prefix: &str) -> Result<Self, ServicesError> {
        let prefix = prefix.strip_suffix('/').unwrap_or(prefix);
        if let Some(reason) = prefix_problem(prefix) {
            return Err(ServicesError::InvalidPrefix { prefix: prefix.to_owned(), reason });
        }
        Ok(Self {
            prefix: prefix.to_owned(),
            scan: topic_names(prefix, SCAN)?,
            cmd_vel: topic_names(prefix, CMD_VEL)?,
            cmd_vel_executed: topic_names(prefix, CMD_VEL_EXECUTED)?,
            odom: topic_names(prefix, ODOM)?,
            status: topic_names(prefix, STATUS)?,
            ground_truth: topic_names(prefix, GROUND_TRUTH)?,
        })
    }

    /// The names a robot uses in production: no prefix.
    pub fn production() -> Self {
        // The constant names are valid service names; the unit tests check it.
        Self::new("").unwrap_or_else(|e| unreachable!("{e}"))
    }

    /// The prefix, without a trailing `/`; empty for production names.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// [`SCAN`] and [`SCAN_EVENT`] under the prefix.
    pub fn scan(&self) -> &TopicNames {
        &self.scan
    }

    /// [`CMD_VEL`] and [`CMD_VEL_EVENT`] under the prefix.
    pub fn cmd_vel(&self) -> &TopicNames {
        &self.cmd_vel
    }

    /// [`CMD_VEL_EXECUTED`] and [`CMD_VEL_EXECUTED_EVENT`] under the prefix.
    pub fn cmd_vel_executed(&self) -> &TopicNames {
        &self.cmd_vel_executed
    }

    /// [`ODOM`] and [`ODOM_EVENT`] under the prefix.
    pub fn odom(&self) -> &TopicNames {
        &self.odom
    }

    /// [`STATUS`] and [`STATUS_EVENT`] under the prefix.
    pub fn status(&self) -> &TopicNames {
        &self.status
    }

    /// [`GROUND_TRUTH`] and [`GROUND_TRUTH_EVENT`] under the prefix.
    pub fn ground_truth(&self) -> &TopicNames {
        &self.ground_truth
    }
}

impl Default for Services {
    fn default() -> Self {
        Self::production()
    }
}

impl fmt::Display for Services {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.prefix.is_empty() { f.write_str("(no prefix)") } else { write!(f, "prefix {:?}", self.prefix) }
    }
}

/// Why [`Services::new`] refused a prefix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ServicesError {
    /// The prefix contains something a service name must not.
    #[error("service name prefix {prefix:?} is unusable: {reason}")]
    InvalidPrefix {
        /// The prefix given, without a trailing `/`.
        prefix: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A name under the prefix is not a valid iceoryx2 service name (too long, most likely).
    #[error("service name {name:?} is not a valid iceoryx2 service name (at most {max} bytes): {source}")]
    InvalidName {
        /// The full name.
        name: String,
        /// The longest name iceoryx2 accepts.
        max: usize,
        /// iceoryx2's reason.
        source: ServiceNameError,
    },
}

fn prefix_problem(prefix: &str) -> Option<&'static str> {
    if prefix.starts_with('/') {
        Some("it must not start with '/'")
    } else if prefix.contains("//") {
        Some("it must not contain an empty path segment '//'")
    } else if prefix.chars().any(|c| c.is_control() || c.is_whitespace()) {
        Some("it must not contain whitespace or control characters")
    } else if ServiceName::has_iox2_prefix(prefix) {
        Some("the 'iox2://' prefix is reserved by iceoryx2")
    } else {
        None
    }
}

fn topic_names(prefix: &str, base: &str) -> Result<TopicNames, ServicesError> {
    let data = if prefix.is_empty() { base.to_owned() } else { format!("{prefix}/{base}") };
    let event = format!("{data}{EVENT_SUFFIX}");
    Ok(TopicNames { data: service_name(&data)?, event: service_name(&event)? })
}

fn service_name(name: &str) -> Result<ServiceName, ServicesError> {
    ServiceName::new(name).map_err(|source| ServicesError::InvalidName {
        name: name.to_owned(),
        max: ServiceName::max_len(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn production_names_are_the_constants() {
        let s = Services::production();
        assert_eq!(s.prefix(), "");
        assert_eq!(s.scan().data.as_str(), SCAN);
        assert_eq!(s.scan().event.as_str(), SCAN_EVENT);
        assert_eq!(s.cmd_vel().data.as_str(), CMD_VEL);
        assert_eq!(s.cmd_vel().event.as_str(), CMD_VEL_EVENT);
        assert_eq!(s.cmd_vel_executed().data.as_str(), CMD_VEL_EXECUTED);
        assert_eq!(s.cmd_vel_executed().event.as_str(), CMD_VEL_EXECUTED_EVENT);
        assert_eq!(s.odom().data.as_str(), ODOM);
        assert_eq!(s.odom().event.as_str(), ODOM_EVENT);
        assert_eq!(s.status().data.as_str(), STATUS);
        assert_eq!(s.status().event.as_str(), STATUS_EVENT);
        assert_eq!(s.ground_truth().data.as_str(), GROUND_TRUTH);
        assert_eq!(s.ground_truth().event.as_str(), GROUND_TRUTH_EVENT);
        assert_eq!(Services::default(), s);
    }

    #[test]
    fn prefix_goes_in_front() {
        let s = Services::new("test-1234/").unwrap();
        assert_eq!(s.prefix(), "test-1234");
        assert_eq!(s.scan().data.as_str(), "test-1234/mmae/scan");
        assert_eq!(s.status().event.as_str(), "test-1234/mmae/status/event");
        assert_eq!(Services::new("robot2").unwrap().cmd_vel().data.as_str(), "robot2/mmae/cmd_vel");
    }

    #[test]
    fn bad_prefixes_are_errors() {
        for bad in ["/abs", "a//b", "with space", "tab\t", "iox2://x"] {
            let err = Services::new(bad).unwrap_err();
            assert!(matches!(err, ServicesError::InvalidPrefix { .. }), "{bad:?}: {err}");
        }
        let long = "x".repeat(300);
        let err = Services::new(&long).unwrap_err();
        assert!(matches!(err, ServicesError::InvalidName { .. }), "{err}");
        assert!(err.to_string().contains("at most"));
    }

    #[test]
    fn every_qos_is_creatable() {
        // iceoryx2 refuses a history larger than the buffer when overflow is not safe.
        for q in [Qos::SCAN, Qos::CMD_VEL, Qos::ODOM, Qos::STATUS, Qos::GROUND_TRUTH] {
            assert!(q.enable_safe_overflow || q.history_size <= q.subscriber_max_buffer_size);
            assert!(q.max_nodes >= 2 && q.max_publishers >= 1 && q.max_subscribers >= 1);
        }
    }
}
