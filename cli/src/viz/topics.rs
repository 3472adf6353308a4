//! The topics mmae shows in Foxglove, as channels of one Foxglove context: what `mmae view`
//! serves live and what every MCAP log of a run holds. A context has one set; its sinks (the
//! WebSocket server's clients, an MCAP writer) get whatever is logged on them.

use std::sync::Arc;

use foxglove::messages::{FrameTransform, Grid, LaserScan, Log, PoseInFrame, PosesInFrame, SceneUpdate};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, SinkId};
use serde_json::Value;

use super::json;

/// The laser scans (`foxglove.LaserScan`, frame `laser`).
pub const SCAN: &str = "/scan";
/// Every transform (`foxglove.FrameTransform`): `map`→`odom`, `odom`→`base_link`,
/// `base_link`→`laser`.
pub const TF: &str = "/tf";
/// The odometry's pose of the base in `odom` (`foxglove.PoseInFrame`).
pub const ODOM_POSE: &str = "/odom/pose";
/// The path the odometry drove (`foxglove.PosesInFrame`).
pub const ODOM_PATH: &str = "/odom/path";
/// The odometry's numbers, for plots (`mmae.Odometry`, JSON).
pub const ODOM: &str = "/odom";
/// The emulator's true pose in `map` (`foxglove.PoseInFrame`).
pub const TRUTH_POSE: &str = "/ground_truth/pose";
/// The path the robot truly drove (`foxglove.PosesInFrame`).
pub const TRUTH_PATH: &str = "/ground_truth/path";
/// The emulator's ground truth, for plots (`mmae.GroundTruth`, JSON).
pub const TRUTH: &str = "/ground_truth";
/// The world's occupancy grid (`foxglove.Grid`, frame `map`).
pub const MAP: &str = "/map";
/// The robot's footprint (`foxglove.SceneUpdate`, frame `base_link`).
pub const FOOTPRINT: &str = "/footprint";
/// The commands the controller (or teleop) sent (`mmae.VelocityCommand`, JSON).
pub const CMD_VEL: &str = "/cmd_vel";
/// The commands the motor bridge executed (`mmae.VelocityCommand`, JSON).
pub const CMD_VEL_EXECUTED: &str = "/cmd_vel_executed";
/// The nodes' health reports (`mmae.NodeStatus`, JSON).
pub const STATUS: &str = "/status";
/// What happened, as log lines (`foxglove.Log`): services coming and going, nodes changing state.
pub const LOG: &str = "/log";
/// The iceoryx2 services the viewer sees (`mmae.Services`, JSON).
pub const SERVICES: &str = "/services";

/// The channels, typed where Foxglove has a standard message and JSON for mmae's own.
pub struct Topics {
    /// [`SCAN`].
    pub scan: Channel<LaserScan>,
    /// [`TF`].
    pub tf: Channel<FrameTransform>,
    /// [`ODOM_POSE`].
    pub odom_pose: Channel<PoseInFrame>,
    /// [`ODOM_PATH`].
    pub odom_path: Channel<PosesInFrame>,
    /// [`TRUTH_POSE`].
    pub truth_pose: Channel<PoseInFrame>,
    /// [`TRUTH_PATH`].
    pub truth_path: Channel<PosesInFrame>,
    /// [`MAP`].
    pub map: Channel<Grid>,
    /// [`FOOTPRINT`].
    pub footprint: Channel<SceneUpdate>,
    /// [`LOG`].
    pub log: Channel<Log>,
    /// [`CMD_VEL`].
    pub cmd_vel: Arc<RawChannel>,
    /// [`CMD_VEL_EXECUTED`].
    pub cmd_vel_executed: Arc<RawChannel>,
    /// [`ODOM`].
    pub odom: Arc<RawChannel>,
    /// [`STATUS`].
    pub status: Arc<RawChannel>,
    /// [`TRUTH`].
    pub truth: Arc<RawChannel>,
    /// [`SERVICES`].
    pub services: Arc<RawChannel>,
}

impl Topics {
    /// Every channel, in `context`.
    pub fn new(context: &Arc<Context>) -> Result<Self, foxglove::FoxgloveError> {
        let typed = |topic: &str| context.channel_builder(topic);
        let raw = |topic: &str, schema: &'static str| {
            context.channel_builder(topic).message_encoding("json").schema(json::schema(schema)).build_raw()
        };
        Ok(Self {
            scan: typed(SCAN).build(),
            tf: typed(TF).build(),
            odom_pose: typed(ODOM_POSE).build(),
            odom_path: typed(ODOM_PATH).build(),
            truth_pose: typed(TRUTH_POSE).build(),
            truth_path: typed(TRUTH_PATH).build(),
            map: typed(MAP).build(),
            footprint: typed(FOOTPRINT).build(),
            log: typed(LOG).build(),
            cmd_vel: raw(CMD_VEL, json::VELOCITY_COMMAND)?,
            cmd_vel_executed: raw(CMD_VEL_EXECUTED, json::VELOCITY_COMMAND)?,
            odom: raw(ODOM, json::ODOMETRY)?,
            status: raw(STATUS, json::NODE_STATUS)?,
            truth: raw(TRUTH, json::GROUND_TRUTH)?,
            services: raw(SERVICES, json::SERVICES)?,
        })
    }
}

