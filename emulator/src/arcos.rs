//! An emulated P3-DX controller (ARCOS server): the byte protocol, the connection states, the
//! velocity servo with its acceleration limits, and the firmware watchdog. The world and the
//! base's motion are the caller's (the emulator runner integrates [`P3dxEmulator::motion`] in a
//! simulator and hands the result back in [`BaseState`]).
//!
//! Behaviour modelled, after the Pioneer 3 Operations Manual and AMRISim's `EmulatePioneer`:
//!
//! - Closed: SYNC0, SYNC1 are echoed in order; SYNC2 is answered with the robot's name, class
//!   and subclass as NUL-terminated strings; an out-of-order packet restarts the handshake
//!   (ARCOS restarts at SYNC0). Then OPEN starts the session: motors disabled (as after every
//!   connect), odometry at zero (as AMRISim's new session), a SIP every 100 ms.
//! - Open: PULSE, ENABLE, VEL, RVEL (and ROTATE), VEL2, SETV, SETRV, SETA, SETRA, SETO, STOP,
//!   ESTOP, CONFIG (answered with a CONFIGpac, which offers AUTOBAUD), CLOSE, HOSTBAUD, and the
//!   position commands: MOVE (translate a distance, then stop), HEAD (turn to a heading of the
//!   odometry frame) and DHEAD (turn by an angle), each at the velocity limits with the
//!   accelerations in force, decelerating to land on the goal; VEL and VEL2 end a MOVE, RVEL
//!   and VEL2 a HEAD or DHEAD, as in ARCOS. The heading and distance they use are the
//!   firmware's own (integrated from what it drove). Other commands are ignored and counted.
//! - The simulators' extensions ([`sim`]): SIM_LRF_ENABLE, SIM_LRF_SET_FOV_START/END,
//!   SIM_LRF_SET_RES (and SRISim's 35-38), SIM_SET_POSE and SIM_STAT are kept for the caller,
//!   who casts the laser, moves the robot and sends the packets ([`sim_laser`],
//!   [`take_sim_pose`], [`take_sim_stat_due`]).
//! - HOSTBAUD switches the host line (the serial one; the caller paces its bytes at
//!   [`host_baud`](P3dxEmulator::host_baud)) for everything sent after it; the line goes back
//!   to 9600 baud when the session closes.
//!   SYNC0 is PULSE and SYNC2 is CLOSE here, so a client that syncs blindly into an open
//!   session sees SIPs instead of echoes and must CLOSE first, as ARIA does.
//! - The firmware watchdog: after 2 s without any valid client packet the motors stop; the next
//!   packet ends the watchdog state and the robot follows the next motion command (the old
//!   setpoint is dropped, so a PULSE alone does not restart the motion).
//! - A session stays open when the client goes away (a pulled serial cable) unless
//!   [`EmulatorLimits::close_after_silence_s`] is set; only CLOSE ends it otherwise.
//! - Bytes before a header and packets with bad checksums are skipped and counted.
//!
//! [`sim_laser`]: P3dxEmulator::sim_laser
//! [`take_sim_pose`]: P3dxEmulator::take_sim_pose
//! [`take_sim_stat_due`]: P3dxEmulator::take_sim_stat_due

use mmae_driver_bridge::arcos::command::{self, Argument, Command, CommandError, id};
use mmae_driver_bridge::arcos::config_packet::ConfigPacket;
use mmae_driver_bridge::arcos::model::{ConversionFactors, RobotModel};
use mmae_driver_bridge::arcos::odometry::normalize_angle;
use mmae_driver_bridge::arcos::packet::{self, FrameError, Packet, PacketParser};
use mmae_driver_bridge::arcos::sim;
use mmae_driver_bridge::arcos::sip::{SipIo, StandardSip};

pub use mmae_driver_bridge::arcos::sim::EMULATOR_NAME;

/// The simulated base as the simulator has it now, SI units, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseState {
    /// Position, metres.
    pub x_m: f64,
    /// Position, metres.
    pub y_m: f64,
    /// Heading, radians, counter-clockwise from x.
    pub theta_rad: f64,
    /// Left wheel velocity, m/s.
    pub left_mps: f64,
    /// Right wheel velocity, m/s.
    pub right_mps: f64,
    /// The left wheel is stalled.
    pub stall_left: bool,
    /// The right wheel is stalled.
    pub stall_right: bool,
    /// Pressed front bumper segments, segment 1 in bit 0 (7 at most).
    pub bumpers_front: u8,
    /// Pressed rear bumper segments, segment 1 in bit 0 (7 at most).
    pub bumpers_rear: u8,
    /// Battery voltage, volts.
    pub battery_v: f64,
}

impl Default for BaseState {
    fn default() -> Self {
        Self {
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
            left_mps: 0.0,
            right_mps: 0.0,
            stall_left: false,
            stall_right: false,
            bumpers_front: 0,
            bumpers_rear: 0,
            battery_v: 12.5,
        }
    }
}

