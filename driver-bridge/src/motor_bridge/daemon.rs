//! The daemon's loop: the link to the robot, iceoryx2 in and out, status, shutdown.
//!
//! One thread. Each pass reads the link (waiting at most [`LINK_READ_TIMEOUT`]), feeds the bytes
//! to the [`Connection`], drains the command queue without waiting, decides with the
//! [`CommandWatchdog`], and sends: at once when a command arrives or the decision changes, else
//! once per output cycle. So a stale command is noticed within one pass (10 ms) of going stale.
//! Losing the link (unplugged adapter, closed pty, closed socket), a failed handshake and
//! silent SIPs all end in the same place: the link is closed and reopened with backoff, the
//! status says Degraded, and odometry starts a new frame.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::prelude::{Node, ipc};
use mmae_daemon::{Every, Notifier, Period};
use mmae_ipc::clock::Clock;
use mmae_ipc::{
    ControlMode, GroundTruth, LaserScan, LifecycleState, NodeStatus, Odometry, Publisher, Services, Subscriber, Topic,
    VelocityCommand, cmd_flags, create_node, node_names, open_cmd_vel, open_cmd_vel_executed, open_ground_truth,
    open_odom, open_scan, open_status, status_flags,
};

use crate::arcos::{ConversionFactors, OdometryIntegrator};
use crate::backoff::Backoff;
use crate::link::{Endpoint, Link};

use super::config::{BridgeConfig, ConfigError};
use super::connection::{Connection, Event, RobotIdentity};
use super::controller_watch::ControllerWatch;
use super::limits::VelocityLimiter;
use super::odom::{OdomContext, odometry_from_sip};
use super::output::{Output, OutputPolicy, to_arcos_units};
use super::sim_laser::{self, SimLaser};
use super::watchdog::{CommandWatchdog, Decision};
use crate::arcos::ModelSetting;

/// Longest wait for bytes from the robot in one pass of the loop.
pub const LINK_READ_TIMEOUT: Duration = Duration::from_millis(10);
/// A stop is repeated for this long before the bridge falls back to PULSEs.
const HOLD_ZERO_NS: u64 = 1_000_000_000;
/// Status reports go out this often.
const STATUS_PERIOD_NS: u64 = 1_000_000_000;
/// With `sim_laser`, a connection that brings no sweep for this long after opening is not a
/// simulator's (or its laser is off): said once per connection.
const SIM_LASER_SILENT_NS: u64 = 2_000_000_000;
/// A refused sweep is logged at most this often.
const SIM_REFUSAL_LOG_NS: u64 = 5_000_000_000;

