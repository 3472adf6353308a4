//! The laser scans and velocity commands `mmae mcap import` reads, by schema: Foxglove's
//! LaserScan (protobuf or JSON), ROS 2's and ROS 1's `sensor_msgs/LaserScan`, ROS 2's and ROS 1's
//! `geometry_msgs/Twist` and `TwistStamped`, and mmae's own `mmae.VelocityCommand`.
//!
//! ROS 2 messages are CDR (XCDR1, as rosbag2 writes them): a 4-byte encapsulation header (`00 01`
//! little-endian, `00 00` big-endian, then two option bytes), then the fields, each aligned to
//! its size counted from the end of the header; strings and sequences are a u32 length first
//! (a string's counts its NUL). ROS 1 messages are the fields little-endian without padding,
//! strings and arrays with a u32 length first.

use foxglove::Decode;

/// A laser sweep as its source describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct ForeignScan {
    /// Angle of the first beam, radians, counter-clockwise from the laser's x axis.
    pub angle_min_rad: f64,
    /// Angle between beams, radians (negative for a clockwise sweep).
    pub angle_increment_rad: f64,
    /// Shortest valid range, metres (0 if the source does not say).
    pub range_min_m: f64,
    /// Longest valid range, metres (infinite if the source does not say).
    pub range_max_m: f64,
    /// The ranges, first beam first.
    pub ranges_m: Vec<f32>,
}

/// A velocity command as its source gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForeignTwist {
    /// Forward velocity, m/s (`linear.x`).
    pub linear_mps: f64,
    /// Rotational velocity, rad/s (`angular.z`).
    pub angular_rps: f64,
    /// The data set time of the frame, when the message is an mmae export's.
    pub stamp_s: Option<f64>,
}

/// How a channel's scans are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanFormat {
    /// `foxglove.LaserScan`, protobuf.
    FoxgloveProtobuf,
    /// `foxglove.LaserScan`, JSON.
    FoxgloveJson,
    /// `sensor_msgs/msg/LaserScan`, CDR.
    Ros2,
    /// `sensor_msgs/LaserScan`, ROS 1.
    Ros1,
}

/// How a channel's velocity commands are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwistFormat {
    /// `mmae.VelocityCommand`, JSON.
    Mmae,
    /// `geometry_msgs/msg/Twist`, CDR.
    Ros2Twist,
    /// `geometry_msgs/msg/TwistStamped`, CDR.
    Ros2TwistStamped,
    /// `geometry_msgs/Twist`, ROS 1.
    Ros1Twist,
    /// `geometry_msgs/TwistStamped`, ROS 1.
    Ros1TwistStamped,
}

/// The scan format of a channel, from its schema name and message encoding.
pub fn scan_format(schema: &str, message_encoding: &str) -> Option<ScanFormat> {
    match (schema, message_encoding) {
        ("foxglove.LaserScan", "protobuf") => Some(ScanFormat::FoxgloveProtobuf),
        ("foxglove.LaserScan", "json") => Some(ScanFormat::FoxgloveJson),
        ("sensor_msgs/msg/LaserScan", "cdr") => Some(ScanFormat::Ros2),
        ("sensor_msgs/LaserScan", "ros1") => Some(ScanFormat::Ros1),
        _ => None,
    }
}

/// The velocity format of a channel, from its schema name and message encoding.
pub fn twist_format(schema: &str, message_encoding: &str) -> Option<TwistFormat> {
    match (schema, message_encoding) {
        ("mmae.VelocityCommand", "json") => Some(TwistFormat::Mmae),
        ("geometry_msgs/msg/Twist", "cdr") => Some(TwistFormat::Ros2Twist),
        ("geometry_msgs/msg/TwistStamped", "cdr") => Some(TwistFormat::Ros2TwistStamped),
        ("geometry_msgs/Twist", "ros1") => Some(TwistFormat::Ros1Twist),
        ("geometry_msgs/TwistStamped", "ros1") => Some(TwistFormat::Ros1TwistStamped),
        _ => None,
    }
}