/// The emulated firmware's working limits and timers, SI units.
///
/// The velocity limits start at the model's absolute maxima (ARIA's `MaxVelocity`,
/// `MaxRVelocity`); the accelerations are emulator defaults a client can change with SETA and
/// SETRA, not the FLASH values of a particular robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatorLimits {
    /// Largest translational velocity, m/s.
    pub max_linear_mps: f64,
    /// Largest rotational velocity, rad/s.
    pub max_angular_rps: f64,
    /// Translational acceleration, m/s².
    pub linear_accel_mps2: f64,
    /// Translational deceleration, m/s².
    pub linear_decel_mps2: f64,
    /// Rotational acceleration, rad/s².
    pub angular_accel_rps2: f64,
    /// Rotational deceleration, rad/s².
    pub angular_decel_rps2: f64,
    /// Firmware watchdog: motors stop after this long without a client packet, seconds.
    pub watchdog_s: f64,
    /// Time between SIPs, seconds.
    pub sip_period_s: f64,
    /// Close the session after this long without a client packet; `None`: stay open.
    pub close_after_silence_s: Option<f64>,
}

impl EmulatorLimits {
    /// The defaults for a model.
    pub fn for_model(model: RobotModel) -> Self {
        let f = model.factors();
        Self {
            max_linear_mps: f.max_velocity_mmps * 1e-3,
            max_angular_rps: f.max_rot_velocity_dps.to_radians(),
            linear_accel_mps2: 0.3,
            linear_decel_mps2: 0.3,
            angular_accel_rps2: 100f64.to_radians(),
            angular_decel_rps2: 100f64.to_radians(),
            watchdog_s: 2.0,
            sip_period_s: 0.1,
            close_after_silence_s: None,
        }
    }
}

/// Where the emulated controller is in its connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionState {
    /// Waiting for SYNC0.
    Closed,
    /// SYNC0 answered, waiting for SYNC1.
    Sync1,
    /// SYNC1 answered, waiting for SYNC2.
    Sync2,
    /// Handshake done, waiting for OPEN.
    Synced,
    /// Open: SIPs flow, motion commands are obeyed.
    Open,
}

/// What the emulator has received.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmulatorStats {
    /// Valid packets.
    pub packets: u64,
    /// Packets rejected for their checksum.
    pub checksum_errors: u64,
    /// Headers with an impossible byte count.
    pub byte_count_errors: u64,
    /// Bytes skipped while looking for packets.
    pub dropped_bytes: u64,
    /// Commands whose argument did not fit.
    pub bad_arguments: u64,
    /// Commands the emulator does not implement.
    pub ignored_commands: u64,
    /// Sessions opened.
    pub opens: u64,
    /// Sessions closed (CLOSE or silence).
    pub closes: u64,
    /// Times the firmware watchdog stopped the motors.
    pub watchdog_stops: u64,
    /// SIPs encoded.
    pub sips: u64,
}

/// What a client asked of the simulator extensions ([`sim`](mmae_driver_bridge::arcos::sim)): the laser's sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimLaserRequest {
    /// 0 off, 1 on (0x60 packets), 2 on with extended packets (0x61).
    pub mode: i32,
    /// First angle, degrees from the centre.
    pub fov_start_deg: i32,
    /// Last angle, degrees from the centre.
    pub fov_end_deg: i32,
    /// Degrees between readings.
    pub res_deg: i32,
}

impl Default for SimLaserRequest {
    fn default() -> Self {
        Self { mode: 0, fov_start_deg: -90, fov_end_deg: 90, res_deg: 1 }
    }
}

impl SimLaserRequest {
    /// The angles of the readings, degrees from the centre, first to last.
    pub fn angles_deg(&self) -> impl Iterator<Item = i32> + '_ {
        let step = self.res_deg.max(1);
        (self.fov_start_deg..=self.fov_end_deg).step_by(step as usize)
    }
}

/// The host serial rate after power-on and after a session closes.
pub const DEFAULT_HOST_BAUD: u32 = 9600;

/// What the translational servo follows.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Translation {
    /// The velocity setpoint (VEL, VEL2).
    Velocity,
    /// MOVE: to this distance along the firmware's odometry, metres.
    Move { goal_m: f64 },
}

/// What the rotational servo follows.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rotation {
    /// The velocity setpoint (RVEL, VEL2).
    Velocity,
    /// HEAD, DHEAD: to this heading of the firmware's odometry, radians.
    Heading { goal_rad: f64 },
}

/// The controller state apart from the byte parser, so both can be borrowed at once.
#[derive(Debug, Clone)]
struct Controller {
    model: RobotModel,
    factors: ConversionFactors,
    limits: EmulatorLimits,
    session: SessionState,
    motors_enabled: bool,
    /// Setpoint (m/s, rad/s) the servo drives towards.
    target: (f64, f64),
    /// Last velocity the client asked for.
    commanded: (f64, f64),
    /// Velocity the base is driven at now.
    current: (f64, f64),
    translation: Translation,
    rotation: Rotation,
    /// Distance driven (signed) and heading, integrated from `current` since OPEN or SETO.
    odo_distance_m: f64,
    odo_heading_rad: f64,
    host_baud: u32,
    sim_laser: SimLaserRequest,
    /// SIM_STAT: 0 none, 1 one packet, 2 one every SIP cycle.
    sim_stat: i32,
    /// A SIM_SET_POSE not applied yet: x, y mm, theta degrees.
    sim_pose: Option<(i32, i32, i32)>,
    last_packet_s: Option<f64>,
    in_watchdog: bool,
    next_sip_s: f64,
    /// World pose that is the odometry origin; `None` until the next SIP sets it.
    odom_origin: Option<(f64, f64, f64)>,
    stats: EmulatorStats,
}

/// Byte sources [`P3dxEmulator::receive_from`] keeps apart.
pub const SOURCES: usize = 4;

