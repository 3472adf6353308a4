//! mmae's own messages as JSON, with a JSON Schema each, for Foxglove's plots and tables:
//! velocity commands with their flags and confidence, odometry, node status, the emulator's
//! ground truth and the services the viewer sees.
//!
//! JSON rather than a binary encoding because the messages are small, 10 to 20 a second, any
//! tool reads them, and a reader years from now needs no schema compiler. Every field is named
//! with its unit, as in the iceoryx2 messages. Times are `{sec, nsec}` objects (Foxglove's time
//! type); NaN (no confidence, no battery reading) is `null`.

use foxglove::Schema;
use mmae_ipc::{GroundTruth, NodeStatus, Odometry, VelocityCommand, cmd_flags, odom_flags, status_flags};
use serde_json::{Map, Value, json};

use super::scene::timestamp;

/// Schema name of [`velocity_command`].
pub const VELOCITY_COMMAND: &str = "mmae.VelocityCommand";
/// Schema name of [`odometry`].
pub const ODOMETRY: &str = "mmae.Odometry";
/// Schema name of [`node_status`].
pub const NODE_STATUS: &str = "mmae.NodeStatus";
/// Schema name of [`ground_truth`].
pub const GROUND_TRUTH: &str = "mmae.GroundTruth";
/// Schema name of the viewer's list of services.
pub const SERVICES: &str = "mmae.Services";

/// The schema of one of the messages below, by name.
pub fn schema(name: &'static str) -> Schema {
    let (properties, required): (Value, &[&str]) = match name {
        VELOCITY_COMMAND => (
            with_flags(
                json!({
                    "seq": {"type": "integer"},
                    "linear_mps": {"type": "number", "description": "forward velocity, m/s"},
                    "angular_rps": {"type": "number", "description": "rotational velocity, rad/s, counter-clockwise"},
                    "confidence": {"type": ["number", "null"], "description": "generator's confidence 0..1, null if none"},
                    "mode": {"type": "string", "description": "zci, pgci, smae, teleop or external"},
                    "latency_s": {"type": ["number", "null"], "description": "from the input scan to the command, s"},
                    "stamp_s": {"type": "number", "description": "data set time of the frame, s (exports only)"},
                }),
                cmd_flags::NAMES,
            ),
            &["timestamp", "linear_mps", "angular_rps"],
        ),
        ODOMETRY => (
            with_flags(
                json!({
                    "seq": {"type": "integer"},
                    "x_m": {"type": "number"}, "y_m": {"type": "number"}, "theta_rad": {"type": "number"},
                    "linear_mps": {"type": "number"}, "angular_rps": {"type": "number"},
                    "left_wheel_mps": {"type": "number"}, "right_wheel_mps": {"type": "number"},
                    "battery_v": {"type": ["number", "null"]},
                    "bumpers": {"type": "integer", "description": "bits 0-7 front (0 leftmost), 8-15 rear"},
                }),
                odom_flags::NAMES,
            ),
            &["timestamp", "x_m", "y_m", "theta_rad"],
        ),
        NODE_STATUS => (
            with_flags(
                json!({
                    "node": {"type": "string"}, "pid": {"type": "integer"},
                    "state": {"type": "string", "description": "starting, running, degraded, stopped or fault"},
                    "uptime_s": {"type": "number"},
                    "cycles": {"type": "integer"}, "missed_deadlines": {"type": "integer"},
                    "faults": {"type": "integer"}, "reconnects": {"type": "integer"},
                    "dropped_bytes": {"type": "integer"},
                    "messages_in": {"type": "integer"}, "messages_out": {"type": "integer"},
                    "last_error": {"type": "string"},
                }),
                status_flags::NAMES,
            ),
            &["timestamp", "node", "state"],
        ),
        GROUND_TRUTH => (
            json!({
                "timestamp": time_schema(),
                "world": {"type": "string", "description": "built-in world name or map file"},
                "x_m": {"type": "number"}, "y_m": {"type": "number"}, "theta_rad": {"type": "number"},
                "linear_mps": {"type": "number"}, "angular_rps": {"type": "number"},
                "distance_m": {"type": "number"}, "collisions": {"type": "integer"},
                "in_contact": {"type": "boolean"},
            }),
            &["timestamp", "x_m", "y_m", "theta_rad"],
        ),
        SERVICES => (
            json!({
                "timestamp": time_schema(),
                "services": {"type": "array", "items": {"type": "object", "properties": {
                    "service": {"type": "string"},
                    "publishers": {"type": "integer"},
                    "messages": {"type": "integer", "description": "received since the viewer started"},
                    "rate_hz": {"type": "number", "description": "over the last second"},
                    "shown": {"type": "boolean", "description": "false for a service of a type the viewer does not know"},
                }}},
            }),
            &["timestamp", "services"],
        ),
        other => unreachable!("no JSON schema named {other}"),
    };
    let schema = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": name,
        "type": "object",
        "properties": properties,
        "required": required,
    });
    Schema::new(name, "jsonschema", serde_json::to_vec(&schema).unwrap_or_default())
}