/// The schemas and encodings read, for messages.
pub const SUPPORTED: &str = "scans: foxglove.LaserScan (protobuf, json), sensor_msgs/msg/LaserScan (cdr), \
    sensor_msgs/LaserScan (ros1); velocities: mmae.VelocityCommand (json), geometry_msgs/msg/Twist and \
    TwistStamped (cdr), geometry_msgs/Twist and TwistStamped (ros1)";

/// Decodes a scan.
pub fn decode_scan(format: ScanFormat, data: &[u8]) -> Result<ForeignScan, String> {
    match format {
        ScanFormat::FoxgloveProtobuf => {
            let m = foxglove::messages::LaserScan::decode(data).map_err(|e| format!("protobuf: {e}"))?;
            Ok(foxglove_scan(m.start_angle, m.end_angle, m.pose.and_then(|p| p.orientation), &m.ranges))
        }
        ScanFormat::FoxgloveJson => {
            let v: serde_json::Value = serde_json::from_slice(data).map_err(|e| format!("json: {e}"))?;
            let number = |key: &str| v[key].as_f64().ok_or_else(|| format!("json: no number {key}"));
            let (start, end) = (number("start_angle")?, number("end_angle")?);
            let ranges: Vec<f64> = v["ranges"]
                .as_array()
                .ok_or("json: no array ranges")?
                .iter()
                .map(|r| r.as_f64().unwrap_or(f64::NAN))
                .collect();
            let o = &v["pose"]["orientation"];
            let orientation = o.is_object().then(|| foxglove::messages::Quaternion {
                x: o["x"].as_f64().unwrap_or(0.0),
                y: o["y"].as_f64().unwrap_or(0.0),
                z: o["z"].as_f64().unwrap_or(0.0),
                w: o["w"].as_f64().unwrap_or(1.0),
            });
            Ok(foxglove_scan(start, end, orientation, &ranges))
        }
        ScanFormat::Ros2 => {
            let mut r = Reader::cdr(data)?;
            r.ros2_header()?;
            ros_scan(&mut r)
        }
        ScanFormat::Ros1 => {
            let mut r = Reader::ros1(data);
            r.ros1_header()?;
            ros_scan(&mut r)
        }
    }
}

/// Decodes a velocity command.
pub fn decode_twist(format: TwistFormat, data: &[u8]) -> Result<ForeignTwist, String> {
    let twist = |r: &mut Reader| -> Result<ForeignTwist, String> {
        let linear_mps = r.f64()?;
        let (_, _, _, _) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?);
        let angular_rps = r.f64()?;
        Ok(ForeignTwist { linear_mps, angular_rps, stamp_s: None })
    };
    match format {
        TwistFormat::Mmae => {
            let v: serde_json::Value = serde_json::from_slice(data).map_err(|e| format!("json: {e}"))?;
            let number = |key: &str| v[key].as_f64().ok_or_else(|| format!("json: no number {key}"));
            Ok(ForeignTwist {
                linear_mps: number("linear_mps")?,
                angular_rps: number("angular_rps")?,
                stamp_s: v["stamp_s"].as_f64(),
            })
        }
        TwistFormat::Ros2Twist => twist(&mut Reader::cdr(data)?),
        TwistFormat::Ros2TwistStamped => {
            let mut r = Reader::cdr(data)?;
            r.ros2_header()?;
            twist(&mut r)
        }
        TwistFormat::Ros1Twist => twist(&mut Reader::ros1(data)),
        TwistFormat::Ros1TwistStamped => {
            let mut r = Reader::ros1(data);
            r.ros1_header()?;
            twist(&mut r)
        }
    }
}

