//! The device emulators behind `mmae emulate`: one process that runs a simulated world in real
//! time behind an emulated P3-DX (ARCOS on a pty and on TCP) and an emulated LMS200 (on a pty).
//!
//! The production daemons open the ptys as they open the robot's serial ports, so the bytes
//! they exchange are the devices' own. Each loop iteration ([`Emulator::step`]) reads what the
//! clients sent, lets the device models answer, drives the simulated base with the velocity
//! the emulated firmware commands, and sends the laser's scans and the robot's SIPs when they
//! are due. Time comes from the caller, so a test can step the emulator on a simulated clock.
//!
//! The emulator reports on its standard output, one JSON object a line ([`Report`]): where the
//! devices are, a status every so often (pose, velocities, collisions, distance), and events
//! (a collision, the commanded velocity changing, the ARCOS connection opening). It takes
//! commands on its standard input, one a line ([`Control`]): fault switches per line, a status
//! request, quit.

pub mod arcos;
pub mod base;
pub mod faults;
pub mod lms200;
pub mod pty;
pub mod runner;
pub mod transmitter;

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};

use mmae_sim::geometry::Pose;
use mmae_sim::laser::{BEAMS, Laser, LaserConfig};
use mmae_sim::robot::VelocityCommand;
use mmae_sim::world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

use crate::arcos::{BaseState, P3dxEmulator, SimLaserRequest};
use crate::lms200::{Lms200Emulator, OutputTiming, SentScan};
use mmae_driver_bridge::arcos::model::RobotModel;
use mmae_driver_bridge::arcos::sim::{LaserPacket, SimStat};
use mmae_driver_bridge::lms200::BaudRate;
use base::SimulatedBase;
use faults::{Fault, LineFaults};
use glam::DVec2;
use pty::PtyPort;
use transmitter::Transmitter;

/// Parser of the P3-DX that TCP clients' bytes go to (the pty's is 0).
const TCP_SOURCE: usize = 1;

/// Battery voltage the emulated robot reports, volts (a charged P3-DX: 12-13 V).
const BATTERY_V: f64 = 12.6;

/// What to emulate and where.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// The world the robot drives in.
    pub world: World,
    /// Where the robot starts, in the world's frame.
    pub start: Pose,
    /// Standard deviation of the laser's range noise, metres.
    pub noise_sigma_m: f64,
    /// Seed of the laser noise and the line faults.
    pub seed: u64,
    /// Robot model whose conversion factors the emulated firmware uses and whose body
    /// (footprint about the axle, laser mounting) the simulated base has.
    pub model: RobotModel,
    /// Symlink to make to the LMS200's pty; `None`: no laser.
    pub lms_pty: Option<PathBuf>,
    /// When the LMS200 starts a scan telegram.
    pub lms_output: OutputTiming,
    /// Symlink to make to the P3-DX's pty; `None`: no serial P3-DX.
    pub arcos_pty: Option<PathBuf>,
    /// Address to serve ARCOS on over TCP (MobileSim's is 127.0.0.1:8101); `None`: no TCP.
    pub arcos_tcp: Option<SocketAddr>,
    /// How the simulated laser's packets go out, for tests of their receivers.
    pub sim_laser: SimLaserOptions,
}

/// How the simulator's laser packets (0x60, 0x61) go out: by default as MobileSim sends them,
/// the sweep the client asked for in as few packets as fit; the rest are for tests of a
/// receiver (a sweep over many packets, a packet lost, a simulator set up otherwise).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SimLaserOptions {
    /// Readings in one packet at most [default: as many as fit].
    pub packet_readings: Option<usize>,
    /// Leave out this packet (0-based) of every sweep.
    pub lose_packet: Option<usize>,
    /// Send this many readings a sweep whatever the client asked for (over the same field of
    /// view), as a simulator configured with another resolution does.
    pub readings: Option<usize>,
}

/// The serial line of one emulated device.
#[derive(Debug)]
struct Line {
    port: PtyPort,
    faults: LineFaults,
}

