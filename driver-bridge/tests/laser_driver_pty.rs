//! The real `mmae-laser-driver` process against the emulated LMS200 on a pseudo-terminal,
//! watched over iceoryx2: it publishes scans at the scanner's rate, survives unplugging,
//! counts and skips damaged bytes, and finds a scanner left streaming at 38400 baud.
//!
//! Assertions are on counts and on the driver's own stamps, with generous waits, so a loaded
//! machine makes the tests slower, not flaky.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use mmae_emulator::pty::PtyPort;
use mmae_emulator::lms200::Lms200Emulator;
use mmae_driver_bridge::lms200::command::{BaudRate, OperatingMode, Request};
use mmae_driver_bridge::lms200::scan::encode_scan;
use mmae_driver_bridge::lms200::telegram::{ADDRESS_TO_SCANNER, encode_telegram};
use mmae_ipc::{
    LaserScan, LifecycleState, NodeStatus, Services, Subscriber, open_scan, open_status, scan_flags, status_flags,
};

/// What the test tells the emulated line to do.
#[derive(Default)]
struct Control {
    /// Garbage written after every scan telegram.
    garbage: Vec<u8>,
    /// Every n-th scan telegram gets a byte flipped (0: none).
    corrupt_every: u64,
    unplug: bool,
    plug: bool,
    scans_sent: u64,
    corrupted: u64,
    streaming: bool,
    baud: u32,
}

/// The emulated scanner on a pty, run by a thread in real time.
struct Line {
    control: Arc<Mutex<Control>>,
    quit: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

fn ranges() -> [f32; 181] {
    let mut r = [2.5f32; 181];
    r[45] = f32::INFINITY;
    r[135] = 1.234;
    r
}

impl Line {
    fn start(symlink: &Path, lms: Lms200Emulator) -> Line {
        let mut port = PtyPort::open(Some(symlink)).expect("a pty");
        let control = Arc::new(Mutex::new(Control::default()));
        let quit = Arc::new(AtomicBool::new(false));
        let (c, q) = (Arc::clone(&control), Arc::clone(&quit));
        let thread = std::thread::spawn(move || {
            let mut lms = lms;
            let start = Instant::now();
            let mut buf = [0u8; 4096];
            while !q.load(Ordering::Relaxed) {
                let now = start.elapsed().as_secs_f64();
                {
                    let mut ctl = c.lock().unwrap();
                    if std::mem::take(&mut ctl.unplug) {
                        port.hang_up();
                    }
                    if std::mem::take(&mut ctl.plug) {
                        port.plug_in().expect("a new pty");
                    }
                }
                let n = port.read(&mut buf).unwrap_or(0);
                // At the wrong rate the scanner hears garbage: ignore it.
                if n > 0 && port.host_baud() == Some(lms.baud_rate()) {
                    lms.receive(&buf[..n], now);
                }
                while let Some(sweep) = lms.next_sweep(now).filter(|s| s.start_s <= now) {
                    let mut telegram = Vec::new();
                    encode_scan(&ranges(), lms.units(), 0, &mut telegram);
                    let mut ctl = c.lock().unwrap();
                    ctl.scans_sent += 1;
                    if ctl.corrupt_every > 0 && ctl.scans_sent.is_multiple_of(ctl.corrupt_every) {
                        telegram[200] ^= 0x04;
                        ctl.corrupted += 1;
                    }
                    telegram.extend_from_slice(&ctl.garbage);
                    drop(ctl);
                    lms.send_scan_bytes(sweep, &telegram);
                }
                let host = port.host_baud();
                let mut out = Vec::new();
                lms.transmit_with_rate(now, |bytes, rate| {
                    if host == Some(rate) {
                        out.extend_from_slice(bytes);
                    }
                });
                let _ = port.write(&out);
                {
                    let mut ctl = c.lock().unwrap();
                    ctl.streaming = lms.is_streaming();
                    ctl.baud = lms.baud_rate();
                }
                let next = lms.next_event_s(now).map_or(0.002, |t| (t - now).clamp(0.0, 0.002));
                std::thread::sleep(Duration::from_secs_f64(next));
            }
        });
        Line { control, quit, thread: Some(thread) }
    }