/// A Foxglove scan's geometry: beams evenly from start to end angle, turned by the scan's pose.
fn foxglove_scan(
    start: f64,
    end: f64,
    orientation: Option<foxglove::messages::Quaternion>,
    ranges: &[f64],
) -> ForeignScan {
    let yaw = orientation.map_or(0.0, |q| (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z)));
    let increment = if ranges.len() > 1 { (end - start) / (ranges.len() - 1) as f64 } else { 0.0 };
    ForeignScan {
        angle_min_rad: start + yaw,
        angle_increment_rad: increment,
        range_min_m: 0.0,
        range_max_m: f64::INFINITY,
        ranges_m: ranges.iter().map(|&r| r as f32).collect(),
    }
}

/// The body of a ROS LaserScan after its header.
fn ros_scan(r: &mut Reader) -> Result<ForeignScan, String> {
    let angle_min = r.f32()?;
    let _angle_max = r.f32()?;
    let increment = r.f32()?;
    let _time_increment = r.f32()?;
    let _scan_time = r.f32()?;
    let range_min = r.f32()?;
    let range_max = r.f32()?;
    let ranges = r.f32_sequence()?;
    Ok(ForeignScan {
        angle_min_rad: f64::from(angle_min),
        angle_increment_rad: f64::from(increment),
        range_min_m: f64::from(range_min),
        range_max_m: if range_max > 0.0 { f64::from(range_max) } else { f64::INFINITY },
        ranges_m: ranges,
    })
}

/// Reads CDR or ROS 1 fields in order.
struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    little_endian: bool,
    /// CDR aligns fields; ROS 1 does not.
    aligned: bool,
}

impl<'a> Reader<'a> {
    fn cdr(data: &'a [u8]) -> Result<Self, String> {
        let little_endian = match data {
            [0x00, 0x01, _, _, ..] => true,
            [0x00, 0x00, _, _, ..] => false,
            [a, b, _, _, ..] => return Err(format!("cdr: unsupported encapsulation {a:02x} {b:02x}")),
            _ => return Err(format!("cdr: {} bytes, shorter than the encapsulation header", data.len())),
        };
        Ok(Self { data: &data[4..], pos: 0, little_endian, aligned: true })
    }

    fn ros1(data: &'a [u8]) -> Self {
        Self { data, pos: 0, little_endian: true, aligned: false }
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        if self.aligned {
            self.pos = self.pos.div_ceil(N) * N;
        }
        let bytes = self
            .data
            .get(self.pos..self.pos + N)
            .ok_or_else(|| format!("message ends at byte {} inside a {N}-byte field", self.data.len()))?;
        self.pos += N;
        let mut out = [0; N];
        out.copy_from_slice(bytes);
        if !self.little_endian {
            out.reverse();
        }
        Ok(out)
    }

    fn u32(&mut self) -> Result<u32, String> {
        self.take::<4>().map(u32::from_le_bytes)
    }

    fn f32(&mut self) -> Result<f32, String> {
        self.take::<4>().map(f32::from_le_bytes)
    }

    fn f64(&mut self) -> Result<f64, String> {
        self.take::<8>().map(f64::from_le_bytes)
    }

    fn skip_bytes(&mut self, n: usize) -> Result<(), String> {
        if self.pos + n > self.data.len() {
            return Err(format!("a {n}-byte field at byte {} runs past the end ({} bytes)", self.pos, self.data.len()));
        }
        self.pos += n;
        Ok(())
    }

    fn f32_sequence(&mut self) -> Result<Vec<f32>, String> {
        let n = self.u32()? as usize;
        let left = self.data.len().saturating_sub(self.pos);
        if n.saturating_mul(4) > left {
            return Err(format!(
                "a sequence of {n} floats at byte {} needs {} bytes, {left} are left",
                self.pos,
                n.saturating_mul(4)
            ));
        }
        (0..n).map(|_| self.f32()).collect()
    }