impl Line {
    fn open(path: &Path, seed: u64) -> io::Result<Line> {
        let port = PtyPort::open(Some(path))
            .map_err(|e| io::Error::new(e.kind(), format!("opening the pty {}: {e}", path.display())))?;
        Ok(Line { port, faults: LineFaults::new(seed) })
    }
}

/// The ARCOS server over TCP: one client at a time, a new one replaces the old (the robot has
/// one connection, as in MobileSim).
#[derive(Debug)]
struct TcpServer {
    listener: TcpListener,
    client: Option<TcpStream>,
}

/// The running emulator.
#[derive(Debug)]
pub struct Emulator {
    world: World,
    base: SimulatedBase,
    laser: Laser,
    rng: ChaCha8Rng,
    lms: Option<(Line, Lms200Emulator)>,
    p3dx: P3dxEmulator,
    arcos_line: Option<Line>,
    /// The P3-DX's bytes on their way out of its serial port, at its host rate.
    arcos_tx: Transmitter,
    arcos_tcp: Option<TcpServer>,
    /// Faults of the TCP connection (only hang-up and silence make sense there, but all apply).
    tcp_faults: LineFaults,
    last_step_s: f64,
    last_commanded: (f64, f64),
    was_open: bool,
    was_streaming: bool,
    was_in_watchdog: bool,
    counters: Counters,
    ranges: [f32; BEAMS],
    /// CLOCK_MONOTONIC at emulator time 0, for the stamps of the sweep reports.
    mono_origin_ns: u64,
    sim_laser: SimLaserOptions,
}

#[derive(Debug, Default, Clone, Copy)]
struct Counters {
    scans_sent: u64,
    sips_sent: u64,
    lms_bytes_in: u64,
    arcos_bytes_in: u64,
    tcp_clients: u64,
    sim_sweeps_sent: u64,
}

/// One line of the emulator's output.
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    /// Where the devices are; printed once at start.
    Ready(Value),
    /// The state of the world and the devices.
    Status(Value),
    /// Something happened.
    Event(Value),
    /// The answer to a control command.
    Reply(Value),
}

impl Report {
    /// The report as one JSON line, with `mono_ns` (CLOCK_MONOTONIC, as the daemons stamp
    /// their messages) so a test can line events up with its own clock.
    pub fn to_json_line(&self, mono_ns: u64) -> String {
        let (kind, value) = match self {
            Report::Ready(v) => ("ready", v),
            Report::Status(v) => ("status", v),
            Report::Event(v) => ("event", v),
            Report::Reply(v) => ("reply", v),
        };
        let mut object = match value {
            Value::Object(map) => map.clone(),
            other => {
                let mut map = serde_json::Map::new();
                map.insert("value".into(), other.clone());
                map
            }
        };
        object.insert("type".into(), kind.into());
        object.insert("mono_ns".into(), mono_ns.into());
        Value::Object(object).to_string()
    }
}

/// A command on the emulator's control input.
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// `fault lms|arcos FAULT...`: a fault switch on one line.
    Fault(Device, Fault),
    /// `status`: report the status now.
    Status,
    /// `quit`: stop the emulator.
    Quit,
}

/// Which emulated device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Device {
    /// The LMS200's line.
    Lms,
    /// The P3-DX's lines (pty and TCP).
    Arcos,
}

impl Control {
    /// Parses one control line.
    pub fn parse(line: &str) -> Result<Control, String> {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.first().copied() {
            Some("fault") => {
                let device = match words.get(1).copied() {
                    Some("lms") => Device::Lms,
                    Some("arcos") => Device::Arcos,
                    Some(other) => return Err(format!("unknown device {other:?}: expected lms or arcos")),
                    None => return Err("fault needs a device: lms or arcos".into()),
                };
                Ok(Control::Fault(device, Fault::parse(&words[2..])?))
            }
            Some("status") => Ok(Control::Status),
            Some("quit") | Some("exit") => Ok(Control::Quit),
            Some(other) => Err(format!("unknown command {other:?}: expected fault, status or quit")),
            None => Err("empty command".into()),
        }
    }
}

