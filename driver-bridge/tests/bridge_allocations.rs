//! Allocations of the motor bridge's loop: `Bridge::step` whole (read the link, feed the ARCOS
//! connection, publish odometry, drain the commands, the watchdog's decision, VEL/RVEL to the
//! robot, the executed command, the dead-controller check, the once-a-second status on iceoryx2
//! and as `STATUS=`, systemd's watchdog ping), with real iceoryx2 ports, a real ARCOS peer on a
//! pty opened as a serial port, and `NOTIFY_SOCKET` pointing at a bound socket. iceoryx2 0.10
//! allocates once per published sample (see the mmae-ipc crate doc), and that is all a pass may
//! allocate.
//!
//! Why it is quick: the bridge runs on a simulated clock that moves 100 ms per pass, the SIP
//! period of a P3-DX, and the emulated robot (the in-process `P3dxEmulator`, stepped by the test
//! between passes, outside the count) writes a SIP into the pty before every pass. So every
//! link read returns at once with a SIP instead of waiting out the 10 ms read timeout, and
//! every pass does the work of a busy one (odometry, a command, a velocity packet, an executed
//! command): 10,000 passes, 1,000 s of the robot's time, in a few seconds. The controller's
//! commands come at its 10 Hz, stamped by the same clock, with a gap of 300 ms every 100 passes
//! so the watchdog stops the robot and fresh commands start it again.
//!
//! The count is the loop thread's. Listing the nodes at the command service to find a dead
//! controller reads files and allocates about a thousand times in iceoryx2, so it runs on the
//! bridge's `controller-watch` thread (here with a live node of the watched name to find, every
//! 500 ms of real time), and the loop only reads that thread's count of deaths.
//!
//! Not covered: `sim_laser` (off here) publishes a simulator's sweeps and may allocate per laser
//! packet; reconnecting (opening a link, a failed handshake) allocates and is not the steady
//! loop. No tracing subscriber is installed, so log lines, said only when something changes,
//! cost nothing here.
//!
//! This file holds one test: it sets `NOTIFY_SOCKET`, which no other thread may read meanwhile.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::os::unix::net::UnixDatagram;

use mmae_driver_bridge::arcos::ModelSetting;
use mmae_emulator::arcos::{BaseState, P3dxEmulator};
use mmae_driver_bridge::arcos::model::RobotModel;
use mmae_emulator::pty::PtyPort;
use mmae_driver_bridge::motor_bridge::{Bridge, BridgeConfig, Ports};
use mmae_ipc::{
    Clock, ControlMode, Services, SimClock, VelocityCommand, cmd_flags, create_node, open_cmd_vel,
    open_cmd_vel_executed, open_odom, open_status,
};

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded unchanged to the system allocator (alloc_zeroed and realloc
// go through `alloc` by default, so they are counted too).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNTING.try_with(|c| {
            if c.get() {
                COUNT.with(|n| n.set(n.get() + 1));
            }
        });
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted<T>(f: impl FnOnce() -> T) -> (T, u64) {
    COUNT.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, COUNT.with(|n| n.get()))
}

const MS: u64 = 1_000_000;
const PASS_NS: u64 = 100 * MS;
const PASSES: u64 = 10_000;
/// Passes after the connection is open, the line switched and the robot driving, before counting.
const SETTLE: u64 = 50;