fn time_schema() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}})
}

/// Adds `timestamp`, `flags`, `flag_names` and one boolean per flag to `properties`.
fn with_flags(mut properties: Value, names: &[(u32, &str)]) -> Value {
    let map = properties.as_object_mut().map(std::mem::take).unwrap_or_default();
    let mut out = Map::new();
    out.insert("timestamp".into(), time_schema());
    out.extend(map);
    out.insert("flags".into(), json!({"type": "integer"}));
    out.insert("flag_names".into(), json!({"type": "string", "description": "set flags as NAME|NAME, - if none"}));
    for &(_, name) in names {
        out.insert(name.to_ascii_lowercase(), json!({"type": "boolean"}));
    }
    Value::Object(out)
}

fn time(unix_ns: u64) -> Value {
    let t = timestamp(unix_ns);
    json!({"sec": t.sec(), "nsec": t.nsec()})
}

/// A number, or null for NaN and infinities (which JSON cannot hold).
fn number(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

fn flags(object: &mut Map<String, Value>, bits: u32, names: &'static [(u32, &'static str)], display: String) {
    object.insert("flags".into(), bits.into());
    object.insert("flag_names".into(), display.into());
    for &(bit, name) in names {
        object.insert(name.to_ascii_lowercase(), (bits & bit != 0).into());
    }
}

fn object(value: Value) -> Map<String, Value> {
    match value {
        Value::Object(map) => map,
        _ => Map::new(),
    }
}

/// A velocity command, commanded or executed.
pub fn velocity_command(c: &VelocityCommand, unix_ns: u64) -> Value {
    let latency = (c.input_stamp_ns != 0 && c.stamp_ns >= c.input_stamp_ns)
        .then(|| (c.stamp_ns - c.input_stamp_ns) as f64 * 1e-9);
    let mut o = object(json!({
        "timestamp": time(unix_ns),
        "seq": c.seq,
        "linear_mps": number(f64::from(c.linear_mps)),
        "angular_rps": number(f64::from(c.angular_rps)),
        "confidence": number(f64::from(c.confidence)),
        "mode": c.mode().map(|m| m.name().to_string()).unwrap_or_else(|e| e.to_string()),
        "latency_s": latency.map_or(Value::Null, number),
    }));
    flags(&mut o, c.flags, cmd_flags::NAMES, cmd_flags::display(c.flags).to_string());
    Value::Object(o)
}

/// The command of a data set frame: its velocities and its exact time in the data set.
pub fn dataset_command(linear_mps: f32, angular_rps: f32, stamp_s: f64, unix_ns: u64) -> Value {
    let mut o = object(json!({
        "timestamp": time(unix_ns),
        "linear_mps": f64::from(linear_mps),
        "angular_rps": f64::from(angular_rps),
        "stamp_s": stamp_s,
    }));
    flags(&mut o, 0, cmd_flags::NAMES, cmd_flags::display(0).to_string());
    Value::Object(o)
}

/// Odometry, for plots of the measured velocities and the base's state.
pub fn odometry(m: &Odometry, unix_ns: u64) -> Value {
    let mut o = object(json!({
        "timestamp": time(unix_ns),
        "seq": m.seq,
        "x_m": number(m.x_m), "y_m": number(m.y_m), "theta_rad": number(m.theta_rad),
        "linear_mps": number(f64::from(m.linear_mps)), "angular_rps": number(f64::from(m.angular_rps)),
        "left_wheel_mps": number(f64::from(m.left_wheel_mps)),
        "right_wheel_mps": number(f64::from(m.right_wheel_mps)),
        "battery_v": number(f64::from(m.battery_v)),
        "bumpers": m.bumpers,
    }));
    flags(&mut o, m.flags, odom_flags::NAMES, odom_flags::display(m.flags).to_string());
    Value::Object(o)
}

/// A node's health report.
pub fn node_status(s: &NodeStatus, unix_ns: u64) -> Value {
    let mut o = object(json!({
        "timestamp": time(unix_ns),
        "node": s.node_name(),
        "pid": s.pid,
        "state": s.state().map(|st| st.name().to_string()).unwrap_or_else(|e| e.to_string()),
        "uptime_s": s.stamp_ns.saturating_sub(s.started_ns) as f64 * 1e-9,
        "cycles": s.cycles, "missed_deadlines": s.missed_deadlines, "faults": s.faults,
        "reconnects": s.reconnects, "dropped_bytes": s.dropped_bytes,
        "messages_in": s.messages_in, "messages_out": s.messages_out,
        "last_error": s.last_error(),
    }));
    flags(&mut o, s.flags, status_flags::NAMES, status_flags::display(s.flags).to_string());
    Value::Object(o)
}

