//! The real `mmae-motor-bridge` process against the P3-DX emulator model, over a pty and over
//! TCP: commands published on iceoryx2 move the emulated robot, stale commands stop it within
//! the watchdog time, unplugging and replugging recovers (through the "robot still open" path),
//! corrupt bytes are counted and skipped, and SIGTERM stops and closes the robot.
//!
//! The emulator runs in a thread of the test; it also records every command the bridge sends,
//! with the time it arrived, so timing is measured where the robot would see it.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use mmae_driver_bridge::arcos::command::Command as ArcosCommand;
use mmae_emulator::arcos::{BaseState, P3dxEmulator, SessionState};
use mmae_driver_bridge::arcos::model::RobotModel;
use mmae_driver_bridge::arcos::packet::PacketParser;
use mmae_driver_bridge::arcos::sip::StandardSip;
use mmae_emulator::pty::PtyPort;
use mmae_ipc::{
    ControlMode, NodeStatus, Odometry, Publisher, Services, Subscriber, VelocityCommand, monotonic_now_ns, odom_flags,
    open_cmd_vel, open_odom, open_status, status_flags,
};

/// Where the emulated robot is plugged in.
enum Transport {
    Pty(PtyPort),
    Tcp { listener: TcpListener, stream: Option<TcpStream> },
}

impl Transport {
    fn read(&mut self, buf: &mut [u8]) -> usize {
        match self {
            Transport::Pty(p) => p.read(buf).unwrap_or(0),
            Transport::Tcp { listener, stream } => {
                if stream.is_none()
                    && let Ok((s, _)) = listener.accept()
                {
                    s.set_nonblocking(true).unwrap();
                    s.set_nodelay(true).unwrap();
                    *stream = Some(s);
                }
                let Some(s) = stream else { return 0 };
                match s.read(buf) {
                    Ok(0) => {
                        *stream = None;
                        0
                    }
                    Ok(n) => n,
                    Err(_) => 0,
                }
            }
        }
    }

    fn write(&mut self, bytes: &[u8]) {
        match self {
            Transport::Pty(p) => {
                let _ = p.write(bytes);
            }
            Transport::Tcp { stream: Some(s), .. } => {
                let _ = s.write_all(bytes);
            }
            Transport::Tcp { stream: None, .. } => {}
        }
    }

    fn unplug(&mut self) {
        match self {
            Transport::Pty(p) => p.hang_up(),
            Transport::Tcp { stream, .. } => *stream = None,
        }
    }

    fn plug_in(&mut self) {
        if let Transport::Pty(p) = self {
            p.plug_in().unwrap();
        }
    }
}

/// A command the bridge sent, as the robot received it.
#[derive(Debug, Clone, Copy)]
struct Received {
    at: Instant,
    id: u8,
    /// The integer argument, if any.
    value: Option<i32>,
}

struct World {
    emu: P3dxEmulator,
    base: BaseState,
    received: Vec<Received>,
    /// Bytes to send to the client on the next tick, after the emulator's own.
    inject: Vec<u8>,
    unplug: bool,
    plug_in: bool,
}