impl Emulator {
    /// Opens the endpoints and places the robot at the start.
    pub fn new(config: EmulatorConfig) -> io::Result<Emulator> {
        let lms = match &config.lms_pty {
            Some(path) => {
                Some((Line::open(path, config.seed ^ 0x1a5e)?, Lms200Emulator::with_timing(config.lms_output)))
            }
            None => None,
        };
        let arcos_line = match &config.arcos_pty {
            Some(path) => Some(Line::open(path, config.seed ^ 0xa3c0)?),
            None => None,
        };
        let arcos_tcp = match config.arcos_tcp {
            Some(address) => {
                let listener = TcpListener::bind(address)
                    .map_err(|e| io::Error::new(e.kind(), format!("listening on {address}: {e}")))?;
                listener.set_nonblocking(true)?;
                Some(TcpServer { listener, client: None })
            }
            None => None,
        };
        let laser = Laser::new(LaserConfig { noise_sigma_m: config.noise_sigma_m.max(0.0), ..LaserConfig::default() });
        Ok(Emulator {
            base: SimulatedBase::new(base::body_of(config.model), config.start),
            world: config.world,
            laser,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            lms,
            p3dx: P3dxEmulator::new(config.model),
            arcos_line,
            arcos_tx: Transmitter::new(),
            arcos_tcp,
            tcp_faults: LineFaults::new(config.seed ^ 0x7c9),
            last_step_s: 0.0,
            last_commanded: (0.0, 0.0),
            was_open: false,
            was_streaming: false,
            was_in_watchdog: false,
            counters: Counters::default(),
            ranges: [0.0; BEAMS],
            mono_origin_ns: 0,
            sim_laser: config.sim_laser,
        })
    }

    /// Where the devices are, for the `ready` report.
    pub fn endpoints(&self) -> Value {
        let path = |line: Option<&Line>| {
            line.map(|l| {
                json!({
                    "path": l.port.path().map(|p| p.display().to_string()),
                    "device": l.port.slave_path().map(|p| p.display().to_string()),
                })
            })
        };
        json!({
            "world": self.world.name,
            "lms_pty": path(self.lms.as_ref().map(|(line, _)| line)),
            "arcos_pty": path(self.arcos_line.as_ref()),
            "arcos_tcp": self.arcos_tcp.as_ref().and_then(|s| s.listener.local_addr().ok()).map(|a| a.to_string()),
            "start": [self.base.pose().x, self.base.pose().y, self.base.pose().theta.to_degrees()],
        })
    }

    /// Sets CLOCK_MONOTONIC at emulator time 0, so the sweep reports carry monotonic stamps
    /// comparable with the daemons'.
    pub fn set_mono_origin_ns(&mut self, mono_ns: u64) {
        self.mono_origin_ns = mono_ns;
    }

    /// The next time something is due on a line after `now_s`: the end of a telegram being sent
    /// (so its last byte is handed over on time) or the start of the next scan telegram.
    pub fn next_event_s(&self, now_s: f64) -> Option<f64> {
        let lms = self.lms.as_ref().and_then(|(_, device)| device.next_event_s(now_s));
        let arcos = self.arcos_tx.current_end_s();
        [lms, arcos].into_iter().flatten().reduce(f64::min)
    }

    /// The world the robot drives in.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The simulated base.
    pub fn base(&self) -> &SimulatedBase {
        &self.base
    }