/// An emulated P3-DX controller; see the module documentation.
#[derive(Debug, Clone)]
pub struct P3dxEmulator {
    /// One parser per byte source, so a pty client and a TCP client never mix half packets.
    parsers: [PacketParser; SOURCES],
    ctl: Controller,
}

impl P3dxEmulator {
    /// A powered-on controller with no connection.
    pub fn new(model: RobotModel) -> Self {
        Self::with_limits(model, EmulatorLimits::for_model(model))
    }

    /// As [`new`](Self::new), with other limits.
    pub fn with_limits(model: RobotModel, limits: EmulatorLimits) -> Self {
        Self {
            parsers: core::array::from_fn(|_| PacketParser::new()),
            ctl: Controller {
                model,
                factors: model.factors(),
                limits,
                session: SessionState::Closed,
                motors_enabled: false,
                target: (0.0, 0.0),
                commanded: (0.0, 0.0),
                current: (0.0, 0.0),
                translation: Translation::Velocity,
                rotation: Rotation::Velocity,
                odo_distance_m: 0.0,
                odo_heading_rad: 0.0,
                host_baud: DEFAULT_HOST_BAUD,
                sim_laser: SimLaserRequest::default(),
                sim_stat: 0,
                sim_pose: None,
                last_packet_s: None,
                in_watchdog: false,
                next_sip_s: 0.0,
                odom_origin: None,
                stats: EmulatorStats::default(),
            },
        }
    }

    /// Bytes from the client (one robot: the runner may feed a pty client and a TCP client
    /// into the same robot). Bytes before a header are skipped. Replies (sync echoes, the SYNC2
    /// identity, a CONFIGpac) are appended to `out`.
    pub fn receive(&mut self, bytes: &[u8], now_s: f64, out: &mut Vec<u8>) {
        self.receive_from(0, bytes, now_s, out);
    }

    /// As [`receive`](Self::receive), for bytes from one of several clients (`source` below
    /// [`SOURCES`]; larger numbers share the last parser). Each source has its own parser; the
    /// packets all go to the one controller, as on a robot with two serial ports.
    pub fn receive_from(&mut self, source: usize, bytes: &[u8], now_s: f64, out: &mut Vec<u8>) {
        let ctl = &mut self.ctl;
        self.parsers[source.min(SOURCES - 1)].feed(bytes, |result| match result {
            Ok(packet) => ctl.handle(packet, now_s, out),
            Err(FrameError::BadChecksum { .. }) => ctl.stats.checksum_errors += 1,
            Err(FrameError::BadByteCount { .. }) => ctl.stats.byte_count_errors += 1,
        });
        self.ctl.stats.dropped_bytes = self.parsers.iter().map(|p| p.stats().dropped_bytes).sum();
    }

    /// The base velocity the firmware drives now (m/s, rad/s), after the enable state, the
    /// acceleration limits and the watchdog. Call every simulation step with its length.
    pub fn motion(&mut self, now_s: f64, dt_s: f64) -> (f64, f64) {
        self.ctl.timers(now_s);
        let c = &mut self.ctl;
        c.position_setpoints();
        let (tv, tw) = if c.session == SessionState::Open && c.motors_enabled { c.target } else { (0.0, 0.0) };
        let l = c.limits;
        let dt = dt_s.max(0.0);
        c.current.0 = ramp(c.current.0, tv, l.linear_accel_mps2 * dt, l.linear_decel_mps2 * dt);
        c.current.1 = ramp(c.current.1, tw, l.angular_accel_rps2 * dt, l.angular_decel_rps2 * dt);
        c.odo_distance_m += c.current.0 * dt;
        c.odo_heading_rad = normalize_angle(c.odo_heading_rad + c.current.1 * dt);
        c.current
    }

    /// The host serial rate the controller talks at now (9600 until a HOSTBAUD).
    pub fn host_baud(&self) -> u32 {
        self.ctl.host_baud
    }

    /// The laser sweep a client asked for with the simulator commands (mode 0: none).
    pub fn sim_laser(&self) -> SimLaserRequest {
        self.ctl.sim_laser
    }

    /// Whether a SIMSTAT packet is due with this SIP cycle (SIM_STAT 1: once, 2: every cycle).
    pub fn take_sim_stat_due(&mut self) -> bool {
        let due = self.ctl.sim_stat > 0;
        if self.ctl.sim_stat == 1 {
            self.ctl.sim_stat = 0;
        }
        due
    }

    /// The pose of a SIM_SET_POSE received since the last call: x, y mm, theta degrees.
    pub fn take_sim_pose(&mut self) -> Option<(i32, i32, i32)> {
        self.ctl.sim_pose.take()
    }

    /// Whether a MOVE or a HEAD/DHEAD is still under way.
    pub fn position_command_active(&self) -> bool {
        self.ctl.translation != Translation::Velocity || self.ctl.rotation != Rotation::Velocity
    }

    /// Whether a SIP is due (every SIP period while the session is open).
    pub fn sip_due(&self, now_s: f64) -> bool {
        self.ctl.session == SessionState::Open && now_s >= self.ctl.next_sip_s
    }

