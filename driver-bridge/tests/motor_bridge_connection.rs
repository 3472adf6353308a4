//! The motor bridge's ARCOS session (`Connection`, a state machine without I/O) against the
//! emulated controller, in simulated time: the handshake, a robot left open, silence, and the
//! serial line's rate switch.

use mmae_driver_bridge::arcos::model::RobotModel;
use mmae_driver_bridge::motor_bridge::Connection;
use mmae_driver_bridge::motor_bridge::config::ConnectionConfig;
use mmae_driver_bridge::motor_bridge::connection::{Event, Failure};
use mmae_emulator::arcos::{BaseState, P3dxEmulator, SessionState};

const MS: u64 = 1_000_000;

/// Runs the connection against an in-process emulator in 10 ms steps of simulated time.
struct Bench {
    conn: Connection,
    emu: P3dxEmulator,
    now_ns: u64,
    events: Vec<Event>,
    to_robot: Vec<u8>,
}

impl Bench {
    fn new(emu: P3dxEmulator) -> Self {
        Self::at(emu, 1_000 * MS)
    }

    fn at(emu: P3dxEmulator, now_ns: u64) -> Self {
        let mut b = Bench {
            conn: Connection::new(ConnectionConfig::default()),
            emu,
            now_ns,
            events: Vec::new(),
            to_robot: Vec::new(),
        };
        b.conn.start(b.now_ns, None, &mut b.to_robot);
        b
    }

    fn step(&mut self) {
        let t = self.now_ns as f64 * 1e-9;
        let mut to_client = Vec::new();
        self.emu.receive(&std::mem::take(&mut self.to_robot), t, &mut to_client);
        self.emu.motion(t, 0.01);
        if self.emu.sip_due(t) {
            self.emu.send_sip(&BaseState::default(), t, &mut to_client);
        }
        self.conn.receive(&to_client, self.now_ns, &mut self.to_robot, &mut self.events);
        self.conn.poll(self.now_ns, &mut self.to_robot, &mut self.events);
        self.now_ns += 10 * MS;
    }

    fn run_until_open(&mut self, max_steps: usize) -> usize {
        for i in 0..max_steps {
            if self.conn.is_open() && self.emu.motors_enabled() {
                return i;
            }
            self.step();
        }
        panic!("not open after {max_steps} steps: {:?}, {:?}", self.conn.phase(), self.events);
    }
}

#[test]
fn handshake_against_the_emulator() {
    let mut b = Bench::new(P3dxEmulator::new(RobotModel::P3dxSh));
    let steps = b.run_until_open(100);
    assert!(steps < 20, "{steps}");
    let identity = b.events.iter().find_map(|e| if let Event::Identified(i) = e { Some(i.clone()) } else { None });
    let identity = identity.unwrap();
    assert_eq!((identity.class.as_str(), identity.subclass.as_str()), ("Pioneer", "p3dx-sh"));
    assert!(identity.is_emulated());
    assert!(b.events.contains(&Event::Opened));
    for _ in 0..30 {
        b.step();
    }
    assert!(b.events.iter().any(|e| matches!(e, Event::Config(c) if c.subclass == "p3dx-sh")));
    assert!(b.events.iter().filter(|e| matches!(e, Event::Sip(_))).count() >= 3);
    b.conn.send_velocity(250, -10, &mut b.to_robot);
    b.step();
    assert!((b.emu.commanded().0 - 0.25).abs() < 1e-12);
    b.conn.close(&mut b.to_robot);
    b.step();
    assert_eq!(b.emu.session(), SessionState::Closed);
    assert!(!b.emu.motors_enabled());
}

#[test]
fn a_robot_left_open_is_closed_and_resynced() {
    let mut b = Bench::new(P3dxEmulator::new(RobotModel::P3dx));
    b.run_until_open(100);
    // The client goes away without CLOSE; a new one starts on the same robot 1.5 s later.
    let later = b.now_ns + 1_500 * MS;
    let mut emu = b.emu.clone();
    emu.motion(later as f64 * 1e-9 - 0.5, 1.0);
    assert!(emu.is_open());
    let mut b = Bench::at(emu, later);
    b.run_until_open(300);
    assert_eq!(b.events.first(), Some(&Event::StillOpen));
    assert_eq!(b.emu.stats().closes, 1);
    assert_eq!(b.emu.stats().opens, 2);
}

/// Bytes an earlier session left on the line (a CONFIGpac, SYNC echoes of other steps) reach a client
/// that is syncing. Starting over on each of them kept two SYNC0s in flight, and their echoes
/// restarted the handshake again and again: the bridge never opened and never gave up. They
/// are ignored now, and the handshake finishes.
#[test]
fn stale_packets_do_not_keep_the_handshake_from_finishing() {
    use mmae_driver_bridge::arcos::command::{encode_bare, id};
    use mmae_driver_bridge::arcos::packet;
    let mut stale = Vec::new();
    packet::encode(0x20, b"Pioneer\0p3dx\0EMULATED\0", &mut stale).unwrap();
    encode_bare(id::SYNC1, &mut stale);
    encode_bare(id::SYNC2, &mut stale);
    let mut b = Bench::new(P3dxEmulator::new(RobotModel::P3dx));
    let (now, mut to_robot, mut events) = (b.now_ns, std::mem::take(&mut b.to_robot), Vec::new());
    b.conn.receive(&stale, now, &mut to_robot, &mut events);
    assert_eq!(to_robot, [0xFA, 0xFB, 0x03, 0x00, 0x00, 0x00], "only the first SYNC0 is on its way");
    b.to_robot = to_robot;
    let steps = b.run_until_open(200);
    assert!(steps < 20, "{steps}");
    assert_eq!(b.emu.stats().opens, 1);
}