    /// One iteration at emulator time `now_s` (seconds since start, never decreasing): serve
    /// the lines, drive the base, send what is due. Events are appended to `reports`.
    pub fn step(&mut self, now_s: f64, reports: &mut Vec<Report>) {
        self.serve_arcos(now_s, reports);
        self.apply_sim_pose(now_s, reports);
        let dt = (now_s - self.last_step_s).max(0.0);
        self.last_step_s = now_s;
        let (v, w) = self.p3dx.motion(now_s, dt);
        let collisions_before = self.base.collisions();
        self.base.step(&self.world.grid, VelocityCommand::new(v, w), dt, now_s);
        if self.base.collisions() > collisions_before {
            let p = self.base.pose();
            reports.push(Report::Event(json!({
                "event": "collision", "t_s": now_s, "collisions": self.base.collisions(),
                "pose": [p.x, p.y, p.theta.to_degrees()], "distance_m": self.base.distance_m(),
            })));
        }
        self.send_sips(now_s);
        self.flush_arcos_pty(now_s);
        self.serve_lms(now_s, reports);
        self.report_changes(now_s, reports);
    }

    /// Places the base where a SIM_SET_POSE said (millimetres and degrees of the world frame).
    fn apply_sim_pose(&mut self, now_s: f64, reports: &mut Vec<Report>) {
        if let Some((x_mm, y_mm, theta_deg)) = self.p3dx.take_sim_pose() {
            let pose = Pose::from_degrees(f64::from(x_mm) * 1e-3, f64::from(y_mm) * 1e-3, f64::from(theta_deg));
            self.base.place(pose);
            reports.push(Report::Event(json!({
                "event": "placed", "t_s": now_s, "pose": [pose.x, pose.y, pose.theta.to_degrees()],
            })));
        }
    }

    fn serve_arcos(&mut self, now_s: f64, reports: &mut Vec<Report>) {
        let mut buf = [0u8; 1024];
        let mut replies = Vec::new();
        if let Some(line) = &mut self.arcos_line {
            loop {
                let n = line.port.read(&mut buf).unwrap_or(0);
                if n == 0 {
                    break;
                }
                self.counters.arcos_bytes_in += n as u64;
                let heard = line.faults.to_device(&buf[..n]);
                // A controller at another rate than the host's hears framing errors only.
                if arcos_rates_agree(line.port.host_baud(), self.p3dx.host_baud()) {
                    self.p3dx.receive(heard, now_s, &mut replies);
                }
            }
        }
        if let Some(server) = &mut self.arcos_tcp {
            if let Ok((stream, peer)) = server.listener.accept() {
                let _ = stream.set_nonblocking(true);
                let _ = stream.set_nodelay(true);
                self.counters.tcp_clients += 1;
                reports.push(Report::Event(json!({"event": "tcp_client", "t_s": now_s, "peer": peer.to_string()})));
                server.client = Some(stream);
            }
            let mut lost = false;
            if let Some(client) = &mut server.client {
                loop {
                    match client.read(&mut buf) {
                        Ok(0) => {
                            lost = true;
                            break;
                        }
                        Ok(n) => {
                            self.counters.arcos_bytes_in += n as u64;
                            let heard = self.tcp_faults.to_device(&buf[..n]);
                            // A parser of its own, so half-packets of the two clients never mix.
                            self.p3dx.receive_from(TCP_SOURCE, heard, now_s, &mut replies);
                        }
                        Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                        Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                        Err(_) => {
                            lost = true;
                            break;
                        }
                    }
                }
            }
            if lost {
                server.client = None;
                reports.push(Report::Event(json!({"event": "tcp_client_gone", "t_s": now_s})));
            }
        }
        self.send_arcos(&replies, now_s);
    }

    /// Sends bytes of the P3-DX to every connected client: over TCP at once, through its
    /// faults; on the serial line at the controller's host rate (see [`flush_arcos_pty`]).
    ///
    /// [`flush_arcos_pty`]: Self::flush_arcos_pty
    fn send_arcos(&mut self, bytes: &[u8], now_s: f64) {
        if self.arcos_line.is_some() && !bytes.is_empty() {
            self.arcos_tx.send(bytes, self.p3dx.host_baud(), now_s);
        }
        if let Some(TcpServer { client: Some(client), .. }) = &mut self.arcos_tcp {
            let out = self.tcp_faults.from_device(bytes, now_s, true);
            if !out.is_empty()
                && client.write_all(&out).is_err()
                && let Some(server) = &mut self.arcos_tcp
            {
                server.client = None;
            }
        }
    }

