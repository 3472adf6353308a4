//! The robot as Foxglove draws it: the coordinate frames, where the laser sits on the base, the
//! footprint, and mmae's scans, poses and maps as Foxglove's standard messages.
//!
//! Frames, as in ROS (REP 105): `map` (the world the emulator simulates, when there is one),
//! `odom` (where the motor bridge's odometry starts), `base_link` (the centre of the P3-DX's
//! footprint, x forward, y left, on the floor) and `laser` (the LMS200, x along beam 90).

use foxglove::messages::{
    Color, CubePrimitive, FrameTransform, Grid, LaserScan, PackedElementField, Pose, PoseInFrame, PosesInFrame,
    Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector2, Vector3, packed_element_field::NumericType,
};
use mmae_sim::body::Body;
use mmae_sim::grid::Grid as OccupancyGrid;

/// The map frame: the emulator's world.
pub const MAP: &str = "map";
/// The odometry frame: where the motor bridge's pose integration started.
pub const ODOM: &str = "odom";
/// The robot's base: the centre of the footprint, on the floor.
pub const BASE_LINK: &str = "base_link";
/// The laser scanner.
pub const LASER: &str = "laser";

/// Height of the P3-DX's body, metres (the box the footprint is drawn as).
pub const BODY_HEIGHT_M: f64 = 0.237;

/// A planar pose: position in metres, heading in radians counter-clockwise from x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians.
    pub theta: f64,
}

impl Pose2 {
    /// A pose.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// `self` followed by `other` (other given in self's frame).
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2::new(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y, self.theta + other.theta)
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2::new(-(c * self.x + s * self.y), s * self.x - c * self.y, -self.theta)
    }
}

impl From<mmae_sim::Pose> for Pose2 {
    fn from(p: mmae_sim::Pose) -> Self {
        Pose2::new(p.x, p.y, p.theta)
    }
}

/// Where the laser sits on `base_link`: planar offset and yaw, at the top of the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserMount(pub Pose2);

impl Default for LaserMount {
    /// Where the P3-DX carries its LMS200, as the simulator and the emulator do: ahead of the
    /// wheel axle (`base_link`) by ARIA's LaserX, facing forward.
    fn default() -> Self {
        Self(Pose2::new(Body::P3DX.laser_ahead_m, 0.0, 0.0))
    }
}

impl std::str::FromStr for LaserMount {
    type Err = String;

    /// `x,y,yaw_degrees`, metres and degrees.
    fn from_str(s: &str) -> Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|p| p.trim().parse::<f64>().map_err(|e| format!("'{p}': {e}")))
            .collect::<Result<_, _>>()?;
        match v[..] {
            [x, y, deg] if v.iter().all(|x| x.is_finite()) => Ok(Self(Pose2::new(x, y, deg.to_radians()))),
            _ => Err(format!("expected x,y,yaw_degrees, got '{s}'")),
        }
    }
}

/// Unix nanoseconds as a Foxglove timestamp (saturating in the year 2106).
pub fn timestamp(unix_ns: u64) -> Timestamp {
    let sec = u32::try_from(unix_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new_checked(sec, (unix_ns % 1_000_000_000) as u32).unwrap_or(Timestamp::MAX)
}

/// A rotation about z.
pub fn yaw(theta: f64) -> Quaternion {
    let (s, c) = (theta / 2.0).sin_cos();
    Quaternion { x: 0.0, y: 0.0, z: s, w: c }
}

/// A planar pose at height `z`.
pub fn pose(p: &Pose2, z: f64) -> Pose {
    Pose { position: Some(Vector3 { x: p.x, y: p.y, z }), orientation: Some(yaw(p.theta)) }
}

/// The transform that places `child` at `p` in `parent`.
pub fn transform(parent: &str, child: &str, p: &Pose2, z: f64, unix_ns: u64) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(unix_ns)),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: Some(Vector3 { x: p.x, y: p.y, z }),
        rotation: Some(yaw(p.theta)),
    }
}