    /// Encodes a standard SIP from the simulated base into `out` and schedules the next.
    pub fn send_sip(&mut self, state: &BaseState, now_s: f64, out: &mut Vec<u8>) {
        let c = &mut self.ctl;
        let f = c.factors;
        let (x0, y0, th0) = *c.odom_origin.get_or_insert((state.x_m, state.y_m, state.theta_rad));
        // Odometry runs in the frame of the pose where it was last reset.
        let (s, co) = th0.sin_cos();
        let (dx, dy) = (state.x_m - x0, state.y_m - y0);
        let (ox, oy) = (co * dx + s * dy, -s * dx + co * dy);
        let th = normalize_angle(state.theta_rad - th0);
        let counter = |m: f64| (f.position_units(m).round() as i64).rem_euclid(0x8000) as u16;
        let wheel = |mps: f64| f.wheel_units(mps).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16;
        let (left, right) = (wheel(state.left_mps), wheel(state.right_mps));
        let rot_dps = f.angular_from_wheels_rps(f.wheel_mps(left.into()), f.wheel_mps(right.into())).to_degrees();
        let sip = StandardSip {
            moving: left != 0 || right != 0,
            x: counter(ox),
            y: counter(oy),
            th: f.angle_units(th).round() as i16,
            left_vel: left,
            right_vel: right,
            battery_dv: (state.battery_v * 10.0).round().clamp(0.0, 255.0) as u8,
            stall_bumpers: StandardSip::stall_bumpers_word(
                state.stall_left,
                state.stall_right,
                state.bumpers_front,
                state.bumpers_rear,
            ),
            flags: u16::from(c.motors_enabled),
            io: Some(SipIo::default()),
            battery_x10: Some((state.battery_v * 10.0).round().clamp(0.0, 65535.0) as u16),
            charge_state: Some(0),
            rot_vel_x10: Some((rot_dps * 10.0).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16),
            fault_flags: Some(0),
            ..StandardSip::default()
        };
        sip.encode(out);
        c.stats.sips += 1;
        c.next_sip_s += c.limits.sip_period_s;
        if c.next_sip_s <= now_s {
            c.next_sip_s = now_s + c.limits.sip_period_s;
        }
    }

    /// Whether a session is open.
    pub fn is_open(&self) -> bool {
        self.ctl.session == SessionState::Open
    }

    /// Where the connection handshake is.
    pub fn session(&self) -> SessionState {
        self.ctl.session
    }

    /// Whether the motors are enabled.
    pub fn motors_enabled(&self) -> bool {
        self.ctl.motors_enabled
    }

    /// The last velocity commanded by the client (m/s, rad/s), for status lines.
    pub fn commanded(&self) -> (f64, f64) {
        self.ctl.commanded
    }

    /// The setpoint the servo follows now (zero after STOP, a watchdog stop or a close).
    pub fn setpoint(&self) -> (f64, f64) {
        self.ctl.target
    }

    /// Whether the firmware watchdog holds the motors stopped.
    pub fn in_watchdog(&self) -> bool {
        self.ctl.in_watchdog
    }

    /// What has been received.
    pub fn stats(&self) -> EmulatorStats {
        self.ctl.stats
    }

    /// The model emulated.
    pub fn model(&self) -> RobotModel {
        self.ctl.model
    }

    /// The limits in force (changed by SETV, SETRV, SETA, SETRA).
    pub fn limits(&self) -> EmulatorLimits {
        self.ctl.limits
    }
}

/// Moves `current` towards `target` by at most `accel` when speeding up, `decel` when slowing
/// down or reversing.
fn ramp(current: f64, target: f64, accel: f64, decel: f64) -> f64 {
    let slowing = target.abs() < current.abs() || target * current < 0.0;
    let step = if slowing { decel } else { accel };
    current + (target - current).clamp(-step, step)
}

impl Controller {
    /// The simulator commands with an int argument; anything else is ignored and counted.
    fn handle_other(&mut self, command: u8, arg: Argument<'_>) {
        let Argument::Int(v) = arg else {
            self.stats.ignored_commands += 1;
            return;
        };
        let l = &mut self.sim_laser;
        match command {
            sim::id::SIM_LRF_ENABLE | sim::id::SRISIM_LRF_ENABLE => l.mode = v.clamp(0, 2),
            sim::id::SIM_LRF_SET_FOV_START | sim::id::SRISIM_LRF_SET_FOV_START => l.fov_start_deg = v,
            sim::id::SIM_LRF_SET_FOV_END | sim::id::SRISIM_LRF_SET_FOV_END => l.fov_end_deg = v,
            sim::id::SIM_LRF_SET_RES | sim::id::SRISIM_LRF_SET_RES if v > 0 => l.res_deg = v,
            sim::id::SIM_STAT => self.sim_stat = v.clamp(0, 2),
            _ => self.stats.ignored_commands += 1,
        }
    }

    fn timers(&mut self, now_s: f64) {
        if self.session != SessionState::Open {
            return;
        }
        let Some(last) = self.last_packet_s else { return };
        let silence = now_s - last;
        if let Some(limit) = self.limits.close_after_silence_s
            && silence > limit
        {
            self.close();
            return;
        }
        if silence > self.limits.watchdog_s && !self.in_watchdog {
            self.in_watchdog = true;
            self.target = (0.0, 0.0);
            self.end_position_commands();
            self.stats.watchdog_stops += 1;
        }
    }

    fn close(&mut self) {
        self.session = SessionState::Closed;
        self.motors_enabled = false;
        self.target = (0.0, 0.0);
        self.end_position_commands();
        self.in_watchdog = false;
        self.host_baud = DEFAULT_HOST_BAUD;
        self.stats.closes += 1;
    }