    /// Writes the P3-DX's bytes that are on the serial line by `now_s`, through its faults.
    fn flush_arcos_pty(&mut self, now_s: f64) {
        let Some(line) = &mut self.arcos_line else { return };
        let mut out = Vec::new();
        let host = line.port.host_baud();
        let rng = &mut self.rng;
        self.arcos_tx.take_due_with_rate(now_s, |bytes, rate| {
            if arcos_rates_agree(host, rate) {
                out.extend_from_slice(bytes);
            } else {
                out.extend(bytes.iter().map(|_| rng.random::<u8>()));
            }
        });
        let out = line.faults.from_device(&out, now_s, self.arcos_tx.busy_until_s().is_none());
        if !out.is_empty() {
            let _ = line.port.write(&out);
        }
    }

    fn send_sips(&mut self, now_s: f64) {
        // Fault injection (garbage) needs a chance to run even when nothing is due.
        if !self.p3dx.sip_due(now_s) {
            self.send_arcos(&[], now_s);
            return;
        }
        let pose = self.base.pose();
        let (left, right) = self.base.wheel_velocities_mps(&self.p3dx.model().factors());
        let contact = self.base.in_contact();
        let state = BaseState {
            x_m: pose.x,
            y_m: pose.y,
            theta_rad: pose.theta,
            left_mps: left,
            right_mps: right,
            stall_left: contact,
            stall_right: contact,
            // Front or rear bumper, by the direction the robot was pushing.
            bumpers_front: if contact && self.p3dx.commanded().0 >= 0.0 { 0x1f } else { 0 },
            bumpers_rear: if contact && self.p3dx.commanded().0 < 0.0 { 0x1f } else { 0 },
            battery_v: BATTERY_V,
        };
        let mut sip = Vec::with_capacity(64);
        self.p3dx.send_sip(&state, now_s, &mut sip);
        self.counters.sips_sent += 1;
        // A simulator sends its laser and its true pose with each cycle, after the SIP.
        self.sim_packets(&mut sip);
        self.send_arcos(&sip, now_s);
    }

    /// The simulated laser's packets (when a client enabled it) and a SIMSTAT (when asked for),
    /// as MobileSim sends them, appended to `out`.
    fn sim_packets(&mut self, out: &mut Vec<u8>) {
        let pose = self.base.pose();
        let request = self.p3dx.sim_laser();
        if request.mode > 0 {
            let ranges_mm = self.sim_sweep_mm(&request);
            let extended = request.mode == 2;
            let total = ranges_mm.len().min(usize::from(u16::MAX)) as u16;
            let pose_fields = ((pose.x * 1e3) as i16, (pose.y * 1e3) as i16, pose.theta.to_degrees().round() as i16);
            let fit = LaserPacket::max_readings(extended);
            let per_packet = self.sim_laser.packet_readings.map_or(fit, |n| n.clamp(1, fit));
            for (k, chunk) in ranges_mm.chunks(per_packet).enumerate() {
                if self.sim_laser.lose_packet == Some(k) {
                    continue;
                }
                let first = (k * per_packet) as u16;
                let packet = LaserPacket { total, first, ranges_mm: chunk.to_vec(), extended };
                let _ = packet.encode(pose_fields, out);
            }
            self.counters.sim_sweeps_sent += 1;
        }
        if self.p3dx.take_sim_stat_due() {
            let stat = SimStat {
                sim_interval_ms: 100,
                real_interval_ms: 100,
                last_interval_ms: 100,
                x_mm: (pose.x * 1e3).round() as i32,
                y_mm: (pose.y * 1e3).round() as i32,
                z_mm: 0,
                theta_deg: pose.theta.to_degrees().round() as i32,
            };
            stat.encode(out);
        }
    }