/// Errors setting up the daemon.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The iceoryx2 node could not be created.
    #[error("cannot create the iceoryx2 node: {0}")]
    Node(String),
    /// A service could not be opened.
    #[error(transparent)]
    Open(#[from] mmae_ipc::OpenError),
    /// A port could not be created.
    #[error("{0}")]
    Port(String),
    /// The configuration is unusable.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// The daemon's iceoryx2 ports.
pub struct Ports {
    /// Keeps the node alive; other processes see it in `Node::list`.
    pub node: Node<ipc::Service>,
    /// The command service: its nodes are the controllers this bridge obeys.
    pub cmd_vel: Topic<VelocityCommand>,
    /// Commands in.
    pub commands: Subscriber<VelocityCommand>,
    /// Odometry out.
    pub odometry: Publisher<Odometry>,
    /// What was sent to the robot each time (mmae/cmd_vel_executed), for recorders.
    pub executed: Publisher<VelocityCommand>,
    /// Status out.
    pub status: Publisher<NodeStatus>,
    /// With `sim_laser`: the simulator's laser and true pose out.
    pub sim: Option<SimPorts>,
}

/// Where a simulator's laser and true pose go.
pub struct SimPorts {
    /// The sweeps, as scans (mmae/scan).
    pub scans: Publisher<LaserScan>,
    /// SIMSTAT's true pose (mmae/ground_truth).
    pub truth: Publisher<GroundTruth>,
}

impl Ports {
    /// Opens every service under `services`, with iceoryx2's signal handling off (the daemon
    /// handles SIGTERM itself, so it can stop and close the robot first); with `sim_laser`,
    /// the scan and ground-truth services too.
    pub fn open(services: &Services, sim_laser: bool) -> Result<Self, DaemonError> {
        let node = create_node(Some(node_names::MOTOR_BRIDGE)).map_err(|e| DaemonError::Node(e.to_string()))?;
        let cmd_vel = open_cmd_vel(&node, services)?;
        let commands = cmd_vel.subscriber().map_err(|e| DaemonError::Port(e.to_string()))?;
        let odometry = open_odom(&node, services)?.publisher().map_err(|e| DaemonError::Port(e.to_string()))?;
        let status = open_status(&node, services)?.publisher().map_err(|e| DaemonError::Port(e.to_string()))?;
        let executed =
            open_cmd_vel_executed(&node, services)?.publisher().map_err(|e| DaemonError::Port(e.to_string()))?;
        let port = |e: &dyn std::fmt::Display| DaemonError::Port(e.to_string());
        let sim = match sim_laser {
            false => None,
            true => Some(SimPorts {
                scans: open_scan(&node, services)?.publisher().map_err(|e| port(&e))?,
                truth: open_ground_truth(&node, services)?.publisher().map_err(|e| port(&e))?,
            }),
        };
        Ok(Self { node, cmd_vel, commands, odometry, executed, status, sim })
    }
}

/// Counters reported in the status.
#[derive(Debug, Clone, Copy, Default)]
struct Counters {
    cycles: u64,
    faults: u64,
    reconnects: u64,
    messages_in: u64,
    messages_out: u64,
    odom_seq: u64,
    links_opened: u64,
}

/// The running bridge.
pub struct Bridge<'p, C: Clock> {
    config: BridgeConfig,
    endpoint: Endpoint,
    factors: ConversionFactors,
    ports: &'p Ports,
    clock: C,
    link: Option<Link>,
    conn: Connection,
    backoff: Backoff,
    watchdog: CommandWatchdog,
    limiter: VelocityLimiter,
    policy: OutputPolicy,
    integrator: OdometryIntegrator,
    identity: Option<RobotIdentity>,
    /// Why the robot was refused (its model disagrees with the configured one); the loop ends.
    refusal: Option<String>,
    /// The rate HOSTBAUD last switched the line to: after a loss the robot may still be there.
    switched_baud: Option<u32>,
    /// Open the next link at `switched_baud` rather than the configured rate.
    open_at_switched: bool,
    ever_open: bool,
    /// Lists the nodes at the command service on a thread of its own (iceoryx2 reads files
    /// and allocates for that) and counts the controller's deaths.
    controller_watch: ControllerWatch,
    /// The watch's count of deaths the loop has acted on.
    controller_deaths: u64,
    status: NodeStatus,
    counters: Counters,
    decision: Decision,
    out: Vec<u8>,
    events: Vec<Event>,
    read_buf: [u8; 512],
    cycle: Period,
    last_output_ns: u64,
    status_every: Every,
    fault_log_every: Every,
    /// Mode of the newest command, carried into the executed commands.
    last_mode: u8,
    executed_seq: u64,
    /// With `sim_laser`: the simulator's sweeps and true pose.
    sim: Option<SimLaser>,
    /// Where to place a simulated robot (SIM_SET_POSE) when the first connection opens.
    sim_start: Option<(f64, f64, f64)>,
    /// When the connection opened and whether a sweep came since, for the silent-laser warning.
    opened_ns: u64,
    sweeps_at_open: Option<u64>,
    last_sim_log_ns: Option<u64>,
    /// Velocities of the last SIP, for the ground truth.
    last_velocity: (f32, f32),
    /// systemd's notify socket, opened once: WATCHDOG=1 and STATUS= from fixed buffers.
    notifier: Notifier,
}

fn ns(seconds: f64) -> u64 {
    (seconds * 1e9) as u64
}