/// The emulator thread and what it shares with the test.
struct Emulator {
    world: Arc<Mutex<World>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Emulator {
    fn start(mut transport: Transport) -> Emulator {
        let world = Arc::new(Mutex::new(World {
            emu: P3dxEmulator::new(RobotModel::P3dx),
            base: BaseState::default(),
            received: Vec::new(),
            inject: Vec::new(),
            unplug: false,
            plug_in: false,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let (w, s) = (Arc::clone(&world), Arc::clone(&stop));
        let thread = std::thread::spawn(move || {
            let factors = RobotModel::P3dx.factors();
            let t0 = Instant::now();
            let mut last = 0.0;
            let mut sniffer = PacketParser::new();
            let mut buf = [0u8; 1024];
            let mut out = Vec::new();
            while !s.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(5));
                let n = transport.read(&mut buf);
                let now = t0.elapsed().as_secs_f64();
                let dt = now - last;
                last = now;
                let mut world = w.lock().unwrap();
                let World { emu, base, received, inject, unplug, plug_in } = &mut *world;
                let arrived = Instant::now();
                sniffer.feed(&buf[..n], |r| {
                    if let Ok(p) = r {
                        let value = match ArcosCommand::decode(p) {
                            Ok(ArcosCommand::Vel(v) | ArcosCommand::RotVel(v)) => Some(v),
                            Ok(ArcosCommand::Enable(on)) => Some(i32::from(on)),
                            _ => None,
                        };
                        received.push(Received { at: arrived, id: p.id, value });
                    }
                });
                out.clear();
                emu.receive(&buf[..n], now, &mut out);
                let (v, w_rps) = emu.motion(now, dt);
                base.theta_rad += w_rps * dt;
                base.x_m += v * base.theta_rad.cos() * dt;
                base.y_m += v * base.theta_rad.sin() * dt;
                let d = factors.wheel_difference_mps(w_rps);
                base.left_mps = v - d / 2.0;
                base.right_mps = v + d / 2.0;
                if emu.sip_due(now) {
                    emu.send_sip(base, now, &mut out);
                }
                out.append(inject);
                if *unplug {
                    transport.unplug();
                    *unplug = false;
                }
                if *plug_in {
                    transport.plug_in();
                    *plug_in = false;
                }
                transport.write(&out);
            }
        });
        Emulator { world, stop, thread: Some(thread) }
    }

    fn world(&self) -> MutexGuard<'_, World> {
        self.world.lock().unwrap()
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The bridge process, its log, and the iceoryx2 ports the test uses.
struct Bridge {
    child: Child,
    log: PathBuf,
    commands: Publisher<VelocityCommand>,
    odometry: Subscriber<Odometry>,
    status: Subscriber<NodeStatus>,
    _node: Node<ipc::Service>,
    seq: u64,
    odom_log: Vec<Odometry>,
}

impl Bridge {
    fn spawn(name: &str, port: &str, dir: &Path) -> Bridge {
        Self::spawn_as(name, port, dir, "p3dx")
    }

    /// A bridge started with `--model model`.
    fn spawn_as(name: &str, port: &str, dir: &Path, model: &str) -> Bridge {
        let prefix = format!("test-bridge-{}-{}", std::process::id(), name);
        // A controller name of its own, so a dead controller of another test cannot stop this one.
        Self::spawn_watching(name, port, dir, model, &format!("{prefix}-controller"))
    }

    /// A bridge started with `--model model` that watches controllers named `controller`.
    fn spawn_watching(name: &str, port: &str, dir: &Path, model: &str, controller: &str) -> Bridge {
        let prefix = format!("test-bridge-{}-{}", std::process::id(), name);
        let config = dir.join("motor-bridge.toml");
        std::fs::write(
            &config,
            format!("[watchdog]\ncontroller_node = \"{controller}\"\n[connection]\nreconnect_max_s = 1.0\n"),
        )
        .unwrap();
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let services = Services::new(&prefix).unwrap();
        let commands = open_cmd_vel(&node, &services).unwrap().publisher().unwrap();
        let odometry = open_odom(&node, &services).unwrap().subscriber().unwrap();
        let status = open_status(&node, &services).unwrap().subscriber().unwrap();
        let log = dir.join("bridge.log");
        let child = Command::new(env!("CARGO_BIN_EXE_mmae-motor-bridge"))
            .args(["--port", port, "--model", model, "--service-prefix", &prefix, "--config"])
            .arg(&config)
            .env("RUST_LOG", "debug")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        Bridge { child, log, commands, odometry, status, _node: node, seq: 0, odom_log: Vec::new() }
    }

    fn publish(&mut self, linear_mps: f32, angular_rps: f32) {
        self.seq += 1;
        let cmd = VelocityCommand::new(monotonic_now_ns(), self.seq, linear_mps, angular_rps, ControlMode::External);
        self.commands.send(&cmd).unwrap();
    }

    /// Moves the odometry received into the log (the subscriber holds only 8 messages).
    fn collect(&mut self) {
        let _ = self.odometry.take_events();
        while let Some(s) = self.odometry.receive().unwrap() {
            self.odom_log.push(*s);
        }
    }

    /// The odometry received since the last call.
    fn odometry(&mut self) -> Vec<Odometry> {
        self.collect();
        std::mem::take(&mut self.odom_log)
    }

    fn latest_status(&self) -> Option<NodeStatus> {
        let _ = self.status.take_events();
        let mut latest = None;
        while let Some(s) = self.status.receive().unwrap() {
            if s.node_name() == mmae_ipc::node_names::MOTOR_BRIDGE {
                latest = Some(*s);
            }
        }
        latest
    }

    fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn terminate(&mut self) -> ExitStatus {
        nix::sys::signal::kill(nix::unistd::Pid::from_raw(self.child.id() as i32), nix::sys::signal::SIGTERM).unwrap();
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(Instant::now() < deadline, "no exit 5 s after SIGTERM; log:\n{}", self.log_text());
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        if std::thread::panicking() {
            eprintln!("--- bridge log ---\n{}", self.log_text());
        }
    }
}

/// Publishes `(v, w)` every 50 ms until `done` holds or `timeout` passes; returns whether it held.
fn drive_until(
    bridge: &mut Bridge,
    v: f32,
    w: f32,
    timeout: Duration,
    mut done: impl FnMut(&mut Bridge) -> bool,
) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        bridge.publish(v, w);
        bridge.collect();
        if done(bridge) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

fn wait_until(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if done() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

fn near(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn pty_emulator(dir: &Path) -> (Emulator, String) {
    let link = dir.join("robot");
    let port = PtyPort::open(Some(&link)).unwrap();
    (Emulator::start(Transport::Pty(port)), link.to_string_lossy().into_owned())
}

fn open_and_enabled(emu: &Emulator) -> bool {
    let w = emu.world();
    w.emu.is_open() && w.emu.motors_enabled()
}

#[test]
fn pty_drives_as_commanded_stops_when_stale_and_closes_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let (emu, port) = pty_emulator(dir.path());
    let mut bridge = Bridge::spawn("drive", &port, dir.path());
    assert!(
        wait_until(Duration::from_secs(5), || open_and_enabled(&emu)),
        "robot not opened; log:\n{}",
        bridge.log_text()
    );
    bridge.collect();

    // Forward: the emulated robot is commanded 0.3 m/s and moves along +x.
    assert!(drive_until(&mut bridge, 0.3, 0.0, Duration::from_secs(4), |_| {
        let w = emu.world();
        near(w.emu.commanded().0, 0.3, 1e-9) && w.base.x_m > 0.25
    }));
    let odom = bridge.odometry();
    assert!(!odom.is_empty());
    assert_ne!(odom[0].flags & odom_flags::POSE_RESET, 0, "first odometry after connect resets the pose");
    let last = odom.last().unwrap();
    assert_ne!(last.flags & odom_flags::FROM_EMULATOR, 0);
    assert_ne!(last.flags & odom_flags::MOTORS_ENABLED, 0);
    assert!(last.x_m > 0.15 && last.y_m.abs() < 0.02 && last.linear_mps > 0.2, "{last:?}");

    // Turning left: heading grows on both sides.
    assert!(drive_until(&mut bridge, 0.1, 0.5, Duration::from_secs(4), |_| emu.world().base.theta_rad > 0.4));
    assert!(near(emu.world().emu.commanded().1, 29f64.to_radians(), 1e-9), "RVEL 29 deg/s for 0.5 rad/s");
    std::thread::sleep(Duration::from_millis(200));
    let last = *bridge.odometry().last().unwrap();
    assert!(last.theta_rad > 0.3 && last.angular_rps > 0.3, "{last:?}");
    assert_eq!(last.flags & odom_flags::WATCHDOG_STOPPED, 0);

    // Stop publishing: the robot must be told VEL 0 within the 250 ms watchdog and a cycle.
    bridge.publish(0.1, 0.5);
    let last_publish = Instant::now();
    bridge.odometry();
    for _ in 0..8 {
        std::thread::sleep(Duration::from_millis(100));
        bridge.collect();
    }
    let stopped_at = {
        let w = emu.world();
        w.received.iter().find(|r| r.at > last_publish && r.id == 11 && r.value == Some(0)).map(|r| r.at)
    };
    let stopped_at = stopped_at.expect("no VEL 0 after the commands stopped");
    let delay = stopped_at - last_publish;
    eprintln!("VEL 0 reached the robot {delay:?} after the last command");
    assert!(delay <= Duration::from_millis(400), "VEL 0 came {delay:?} after the last command");
    assert!(delay >= Duration::from_millis(150), "stopped after {delay:?}, before the command went stale");
    assert_eq!(emu.world().emu.commanded(), (0.0, 0.0));
    let odom = bridge.odometry();
    assert_ne!(odom.last().unwrap().flags & odom_flags::WATCHDOG_STOPPED, 0);
    assert!(wait_until(Duration::from_secs(2), || bridge.latest_status().is_some_and(|s| s.flags
        & (status_flags::INPUT_STALE | status_flags::OUTPUT_SAFE_STOP)
        == status_flags::INPUT_STALE | status_flags::OUTPUT_SAFE_STOP
        && s.flags & status_flags::DEVICE_CONNECTED != 0
        && s.flags & status_flags::EMULATED != 0)));

    // SIGTERM: VEL 0, RVEL 0, ENABLE 0, CLOSE, exit 0.
    let sent_before = emu.world().received.len();
    let status = bridge.terminate();
    assert!(status.success(), "{status:?}; log:\n{}", bridge.log_text());
    assert!(wait_until(Duration::from_secs(1), || emu.world().emu.session() == SessionState::Closed));
    let w = emu.world();
    let tail: Vec<(u8, Option<i32>)> = w.received[sent_before..].iter().map(|r| (r.id, r.value)).collect();
    let end = &tail[tail.len().saturating_sub(4)..];
    assert_eq!(end, &[(11, Some(0)), (21, Some(0)), (4, Some(0)), (2, None)], "{tail:?}");
    assert!(!w.emu.motors_enabled());
}

#[test]
fn pty_unplug_and_replug_recovers_through_the_robot_still_open_path() {
    let dir = tempfile::tempdir().unwrap();
    let (emu, port) = pty_emulator(dir.path());
    let mut bridge = Bridge::spawn("replug", &port, dir.path());
    assert!(wait_until(Duration::from_secs(5), || open_and_enabled(&emu)), "log:\n{}", bridge.log_text());
    assert!(drive_until(&mut bridge, 0.2, 0.0, Duration::from_secs(3), |_| near(
        emu.world().emu.commanded().0,
        0.2,
        1e-9
    )));

    // Pull the cable: the robot stays open and keeps its (now unheard) SIPs going.
    emu.world().unplug = true;
    assert!(!drive_until(&mut bridge, 0.2, 0.0, Duration::from_millis(700), |_| false));
    assert!(emu.world().emu.is_open());
    emu.world().plug_in = true;

    // The bridge reopens the port, finds the robot open, closes it, syncs and drives again.
    assert!(
        drive_until(&mut bridge, 0.2, 0.0, Duration::from_secs(10), |_| {
            let w = emu.world();
            w.emu.stats().opens == 2 && w.emu.motors_enabled() && near(w.emu.commanded().0, 0.2, 1e-9)
        }),
        "no recovery; log:\n{}",
        bridge.log_text()
    );
    assert_eq!(emu.world().emu.stats().closes, 1, "the open session was closed by the bridge");
    assert!(bridge.log_text().contains("still open"));
    assert!(wait_until(Duration::from_secs(2), || bridge
        .latest_status()
        .is_some_and(|s| s.reconnects >= 1 && s.flags & status_flags::DEVICE_CONNECTED != 0)));
    let odom = bridge.odometry();
    assert!(odom.iter().any(|o| o.flags & odom_flags::POSE_RESET != 0), "a new odometry frame after reconnecting");
    assert!(bridge.terminate().success());
}

#[test]
fn tcp_drives_and_reconnects_after_the_connection_drops() {
    let dir = tempfile::tempdir().unwrap();
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let port = listener.local_addr().unwrap().to_string();
    let emu = Emulator::start(Transport::Tcp { listener, stream: None });
    let mut bridge = Bridge::spawn("tcp", &port, dir.path());
    assert!(wait_until(Duration::from_secs(5), || open_and_enabled(&emu)), "log:\n{}", bridge.log_text());
    assert!(drive_until(&mut bridge, -0.2, 0.0, Duration::from_secs(4), |_| emu.world().base.x_m < -0.1));
    assert!(bridge.odometry().last().is_some_and(|o| o.x_m < -0.05 && o.linear_mps < -0.1));

    emu.world().unplug = true;
    assert!(
        drive_until(&mut bridge, 0.25, 0.0, Duration::from_secs(10), |_| {
            let w = emu.world();
            w.emu.stats().opens == 2 && near(w.emu.commanded().0, 0.25, 1e-9)
        }),
        "no recovery over TCP; log:\n{}",
        bridge.log_text()
    );
    assert_eq!(emu.world().emu.stats().closes, 1);
    assert!(bridge.terminate().success());
    assert!(wait_until(Duration::from_secs(1), || emu.world().emu.session() == SessionState::Closed));
}

#[test]
fn corrupt_bytes_are_counted_and_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let (emu, port) = pty_emulator(dir.path());
    let mut bridge = Bridge::spawn("corrupt", &port, dir.path());
    assert!(wait_until(Duration::from_secs(5), || open_and_enabled(&emu)), "log:\n{}", bridge.log_text());
    assert!(drive_until(&mut bridge, 0.2, 0.0, Duration::from_secs(3), |_| near(
        emu.world().emu.commanded().0,
        0.2,
        1e-9
    )));
    bridge.odometry();

    // Garbage, a header with an impossible byte count, and a SIP with a broken checksum, in
    // between the emulator's good SIPs.
    let mut bad_sip = Vec::new();
    StandardSip { x: 1234, ..StandardSip::default() }.encode(&mut bad_sip);
    let n = bad_sip.len();
    bad_sip[n - 1] ^= 0x5A;
    let mut junk = b"\x00\x13garbage\xFF".to_vec();
    junk.extend_from_slice(&[0xFA, 0xFB, 0x01]);
    junk.extend_from_slice(&bad_sip);
    let junk_len = junk.len() as u64;
    for _ in 0..5 {
        emu.world().inject.extend_from_slice(&junk);
        bridge.publish(0.2, 0.0);
        bridge.collect();
        std::thread::sleep(Duration::from_millis(60));
    }
    assert!(drive_until(&mut bridge, 0.2, 0.0, Duration::from_secs(3), |b| b
        .latest_status()
        .is_some_and(|s| s.dropped_bytes >= 5 * junk_len && s.faults >= 10)));
    let odom = bridge.odometry();
    assert!(odom.len() >= 5, "odometry keeps flowing: {}", odom.len());
    assert!(odom.windows(2).all(|w| w[1].x_m >= w[0].x_m - 1e-9), "no jump from the corrupted SIP");
    assert!(near(emu.world().emu.commanded().0, 0.2, 1e-9));
    assert_eq!(emu.world().emu.stats().checksum_errors, 0, "the bridge's own packets stay intact");
    assert!(bridge.terminate().success());
}

/// Environment variables that turn [`helper_controller`] into a stand-in controller process.
const HELPER_NODE: &str = "MMAE_TEST_HELPER_NODE";
const HELPER_PREFIX: &str = "MMAE_TEST_HELPER_PREFIX";

/// Not a test by itself: run by [`a_killed_controller_is_found_dead_and_cleaned_up`] in a child
/// process, it publishes 0.2 m/s under a node named like the controller until it is killed.
#[test]
#[ignore = "helper process of another test"]
fn helper_controller() {
    let (Ok(name), Ok(prefix)) = (std::env::var(HELPER_NODE), std::env::var(HELPER_PREFIX)) else { return };
    let node = NodeBuilder::new().name(&NodeName::new(&name).unwrap()).create::<ipc::Service>().unwrap();
    let commands = open_cmd_vel(&node, &Services::new(&prefix).unwrap()).unwrap().publisher().unwrap();
    for seq in 0..600 {
        let cmd = VelocityCommand::new(monotonic_now_ns(), seq, 0.2, 0.0, ControlMode::Smae);
        commands.send(&cmd).unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn dead_nodes_named(name: &str) -> usize {
    let mut dead = 0;
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state
            && view.details().as_ref().is_some_and(|d| d.name().as_str() == name)
        {
            dead += 1;
        }
        CallbackProgression::Continue
    })
    .unwrap();
    dead
}

/// A stand-in controller process named `node`, publishing 0.2 m/s under `prefix`.
fn spawn_helper_controller(node: &str, prefix: &str) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "helper_controller", "--ignored", "--nocapture"])
        .env(HELPER_NODE, node)
        .env(HELPER_PREFIX, prefix)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn a_killed_controller_of_another_robot_does_not_stop_this_one() {
    // Two robots on one machine, each controller named as the daemon names it: the bridge
    // must watch only the controllers at its own command service.
    let dir = tempfile::tempdir().unwrap();
    let (emu, port) = pty_emulator(dir.path());
    let shared = format!("test-shared-{}-controller", std::process::id());
    let bridge = Bridge::spawn_watching("mine", &port, dir.path(), "p3dx", &shared);
    let mine = format!("test-bridge-{}-mine", std::process::id());
    let other = format!("test-bridge-{}-other", std::process::id());
    assert!(wait_until(Duration::from_secs(5), || open_and_enabled(&emu)), "log:\n{}", bridge.log_text());
    let mut controller = spawn_helper_controller(&shared, &mine);
    let mut stranger = spawn_helper_controller(&shared, &other);
    let driven = wait_until(Duration::from_secs(10), || near(emu.world().emu.commanded().0, 0.2, 1e-9));
    assert!(driven, "the stand-in controller never drove the robot; log:\n{}", bridge.log_text());
    // Long enough for node checks (every 0.5 s) to see both alive.
    std::thread::sleep(Duration::from_millis(600));
    stranger.kill().unwrap();
    stranger.wait().unwrap();
    // Three node checks later this robot still drives.
    let stopped = wait_until(Duration::from_millis(1600), || emu.world().emu.commanded() != (0.2, 0.0));
    let log = bridge.log_text();
    controller.kill().unwrap();
    controller.wait().unwrap();
    assert!(!stopped, "another robot's dead controller stopped this one; log:\n{log}");
    assert!(!log.contains("is dead") && !log.contains("is gone"), "{log}");
    // Its own controller's death still stops it.
    assert!(wait_until(Duration::from_secs(2), || emu.world().emu.commanded() == (0.0, 0.0)), "{}", bridge.log_text());
}

#[test]
fn a_killed_controller_is_found_dead_and_cleaned_up() {
    let dir = tempfile::tempdir().unwrap();
    let (emu, port) = pty_emulator(dir.path());
    let bridge = Bridge::spawn("dead", &port, dir.path());
    let prefix = format!("test-bridge-{}-dead", std::process::id());
    let controller = format!("{prefix}-controller");
    assert!(wait_until(Duration::from_secs(5), || open_and_enabled(&emu)), "log:\n{}", bridge.log_text());
    let mut helper = spawn_helper_controller(&controller, &prefix);
    let driven = wait_until(Duration::from_secs(10), || near(emu.world().emu.commanded().0, 0.2, 1e-9));
    // Long enough for a node check (every 0.5 s) to see the stand-in alive.
    std::thread::sleep(Duration::from_millis(600));
    helper.kill().unwrap();
    let killed_at = Instant::now();
    helper.wait().unwrap();
    assert!(driven, "the stand-in controller never drove the robot; log:\n{}", bridge.log_text());

    assert!(wait_until(Duration::from_secs(1), || emu.world().emu.commanded() == (0.0, 0.0)));
    let stopped =
        emu.world().received.iter().find(|r| r.at > killed_at && r.id == 11 && r.value == Some(0)).map(|r| r.at);
    assert!(stopped.is_some_and(|t| t - killed_at <= Duration::from_millis(400)), "{stopped:?}");
    // The bridge notices at its next node check: the node is dead (and the bridge removes what
    // it left behind) or already gone (another process's new node cleaned it up first).
    assert!(
        wait_until(Duration::from_secs(3), || {
            let log = bridge.log_text();
            (log.contains("is dead") || log.contains("is gone")) && dead_nodes_named(&controller) == 0
        }),
        "log:\n{}",
        bridge.log_text()
    );
}

#[test]
fn a_robot_of_another_model_is_refused_naming_both_and_auto_takes_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let (emu, port) = pty_emulator(dir.path());
    // The emulated robot is a p3dx; a bridge told it drives a p3dx-sh refuses it and exits.
    let mut bridge = Bridge::spawn_as("refuse", &port, dir.path(), "p3dx-sh");
    let exited = wait_until(Duration::from_secs(15), || bridge.child.try_wait().unwrap().is_some());
    assert!(exited, "still running; log:\n{}", bridge.log_text());
    let status = bridge.child.wait().unwrap();
    assert!(!status.success(), "{status:?}");
    let log = bridge.log_text();
    assert!(log.contains("\"p3dx\"") && log.contains("configured for p3dx-sh"), "{log}");
    assert!(!emu.world().emu.motors_enabled(), "never enabled, closed on the way out");
    drop(bridge);
    // With auto it takes the model the robot reports.
    let dir2 = tempfile::tempdir().unwrap();
    let mut bridge = Bridge::spawn_as("auto", &port, dir2.path(), "auto");
    assert!(wait_until(Duration::from_secs(15), || open_and_enabled(&emu)), "{}", bridge.log_text());
    assert!(bridge.terminate().success());
}