    fn end_position_commands(&mut self) {
        self.translation = Translation::Velocity;
        self.rotation = Rotation::Velocity;
    }

    /// The velocity setpoints of a MOVE or HEAD under way: as fast as the limits allow, and no
    /// faster than the deceleration can stop from at the goal; done within 1 mm or 0.1 degree
    /// once nearly stopped.
    fn position_setpoints(&mut self) {
        let l = self.limits;
        let approach =
            |remaining: f64, max: f64, decel: f64| remaining.signum() * max.min((2.0 * decel * remaining.abs()).sqrt());
        if let Translation::Move { goal_m } = self.translation {
            let remaining = goal_m - self.odo_distance_m;
            if remaining.abs() < 1e-3 && self.current.0.abs() < 0.01 {
                self.translation = Translation::Velocity;
                self.target.0 = 0.0;
            } else {
                self.target.0 = approach(remaining, l.max_linear_mps, l.linear_decel_mps2);
            }
        }
        if let Rotation::Heading { goal_rad } = self.rotation {
            let remaining = normalize_angle(goal_rad - self.odo_heading_rad);
            if remaining.abs() < 0.1f64.to_radians() && self.current.1.abs() < 0.01 {
                self.rotation = Rotation::Velocity;
                self.target.1 = 0.0;
            } else {
                self.target.1 = approach(remaining, l.max_angular_rps, l.angular_decel_rps2);
            }
        }
    }

    fn handle(&mut self, packet: Packet<'_>, now_s: f64, out: &mut Vec<u8>) {
        self.stats.packets += 1;
        self.last_packet_s = Some(now_s);
        self.in_watchdog = false;
        match self.session {
            SessionState::Open => self.handle_open(packet, now_s, out),
            _ => self.handle_handshake(packet.id, now_s, out),
        }
    }

    fn handle_handshake(&mut self, command: u8, now_s: f64, out: &mut Vec<u8>) {
        match (self.session, command) {
            (_, id::SYNC0) => {
                command::encode_bare(id::SYNC0, out);
                self.session = SessionState::Sync1;
            }
            (SessionState::Sync1, id::SYNC1) => {
                command::encode_bare(id::SYNC1, out);
                self.session = SessionState::Sync2;
            }
            (SessionState::Sync2, id::SYNC2) => {
                let mut data = Vec::with_capacity(48);
                for text in [EMULATOR_NAME, self.model.class(), self.model.name()] {
                    data.extend_from_slice(text.as_bytes());
                    data.push(0);
                }
                let _ = packet::encode(id::SYNC2, &data, out);
                self.session = SessionState::Synced;
            }
            (SessionState::Synced, id::OPEN) => self.open(now_s),
            (SessionState::Synced, id::CLOSE) => self.session = SessionState::Closed,
            // Out of order: ARCOS starts the handshake over.
            _ => self.session = SessionState::Closed,
        }
    }

    fn open(&mut self, now_s: f64) {
        self.session = SessionState::Open;
        self.motors_enabled = false;
        self.target = (0.0, 0.0);
        self.commanded = (0.0, 0.0);
        self.odom_origin = None;
        self.odo_distance_m = 0.0;
        self.odo_heading_rad = 0.0;
        self.end_position_commands();
        self.sim_laser = SimLaserRequest::default();
        self.sim_stat = 0;
        self.next_sip_s = now_s;
        self.stats.opens += 1;
    }