impl<'p, C: Clock> Bridge<'p, C> {
    /// A bridge that will open `config.port`; nothing is opened until [`step`](Self::step).
    pub fn new(config: BridgeConfig, ports: &'p Ports, clock: C) -> Result<Self, DaemonError> {
        config.validate()?;
        let endpoint = config.endpoint()?;
        let now = clock.now_ns();
        let c = config.connection;
        let controller_watch = ControllerWatch::start(
            *ports.cmd_vel.names(),
            config.watchdog.controller_node.clone(),
            Duration::from_secs_f64(config.watchdog.node_check_period_s),
        )
        .map_err(DaemonError::Node)?;
        // Until the robot says what it is, the configured model or, for auto, the P3-DX's.
        let factors = match config.model {
            ModelSetting::Fixed(model) => model.factors(),
            ModelSetting::Auto => crate::arcos::RobotModel::P3dx.factors(),
        };
        Ok(Self {
            endpoint,
            factors,
            ports,
            link: None,
            conn: Connection::new(c),
            backoff: Backoff::new(
                Duration::from_secs_f64(c.reconnect_initial_s),
                Duration::from_secs_f64(c.reconnect_max_s),
            ),
            watchdog: CommandWatchdog::new(ns(config.watchdog.command_timeout_s)),
            limiter: VelocityLimiter::new(config.limits),
            policy: OutputPolicy::new(ns(c.pulse_period_s), HOLD_ZERO_NS),
            integrator: OdometryIntegrator::new(factors),
            identity: None,
            refusal: None,
            switched_baud: None,
            open_at_switched: false,
            ever_open: false,
            controller_watch,
            controller_deaths: 0,
            status: NodeStatus::new(node_names::MOTOR_BRIDGE, std::process::id(), now),
            counters: Counters::default(),
            decision: Decision::Stop(super::watchdog::StopReason::NoCommand),
            out: Vec::with_capacity(256),
            events: Vec::with_capacity(16),
            read_buf: [0; 512],
            cycle: Period::new(ns(config.period_s), now),
            last_output_ns: now,
            status_every: Every::since(STATUS_PERIOD_NS, 0),
            fault_log_every: Every::since(1_000_000_000, 0),
            last_mode: ControlMode::External as u8,
            executed_seq: 0,
            sim: config.sim_laser.then(SimLaser::new),
            sim_start: None,
            opened_ns: now,
            sweeps_at_open: None,
            last_sim_log_ns: None,
            last_velocity: (0.0, 0.0),
            notifier: Notifier::from_env(),
            clock,
            config,
        })
    }

    /// Places the simulated robot at `x_m`, `y_m`, `theta_rad` (SIM_SET_POSE) when the first
    /// connection opens; later reconnections leave it where it is.
    pub fn place_simulated_robot(&mut self, x_m: f64, y_m: f64, theta_rad: f64) {
        self.sim_start = Some((x_m, y_m, theta_rad));
    }

    /// Runs until `terminate` is set, then stops and closes the robot; returns
    /// [`shutdown`](Self::shutdown)'s answer.
    pub fn run(&mut self, terminate: &AtomicBool) -> bool {
        self.publish_status(self.clock.now_ns(), Some(LifecycleState::Starting));
        while !terminate.load(Ordering::Relaxed) && self.refusal.is_none() {
            self.step();
        }
        self.shutdown()
    }

    /// Why the robot was refused, if it was: its model disagrees with the configured one. The
    /// loop has ended and the robot was closed; the process should exit with this error.
    pub fn refusal(&self) -> Option<&str> {
        self.refusal.as_deref()
    }

    /// One pass of the loop.
    pub fn step(&mut self) {
        let now = self.clock.now_ns();
        if self.link.is_none() {
            self.try_open(now);
        }
        let read = match &mut self.link {
            Some(link) => link.read(&mut self.read_buf).map_err(|e| format!("lost {}: {e}", link.describe())),
            None => {
                std::thread::sleep(self.backoff.remaining(now).clamp(Duration::from_millis(1), LINK_READ_TIMEOUT));
                Ok(0)
            }
        };
        let received = read.unwrap_or_else(|why| {
            self.lose_link(&why);
            0
        });
        let now = self.clock.now_ns();
        if received > 0 {
            self.conn.receive(&self.read_buf[..received], now, &mut self.out, &mut self.events);
        }
        self.conn.poll(now, &mut self.out, &mut self.events);
        self.handle_events(now);
        let new_command = self.drain_commands(now);
        self.check_controller(now);
        self.drive(now, new_command);
        self.check_sim_laser(now);
        self.flush();
        if self.status_every.is_due(now) {
            self.publish_status(now, None);
        }
    }