/// Logs a JSON message on a raw channel at `unix_ns`.
pub fn log_json(channel: &RawChannel, message: &Value, unix_ns: u64) {
    log_json_to(channel, message, unix_ns, None);
}

/// Logs a JSON message to one sink only (`None`: all).
pub fn log_json_to(channel: &RawChannel, message: &Value, unix_ns: u64, sink: Option<SinkId>) {
    // Serialising a Value cannot fail (its keys are strings).
    let bytes = serde_json::to_vec(message).unwrap_or_default();
    channel.log_with_meta_to_sink(&bytes, PartialMetadata::with_log_time(unix_ns), sink);
}

/// A log line on [`LOG`].
pub fn log_line(topics: &Topics, level: foxglove::messages::log::Level, message: String, unix_ns: u64) {
    topics.log.log_with_time(
        &Log {
            timestamp: Some(super::scene::timestamp(unix_ns)),
            level: level as i32,
            message,
            name: "mmae view".into(),
            file: String::new(),
            line: 0,
        },
        unix_ns,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// Every topic of [`Topics`] with the JSON schema of its messages, if it has one.
    const ALL: &[(&str, Option<&str>)] = &[
        (SCAN, None),
        (TF, None),
        (ODOM_POSE, None),
        (ODOM_PATH, None),
        (ODOM, Some(json::ODOMETRY)),
        (TRUTH_POSE, None),
        (TRUTH_PATH, None),
        (TRUTH, Some(json::GROUND_TRUTH)),
        (MAP, None),
        (FOOTPRINT, None),
        (CMD_VEL, Some(json::VELOCITY_COMMAND)),
        (CMD_VEL_EXECUTED, Some(json::VELOCITY_COMMAND)),
        (STATUS, Some(json::NODE_STATUS)),
        (LOG, None),
        (SERVICES, Some(json::SERVICES)),
    ];

    fn message_paths(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::Object(map) => {
                for (key, value) in map {
                    match (key.as_str(), value) {
                        ("value" | "topicPath" | "topicToRender", Value::String(path)) => out.push(path.clone()),
                        _ => message_paths(value, out),
                    }
                }
            }
            Value::Array(items) => items.iter().for_each(|i| message_paths(i, out)),
            _ => {}
        }
    }

    #[test]
    fn the_layout_in_the_repository_shows_topics_and_fields_that_exist() {
        let layout: Value = serde_json::from_str(include_str!("../../../foxglove/mmae-stack.json")).unwrap();
        let configs = layout["configById"].as_object().unwrap();
        let mut panels = Vec::new();
        let mut stack = vec![&layout["layout"]];
        while let Some(node) = stack.pop() {
            match node {
                Value::String(id) => panels.push(id.as_str()),
                _ => stack.extend([&node["first"], &node["second"]]),
            }
        }
        assert_eq!(panels.len(), configs.len(), "every panel is placed once");
        for id in &panels {
            assert!(configs.contains_key(*id), "{id} has no configuration");
        }
        for topic in configs["3D!stack"]["topics"].as_object().unwrap().keys() {
            assert!(ALL.iter().any(|(t, _)| t == topic), "the 3D panel shows {topic}, which is not a topic");
        }
        let mut paths = Vec::new();
        message_paths(&layout["configById"], &mut paths);
        assert!(paths.len() >= 10, "{paths:?}");
        for path in paths {
            // "/topic{filter}.field" or "/topic.field" or "/topic".
            let topic_end = path.find(['{', '.']).unwrap_or(path.len());
            let (topic, rest) = path.split_at(topic_end);
            let Some((_, schema)) = ALL.iter().find(|(t, _)| *t == topic) else { panic!("{path}: no topic {topic}") };
            let field = rest.rsplit('.').next().filter(|_| rest.contains('.'));
            if let (Some(field), Some(schema)) = (field, schema) {
                let schema: Value = serde_json::from_slice(&json::schema(schema).data).unwrap();
                assert!(schema["properties"].get(field).is_some(), "{path}: {topic} has no field {field}");
            }
            if let Some(filter) = rest.strip_prefix('{').and_then(|r| r.split('}').next()) {
                let node = filter.split("==").nth(1).unwrap().trim_matches('"');
                assert!(
                    [
                        mmae_ipc::node_names::CONTROLLER,
                        mmae_ipc::node_names::LASER_DRIVER,
                        mmae_ipc::node_names::MOTOR_BRIDGE
                    ]
                    .contains(&node),
                    "{path}: no node {node}"
                );
            }
        }
    }
}