    fn handle_open(&mut self, packet: Packet<'_>, _now_s: f64, out: &mut Vec<u8>) {
        // SIM_SET_POSE carries 4-byte ints, not the usual argument.
        if packet.id == sim::id::SIM_SET_POSE {
            match sim::decode_set_pose(packet) {
                Ok(pose) => self.sim_pose = Some(pose),
                Err(_) => self.stats.bad_arguments += 1,
            }
            return;
        }
        let command = match Command::decode(packet) {
            Ok(c) => c,
            Err(CommandError::Truncated { .. } | CommandError::ExpectedInt { .. }) => {
                self.stats.bad_arguments += 1;
                return;
            }
        };
        let f = self.factors;
        let l = &mut self.limits;
        match command {
            Command::Pulse | Command::Open => {}
            Command::Close => self.close(),
            Command::Enable(on) => {
                self.motors_enabled = on;
                self.target = (0.0, 0.0);
                self.end_position_commands();
            }
            Command::Vel(mmps) => {
                let v = (f64::from(mmps) * 1e-3).clamp(-l.max_linear_mps, l.max_linear_mps);
                self.target.0 = v;
                self.commanded.0 = v;
                self.translation = Translation::Velocity;
            }
            Command::RotVel(dps) => {
                let w = f64::from(dps).to_radians().clamp(-l.max_angular_rps, l.max_angular_rps);
                self.target.1 = w;
                self.commanded.1 = w;
                self.rotation = Rotation::Velocity;
            }
            Command::Move(mm) => {
                self.translation = Translation::Move { goal_m: self.odo_distance_m + f64::from(mm) * 1e-3 };
                self.commanded.0 = 0.0;
            }
            Command::Head(deg) => {
                self.rotation = Rotation::Heading { goal_rad: normalize_angle(f64::from(deg).to_radians()) };
                self.commanded.1 = 0.0;
            }
            Command::DeltaHead(deg) => {
                let goal = normalize_angle(self.odo_heading_rad + f64::from(deg).to_radians());
                self.rotation = Rotation::Heading { goal_rad: goal };
                self.commanded.1 = 0.0;
            }
            Command::HostBaud(index) => match usize::try_from(index).ok().and_then(|i| id::HOST_BAUD_RATES.get(i)) {
                Some(&rate) => self.host_baud = rate,
                None => self.stats.bad_arguments += 1,
            },
            Command::Vel2 { left, right } => {
                let left = f64::from(left) * f.vel2_divisor * 1e-3;
                let right = f64::from(right) * f.vel2_divisor * 1e-3;
                let v = ((left + right) / 2.0).clamp(-l.max_linear_mps, l.max_linear_mps);
                let w = f.angular_from_wheels_rps(left, right).clamp(-l.max_angular_rps, l.max_angular_rps);
                self.target = (v, w);
                self.commanded = (v, w);
                self.end_position_commands();
            }
            Command::SetMaxVel(mmps) => {
                l.max_linear_mps = (f64::from(mmps.max(0)) * 1e-3).min(f.max_velocity_mmps * 1e-3);
            }
            Command::SetMaxRotVel(dps) => {
                l.max_angular_rps = f64::from(dps.max(0)).min(f.max_rot_velocity_dps).to_radians();
            }
            Command::SetAccel(a) if a < 0 => l.linear_decel_mps2 = f64::from(-a) * 1e-3,
            Command::SetAccel(a) => l.linear_accel_mps2 = f64::from(a) * 1e-3,
            Command::SetRotAccel(a) if a < 0 => l.angular_decel_rps2 = f64::from(-a).to_radians(),
            Command::SetRotAccel(a) => l.angular_accel_rps2 = f64::from(a).to_radians(),
            Command::SetOrigin => {
                self.odom_origin = None;
                self.odo_distance_m = 0.0;
                self.odo_heading_rad = 0.0;
                self.end_position_commands();
            }
            Command::Stop => {
                self.target = (0.0, 0.0);
                self.end_position_commands();
            }
            Command::EStop => {
                self.target = (0.0, 0.0);
                self.current = (0.0, 0.0);
                self.end_position_commands();
            }
            Command::Config => {
                let config = ConfigPacket {
                    class: self.model.class().into(),
                    subclass: self.model.name().into(),
                    serial: "EMULATED".into(),
                    rot_vel_top: f.max_rot_velocity_dps as i16,
                    trans_vel_top: f.max_velocity_mmps as i16,
                    rot_acc_top: 300,
                    trans_acc_top: 1000,
                    name: EMULATOR_NAME.into(),
                    sip_cycle_ms: (l.sip_period_s * 1e3).round() as u8,
                    watchdog_ms: (l.watchdog_s * 1e3).round() as u16,
                    rot_vel_max: l.max_angular_rps.to_degrees().round() as i16,
                    trans_vel_max: (l.max_linear_mps * 1e3).round() as i16,
                    rot_acc: l.angular_accel_rps2.to_degrees().round() as i16,
                    rot_decel: l.angular_decel_rps2.to_degrees().round() as i16,
                    trans_acc: (l.linear_accel_mps2 * 1e3).round() as i16,
                    trans_decel: (l.linear_decel_mps2 * 1e3).round() as i16,
                    host_baud: id::HOST_BAUD_RATES.iter().position(|&r| r == self.host_baud).unwrap_or(0) as u8,
                    autobaud: true,
                };
                let _ = config.encode(out);
            }
            Command::Other { id, arg } => self.handle_other(id, arg),
        }
    }
}