#[test]
fn ten_thousand_passes_allocate_only_the_iceoryx2_sample_of_each_publish() {
    // systemd's side of the notify socket.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notify");
    let systemd = UnixDatagram::bind(&path).unwrap();
    systemd.set_nonblocking(true).unwrap();
    // SAFETY: the only test of this binary, before it starts any thread that reads the
    // environment; the bridge's notifier reads it once, in `Bridge::new`.
    unsafe { std::env::set_var("NOTIFY_SOCKET", &path) };

    let mut pty = PtyPort::open(None).unwrap();
    let prefix = format!("alloc-bridge-{}", std::process::id());
    let controller = format!("{prefix}-controller");
    let mut config = BridgeConfig {
        port: pty.path().unwrap().to_string_lossy().into_owned(),
        model: ModelSetting::Fixed(RobotModel::P3dx),
        service_prefix: prefix.clone(),
        ..BridgeConfig::default()
    };
    config.watchdog.controller_node = controller.clone();
    let services = Services::new(&prefix).unwrap();
    let ports = Ports::open(&services, false).unwrap();

    // The controller's side: a node of the watched name (the bridge's node check finds it
    // alive every 500 ms), its command publisher, and subscribers of what the bridge publishes.
    let node = create_node(Some(&controller)).unwrap();
    let commands = open_cmd_vel(&node, &services).unwrap().publisher().unwrap();
    let odometry = open_odom(&node, &services).unwrap().subscriber().unwrap();
    let executed = open_cmd_vel_executed(&node, &services).unwrap().subscriber().unwrap();
    let status = open_status(&node, &services).unwrap().subscriber().unwrap();

    let clock = SimClock::new(1_000 * MS);
    let mut bridge = Bridge::new(config, &ports, clock.clone()).unwrap();
    let mut emu = P3dxEmulator::new(RobotModel::P3dx);
    let base = BaseState::default();
    let (mut from_bridge, mut to_bridge) = ([0u8; 1024], Vec::with_capacity(1024));
    let mut seq = 0;

    let (mut allocations, mut odom, mut cmds, mut statuses) = (0u64, 0u64, 0u64, 0u64);
    let (mut driving, mut stopped_by_watchdog, mut watchdogs, mut status_lines) = (0u64, 0u64, 0u64, 0u64);
    let mut buf = [0u8; 1024];
    let mut counting_from = None;
    let mut k = 0u64;
    let mut start_ns = 0;
    loop {
        k += 1;
        assert!(counting_from.is_some() || k < 1_000, "not open and driving after {k} passes: {}", bridge.summary());
        let counting = counting_from.is_some_and(|from| k >= from);
        if counting_from.is_some_and(|from| k == from) {
            start_ns = clock.now_ns();
        }
        if counting_from.is_some_and(|from| k >= from + PASSES) {
            break;
        }
        // The robot's side of the cable: what the bridge wrote, the firmware's answers, a SIP.
        clock.advance(PASS_NS);
        let t = clock.now_ns() as f64 * 1e-9;
        to_bridge.clear();
        loop {
            match pty.read(&mut from_bridge).unwrap() {
                0 => break,
                n => emu.receive(&from_bridge[..n], t, &mut to_bridge),
            }
        }
        emu.motion(t, PASS_NS as f64 * 1e-9);
        if emu.is_open() {
            emu.send_sip(&base, t, &mut to_bridge);
        }
        assert_eq!(pty.write(&to_bridge).unwrap(), to_bridge.len());
        // The controller at 10 Hz, silent for 3 passes in every 100.
        if k % 100 >= 3 {
            seq += 1;
            let cmd = VelocityCommand::new(clock.now_ns(), seq, 0.3, 0.1, ControlMode::Smae);
            commands.send(&cmd).unwrap();
        }

        let ((), n) = counted(|| bridge.step());

        // What the pass published, and what systemd received.
        let (mut o, mut c, mut s) = (0, 0, 0);
        while odometry.receive().unwrap().is_some() {
            o += 1;
        }
        while let Some(sample) = executed.receive().unwrap() {
            c += 1;
            let stopped = sample.flags & cmd_flags::STOPPED_NO_DATA != 0;
            stopped_by_watchdog += u64::from(counting && stopped);
            driving += u64::from(counting && !stopped && sample.linear_mps > 0.0);
        }
        while status.receive().unwrap().is_some() {
            s += 1;
        }
        let published = o + c + s;
        let (mut pings, mut lines) = (0, 0);
        while let Ok(len) = systemd.recv(&mut buf) {
            match &buf[..len] {
                b"WATCHDOG=1" => pings += 1,
                m if m.starts_with(b"STATUS=") => lines += 1,
                m => panic!("unexpected notification {:?}", String::from_utf8_lossy(m)),
            }
        }
        if !counting {
            // Warm-up: until the robot is open at the switched rate and driving.
            if counting_from.is_none() && bridge.is_connected() && emu.motors_enabled() && emu.host_baud() == 38400 {
                counting_from = Some(k + SETTLE);
            }
            continue;
        }
        assert!(n <= published, "pass {k} allocated {n} times for {published} samples ({})", bridge.summary());
        allocations += n;
        (odom, cmds, statuses) = (odom + o, cmds + c, statuses + s);
        watchdogs += pings;
        status_lines += lines;
    }
    let samples = odom + cmds + statuses;
    let seconds = (clock.now_ns() - start_ns) as f64 / 1e9;
    println!(
        "{PASSES} passes ({seconds:.0} s simulated): {allocations} allocations for {samples} samples published \
         ({odom} odometry, {cmds} executed commands: {driving} driving, {stopped_by_watchdog} stopped by the \
         watchdog; {statuses} status); {watchdogs} watchdog pings, {status_lines} STATUS= lines"
    );
    assert!(allocations <= samples, "{allocations} allocations for {samples} samples");
    assert!(bridge.is_connected(), "{}", bridge.summary());
    // Every pass read a SIP and sent a command: the loop was busy the whole time.
    assert_eq!(odom, PASSES);
    assert!(cmds >= PASSES, "{cmds} executed commands");
    assert!(driving > PASSES * 9 / 10 && stopped_by_watchdog >= PASSES / 100, "{driving} {stopped_by_watchdog}");
    // Status once a second on iceoryx2 and as STATUS=; pings at most every 250 ms, and as a pass
    // comes every 100 ms, at least every 300 ms.
    let whole = seconds as u64;
    assert!((whole - 1..=whole + 1).contains(&statuses), "{statuses} status messages in {seconds} s");
    assert!((whole - 1..=whole + 1).contains(&status_lines), "{status_lines} STATUS= lines in {seconds} s");
    let (least, most) = ((seconds / 0.3) as u64 - 1, (seconds / 0.25) as u64 + 1);
    assert!((least..=most).contains(&watchdogs), "{watchdogs} pings in {seconds} s");
}