/// Where the laser sits on the base.
pub fn laser_mount(mount: &LaserMount, unix_ns: u64) -> FrameTransform {
    transform(BASE_LINK, LASER, &mount.0, BODY_HEIGHT_M, unix_ns)
}

/// One pose in a frame.
pub fn pose_in_frame(frame: &str, p: &Pose2, unix_ns: u64) -> PoseInFrame {
    PoseInFrame { timestamp: Some(timestamp(unix_ns)), frame_id: frame.into(), pose: Some(pose(p, 0.0)) }
}

/// A sweep in the laser frame: beam `i` at `angle_min_rad + i * increment`, ranges as measured
/// (an invalid beam stays NaN or infinite, so Foxglove leaves it out).
pub fn laser_scan(angle_min_rad: f32, angle_increment_rad: f32, ranges_m: &[f32], unix_ns: u64) -> LaserScan {
    let last = ranges_m.len().saturating_sub(1) as f64;
    let start = f64::from(angle_min_rad);
    LaserScan {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: LASER.into(),
        pose: Some(pose(&Pose2::new(0.0, 0.0, 0.0), 0.0)),
        start_angle: start,
        end_angle: start + last * f64::from(angle_increment_rad),
        ranges: ranges_m.iter().map(|&r| f64::from(r)).collect(),
        intensities: Vec::new(),
    }
}

/// The scan of an mmae [`LaserScan`](mmae_ipc::LaserScan) message.
pub fn ipc_scan(scan: &mmae_ipc::LaserScan, unix_ns: u64) -> LaserScan {
    laser_scan(scan.angle_min_rad, scan.angle_increment_rad, &scan.ranges_m, unix_ns)
}

/// The P3-DX's footprint as a box on `base_link` (the wheel axle, well forward of the box's
/// centre: ARIA's RobotLengthFront and RobotLengthRear), drawn with it wherever the base goes.
pub fn footprint(unix_ns: u64) -> SceneUpdate {
    let b = Body::P3DX;
    let centre_x = (b.length_front_m - b.length_rear_m) / 2.0;
    let body = CubePrimitive {
        pose: Some(pose(&Pose2::new(centre_x, 0.0, 0.0), BODY_HEIGHT_M / 2.0)),
        size: Some(Vector3 { x: b.length_m(), y: b.width_m, z: BODY_HEIGHT_M }),
        color: Some(Color { r: 0.85, g: 0.15, b: 0.1, a: 0.6 }),
    };
    // A short bar on the front edge shows which way the robot faces.
    let nose = CubePrimitive {
        pose: Some(pose(&Pose2::new(b.length_front_m - 0.02, 0.0, 0.0), BODY_HEIGHT_M + 0.01)),
        size: Some(Vector3 { x: 0.04, y: b.width_m * 0.6, z: 0.02 }),
        color: Some(Color { r: 1.0, g: 1.0, b: 1.0, a: 0.9 }),
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(unix_ns)),
            frame_id: BASE_LINK.into(),
            id: "footprint".into(),
            lifetime: None,
            frame_locked: true,
            cubes: vec![body, nose],
            ..Default::default()
        }],
    }
}

/// Occupancy value of a free cell (as in a ROS OccupancyGrid, for Foxglove's map colours).
pub const GRID_FREE: i8 = 0;
/// Occupancy value of an occupied cell.
pub const GRID_OCCUPIED: i8 = 100;