    /// The readings of the sweep a client asked for, mm, "no return" as the maximum range.
    /// The standard 181 readings from -90 to +90 degrees come from the LMS200 model (with its
    /// noise); another sweep is cast ray by ray.
    fn sim_sweep_mm(&mut self, request: &SimLaserRequest) -> Vec<u16> {
        let pose = self.base.laser_pose();
        let max = self.laser.config().range_max_m;
        let to_mm = |r: f64| (r.clamp(0.0, max) * 1e3).round() as u16;
        if let Some(n) = self.sim_laser.readings {
            // A simulator set up with its own resolution: n readings over the field asked for.
            let (start, end) = (f64::from(request.fov_start_deg), f64::from(request.fov_end_deg));
            let step = if n > 1 { (end - start) / (n - 1) as f64 } else { 0.0 };
            return (0..n)
                .map(|i| {
                    let a = pose.theta + (start + step * i as f64).to_radians();
                    to_mm(mmae_sim::laser::cast_ray(
                        &self.world.grid,
                        pose.position(),
                        DVec2::new(a.cos(), a.sin()),
                        max,
                    ))
                })
                .collect();
        }
        if *request == (SimLaserRequest { mode: request.mode, ..SimLaserRequest::default() }) {
            self.laser.scan_noisy(&self.world.grid, &pose, &mut self.rng, &mut self.ranges);
            return self.ranges.iter().map(|&r| to_mm(f64::from(r))).collect();
        }
        request
            .angles_deg()
            .map(|deg| {
                let a = pose.theta + f64::from(deg).to_radians();
                to_mm(mmae_sim::laser::cast_ray(&self.world.grid, pose.position(), DVec2::new(a.cos(), a.sin()), max))
            })
            .collect()
    }

    fn serve_lms(&mut self, now_s: f64, reports: &mut Vec<Report>) {
        let Some((line, device)) = &mut self.lms else { return };
        // A host at another rate than the scanner's is not understood and hears noise. The rate
        // is the one in force when the bytes are on the line: a reply to a rate change still
        // goes out at the old rate (the device model switches after its reply).
        let mut buf = [0u8; 1024];
        loop {
            let n = line.port.read(&mut buf).unwrap_or(0);
            if n == 0 {
                break;
            }
            self.counters.lms_bytes_in += n as u64;
            let heard = line.faults.to_device(&buf[..n]);
            // A device at another rate hears framing errors and does not answer.
            if lms_rates_agree(line.port.host_baud(), device.baud_rate()) {
                device.receive(heard, now_s);
            }
        }
        // Every sweep whose telegram is due starts now (a late step catches up on its start).
        while let Some(sweep) = device.next_sweep(now_s).filter(|s| s.start_s <= now_s) {
            let laser = self.base.laser_pose();
            self.laser.scan_noisy(&self.world.grid, &laser, &mut self.rng, &mut self.ranges);
            // The simulator reads "no return" as its maximum range; the LMS200 has a code for it.
            let max = self.laser.config().range_max_m as f32;
            for r in &mut self.ranges {
                if *r >= max {
                    *r = f32::INFINITY;
                }
            }
            if line.faults.dazzle {
                self.ranges.fill(f32::NAN);
            }
            let sent = device.send_scan(sweep, &self.ranges);
            self.counters.scans_sent += 1;
            reports.push(Report::Event(scan_report(&sent, self.mono_origin_ns)));
        }
        let mut out = Vec::new();
        let host = line.port.host_baud();
        let rng = &mut self.rng;
        device.transmit_with_rate(now_s, |bytes, rate| {
            if lms_rates_agree(host, rate) {
                out.extend_from_slice(bytes);
            } else {
                // Bytes at another rate than the host's arrive as noise of about their length.
                out.extend(bytes.iter().map(|_| rng.random::<u8>()));
            }
        });
        let out = line.faults.from_device(&out, now_s, device.line_idle());
        if !out.is_empty() {
            let _ = line.port.write(&out);
        }
        let streaming = device.is_streaming();
        if streaming != self.was_streaming {
            self.was_streaming = streaming;
            reports.push(Report::Event(json!({
                "event": if streaming { "lms_streaming" } else { "lms_idle" },
                "t_s": now_s, "baud": device.baud_rate(), "output": device.timing().name(),
            })));
        }
    }