    /// Stops the robot and closes the connection (VEL 0, RVEL 0, ENABLE 0, CLOSE), and reports
    /// Stopped. Returns whether the robot was open and the packets were written.
    pub fn shutdown(&mut self) -> bool {
        let was_open = self.conn.is_open();
        self.out.clear();
        self.conn.close(&mut self.out);
        let mut delivered = false;
        if let Some(link) = &mut self.link
            && !self.out.is_empty()
        {
            delivered = link.write_all(&self.out).is_ok();
        }
        self.out.clear();
        self.link = None;
        let now = self.clock.now_ns();
        self.publish_status(now, Some(LifecycleState::Stopped));
        self.notifier.stopping("stopped");
        was_open && delivered
    }

    /// Whether the robot connection is open.
    pub fn is_connected(&self) -> bool {
        self.conn.is_open()
    }

    /// A one-line summary for logs and systemd's STATUS=.
    pub fn summary(&self) -> String {
        Summary(self).to_string()
    }

    /// Tells systemd the bridge is up (READY=1, with a status line).
    pub fn notify_ready(&mut self, text: &str) {
        self.notifier.ready(text);
    }

    fn try_open(&mut self, now: u64) {
        if !self.backoff.ready(now) {
            return;
        }
        let baud = match (self.open_at_switched, self.switched_baud) {
            (true, Some(switched)) => switched,
            _ => self.config.baud,
        };
        match Link::open(&self.endpoint, baud, LINK_READ_TIMEOUT) {
            Ok(mut link) => {
                let _ = link.clear_input();
                tracing::info!(link = %link.describe(), "link open, syncing with the robot");
                self.counters.links_opened += 1;
                if self.counters.links_opened > 1 {
                    self.counters.reconnects += 1;
                }
                let line_baud = link.baud_rate();
                self.link = Some(link);
                self.conn.start(now, line_baud, &mut self.out);
            }
            Err(e) => {
                self.backoff.failed(now);
                let message = format!("cannot open {}: {e}", self.endpoint);
                // The backoff bounds this to one line per attempt, at most every few seconds.
                tracing::warn!("{message}; retrying in {:?}", self.backoff.remaining(now));
                self.status.set_last_error(&message);
            }
        }
    }

    fn lose_link(&mut self, why: &str) {
        tracing::warn!("{why}; the robot is stopped by its firmware watchdog, reconnecting");
        self.status.set_last_error(why);
        self.counters.faults += 1;
        self.link = None;
        self.conn.drop_link();
        self.out.clear();
        self.backoff.failed(self.clock.now_ns());
        self.integrator.reset();
        self.limiter.reset();
        self.policy.reset();
        if let Some(sim) = &mut self.sim {
            sim.reset();
        }
    }

    fn log_fault(&mut self, now: u64, message: std::fmt::Arguments<'_>) {
        self.counters.faults += 1;
        if self.fault_log_every.take(now) {
            tracing::warn!("{message}");
        } else {
            tracing::debug!("{message}");
        }
    }