/// An occupancy grid as a Foxglove grid in the map frame: one `int8` field `occupancy`, 0 free
/// and 100 occupied, row 0 at the bottom.
pub fn map_grid(grid: &OccupancyGrid, unix_ns: u64) -> Grid {
    let origin = grid.origin();
    let data: Vec<u8> =
        grid.occupancy().iter().map(|&occupied| (if occupied { GRID_OCCUPIED } else { GRID_FREE }) as u8).collect();
    Grid {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: MAP.into(),
        pose: Some(pose(&Pose2::new(origin.x, origin.y, 0.0), 0.0)),
        column_count: grid.width() as u32,
        cell_size: Some(Vector2 { x: grid.resolution(), y: grid.resolution() }),
        row_stride: grid.width() as u32,
        cell_stride: 1,
        fields: vec![PackedElementField { name: "occupancy".into(), offset: 0, r#type: NumericType::Int8 as i32 }],
        data: data.into(),
    }
}

/// A path of poses, kept short: a new pose is added once the robot moved or turned enough,
/// the oldest go when the path is full, and the whole path is sent at most once a second (it
/// grows to [`Path::new`]'s capacity; the pose topics carry every step).
#[derive(Debug, Clone)]
pub struct Path {
    frame: &'static str,
    poses: std::collections::VecDeque<Pose2>,
    capacity: usize,
    changed: bool,
    next_send_ns: u64,
}

impl Path {
    /// Nanoseconds between two messages of the path.
    pub const PERIOD_NS: u64 = 1_000_000_000;
    /// Poses closer than this to the last one kept are skipped, metres.
    pub const MIN_STEP_M: f64 = 0.05;
    /// Turns smaller than this since the last pose kept are skipped, radians.
    pub const MIN_TURN_RAD: f64 = 0.1;

    /// An empty path in `frame` keeping at most `capacity` poses.
    pub fn new(frame: &'static str, capacity: usize) -> Self {
        Self { frame, poses: Default::default(), capacity: capacity.max(2), changed: false, next_send_ns: 0 }
    }

    /// Adds `p` if it is far enough from the last pose; returns whether it did.
    pub fn push(&mut self, p: Pose2) -> bool {
        if let Some(last) = self.poses.back() {
            let moved = (p.x - last.x).hypot(p.y - last.y);
            let turned = mmae_sim::geometry::wrap_angle(p.theta - last.theta).abs();
            if moved < Self::MIN_STEP_M && turned < Self::MIN_TURN_RAD {
                return false;
            }
        }
        if self.poses.len() == self.capacity {
            self.poses.pop_front();
        }
        self.poses.push_back(p);
        self.changed = true;
        true
    }

    /// Forgets every pose (the odometry was reset).
    pub fn clear(&mut self) {
        self.poses.clear();
        self.changed = true;
    }

    /// The path as a message at `unix_ns`, if it changed and the last was sent a period ago.
    pub fn due(&mut self, unix_ns: u64) -> Option<PosesInFrame> {
        if !self.changed || unix_ns < self.next_send_ns {
            return None;
        }
        self.changed = false;
        self.next_send_ns = unix_ns.saturating_add(Self::PERIOD_NS);
        Some(self.message(unix_ns))
    }

    /// The path as a message.
    pub fn message(&self, unix_ns: u64) -> PosesInFrame {
        PosesInFrame {
            timestamp: Some(timestamp(unix_ns)),
            frame_id: self.frame.into(),
            poses: self.poses.iter().map(|p| pose(p, 0.0)).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    fn close(a: &Pose2, b: &Pose2) -> bool {
        (a.x - b.x).abs() < 1e-12
            && (a.y - b.y).abs() < 1e-12
            && mmae_sim::geometry::wrap_angle(a.theta - b.theta).abs() < 1e-12
    }

    #[test]
    fn composing_with_the_inverse_gives_the_identity_and_map_to_odom_places_the_base_at_the_truth() {
        let truth = Pose2::new(3.0, -1.0, 2.5);
        let odom = Pose2::new(0.4, 0.2, -0.3);
        assert!(close(&odom.compose(&odom.inverse()), &Pose2::new(0.0, 0.0, 0.0)));
        let map_to_odom = truth.compose(&odom.inverse());
        assert!(close(&map_to_odom.compose(&odom), &truth));
        // A quarter turn moves x onto y.
        assert!(close(&Pose2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2).compose(&Pose2::new(1.0, 0.0, 0.0)), &{
            Pose2::new(1.0, 1.0, std::f64::consts::FRAC_PI_2)
        }));
    }

    #[test]
    fn scans_keep_every_range_bit_for_bit_and_span_the_sweep() {
        let mut scan = mmae_ipc::LaserScan::new_lms200(5, 1);
        for (i, r) in scan.ranges_m.iter_mut().enumerate() {
            *r = 0.1 + i as f32 * 0.037;
        }
        scan.ranges_m[7] = f32::INFINITY;
        let msg = ipc_scan(&scan, 1_500_000_000);
        assert_eq!(msg.frame_id, LASER);
        assert_eq!(msg.ranges.len(), 181);
        for (sent, got) in scan.ranges_m.iter().zip(&msg.ranges) {
            assert_eq!(sent.to_bits(), (*got as f32).to_bits());
        }
        assert!((msg.start_angle + std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert!((msg.end_angle - std::f64::consts::FRAC_PI_2).abs() < 1e-5);
        let t = msg.timestamp.unwrap();
        assert_eq!((t.sec(), t.nsec()), (1, 500_000_000));
    }

    #[test]
    fn the_grid_has_a_cell_per_map_cell_with_row_zero_at_the_bottom() {
        let (w, h) = (4, 3);
        let mut cells = vec![false; w * h];
        cells[1] = true; // row 0 (bottom), column 1
        cells[w * 2 + 3] = true; // top row, last column
        let grid = OccupancyGrid::new(w, h, 0.5, DVec2::new(-1.0, 2.0), cells).unwrap();
        let msg = map_grid(&grid, 0);
        assert_eq!((msg.column_count, msg.row_stride, msg.cell_stride), (4, 4, 1));
        assert_eq!(msg.data.len(), 12);
        assert_eq!(msg.data[1] as i8, GRID_OCCUPIED);
        assert_eq!(msg.data[11] as i8, GRID_OCCUPIED);
        assert_eq!(msg.data.iter().filter(|&&c| c as i8 == GRID_FREE).count(), 10);
        let origin = msg.pose.unwrap().position.unwrap();
        assert_eq!((origin.x, origin.y), (-1.0, 2.0));
    }

    #[test]
    fn a_path_skips_poses_that_barely_moved_and_drops_the_oldest_when_full() {
        let mut path = Path::new(ODOM, 3);
        assert!(path.push(Pose2::new(0.0, 0.0, 0.0)));
        assert!(!path.push(Pose2::new(0.01, 0.0, 0.01)));
        assert!(path.push(Pose2::new(0.0, 0.0, 0.5)), "a turn on the spot is kept");
        assert!(path.push(Pose2::new(0.1, 0.0, 0.5)));
        assert!(path.push(Pose2::new(0.2, 0.0, 0.5)));
        let msg = path.due(0).expect("changed");
        assert_eq!(msg.poses.len(), 3);
        assert!(path.due(1).is_none(), "unchanged");
        assert!(path.push(Pose2::new(0.3, 0.0, 0.5)));
        assert!(path.due(Path::PERIOD_NS - 1).is_none(), "too soon");
        assert_eq!(path.due(Path::PERIOD_NS).unwrap().poses.len(), 3);
        assert_eq!(msg.poses[0].position.unwrap().x, 0.0);
        assert_eq!(msg.poses[2].position.unwrap().x, 0.2);
    }

    #[test]
    fn laser_mounts_parse_in_degrees_and_refuse_nonsense() {
        let m: LaserMount = "0.16, 0, 90".parse().unwrap();
        assert!((m.0.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(m.0.x, 0.16);
        assert!("1,2".parse::<LaserMount>().is_err());
        assert!("a,0,0".parse::<LaserMount>().unwrap_err().contains("'a'"));
        assert!("nan,0,0".parse::<LaserMount>().is_err());
    }
}