/// A late echo of an earlier step (the robot answered a SYNC0 that had been sent twice) is
/// passed over; the next step's echo still moves the handshake on.
#[test]
fn a_late_echo_is_passed_over() {
    use mmae_driver_bridge::arcos::command::{encode_bare, id};
    let mut conn = Connection::new(ConnectionConfig::default());
    let (mut out, mut events) = (Vec::new(), Vec::new());
    conn.start(0, None, &mut out);
    out.clear();
    let echo = |step| {
        let mut v = Vec::new();
        encode_bare(step, &mut v);
        v
    };
    conn.receive(&echo(id::SYNC0), MS, &mut out, &mut events);
    assert_eq!(std::mem::take(&mut out), echo(id::SYNC1));
    conn.receive(&echo(id::SYNC0), 2 * MS, &mut out, &mut events);
    assert!(out.is_empty(), "a late SYNC0 echo sends nothing: {out:02x?}");
    conn.receive(&echo(id::SYNC1), 3 * MS, &mut out, &mut events);
    assert_eq!(std::mem::take(&mut out), echo(id::SYNC2));
    assert!(events.is_empty(), "{events:?}");
}

#[test]
fn silence_fails_an_open_link() {
    let mut b = Bench::new(P3dxEmulator::new(RobotModel::P3dx));
    b.run_until_open(100);
    b.events.clear();
    let t0 = b.now_ns;
    while b.conn.is_open() {
        // The robot stops answering: nothing is passed to the emulator or back.
        b.now_ns += 10 * MS;
        b.conn.poll(b.now_ns, &mut b.to_robot, &mut b.events);
    }
    assert!(matches!(b.events[..], [Event::Failed(Failure::SipTimeout { .. })]));
    assert!(b.now_ns - t0 <= 1_100 * MS);
}

/// Runs the connection on a serial line at `line` baud against the emulator, both ends
/// hearing each other only at the same rate, as the caller of [`Event::SetBaud`] does;
/// `deaf_after_switch`: the robot never answers at the new rate.
fn serial_run(deaf_after_switch: bool) -> (Connection, P3dxEmulator, Vec<Event>) {
    let mut conn = Connection::new(ConnectionConfig::default());
    let mut emu = P3dxEmulator::new(RobotModel::P3dx);
    let (mut line, mut now) = (9600u32, 1_000 * MS);
    let (mut to_robot, mut events) = (Vec::new(), Vec::new());
    conn.start(now, Some(line), &mut to_robot);
    let mut switched = false;
    for _ in 0..300 {
        let t = now as f64 * 1e-9;
        let mut to_client = Vec::new();
        if line == emu.host_baud() && !(deaf_after_switch && switched) {
            emu.receive(&std::mem::take(&mut to_robot), t, &mut to_client);
        }
        to_robot.clear();
        emu.motion(t, 0.01);
        if emu.sip_due(t) {
            emu.send_sip(&BaseState::default(), t, &mut to_client);
        }
        if line != emu.host_baud() || (deaf_after_switch && switched) {
            to_client.clear();
        }
        let before = events.len();
        conn.receive(&to_client, now, &mut to_robot, &mut events);
        conn.poll(now, &mut to_robot, &mut events);
        for e in &events[before..] {
            if let Event::SetBaud { baud, .. } = e {
                // What is queued goes out at the old rate, then the line changes.
                if line == emu.host_baud() && !(deaf_after_switch && switched) {
                    emu.receive(&std::mem::take(&mut to_robot), t, &mut Vec::new());
                }
                to_robot.clear();
                line = *baud;
                switched = true;
                conn.send_pulse(&mut to_robot);
            }
        }
        now += 10 * MS;
    }
    (conn, emu, events)
}

#[test]
fn a_serial_line_is_switched_to_38400_when_the_robot_offers_autobaud() {
    let (conn, emu, events) = serial_run(false);
    assert!(conn.is_open(), "{events:?}");
    assert_eq!((conn.line_baud(), emu.host_baud()), (Some(38400), 38400));
    assert!(events.contains(&Event::SetBaud { baud: 38400, reverting: false }));
    assert!(events.contains(&Event::BaudSwitched { baud: 38400 }));
    // SIPs keep coming at the new rate.
    let after = events.iter().position(|e| matches!(e, Event::BaudSwitched { .. })).unwrap();
    assert!(events[after..].iter().filter(|e| matches!(e, Event::Sip(_))).count() >= 10);
    // Over TCP there is no line to switch.
    let mut b = Bench::new(P3dxEmulator::new(RobotModel::P3dx));
    b.run_until_open(100);
    for _ in 0..30 {
        b.step();
    }
    assert!(!b.events.iter().any(|e| matches!(e, Event::SetBaud { .. })));
    assert_eq!(b.emu.host_baud(), 9600);
}

#[test]
fn no_answer_at_the_new_rate_goes_back_to_the_old_one() {
    let (conn, _, events) = serial_run(true);
    assert!(events.contains(&Event::SetBaud { baud: 9600, reverting: true }), "{events:?}");
    assert!(!events.iter().any(|e| matches!(e, Event::BaudSwitched { .. })));
    assert_ne!(conn.line_baud(), Some(38400));
}