    fn handle_events(&mut self, now: u64) {
        let mut events = std::mem::take(&mut self.events);
        for event in events.drain(..) {
            match event {
                Event::Sip(sip) => {
                    self.counters.messages_in += 1;
                    self.counters.odom_seq += 1;
                    let ctx = OdomContext {
                        stamp_ns: now,
                        seq: self.counters.odom_seq,
                        watchdog_stopped: self.decision.watchdog_stopped(),
                        emulated: self.identity.as_ref().is_some_and(RobotIdentity::is_emulated),
                        low_battery_v: self.config.low_battery_v,
                    };
                    let msg = odometry_from_sip(&sip, &mut self.integrator, &self.factors, &ctx);
                    if let Some(sim) = &mut self.sim {
                        sim.on_sip(&sip);
                        self.last_velocity = (msg.linear_mps, msg.angular_rps);
                    }
                    match self.ports.odometry.send(&msg) {
                        Ok(_) => self.counters.messages_out += 1,
                        Err(e) => self.log_fault(now, format_args!("publishing odometry: {e}")),
                    }
                }
                Event::StillOpen => {
                    tracing::warn!("the robot is still open from an earlier session: closing it and syncing again");
                }
                Event::Identified(identity) => {
                    tracing::info!(
                        name = %identity.name,
                        class = %identity.class,
                        subclass = %identity.subclass,
                        emulated = identity.is_emulated(),
                        "robot answered the handshake, opening"
                    );
                    self.use_model_of(&identity.subclass);
                    self.identity = Some(identity);
                }
                Event::Opened => {
                    tracing::info!("robot open: SIPs flowing");
                    self.ever_open = true;
                    self.backoff.succeeded();
                    self.integrator.reset();
                    self.limiter.reset();
                    self.policy.reset();
                    self.status.set_last_error("");
                    self.start_simulator(now);
                    self.publish_status(now, None);
                }
                Event::Config(c) => {
                    tracing::info!(
                        subclass = %c.subclass,
                        serial = %c.serial,
                        watchdog_ms = c.watchdog_ms,
                        trans_vel_max = c.trans_vel_max,
                        rot_vel_max = c.rot_vel_max,
                        autobaud = c.autobaud,
                        "robot configuration"
                    );
                    self.use_model_of(&c.subclass);
                }
                Event::SetBaud { baud, reverting } => self.set_line_baud(baud, reverting),
                Event::CloseAtEveryRate => self.close_at_every_rate(),
                Event::BaudSwitched { baud } => {
                    tracing::info!("the robot answers at {baud} baud");
                    self.switched_baud = Some(baud);
                }
                Event::Failed(failure) => {
                    if matches!(failure, super::connection::Failure::NoAnswer { .. }) && self.switched_baud.is_some() {
                        // The robot may still be at the rate HOSTBAUD set: try there, then back.
                        self.open_at_switched = !self.open_at_switched;
                    }
                    let text = format!("connection to {} failed: {failure}", self.endpoint);
                    self.lose_link(&text);
                }
                Event::Frame(e) => self.log_fault(now, format_args!("{e}")),
                Event::BadSip(e) => self.log_fault(now, format_args!("{e}")),
                Event::BadConfig(e) => self.log_fault(now, format_args!("{e}")),
                Event::SimLaser(packet) => self.on_sim_laser(&packet, now),
                Event::SimStat(stat) => self.on_sim_stat(&stat, now),
                Event::BadSimPacket(e) => self.log_fault(now, format_args!("{e}")),
            }
        }
        self.events = events;
    }

    /// With `sim_laser`, on opening: sets the simulator's laser up and asks for its true pose;
    /// places the robot on the first connection if asked to.
    fn start_simulator(&mut self, now: u64) {
        let Some(sim) = &self.sim else { return };
        sim_laser::encode_setup(&mut self.out);
        self.opened_ns = now;
        self.sweeps_at_open = Some(sim.sweeps + sim.refused);
        if let Some((x, y, theta)) = self.sim_start.take() {
            tracing::info!("placing the simulated robot at ({x:.3} m, {y:.3} m, {:.1} deg)", theta.to_degrees());
            sim_laser::encode_place(x, y, theta, &mut self.out);
        }
        tracing::info!("asked the simulator for its laser (-90..+90 degrees at 1 degree) and true pose");
    }