/// The emulator's ground truth.
pub fn ground_truth(t: &GroundTruth, unix_ns: u64) -> Value {
    json!({
        "timestamp": time(unix_ns),
        "world": t.world_spec(),
        "x_m": number(t.x_m), "y_m": number(t.y_m), "theta_rad": number(t.theta_rad),
        "linear_mps": number(f64::from(t.linear_mps)), "angular_rps": number(f64::from(t.angular_rps)),
        "distance_m": number(t.distance_m), "collisions": t.collisions,
        "in_contact": t.in_contact(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmae_ipc::{ControlMode, LifecycleState};

    fn schema_json(name: &'static str) -> Value {
        serde_json::from_slice(&schema(name).data).unwrap()
    }

    /// Every field a message carries is declared in its schema, and every required field is there.
    fn conforms(message: &Value, name: &'static str) {
        let schema = schema_json(name);
        let properties = schema["properties"].as_object().unwrap();
        for key in message.as_object().unwrap().keys() {
            assert!(properties.contains_key(key), "{name}: {key} is not in the schema");
        }
        for key in schema["required"].as_array().unwrap() {
            assert!(message.get(key.as_str().unwrap()).is_some(), "{name}: {key} is missing");
        }
    }

    #[test]
    fn commands_carry_their_flags_by_name_and_no_nan() {
        let mut c = VelocityCommand::new(2_000_000_000, 7, 0.25, -0.5, ControlMode::Smae);
        c.input_stamp_ns = 1_990_000_000;
        c.flags = cmd_flags::LOW_CONFIDENCE | cmd_flags::CLAMPED;
        let m = velocity_command(&c, 3_000_000_001);
        conforms(&m, VELOCITY_COMMAND);
        assert_eq!(m["timestamp"], json!({"sec": 3, "nsec": 1}));
        assert_eq!(m["linear_mps"], 0.25);
        assert_eq!(m["confidence"], Value::Null, "NaN confidence is null");
        assert_eq!(m["low_confidence"], true);
        assert_eq!(m["clamped"], true);
        assert_eq!(m["stop"], false);
        assert_eq!(m["flag_names"], "LOW_CONFIDENCE|CLAMPED");
        assert_eq!(m["mode"], "smae");
        assert!((m["latency_s"].as_f64().unwrap() - 0.01).abs() < 1e-12);
        assert!(!serde_json::to_string(&m).unwrap().contains("NaN"));
    }

    #[test]
    fn dataset_commands_keep_the_exact_numbers() {
        let (v, w, t) = (0.1f32, f32::from_bits(0xbe99_999a), 12.300000000000011f64);
        let m = dataset_command(v, w, t, 0);
        conforms(&m, VELOCITY_COMMAND);
        let back: Value = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
        assert_eq!((back["linear_mps"].as_f64().unwrap() as f32).to_bits(), v.to_bits());
        assert_eq!((back["angular_rps"].as_f64().unwrap() as f32).to_bits(), w.to_bits());
        assert_eq!(back["stamp_s"].as_f64().unwrap().to_bits(), t.to_bits());
    }

    #[test]
    fn odometry_status_and_truth_conform_to_their_schemas() {
        let mut o = Odometry::new(1, 2);
        o.flags = odom_flags::BUMPER_FRONT;
        let m = odometry(&o, 0);
        conforms(&m, ODOMETRY);
        assert_eq!(m["bumper_front"], true);
        assert_eq!(m["battery_v"], Value::Null);

        let mut s = NodeStatus::new("controller", 42, 1_000_000_000);
        s.stamp_ns = 3_500_000_000;
        s.set_state(LifecycleState::Degraded);
        s.flags = status_flags::INPUT_STALE;
        let m = node_status(&s, 0);
        conforms(&m, NODE_STATUS);
        assert_eq!((m["node"].as_str(), m["state"].as_str()), (Some("controller"), Some("degraded")));
        assert_eq!(m["uptime_s"], 2.5);
        assert_eq!(m["input_stale"], true);

        let mut t = GroundTruth::new(1, 1, "short");
        t.x_m = 1.5;
        let m = ground_truth(&t, 0);
        conforms(&m, GROUND_TRUTH);
        assert_eq!(m["world"], "short");
        assert_eq!(m["in_contact"], false);
    }
}