    fn report_changes(&mut self, now_s: f64, reports: &mut Vec<Report>) {
        let commanded = self.p3dx.commanded();
        if commanded != self.last_commanded {
            self.last_commanded = commanded;
            reports.push(Report::Event(json!({
                "event": "commanded", "t_s": now_s, "linear_mps": commanded.0, "angular_rps": commanded.1,
                "stop": commanded == (0.0, 0.0),
            })));
        }
        let in_watchdog = self.p3dx.in_watchdog();
        if in_watchdog != self.was_in_watchdog {
            self.was_in_watchdog = in_watchdog;
            // The firmware stops the motors by itself: no packet from the client for 2 s.
            reports.push(Report::Event(json!({
                "event": if in_watchdog { "firmware_watchdog" } else { "firmware_watchdog_cleared" }, "t_s": now_s,
            })));
        }
        let open = self.p3dx.is_open();
        if open != self.was_open {
            self.was_open = open;
            reports
                .push(Report::Event(json!({"event": if open { "arcos_open" } else { "arcos_closed" }, "t_s": now_s})));
        }
    }

    /// Applies a control command at `now_s`; the reply to print.
    pub fn control(&mut self, control: &Control, now_s: f64) -> Report {
        match control {
            Control::Status => Report::Status(self.status(now_s)),
            Control::Quit => Report::Reply(json!({"ok": true, "command": "quit"})),
            Control::Fault(device, fault) => match self.apply_fault(*device, *fault, now_s) {
                Ok(()) => {
                    Report::Reply(json!({"ok": true, "command": format!("fault {} {fault}", device_name(*device))}))
                }
                Err(e) => Report::Reply(json!({"ok": false, "error": e})),
            },
        }
    }

    fn apply_fault(&mut self, device: Device, fault: Fault, now_s: f64) -> Result<(), String> {
        let lines: Vec<&mut LineFaults> = match device {
            Device::Lms => match &mut self.lms {
                Some((line, _)) => vec![&mut line.faults],
                None => return Err("no LMS200 is emulated (start with --lms-pty)".into()),
            },
            Device::Arcos => {
                if self.arcos_line.is_none() && self.arcos_tcp.is_none() {
                    return Err("no P3-DX is emulated (start with --arcos-pty or --arcos-tcp)".into());
                }
                let mut v = vec![&mut self.tcp_faults];
                if let Some(line) = &mut self.arcos_line {
                    v.push(&mut line.faults);
                }
                v
            }
        };
        for faults in lines {
            match fault {
                Fault::Drop(p) => faults.drop_probability = p,
                Fault::Corrupt(p) => faults.corrupt_probability = p,
                Fault::Garbage(on) => faults.garbage = on,
                Fault::Stall(s) => faults.stalled_until_s = now_s + s,
                Fault::Silent(on) => faults.silent = on,
                Fault::Dazzle(on) => faults.dazzle = on,
                Fault::Clear => faults.clear(),
                Fault::HangUp | Fault::PlugIn => {}
            }
        }
        let plug = |port: &mut PtyPort, fault: Fault| -> Result<(), String> {
            match fault {
                Fault::HangUp => port.hang_up(),
                Fault::PlugIn | Fault::Clear => port.plug_in().map_err(|e| format!("plugging the pty in: {e}"))?,
                _ => {}
            }
            Ok(())
        };
        match device {
            Device::Lms => {
                if let Some((line, _)) = &mut self.lms {
                    plug(&mut line.port, fault)?;
                }
            }
            Device::Arcos => {
                if let Some(line) = &mut self.arcos_line {
                    plug(&mut line.port, fault)?;
                }
                if fault == Fault::HangUp {
                    // What was on its way out of the unplugged port is lost.
                    self.arcos_tx.clear(now_s);
                }
                if fault == Fault::HangUp
                    && let Some(server) = &mut self.arcos_tcp
                {
                    server.client = None;
                }
            }
        }
        Ok(())
    }