    fn on_sim_laser(&mut self, packet: &crate::arcos::sim::LaserPacket, now: u64) {
        let (Some(sim), Some(ports)) = (&mut self.sim, &self.ports.sim) else { return };
        let mut refused = None;
        let mut failed = None;
        let mut sent = 0;
        sim.on_packet(packet, now, |update| match update {
            Ok(scan) => match ports.scans.send(scan) {
                Ok(_) => sent += 1,
                Err(e) => failed = Some(e.to_string()),
            },
            Err(wrong) => refused = Some(wrong),
        });
        self.counters.messages_out += sent;
        if let Some(e) = failed {
            self.log_fault(now, format_args!("publishing the simulator's scan: {e}"));
        }
        if let Some(wrong) = refused {
            self.counters.faults += 1;
            let message = format!("refusing the simulator's laser: {wrong}");
            self.status.set_last_error(&message);
            if self.last_sim_log_ns.is_none_or(|t| now.saturating_sub(t) >= SIM_REFUSAL_LOG_NS) {
                tracing::error!("{message} (this is said at most every 5 s; the controller gets no scans)");
                self.last_sim_log_ns = Some(now);
            }
        }
    }

    fn on_sim_stat(&mut self, stat: &crate::arcos::sim::SimStat, now: u64) {
        let (Some(sim), Some(ports)) = (&mut self.sim, &self.ports.sim) else { return };
        let (v, w) = self.last_velocity;
        let truth = sim.truth_of(stat, now, v, w);
        if let Err(e) = ports.truth.send(&truth) {
            self.log_fault(now, format_args!("publishing the simulator's true pose: {e}"));
        }
    }

    /// Says once per connection when `sim_laser` is on and no sweep comes.
    fn check_sim_laser(&mut self, now: u64) {
        let (Some(sim), Some(at_open)) = (&self.sim, self.sweeps_at_open) else { return };
        if sim.sweeps + sim.refused > at_open {
            self.sweeps_at_open = None;
        } else if self.conn.is_open() && now.saturating_sub(self.opened_ns) > SIM_LASER_SILENT_NS {
            let message = format!(
                "sim_laser is on but {} sent no laser sweep in {} s: is it MobileSim/AMRISim with a laser?",
                self.endpoint,
                SIM_LASER_SILENT_NS / 1_000_000_000
            );
            tracing::warn!("{message}");
            self.status.set_last_error(&message);
            self.sweeps_at_open = None;
        }
    }

    /// Takes the conversion factors of the model the robot reports, or refuses the robot if
    /// it disagrees with a fixed model (the loop then closes it and ends).
    fn use_model_of(&mut self, subclass: &str) {
        match self.config.model.resolve(subclass) {
            Ok(model) => {
                if model.factors() != self.factors {
                    tracing::info!("driving the robot as a {model} (the subclass it reports)");
                    self.factors = model.factors();
                    self.integrator = OdometryIntegrator::new(self.factors);
                }
            }
            Err(why) => {
                tracing::error!("refusing the robot: {why}");
                self.status.set_last_error(&why);
                self.conn.close(&mut self.out);
                self.flush();
                self.refusal = Some(why);
            }
        }
    }