/// The ARCOS fuzz entry point with the robot's side: arbitrary bytes through the client's
/// parsers and decoders ([`mmae_driver_bridge::arcos::fuzz_parse`]) and then into an emulated
/// controller, which moves and sends a SIP. It must return for every input without a panic.
pub fn fuzz_parse(bytes: &[u8]) {
    mmae_driver_bridge::arcos::fuzz_parse(bytes);
    let mut emulator = P3dxEmulator::new(RobotModel::P3dx);
    let mut out = Vec::new();
    emulator.receive(bytes, 0.0, &mut out);
    let (v, w) = emulator.motion(0.1, 0.1);
    debug_assert!(v.is_finite() && w.is_finite());
    if emulator.sip_due(0.1) {
        emulator.send_sip(&BaseState::default(), 0.1, &mut out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmae_driver_bridge::arcos::command::encode_int;
    use mmae_driver_bridge::arcos::sip::TYPE_STOPPED;

    fn packets(bytes: &[u8]) -> Vec<(u8, Vec<u8>)> {
        let mut parser = PacketParser::new();
        let mut out = Vec::new();
        parser.feed(bytes, |r| {
            if let Ok(p) = r {
                out.push((p.id, p.data.to_vec()))
            }
        });
        out
    }

    fn send(emu: &mut P3dxEmulator, c: Command<'_>, now: f64) -> Vec<u8> {
        let mut wire = Vec::new();
        c.encode(&mut wire).unwrap();
        let mut out = Vec::new();
        emu.receive(&wire, now, &mut out);
        out
    }

    fn connect(emu: &mut P3dxEmulator) {
        let mut out = Vec::new();
        emu.receive(b"WMS2\r", 0.0, &mut out);
        assert_eq!(packets(&send(emu, Command::Pulse, 0.0)), vec![(0, vec![])]);
        assert_eq!(packets(&send(emu, Command::Open, 0.0)), vec![(1, vec![])]);
        let reply = packets(&send(emu, Command::Close, 0.0));
        assert_eq!(reply[0].0, 2);
        assert_eq!(reply[0].1, format!("mmae-emulator\0Pioneer\0{}\0", emu.model().name()).as_bytes());
        assert_eq!(emu.session(), SessionState::Synced);
        send(emu, Command::Open, 0.0);
        assert!(emu.is_open() && !emu.motors_enabled());
    }

    #[test]
    fn handshake_open_enable_drive_and_sip() {
        let mut emu = P3dxEmulator::new(RobotModel::P3dx);
        connect(&mut emu);
        assert!(emu.sip_due(0.0));
        send(&mut emu, Command::Enable(true), 0.1);
        send(&mut emu, Command::Vel(300), 0.1);
        send(&mut emu, Command::RotVel(-20), 0.1);
        assert_eq!(emu.commanded().0, 0.3);
        assert!((emu.commanded().1 + 20f64.to_radians()).abs() < 1e-12);
        // Accelerates at 0.3 m/s² from rest.
        let (v, w) = emu.motion(0.2, 0.1);
        assert!((v - 0.03).abs() < 1e-9 && w < 0.0, "{v} {w}");
        let mut t = 0.2;
        for _ in 0..30 {
            t += 0.1;
            emu.motion(t, 0.1);
            send(&mut emu, Command::Pulse, t);
        }
        assert!((emu.motion(t, 0.1).0 - 0.3).abs() < 1e-9);
        let state =
            BaseState { x_m: 1.0, y_m: 0.5, theta_rad: 0.1, left_mps: 0.3, right_mps: 0.3, ..BaseState::default() };
        let mut out = Vec::new();
        emu.send_sip(&BaseState::default(), t, &mut out);
        out.clear();
        emu.send_sip(&state, t + 0.1, &mut out);
        let p = packets(&out);
        let sip = StandardSip::decode(Packet { id: p[0].0, data: &p[0].1 }).unwrap();
        assert!(sip.moving && sip.motors_enabled());
        assert_eq!((sip.left_vel, sip.right_vel, sip.battery_dv), (300, 300, 125));
        assert_eq!(sip.x, (1000.0f64 / 0.485).round() as u16);
        assert_eq!(sip.th, (0.1 / 0.001534f64).round() as i16);
    }

    #[test]
    fn watchdog_stops_after_two_seconds_and_needs_a_new_command() {
        let mut emu = P3dxEmulator::new(RobotModel::P3dxSh);
        connect(&mut emu);
        send(&mut emu, Command::Enable(true), 0.0);
        send(&mut emu, Command::Vel(200), 0.0);
        emu.motion(1.9, 0.1);
        assert!(!emu.in_watchdog());
        emu.motion(2.05, 0.1);
        assert!(emu.in_watchdog() && emu.setpoint() == (0.0, 0.0));
        assert_eq!(emu.stats().watchdog_stops, 1);
        send(&mut emu, Command::Pulse, 2.1);
        assert!(!emu.in_watchdog() && emu.setpoint() == (0.0, 0.0));
        send(&mut emu, Command::Vel(100), 2.2);
        assert_eq!(emu.setpoint().0, 0.1);
        // Stays open through silence unless told otherwise.
        emu.motion(100.0, 0.1);
        assert!(emu.is_open());
    }

    #[test]
    fn open_robot_answers_syncs_with_sips_and_close_resets() {
        let mut emu = P3dxEmulator::new(RobotModel::P3dx);
        connect(&mut emu);
        // A new client syncs: SYNC0 is a PULSE here, no echo.
        assert!(send(&mut emu, Command::Pulse, 1.0).is_empty());
        assert!(emu.sip_due(1.0));
        let mut out = Vec::new();
        emu.send_sip(&BaseState::default(), 1.0, &mut out);
        assert_eq!(packets(&out)[0].0, TYPE_STOPPED);
        send(&mut emu, Command::Close, 1.1);
        assert!(!emu.is_open() && !emu.sip_due(1.2));
        assert_eq!(emu.stats().closes, 1);
        connect(&mut emu);
        assert_eq!(emu.stats().opens, 2);
    }

    #[test]
    fn corrupt_bytes_out_of_order_syncs_and_bad_arguments_are_counted() {
        let mut emu = P3dxEmulator::new(RobotModel::P3dx);
        let mut out = Vec::new();
        emu.receive(&[0xFA, 0xFB, 0x03, 0x00, 0x00, 0x07, 0x55], 0.0, &mut out);
        assert!(out.is_empty());
        assert_eq!(emu.stats().checksum_errors, 1);
        assert_eq!(emu.stats().dropped_bytes, 7);
        // SYNC1 before SYNC0 is ignored and restarts the handshake.
        assert!(send(&mut emu, Command::Open, 0.0).is_empty());
        connect(&mut emu);
        let mut bad = Vec::new();
        packet::encode(id::VEL, &[0x3B, 0x01], &mut bad).unwrap();
        emu.receive(&bad, 0.0, &mut out);
        assert_eq!(emu.stats().bad_arguments, 1);
        let mut say = Vec::new();
        encode_int(id::SONAR, 1, &mut say);
        emu.receive(&say, 0.0, &mut out);
        assert_eq!(emu.stats().ignored_commands, 1);
    }

    #[test]
    fn two_sources_never_mix_half_packets() {
        let mut emu = P3dxEmulator::new(RobotModel::P3dx);
        connect(&mut emu);
        let (mut a, mut b, mut out) = (Vec::new(), Vec::new(), Vec::new());
        Command::Enable(true).encode(&mut a).unwrap();
        Command::Vel(150).encode(&mut b).unwrap();
        emu.receive_from(0, &a[..4], 0.0, &mut out);
        emu.receive_from(1, &b[..5], 0.0, &mut out);
        emu.receive_from(0, &a[4..], 0.0, &mut out);
        emu.receive_from(1, &b[5..], 0.0, &mut out);
        assert!(emu.motors_enabled());
        assert_eq!(emu.setpoint().0, 0.15);
        assert_eq!(emu.stats().checksum_errors, 0);
    }

    #[test]
    fn vel2_config_and_limits() {
        let mut emu = P3dxEmulator::new(RobotModel::P3dx);
        connect(&mut emu);
        send(&mut emu, Command::Vel2 { left: 10, right: 20 }, 0.0);
        let (v, w) = emu.commanded();
        assert!((v - 0.3).abs() < 1e-12, "{v}");
        assert!((w - 0.2 * 1e3 * 0.0056 / 2.0).abs() < 1e-9, "{w}");
        send(&mut emu, Command::SetMaxVel(250), 0.0);
        send(&mut emu, Command::Vel(400), 0.0);
        assert!((emu.setpoint().0 - 0.25).abs() < 1e-12);
        send(&mut emu, Command::SetAccel(-500), 0.0);
        assert!((emu.limits().linear_decel_mps2 - 0.5).abs() < 1e-12);
        let reply = packets(&send(&mut emu, Command::Config, 0.0));
        let config = ConfigPacket::decode(Packet { id: reply[0].0, data: &reply[0].1 }).unwrap();
        assert_eq!((config.subclass.as_str(), config.watchdog_ms, config.trans_vel_max), ("p3dx", 2000, 250));
        let mut quiet = EmulatorLimits::for_model(RobotModel::P3dx);
        quiet.close_after_silence_s = Some(5.0);
        let mut emu = P3dxEmulator::with_limits(RobotModel::P3dx, quiet);
        connect(&mut emu);
        emu.motion(5.5, 0.1);
        assert!(!emu.is_open());
    }

    /// Runs the servo for `seconds` in 10 ms steps from `t`; the distance and heading driven.
    fn drive(emu: &mut P3dxEmulator, t: &mut f64, seconds: f64) -> (f64, f64) {
        let (mut distance, mut heading) = (0.0, 0.0);
        let end = *t + seconds;
        while *t < end {
            *t += 0.01;
            let (v, w) = emu.motion(*t, 0.01);
            distance += v * 0.01;
            heading += w * 0.01;
            send(emu, Command::Pulse, *t);
        }
        (distance, heading)
    }

    #[test]
    fn move_head_and_dhead_land_on_their_goals_and_velocity_commands_end_them() {
        let mut emu = P3dxEmulator::new(RobotModel::P3dx);
        connect(&mut emu);
        let mut t = 0.0;
        send(&mut emu, Command::Enable(true), t);
        send(&mut emu, Command::Move(1000), t);
        assert!(emu.position_command_active());
        let (d, _) = drive(&mut emu, &mut t, 8.0);
        assert!((d - 1.0).abs() < 2e-3, "{d}");
        assert!(!emu.position_command_active() && emu.motion(t, 0.01) == (0.0, 0.0));
        send(&mut emu, Command::Head(90), t);
        let (_, h) = drive(&mut emu, &mut t, 5.0);
        assert!((h - 90f64.to_radians()).abs() < 0.5f64.to_radians(), "{}", h.to_degrees());
        send(&mut emu, Command::DeltaHead(-45), t);
        let (_, h) = drive(&mut emu, &mut t, 5.0);
        assert!((h + 45f64.to_radians()).abs() < 0.5f64.to_radians(), "{}", h.to_degrees());
        // Backwards, and a VEL half way ends the MOVE.
        send(&mut emu, Command::Move(-2000), t);
        drive(&mut emu, &mut t, 1.0);
        send(&mut emu, Command::Vel(0), t);
        assert!(!emu.position_command_active());
        let (d, _) = drive(&mut emu, &mut t, 3.0);
        assert!(d.abs() < 0.2, "{d}");
    }

    #[test]
    fn hostbaud_switches_the_host_line_until_the_session_closes() {
        let mut emu = P3dxEmulator::new(RobotModel::P3dx);
        connect(&mut emu);
        let config = |emu: &mut P3dxEmulator| {
            let reply = packets(&send(emu, Command::Config, 0.0));
            ConfigPacket::decode(Packet { id: reply[0].0, data: &reply[0].1 }).unwrap()
        };
        let c = config(&mut emu);
        assert!(c.autobaud && c.host_baud == 0);
        assert_eq!(emu.host_baud(), 9600);
        send(&mut emu, Command::HostBaud(2), 0.0);
        assert_eq!(emu.host_baud(), 38400);
        assert_eq!(config(&mut emu).host_baud, 2);
        send(&mut emu, Command::HostBaud(9), 0.0);
        assert_eq!((emu.host_baud(), emu.stats().bad_arguments), (38400, 1));
        send(&mut emu, Command::Close, 0.0);
        assert_eq!(emu.host_baud(), 9600);
    }
}