    fn with<T>(&self, f: impl FnOnce(&mut Control) -> T) -> T {
        f(&mut self.control.lock().unwrap())
    }
}

impl Drop for Line {
    fn drop(&mut self) {
        self.quit.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The driver process; killed if the test ends without stopping it.
///
/// Each test spawns it before it creates the pty: a child inherits the descriptors open at the
/// time, and one holding the pty's master would keep the line up when the test unplugs it.
struct Driver {
    child: Option<Child>,
    log: PathBuf,
}

impl Driver {
    fn spawn(dir: &Path, port: &Path, prefix: &str) -> Driver {
        let config = dir.join("laser-driver.toml");
        std::fs::write(
            &config,
            // Short waits keep the tests quick; a long scan timeout keeps a loaded machine from
            // looking like a stalled scanner.
            "reply_timeout_s = 0.5\nmode_switch_timeout_s = 1.0\nreconnect_initial_s = 0.1\nreconnect_max_s = 1.0\n\
             baud_settle_s = 0.05\nscan_timeout_s = 3.0\n",
        )
        .unwrap();
        let log = dir.join("driver.log");
        let child = Command::new(env!("CARGO_BIN_EXE_mmae-laser-driver"))
            .arg("--port")
            .arg(port)
            .arg("--config")
            .arg(&config)
            .arg("--service-prefix")
            .arg(prefix)
            .env("RUST_LOG", "info")
            .env_remove("NOTIFY_SOCKET")
            .stdout(Stdio::null())
            .stderr(File::create(&log).unwrap())
            .spawn()
            .expect("the driver starts");
        Driver { child: Some(child), log }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// SIGTERM, then the exit status within 10 s.
    fn terminate(&mut self) -> std::process::ExitStatus {
        let child = self.child.as_mut().expect("running");
        let pid = nix::unistd::Pid::from_raw(child.id() as i32);
        nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(status) = child.try_wait().unwrap() {
                self.child = None;
                return status;
            }
            assert!(Instant::now() < deadline, "the driver did not exit on SIGTERM:\n{}", self.log());
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The test's iceoryx2 subscribers.
struct Watch {
    _node: Node<ipc::Service>,
    scans: Subscriber<LaserScan>,
    status: Subscriber<NodeStatus>,
    statuses: Vec<NodeStatus>,
}

impl Watch {
    fn open(prefix: &str) -> Watch {
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let services = Services::new(prefix).unwrap();
        let scans = open_scan(&node, &services).unwrap().subscriber().unwrap();
        let status = open_status(&node, &services).unwrap().subscriber().unwrap();
        Watch { _node: node, scans, status, statuses: Vec::new() }
    }

    fn drain_status(&mut self) {
        let _ = self.status.take_events();
        while let Some(s) = self.status.receive().unwrap() {
            self.statuses.push(*s);
        }
    }

    /// Collects `n` scans, waiting at most `timeout`.
    fn scans(&mut self, n: usize, timeout: Duration, driver: &Driver) -> Vec<LaserScan> {
        let deadline = Instant::now() + timeout;
        let mut got = Vec::new();
        while got.len() < n {
            let _ = self.scans.take_events();
            while let Some(s) = self.scans.receive().unwrap() {
                got.push(*s);
            }
            self.drain_status();
            assert!(
                Instant::now() < deadline,
                "{} of {n} scans within {timeout:?}; driver log:\n{}",
                got.len(),
                driver.log()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        got
    }

    /// Waits until a status report satisfies `f`.
    fn status_where(&mut self, timeout: Duration, driver: &Driver, f: impl Fn(&NodeStatus) -> bool) -> NodeStatus {
        let deadline = Instant::now() + timeout;
        loop {
            self.drain_status();
            if let Some(s) = self.statuses.iter().rev().find(|s| f(s)) {
                return *s;
            }
            assert!(Instant::now() < deadline, "no matching status within {timeout:?}; driver log:\n{}", driver.log());
            while self.scans.receive().unwrap().is_some() {}
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

fn prefix(name: &str) -> String {
    format!("test-laser-{}-{name}", std::process::id())
}

fn check_scans(scans: &[LaserScan]) {
    for w in scans.windows(2) {
        assert!(w[1].seq > w[0].seq && w[1].stamp_ns > w[0].stamp_ns);
    }
    for s in scans {
        assert_eq!(s.ranges_m[45], f32::INFINITY);
        assert!((s.ranges_m[135] - 1.234).abs() < 1e-6);
        assert!((s.ranges_m[0] - 2.5).abs() < 1e-6);
        assert_eq!(s.invalid_beams, 1);
        assert_ne!(s.flags & scan_flags::FROM_EMULATOR, 0);
        s.validate().unwrap();
    }
}

fn mean_interval_ms(scans: &[LaserScan]) -> f64 {
    let span = (scans[scans.len() - 1].stamp_ns - scans[0].stamp_ns) as f64 / 1e6;
    span / (scans.len() - 1) as f64
}

#[test]
fn laser_driver_process_publishes_scans_at_about_10_hz() {
    let dir = tempfile::tempdir().unwrap();
    let symlink = dir.path().join("lms200");
    let prefix = prefix("rate");
    let mut watch = Watch::open(&prefix);
    let mut driver = Driver::spawn(dir.path(), &symlink, &prefix);
    let line = Line::start(&symlink, Lms200Emulator::new());

    let scans = watch.scans(25, Duration::from_secs(15), &driver);
    check_scans(&scans);
    // 372-byte telegrams at 38400 baud: 96.9 ms apart; a loaded machine only stretches it.
    let mean = mean_interval_ms(&scans[5..]);
    assert!((60.0..300.0).contains(&mean), "mean scan interval {mean} ms");
    let connected = watch.status_where(Duration::from_secs(5), &driver, |s| {
        s.flags & status_flags::DEVICE_CONNECTED != 0 && s.state() == Ok(LifecycleState::Running)
    });
    assert_ne!(connected.flags & status_flags::EMULATED, 0);
    assert_eq!(connected.node_name(), "laser-driver");

    let status = driver.terminate();
    assert!(status.success(), "exit {status:?}; log:\n{}", driver.log());
    watch.status_where(Duration::from_secs(5), &driver, |s| s.state() == Ok(LifecycleState::Stopped));
    // It stopped continuous output and put the scanner back at 9600 baud on the way out.
    std::thread::sleep(Duration::from_millis(50));
    let (streaming, baud) = line.with(|c| (c.streaming, c.baud));
    assert!(!streaming, "still streaming after shutdown; log:\n{}", driver.log());
    assert_eq!(baud, 9600);
    let log = driver.log();
    assert!(log.contains("38400"), "the log names the rate:\n{log}");
    assert!(log.contains("mmae emulator"), "the log names the scanner type:\n{log}");
}

#[test]
fn laser_driver_process_recovers_from_unplug_and_replug() {
    let dir = tempfile::tempdir().unwrap();
    let symlink = dir.path().join("lms200");
    let prefix = prefix("unplug");
    let mut watch = Watch::open(&prefix);
    let mut driver = Driver::spawn(dir.path(), &symlink, &prefix);
    let line = Line::start(&symlink, Lms200Emulator::new());

    check_scans(&watch.scans(10, Duration::from_secs(15), &driver));
    line.with(|c| c.unplug = true);
    let degraded = watch.status_where(Duration::from_secs(10), &driver, |s| s.state() == Ok(LifecycleState::Degraded));
    assert_eq!(degraded.flags & status_flags::DEVICE_CONNECTED, 0);
    // The hang-up is seen as a failed read, not only as missing scans.
    assert!(
        degraded.last_error().contains("reading the scanner"),
        "{:?}; log:\n{}",
        degraded.last_error(),
        driver.log()
    );
    std::thread::sleep(Duration::from_millis(500));
    line.with(|c| c.plug = true);

    // The scanner kept its rate and kept streaming; the driver finds it again.
    let after = watch.scans(10, Duration::from_secs(15), &driver);
    check_scans(&after);
    let back = watch.status_where(Duration::from_secs(5), &driver, |s| {
        s.state() == Ok(LifecycleState::Running) && s.reconnects >= 1
    });
    assert_ne!(back.flags & status_flags::DEVICE_CONNECTED, 0);
    assert!(driver.terminate().success());
    let log = driver.log();
    assert!(log.contains("lost the scanner"), "{log}");
}

#[test]
fn laser_driver_process_counts_and_skips_corrupt_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let symlink = dir.path().join("lms200");
    let prefix = prefix("corrupt");
    let mut watch = Watch::open(&prefix);
    let mut driver = Driver::spawn(dir.path(), &symlink, &prefix);
    let line = Line::start(&symlink, Lms200Emulator::new());

    check_scans(&watch.scans(5, Duration::from_secs(15), &driver));
    line.with(|c| {
        c.garbage = vec![0xAA, 0x02, 0x80, 0x33, 0x15, 0x7F, 0x02];
        c.corrupt_every = 4;
    });
    // Every scan that arrives intact is published whole and right; the damaged ones are not.
    let scans = watch.scans(20, Duration::from_secs(20), &driver);
    check_scans(&scans);
    let corrupted = line.with(|c| c.corrupted);
    assert!(corrupted >= 3, "{corrupted} corrupted");
    let status = watch.status_where(Duration::from_secs(5), &driver, |s| s.dropped_bytes > 0 && s.faults >= 3);
    assert!(status.dropped_bytes >= 3 * 372, "{} bytes dropped", status.dropped_bytes);
    assert_eq!(status.reconnects, 0, "damaged bytes do not drop the connection");
    assert!(driver.terminate().success());
    assert!(driver.log().contains("bad CRC"), "the log reports the bad CRCs:\n{}", driver.log());
}

#[test]
fn laser_driver_process_finds_a_scanner_already_streaming_at_38400() {
    let dir = tempfile::tempdir().unwrap();
    let symlink = dir.path().join("lms200");
    // An earlier session left the scanner at 38400 baud, streaming.
    let mut lms = Lms200Emulator::new();
    let requests =
        [Request::SwitchMode(OperatingMode::Baud(BaudRate::B38400)), Request::SwitchMode(OperatingMode::ContinuousAll)];
    for (t_s, request) in [0.0, 0.1].into_iter().zip(requests) {
        let mut bytes = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &request.payload(), &mut bytes).unwrap();
        lms.receive(&bytes, t_s);
        lms.transmit(t_s + 0.05, &mut Vec::new());
    }
    assert!(lms.is_streaming() && lms.baud_rate() == 38400);
    let prefix = prefix("streaming");
    let mut watch = Watch::open(&prefix);
    let mut driver = Driver::spawn(dir.path(), &symlink, &prefix);
    let _line = Line::start(&symlink, lms);

    let scans = watch.scans(10, Duration::from_secs(20), &driver);
    check_scans(&scans);
    assert!(driver.terminate().success());
    let log = driver.log();
    assert!(log.contains("no answer at 9600 baud") && log.contains("found at 38400 baud by probing"), "{log}");
}