    /// The state of the world and the devices at `now_s`.
    pub fn status(&self, now_s: f64) -> Value {
        let p = self.base.pose();
        let v = self.base.velocity();
        let lms = self.lms.as_ref().map(|(line, device)| {
            json!({
                "streaming": device.is_streaming(), "baud": device.baud_rate(), "host_baud": line.port.host_baud(),
                "plugged_in": line.port.is_plugged_in(), "faults": line.faults.any(now_s),
                "bytes_in": self.counters.lms_bytes_in, "scans_sent": self.counters.scans_sent,
                "dropped": line.faults.dropped, "corrupted": line.faults.corrupted, "injected": line.faults.injected,
            })
        });
        let arcos_faults = self.arcos_line.as_ref().map(|l| &l.faults).unwrap_or(&self.tcp_faults);
        json!({
            "t_s": now_s,
            "pose": [p.x, p.y, p.theta.to_degrees()],
            "velocity": [v.linear_mps, v.angular_rps],
            "commanded": [self.p3dx.commanded().0, self.p3dx.commanded().1],
            "collisions": self.base.collisions(),
            "first_collision_s": self.base.first_collision_s(),
            "in_contact": self.base.in_contact(),
            "distance_m": self.base.distance_m(),
            "arcos": {
                "open": self.p3dx.is_open(), "motors_enabled": self.p3dx.motors_enabled(),
                "firmware_watchdog": self.p3dx.in_watchdog(),
                "plugged_in": self.arcos_line.as_ref().map(|l| l.port.is_plugged_in()),
                "tcp_client": self.arcos_tcp.as_ref().map(|s| s.client.is_some()),
                "bytes_in": self.counters.arcos_bytes_in, "sips_sent": self.counters.sips_sent,
                "sim_laser_sweeps_sent": self.counters.sim_sweeps_sent,
                "faults": arcos_faults.any(now_s), "dropped": arcos_faults.dropped,
                "corrupted": arcos_faults.corrupted, "injected": arcos_faults.injected,
            },
            "lms": lms,
        })
    }
}

fn device_name(device: Device) -> &'static str {
    match device {
        Device::Lms => "lms",
        Device::Arcos => "arcos",
    }
}

/// Whether a host whose line is set to `host` (as its termios says) understands a scanner
/// talking at `device`. Only a definite other LMS200 rate is a mismatch: a pseudo-terminal
/// carries bytes at any rate and may report a rate the scanner does not have (or none), which
/// is taken as agreeing.
fn lms_rates_agree(host: Option<u32>, device: u32) -> bool {
    match host {
        Some(rate) if rate == device => true,
        Some(rate) => BaudRate::from_bits_per_second(rate).is_none(),
        None => false,
    }
}

/// The report of one scan telegram: which sweep, when it was measured and when it was on the
/// line, in emulator seconds and, for the measurement, CLOCK_MONOTONIC.
fn scan_report(sent: &SentScan, mono_origin_ns: u64) -> Value {
    json!({
        "event": "scan", "sweep": sent.sweep.index, "measured_s": sent.sweep.measured_s,
        "measured_mono_ns": mono_origin_ns + (sent.sweep.measured_s * 1e9).round() as u64,
        "start_s": sent.sweep.start_s, "end_s": sent.end_s, "baud": sent.baud,
    })
}

/// Whether a host whose serial line is set to `host` understands the P3-DX talking at
/// `device`; as for the scanner, only a definite other ARCOS host rate is a mismatch.
fn arcos_rates_agree(host: Option<u32>, device: u32) -> bool {
    match host {
        Some(rate) if rate == device => true,
        Some(rate) => !mmae_driver_bridge::arcos::command::id::HOST_BAUD_RATES.contains(&rate),
        None => false,
    }
}