    /// `std_msgs/msg/Header`: stamp (i32 sec, u32 nanosec), frame_id.
    fn ros2_header(&mut self) -> Result<(), String> {
        let (_sec, _nanosec) = (self.u32()?, self.u32()?);
        let len = self.u32()? as usize;
        self.skip_bytes(len)
    }

    /// `std_msgs/Header`: seq, stamp (u32 sec, u32 nsec), frame_id.
    fn ros1_header(&mut self) -> Result<(), String> {
        let (_seq, _sec, _nsec) = (self.u32()?, self.u32()?, self.u32()?);
        let len = self.u32()? as usize;
        self.skip_bytes(len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn le32(v: f32) -> [u8; 4] {
        v.to_le_bytes()
    }

    /// A ROS 2 LaserScan of three beams, little-endian CDR, with a 5-byte frame id so the floats
    /// after it need padding.
    fn ros2_scan() -> Vec<u8> {
        let mut b = vec![0x00, 0x01, 0x00, 0x00]; // encapsulation: CDR little-endian, no options
        b.extend(7i32.to_le_bytes()); // header.stamp.sec
        b.extend(500u32.to_le_bytes()); // header.stamp.nanosec
        b.extend(5u32.to_le_bytes()); // frame_id length, NUL included
        b.extend(b"base\0"); // frame_id; the body is now at offset 17
        b.extend([0, 0, 0]); // padding to 20 for the floats
        for v in [-1.0f32, 1.0, 1.0, 0.0, 0.1, 0.05, 30.0] {
            b.extend(le32(v)); // angle_min, angle_max, angle_increment, time_increment, scan_time, range_min, range_max
        }
        b.extend(3u32.to_le_bytes()); // ranges: 3
        for v in [1.5f32, f32::INFINITY, 0.01] {
            b.extend(le32(v));
        }
        b.extend(0u32.to_le_bytes()); // intensities: none
        b
    }

    #[test]
    fn ros2_scans_decode_with_alignment_after_the_frame_id() {
        let scan = decode_scan(ScanFormat::Ros2, &ros2_scan()).unwrap();
        assert_eq!(scan.angle_min_rad, -1.0);
        assert_eq!(scan.angle_increment_rad, 1.0);
        assert_eq!((scan.range_min_m, scan.range_max_m), (f64::from(0.05f32), 30.0));
        assert_eq!(scan.ranges_m[0], 1.5);
        assert!(scan.ranges_m[1].is_infinite());
        let mut cut = ros2_scan();
        cut.truncate(cut.len() - 9);
        assert!(decode_scan(ScanFormat::Ros2, &cut).unwrap_err().contains("3 floats at byte"));
        cut.truncate(30);
        assert!(decode_scan(ScanFormat::Ros2, &cut).unwrap_err().contains("ends at byte 26"));
        assert!(decode_scan(ScanFormat::Ros2, &[0x00, 0x07, 0, 0]).unwrap_err().contains("encapsulation 00 07"));
    }

    #[test]
    fn big_endian_cdr_twists_decode() {
        let mut b = vec![0x00, 0x00, 0x00, 0x00]; // encapsulation: CDR big-endian
        for v in [0.4f64, 0.0, 0.0, 0.0, 0.0, -0.25] {
            b.extend(v.to_be_bytes()); // linear x y z, angular x y z
        }
        let t = decode_twist(TwistFormat::Ros2Twist, &b).unwrap();
        assert_eq!((t.linear_mps, t.angular_rps, t.stamp_s), (0.4, -0.25, None));
    }

    #[test]
    fn ros2_twist_stamped_skips_the_header_and_aligns_the_doubles() {
        let mut b = vec![0x00, 0x01, 0x00, 0x00];
        b.extend(1i32.to_le_bytes()); // stamp.sec
        b.extend(2u32.to_le_bytes()); // stamp.nanosec
        b.extend(1u32.to_le_bytes()); // frame_id length: just the NUL
        b.push(0); // frame_id; offset 13
        b.extend([0, 0, 0]); // padding to 16 for the doubles
        for v in [0.2f64, 0.0, 0.0, 0.0, 0.0, 0.3] {
            b.extend(v.to_le_bytes());
        }
        let t = decode_twist(TwistFormat::Ros2TwistStamped, &b).unwrap();
        assert_eq!((t.linear_mps, t.angular_rps), (0.2, 0.3));
    }

    #[test]
    fn ros1_scans_and_twists_decode_without_padding() {
        let mut b = Vec::new();
        b.extend(9u32.to_le_bytes()); // header.seq
        b.extend(1u32.to_le_bytes()); // header.stamp.sec
        b.extend(0u32.to_le_bytes()); // header.stamp.nsec
        b.extend(5u32.to_le_bytes()); // frame_id length (no NUL in ROS 1)
        b.extend(b"laser"); // frame_id; floats follow at once
        for v in [-1.5f32, 1.5, 0.5, 0.0, 0.1, 0.0, 8.0] {
            b.extend(le32(v));
        }
        b.extend(2u32.to_le_bytes());
        b.extend(le32(2.0));
        b.extend(le32(3.0));
        let scan = decode_scan(ScanFormat::Ros1, &b).unwrap();
        assert_eq!((scan.angle_min_rad, scan.angle_increment_rad, scan.range_max_m), (-1.5, 0.5, 8.0));
        assert_eq!(scan.ranges_m, vec![2.0, 3.0]);

        let mut t = Vec::new();
        for v in [0.1f64, 0.0, 0.0, 0.0, 0.0, 0.7] {
            t.extend(v.to_le_bytes());
        }
        assert_eq!(decode_twist(TwistFormat::Ros1Twist, &t).unwrap().angular_rps, 0.7);
        assert!(decode_twist(TwistFormat::Ros1Twist, &t[..40]).is_err());
    }

    #[test]
    fn foxglove_scans_decode_from_protobuf_and_json_with_the_pose_turning_the_sweep() {
        use foxglove::Encode;
        let msg = foxglove::messages::LaserScan {
            start_angle: -0.5,
            end_angle: 0.5,
            ranges: vec![1.0, 2.0, 3.0],
            pose: Some(crate::viz::scene::pose(&crate::viz::scene::Pose2::new(0.0, 0.0, 0.25), 0.0)),
            ..Default::default()
        };
        let mut bytes = Vec::new();
        msg.encode(&mut bytes).unwrap();
        let scan = decode_scan(ScanFormat::FoxgloveProtobuf, &bytes).unwrap();
        assert!((scan.angle_min_rad - -0.25).abs() < 1e-12);
        assert_eq!(scan.angle_increment_rad, 0.5);
        assert_eq!(scan.ranges_m, vec![1.0, 2.0, 3.0]);
        let json = br#"{"start_angle": 0.0, "end_angle": 1.0, "ranges": [4.0, null]}"#;
        let scan = decode_scan(ScanFormat::FoxgloveJson, json).unwrap();
        assert_eq!(scan.angle_increment_rad, 1.0);
        assert!(scan.ranges_m[1].is_nan());
        assert!(decode_scan(ScanFormat::FoxgloveJson, b"{}").unwrap_err().contains("start_angle"));
    }

    #[test]
    fn formats_are_found_by_schema_and_encoding() {
        assert_eq!(scan_format("sensor_msgs/msg/LaserScan", "cdr"), Some(ScanFormat::Ros2));
        assert_eq!(scan_format("sensor_msgs/msg/LaserScan", "ros1"), None);
        assert_eq!(twist_format("mmae.VelocityCommand", "json"), Some(TwistFormat::Mmae));
        assert_eq!(twist_format("geometry_msgs/TwistStamped", "ros1"), Some(TwistFormat::Ros1TwistStamped));
        assert_eq!(twist_format("nav_msgs/msg/Odometry", "cdr"), None);
    }
}