    /// Sends CLOSE at every host rate but the line's, then returns to it: a robot left open at
    /// another rate by an earlier session closes and comes back at its default rate.
    fn close_at_every_rate(&mut self) {
        let Some(link) = &mut self.link else { return };
        let Some(own) = link.baud_rate() else { return };
        tracing::info!("no answer at {own} baud: sending CLOSE at the other rates, for a robot left open at one");
        let mut close = Vec::new();
        crate::arcos::command::encode_bare(crate::arcos::command::id::CLOSE, &mut close);
        for rate in crate::arcos::command::id::HOST_BAUD_RATES.into_iter().filter(|&r| r != own) {
            if link.set_baud_rate(rate).is_ok() {
                let _ = link.write_all(&close);
                // The robot's port takes the bytes at that rate before the line changes again.
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        if let Err(e) = link.set_baud_rate(own) {
            let why = format!("setting the line back to {own} baud: {e}");
            self.lose_link(&why);
        }
    }

    /// Sets the serial line to `baud` after the HOSTBAUD queued is written, then pulses.
    fn set_line_baud(&mut self, baud: u32, reverting: bool) {
        self.flush();
        let Some(link) = &mut self.link else { return };
        match link.set_baud_rate(baud) {
            Ok(()) if reverting => tracing::warn!("no answer at the new rate: the line is back at {baud} baud"),
            Ok(()) => tracing::info!("HOSTBAUD sent: the line is at {baud} baud now"),
            Err(e) => {
                let why = format!("setting the line to {baud} baud: {e}");
                self.lose_link(&why);
                return;
            }
        }
        if reverting {
            self.switched_baud = None;
            self.open_at_switched = false;
        }
        self.conn.send_pulse(&mut self.out);
    }

    fn drain_commands(&mut self, now: u64) -> bool {
        let _ = self.ports.commands.take_events();
        let mut any = false;
        loop {
            match self.ports.commands.receive() {
                Ok(Some(sample)) => {
                    self.watchdog.on_command(&sample, now);
                    self.last_mode = sample.mode;
                    self.counters.messages_in += 1;
                    any = true;
                }
                Ok(None) => break,
                Err(e) => {
                    self.log_fault(now, format_args!("receiving commands: {e}"));
                    break;
                }
            }
        }
        any
    }

    /// Stops the robot when the watch found the controller dead or gone since the last pass.
    fn check_controller(&mut self, now: u64) {
        let deaths = self.controller_watch.deaths();
        if deaths != self.controller_deaths {
            self.controller_deaths = deaths;
            self.watchdog.controller_dead(now);
        }
    }

    /// Publishes what was just sent to the robot, flagged with why it differs from the command.
    fn publish_executed(&mut self, now: u64, decision: Decision, clamped: bool, linear_mps: f32, angular_rps: f32) {
        self.executed_seq += 1;
        let mode = ControlMode::try_from(self.last_mode).unwrap_or(ControlMode::External);
        let mut msg = VelocityCommand::new(now, self.executed_seq, linear_mps, angular_rps, mode);
        msg.input_stamp_ns = self.watchdog.last_arrival_ns().unwrap_or(0);
        if let Decision::Stop(reason) = decision {
            msg.flags |= if reason.is_watchdog() { cmd_flags::STOPPED_NO_DATA } else { cmd_flags::STOP };
        }
        if clamped {
            msg.flags |= cmd_flags::CLAMPED;
        }
        if let Err(e) = self.ports.executed.send(&msg) {
            self.log_fault(now, format_args!("publishing the executed command: {e}"));
        }
    }

    fn drive(&mut self, now: u64, new_command: bool) {
        let decision = self.watchdog.decide(now);
        let changed = !same_kind(&decision, &self.decision);
        if changed {
            match decision {
                Decision::Drive { .. } => tracing::info!("fresh commands: driving"),
                Decision::Stop(reason) if reason.is_watchdog() => {
                    tracing::warn!("watchdog: stopping the robot: {}", reason.describe())
                }
                Decision::Stop(reason) => tracing::info!("stopping the robot: {}", reason.describe()),
            }
        }
        self.decision = decision;
        let due = self.cycle.poll(now);
        if due {
            self.counters.cycles += 1;
        }
        // At most every 250 ms, from a fixed message on the socket opened at start.
        self.notifier.watchdog(now);
        if !(due || changed || new_command) {
            return;
        }
        if new_command {
            // Send with the commands when they come; the cycle covers the gaps.
            self.cycle.restart(now);
        }
        if !self.conn.is_open() {
            self.limiter.reset();
            self.last_output_ns = now;
            return;
        }
        let dt = (now.saturating_sub(self.last_output_ns) as f64 * 1e-9).min(1.0);
        self.last_output_ns = now;
        let limited = self.limiter.apply(decision.velocity(), dt);
        let (vel, rvel) = to_arcos_units(limited.linear_mps, limited.angular_rps);
        let sent = match self.policy.next(vel, rvel, self.conn.robot_moving(), now) {
            Output::Velocity { vel_mmps, rvel_dps } => {
                self.conn.send_velocity(vel_mmps, rvel_dps, &mut self.out);
                self.counters.messages_out += 2;
                Some((f32::from(vel_mmps) * 1e-3, f32::from(rvel_dps).to_radians()))
            }
            Output::Pulse => {
                self.conn.send_pulse(&mut self.out);
                self.counters.messages_out += 1;
                // A pulse keeps a standing robot standing: zero velocity is what it executes.
                Some((0.0, 0.0))
            }
            Output::Nothing => None,
        };
        if let Some((linear_mps, angular_rps)) = sent {
            self.publish_executed(
                now,
                decision,
                limited.linear_mps != decision.velocity().0 || limited.angular_rps != decision.velocity().1,
                linear_mps,
                angular_rps,
            );
        }
    }

    fn flush(&mut self) {
        if self.out.is_empty() {
            return;
        }
        let Some(link) = &mut self.link else {
            self.out.clear();
            return;
        };
        if let Err(e) = link.write_all(&self.out) {
            let why = format!("writing to {}: {e}", link.describe());
            self.lose_link(&why);
        }
        self.out.clear();
    }

    fn publish_status(&mut self, now: u64, state: Option<LifecycleState>) {
        let open = self.conn.is_open();
        let stale = self.decision.watchdog_stopped();
        let emulated = self.identity.as_ref().is_some_and(RobotIdentity::is_emulated);
        let c = self.counters;
        let s = &mut self.status;
        s.stamp_ns = now;
        s.seq += 1;
        s.cycles = c.cycles;
        s.missed_deadlines = self.cycle.overruns();
        s.faults = c.faults;
        s.reconnects = c.reconnects;
        s.dropped_bytes = self.conn.parser_stats().dropped_bytes;
        s.messages_in = c.messages_in;
        s.messages_out = c.messages_out;
        let mut flags = 0;
        if open {
            flags |= status_flags::DEVICE_CONNECTED;
        }
        if stale {
            flags |= status_flags::INPUT_STALE;
        }
        if !open || !matches!(self.decision, Decision::Drive { .. }) {
            flags |= status_flags::OUTPUT_SAFE_STOP;
        }
        if emulated {
            flags |= status_flags::EMULATED;
        }
        s.flags = flags;
        let state = state.unwrap_or(if open && !stale {
            LifecycleState::Running
        } else if !self.ever_open && self.backoff.failures() == 0 {
            LifecycleState::Starting
        } else {
            LifecycleState::Degraded
        });
        s.set_state(state);
        if let Err(e) = self.ports.status.send(s) {
            self.counters.faults += 1;
            tracing::debug!("publishing status: {e}");
        }
        self.status_every.mark(now);
        // Formatted into the notifier's fixed buffer, nothing allocated.
        let mut notifier = std::mem::replace(&mut self.notifier, Notifier::disabled());
        notifier.status_with(now, |w| write!(w, "{}", Summary(self)));
        self.notifier = notifier;
        tracing::debug!("{}", Summary(self));
    }
}

/// The bridge's one-line summary, written where it is wanted without a string of its own.
struct Summary<'b, 'p, C: Clock>(&'b Bridge<'p, C>);

impl<C: Clock> std::fmt::Display for Summary<'_, '_, C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let b = self.0;
        let s = b.conn.parser_stats();
        let state = if b.conn.is_open() { "open" } else { "connecting" };
        write!(f, "{} {state}, ", b.endpoint)?;
        match b.decision {
            Decision::Drive { linear_mps, angular_rps } => {
                write!(f, "driving {linear_mps:.2} m/s {angular_rps:.2} rad/s")?
            }
            Decision::Stop(reason) => write!(f, "stopped ({reason})")?,
        }
        write!(
            f,
            "; {} reconnects, {} faults, {} bytes dropped, {} packets in",
            b.counters.reconnects, b.counters.faults, s.dropped_bytes, s.packets
        )?;
        if let Some(sim) = &b.sim {
            write!(
                f,
                "; simulator laser: {} sweeps, {} refused, {} incomplete",
                sim.sweeps, sim.refused, sim.incomplete
            )?;
        }
        Ok(())
    }
}

/// Whether two decisions are the same kind (drive, or stop for the same kind of reason).
fn same_kind(a: &Decision, b: &Decision) -> bool {
    match (a, b) {
        (Decision::Drive { .. }, Decision::Drive { .. }) => true,
        (Decision::Stop(x), Decision::Stop(y)) => std::mem::discriminant(x) == std::mem::discriminant(y),
        _ => false,
    }
}
