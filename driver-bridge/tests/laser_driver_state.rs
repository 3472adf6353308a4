//! The laser driver's state machine against the emulated LMS200 on an in-memory line, with a
//! simulated clock: start-up, probing, streaming, damaged bytes, loss, stall, shutdown. Every
//! run is exactly repeatable; times are simulated, never wall-clock.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::io;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use mmae_driver_bridge::laser_driver::{Connector, LaserDriver, LaserDriverConfig, Outputs, Phase, Port};
use mmae_driver_bridge::lms200::command::{BaudRate, OperatingMode, Request};
use mmae_driver_bridge::lms200::scan::encode_scan;
use mmae_driver_bridge::lms200::telegram::{ADDRESS_TO_SCANNER, encode_telegram};
use mmae_driver_bridge::lms200::Units;
use mmae_emulator::lms200::{Lms200Emulator, OutputTiming, SentScan};
use mmae_ipc::{Clock, LaserScan, LifecycleState, NodeStatus, SimClock, scan_flags, status_flags};

const MS: u64 = 1_000_000;

/// The line and the scanner behind it.
struct Bench {
    lms: Lms200Emulator,
    clock: SimClock,
    ranges: [f32; 181],
    host_baud: u32,
    to_host: VecDeque<u8>,
    /// Bumped on every unplug: ports of an older generation fail.
    generation: u64,
    plugged: bool,
    /// While unplugged, the cable is back at this time.
    replug_at_ns: u64,
    /// Injected after every scan telegram.
    garbage: Vec<u8>,
    /// Every n-th scan telegram gets one byte flipped (0: none).
    corrupt_every: u64,
    scans_on_line: u64,
    corrupted: u64,
    open_times_ns: Vec<u64>,
    /// Every scan telegram put on the line, with its sweep's true measurement time.
    sent: Vec<SentScan>,
    /// Bytes at another rate than the host's reach it as noise (else as nothing).
    noise_at_other_rates: bool,
}

impl Bench {
    fn new(clock: &SimClock) -> Rc<RefCell<Bench>> {
        let mut ranges = [3.0f32; 181];
        ranges[10] = f32::INFINITY;
        ranges[20] = f32::NAN;
        ranges[30] = 0.731;
        Rc::new(RefCell::new(Bench {
            lms: Lms200Emulator::new(),
            clock: clock.clone(),
            ranges,
            host_baud: 9600,
            to_host: VecDeque::new(),
            generation: 0,
            plugged: true,
            replug_at_ns: 0,
            garbage: Vec::new(),
            corrupt_every: 0,
            scans_on_line: 0,
            corrupted: 0,
            open_times_ns: Vec::new(),
            sent: Vec::new(),
            noise_at_other_rates: false,
        }))
    }

    fn now_s(&self) -> f64 {
        self.clock.now_ns() as f64 / 1e9
    }

    /// Sends a request to the scanner as if an earlier driver had, at the scanner's rate.
    fn prepare(&mut self, request: Request) {
        let mut bytes = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &request.payload(), &mut bytes).unwrap();
        let now = self.now_s();
        self.lms.receive(&bytes, now);
        // Long enough for the reply to be out and a rate change to take effect; the reply went
        // to the earlier driver.
        self.clock.advance(100 * MS);
        let now = self.now_s();
        self.lms.transmit(now, &mut Vec::new());
    }

    /// Puts the telegrams of the sweeps due by now on the line (damaged as asked) and moves
    /// the bytes on the line by now to the host, if it listens at their rate.
    fn pump(&mut self) {
        let now = self.now_s();
        while let Some(sweep) = self.lms.next_sweep(now).filter(|s| s.start_s <= now) {
            let mut telegram = Vec::new();
            encode_scan(&self.ranges, self.lms.units(), 0, &mut telegram);
            self.scans_on_line += 1;
            if self.corrupt_every > 0 && self.scans_on_line.is_multiple_of(self.corrupt_every) {
                telegram[100] ^= 0x10;
                self.corrupted += 1;
            }
            telegram.extend_from_slice(&self.garbage);
            let sent = self.lms.send_scan_bytes(sweep, &telegram);
            self.sent.push(sent);
        }
        let host = self.host_baud;
        let noise = self.noise_at_other_rates;
        let to_host = &mut self.to_host;
        self.lms.transmit_with_rate(now, |bytes, rate| {
            // At the wrong rate the host hears nothing useful: framing errors, or nothing.
            if rate == host {
                to_host.extend(bytes);
            } else if noise {
                to_host.extend(bytes.iter().map(|b| b.rotate_left(3) ^ 0x5a));
            }
        });
    }

    fn unplug(&mut self, for_ns: u64) {
        self.plugged = false;
        self.generation += 1;
        self.replug_at_ns = self.clock.now_ns() + for_ns;
        self.to_host.clear();
    }
}

struct MemPort {
    bench: Rc<RefCell<Bench>>,
    generation: u64,
}

fn gone() -> io::Error {
    io::Error::new(io::ErrorKind::BrokenPipe, "unplugged")
}

impl Port for MemPort {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut b = self.bench.borrow_mut();
        if !b.plugged || b.generation != self.generation {
            return Err(gone());
        }
        if b.to_host.is_empty() {
            // Up to 10 ms of line time, 1 ms at a time, until bytes are on the line.
            for _ in 0..10 {
                b.pump();
                if !b.to_host.is_empty() {
                    break;
                }
                b.clock.advance(MS);
            }
        }
        let n = buf.len().min(b.to_host.len());
        for (slot, byte) in buf.iter_mut().zip(b.to_host.drain(..n)) {
            *slot = byte;
        }
        Ok(n)
    }

    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let mut b = self.bench.borrow_mut();
        if !b.plugged || b.generation != self.generation {
            return Err(gone());
        }
        b.clock.advance(MS);
        // Let a rate change the scanner answered earlier take effect by now.
        b.pump();
        if b.host_baud == b.lms.baud_rate() {
            let now = b.now_s();
            b.lms.receive(bytes, now);
        }
        Ok(())
    }

    fn set_baud_rate(&mut self, baud: u32) -> io::Result<()> {
        self.bench.borrow_mut().host_baud = baud;
        Ok(())
    }

    fn describe(&self) -> String {
        format!("memory line at {} baud", self.bench.borrow().host_baud)
    }
}

struct MemConnector {
    bench: Rc<RefCell<Bench>>,
}

impl Connector for MemConnector {
    type Port = MemPort;

    fn open(&mut self, baud: u32) -> io::Result<MemPort> {
        let mut b = self.bench.borrow_mut();
        let now = b.clock.now_ns();
        b.open_times_ns.push(now);
        if !b.plugged {
            if now < b.replug_at_ns {
                return Err(io::Error::new(io::ErrorKind::NotFound, "no such device"));
            }
            b.plugged = true;
        }
        b.host_baud = baud;
        b.to_host.clear();
        Ok(MemPort { bench: Rc::clone(&self.bench), generation: b.generation })
    }

    fn sleep(&mut self, duration: Duration) {
        self.bench.borrow().clock.advance(duration.as_nanos() as u64);
    }
}

type Hook = Box<dyn FnMut(usize, &mut Bench)>;

/// Records what the driver publishes and stops it after `stop_after` scans; `hook` runs after
/// each scan with the scan count.
struct Recorder {
    scans: Rc<RefCell<Vec<LaserScan>>>,
    statuses: Rc<RefCell<Vec<NodeStatus>>>,
    bench: Rc<RefCell<Bench>>,
    stop: Arc<AtomicBool>,
    stop_after: usize,
    hook: Hook,
}

impl Outputs for Recorder {
    fn scan(&mut self, scan: &LaserScan) -> Result<(), String> {
        let n = {
            let mut scans = self.scans.borrow_mut();
            scans.push(*scan);
            scans.len()
        };
        (self.hook)(n, &mut self.bench.borrow_mut());
        if n >= self.stop_after {
            self.stop.store(true, Ordering::Relaxed);
        }
        Ok(())
    }

    fn status(&mut self, status: &NodeStatus, _summary: &str) -> Result<(), String> {
        self.statuses.borrow_mut().push(*status);
        Ok(())
    }
}

struct Run {
    bench: Rc<RefCell<Bench>>,
    scans: Vec<LaserScan>,
    statuses: Vec<NodeStatus>,
    counters: mmae_driver_bridge::laser_driver::Counters,
    phase: Phase,
}

fn test_config() -> LaserDriverConfig {
    LaserDriverConfig { port: "memory".into(), ..LaserDriverConfig::default() }
}

/// Runs the driver until `stop_after` scans were published (or the simulated `limit_s` passed).
fn run(
    config: LaserDriverConfig,
    prepare: impl FnOnce(&mut Bench),
    stop_after: usize,
    hook: Hook,
    limit_s: u64,
) -> Run {
    let clock = SimClock::new(1_000 * MS);
    let bench = Bench::new(&clock);
    prepare(&mut bench.borrow_mut());
    let stop = Arc::new(AtomicBool::new(false));
    let scans = Rc::new(RefCell::new(Vec::new()));
    let statuses = Rc::new(RefCell::new(Vec::new()));
    let outputs = Recorder {
        scans: Rc::clone(&scans),
        statuses: Rc::clone(&statuses),
        bench: Rc::clone(&bench),
        stop: Arc::clone(&stop),
        stop_after,
        hook,
    };
    // A watchdog on simulated time, so a broken driver fails the test instead of hanging it.
    let limit_ns = clock.now_ns() + limit_s * 1_000 * MS;
    let guard = Arc::clone(&stop);
    let watched = WatchedConnector {
        inner: MemConnector { bench: Rc::clone(&bench) },
        clock: clock.clone(),
        limit_ns,
        stop: guard,
    };
    let mut driver = LaserDriver::new(config, watched, outputs, clock.clone(), stop).unwrap();
    let counters = driver.run();
    let phase = driver.phase();
    drop(driver);
    // A rate change answered last takes effect once its reply is on the line.
    let later = bench.borrow().now_s() + 1.0;
    bench.borrow_mut().lms.transmit(later, &mut Vec::new());
    let scans = scans.borrow().clone();
    let statuses = statuses.borrow().clone();
    Run { bench, scans, statuses, counters, phase }
}

/// Stops the driver once simulated time passes a limit (checked on every open and sleep).
struct WatchedConnector {
    inner: MemConnector,
    clock: SimClock,
    limit_ns: u64,
    stop: Arc<AtomicBool>,
}

impl WatchedConnector {
    fn check(&self) {
        if self.clock.now_ns() >= self.limit_ns {
            self.stop.store(true, Ordering::Relaxed);
        }
    }
}

impl Connector for WatchedConnector {
    type Port = MemPort;

    fn open(&mut self, baud: u32) -> io::Result<MemPort> {
        self.check();
        self.inner.open(baud)
    }

    fn sleep(&mut self, duration: Duration) {
        self.inner.sleep(duration);
        self.check();
    }
}

fn no_hook() -> Hook {
    Box::new(|_, _| {})
}

fn intervals_ms(scans: &[LaserScan]) -> Vec<f64> {
    scans.windows(2).map(|w| (w[1].stamp_ns - w[0].stamp_ns) as f64 / 1e6).collect()
}

#[test]
fn laser_driver_starts_from_power_on_and_streams_at_38400_and_9_4_hz() {
    let r = run(test_config(), |_| {}, 30, no_hook(), 60);
    assert_eq!(r.scans.len(), 30);
    assert_eq!(r.counters.sessions, 1);
    assert_eq!(r.counters.reconnects, 0);
    assert_eq!(r.counters.dropped_bytes, 0, "a clean line drops nothing");
    for (i, scan) in r.scans.iter().enumerate() {
        assert_eq!(scan.seq, i as u64 + 1);
        assert_eq!(scan.ranges_m[10], f32::INFINITY);
        assert!(scan.ranges_m[20].is_nan());
        assert!((scan.ranges_m[30] - 0.731).abs() < 1e-6);
        assert!((scan.ranges_m[0] - 3.0).abs() < 1e-6);
        assert_eq!(scan.invalid_beams, 2);
        assert_eq!(scan.flags, scan_flags::FROM_EMULATOR | scan_flags::INVALID_BEAMS_PRESENT);
        assert_eq!(scan.range_max_m, LaserScan::LMS200_MM_MODE_RANGE_MAX_M);
        scan.validate().unwrap();
    }
    // 372 bytes of 10 bits at 38400 baud are 96.9 ms on the line; the next telegram starts
    // with the next sweep after that, eight sweeps of 13.3 ms on (simulated time, exact).
    for dt in intervals_ms(&r.scans) {
        assert!((dt - 8000.0 / 75.0).abs() < 1.01, "interval {dt} ms");
    }
    let connected =
        r.statuses.iter().find(|s| s.flags & status_flags::DEVICE_CONNECTED != 0).expect("a connected report");
    assert_eq!(connected.state(), Ok(LifecycleState::Running));
    assert_ne!(connected.flags & status_flags::EMULATED, 0);
    let last = r.statuses.last().unwrap();
    assert_eq!(last.state(), Ok(LifecycleState::Stopped));
    assert_eq!(last.messages_out, 30);
    assert_eq!(r.phase, Phase::Stopped);
    // Shutdown stopped continuous output and put the scanner back at 9600 baud.
    let b = r.bench.borrow();
    assert!(!b.lms.is_streaming());
    assert_eq!(b.lms.baud_rate(), 9600);
}

#[test]
fn laser_driver_finds_a_scanner_left_streaming_at_38400() {
    let prepare = |b: &mut Bench| {
        b.prepare(Request::SwitchMode(OperatingMode::Baud(BaudRate::B38400)));
        b.prepare(Request::SwitchMode(OperatingMode::ContinuousAll));
    };
    let r = run(test_config(), prepare, 10, no_hook(), 60);
    assert_eq!(r.scans.len(), 10);
    assert_eq!(r.counters.sessions, 1);
    // Three unanswered attempts at 9600 and one at 19200 (1 s each) before 38400 answered.
    let first_scan_s = (r.scans[0].stamp_ns - 1_000 * MS) as f64 / 1e9;
    assert!(first_scan_s > 4.0 && first_scan_s < 6.0, "first scan after {first_scan_s} s");
}

#[test]
fn laser_driver_finds_a_streaming_scanner_whose_scans_hold_nack_bytes() {
    // A scanner left streaming at 38400 baud, with a 0x15 (the NACK byte) between scans as a
    // range byte of a telegram joined mid-way would be: stray bytes, not refusals of the
    // driver's requests, which must not use up the attempts before the reply comes.
    let prepare = |b: &mut Bench| {
        b.prepare(Request::SwitchMode(OperatingMode::Baud(BaudRate::B38400)));
        b.prepare(Request::SwitchMode(OperatingMode::ContinuousAll));
        b.garbage = vec![0x15, 0x00, 0x15];
    };
    let r = run(test_config(), prepare, 10, no_hook(), 60);
    assert_eq!(r.scans.len(), 10, "counters {:?}", r.counters);
    assert_eq!(r.counters.sessions, 1);
    assert_eq!(r.counters.failed_attempts, 0, "found on the first search");
}

#[test]
fn laser_driver_moves_on_from_a_rate_that_hears_only_noise() {
    // A scanner left streaming at 38400 baud, heard as garbage at 9600 and 19200: the driver
    // tries the next rate as soon as the garbage shows, not after every attempt's timeout.
    let prepare = |b: &mut Bench| {
        b.prepare(Request::SwitchMode(OperatingMode::Baud(BaudRate::B38400)));
        b.prepare(Request::SwitchMode(OperatingMode::ContinuousAll));
        b.noise_at_other_rates = true;
    };
    let r = run(test_config(), prepare, 10, no_hook(), 60);
    assert_eq!(r.scans.len(), 10, "counters {:?}", r.counters);
    assert_eq!(r.counters.sessions, 1);
    let first_scan_s = (r.scans[0].stamp_ns - 1_000 * MS) as f64 / 1e9;
    assert!(first_scan_s < 2.5, "first scan after {first_scan_s} s");
}

#[test]
fn laser_driver_runs_at_500k_and_9600() {
    // At 500 kBd every sweep of the 75 Hz mirror; at 9600 baud the 387.5 ms telegram spans 30.
    for (baud, period_ms) in [(500_000, 1000.0 / 75.0), (9600, 30_000.0 / 75.0)] {
        let r = run(LaserDriverConfig { baud, ..test_config() }, |_| {}, 12, no_hook(), 60);
        assert_eq!(r.scans.len(), 12, "{baud}");
        for dt in intervals_ms(&r.scans) {
            assert!((dt - period_ms).abs() < 1.01, "{baud} baud: interval {dt} ms");
        }
    }
}

/// Each published scan against the sweep it carries (the latest measured no later than its
/// stamp; telegrams are at least a sweep apart): the driver's stamp less the sweep's true
/// measurement time, ms.
fn stamp_errors_ms(r: &Run) -> Vec<f64> {
    let b = r.bench.borrow();
    r.scans
        .iter()
        .map(|scan| {
            let t = scan.stamp_ns as f64 / 1e9;
            let sweep = b.sent.iter().rev().find(|s| s.sweep.measured_s <= t + 1e-6).expect("a sweep before it");
            (t - sweep.sweep.measured_s) * 1e3
        })
        .collect()
}

#[test]
fn scan_stamps_are_the_sweeps_measurement_times() {
    for baud in [38400, 500_000] {
        let r = run(LaserDriverConfig { baud, ..test_config() }, |_| {}, 40, no_hook(), 60);
        let errors = stamp_errors_ms(&r);
        assert_eq!(errors.len(), 40);
        // The host reads every millisecond of simulated time: the last byte is seen up to 1 ms
        // after it is on the line, never before.
        assert!(errors.iter().all(|e| (-0.01..1.0).contains(e)), "{baud} baud: {errors:?}");
    }
    // Telegrams back to back carry a sweep completed up to one revolution before they start.
    let prepare = |b: &mut Bench| b.lms = Lms200Emulator::with_timing(OutputTiming::FreeLine);
    let r = run(test_config(), prepare, 40, no_hook(), 60);
    let errors = stamp_errors_ms(&r);
    assert!(errors.iter().all(|e| (-0.01..1000.0 / 75.0 + 1.0).contains(e)), "{errors:?}");
    for dt in intervals_ms(&r.scans) {
        assert!((dt - 96.875).abs() < 1.0, "interval {dt} ms");
    }
}

#[test]
fn laser_driver_counts_and_skips_garbage_and_corrupt_scans() {
    let prepare = |b: &mut Bench| {
        b.garbage = vec![0x55, 0x02, 0x80, 0xff, 0x13, 0x00];
        b.corrupt_every = 5;
    };
    let r = run(test_config(), prepare, 40, no_hook(), 60);
    assert_eq!(r.scans.len(), 40);
    let b = r.bench.borrow();
    assert!(b.corrupted >= 8, "{} corrupted", b.corrupted);
    assert_eq!(r.counters.crc_errors, b.corrupted, "every corrupted scan is a CRC error");
    assert!(r.counters.dropped_bytes >= b.corrupted * 372 + 40 * 6, "{} dropped", r.counters.dropped_bytes);
    // The scans that got through are whole and right.
    assert!(r.scans.iter().all(|s| (s.ranges_m[30] - 0.731).abs() < 1e-6 && s.invalid_beams == 2));
    // Scan numbers have no gaps: a skipped telegram is not a published scan.
    assert!(r.scans.windows(2).all(|w| w[1].seq == w[0].seq + 1));
    let last = r.statuses.last().unwrap();
    assert_eq!(last.dropped_bytes, r.counters.dropped_bytes);
    assert_eq!(last.faults, r.counters.crc_errors + r.counters.nacks + r.counters.decode_errors);
    assert_eq!(r.counters.sessions, 1, "damaged bytes alone do not drop the session");
}

#[test]
fn laser_driver_reconnects_with_backoff_after_unplug() {
    let hook: Hook = Box::new(|n, b| {
        if n == 20 {
            b.unplug(3_000 * MS);
        }
    });
    let r = run(test_config(), |_| {}, 40, hook, 120);
    assert_eq!(r.scans.len(), 40);
    assert_eq!(r.counters.reconnects, 1);
    assert_eq!(r.counters.sessions, 2);
    // Opens: the first, then failures while unplugged, spaced by a doubling delay.
    let opens = r.bench.borrow().open_times_ns.clone();
    let gaps: Vec<f64> = opens.windows(2).skip(1).map(|w| (w[1] - w[0]) as f64 / 1e9).collect();
    assert!(opens.len() >= 4, "{opens:?}");
    for w in gaps.windows(2).take(gaps.len().saturating_sub(1)) {
        assert!(w[1] >= w[0] * 1.5, "backoff gaps {gaps:?}");
    }
    let degraded = r.statuses.iter().find(|s| s.state() == Ok(LifecycleState::Degraded)).expect("a degraded report");
    assert_eq!(degraded.flags & status_flags::DEVICE_CONNECTED, 0);
    assert!(!degraded.last_error().is_empty());
    let last_running = r.statuses.iter().rev().find(|s| s.state() == Ok(LifecycleState::Running)).unwrap();
    assert_eq!(last_running.reconnects, 1);
    // The scanner kept streaming at 38400 while unplugged; the driver found it there at once.
    assert_eq!(r.bench.borrow().lms.baud_rate(), 9600, "restored at shutdown");
}

#[test]
fn laser_driver_reopens_a_stalled_scanner() {
    let hook: Hook = Box::new(|n, b| {
        if n == 10 {
            // Power cycle: the scanner is back at 9600 and silent.
            let now = b.now_s();
            b.lms.reset(now);
        }
    });
    let r = run(test_config(), |_| {}, 20, hook, 120);
    assert_eq!(r.scans.len(), 20);
    assert_eq!(r.counters.stalls, 1);
    assert_eq!(r.counters.reconnects, 1);
    let gap = intervals_ms(&r.scans)[9];
    assert!(gap > 1000.0, "the stall lasted the scan timeout at least: {gap} ms");
}

#[test]
fn laser_driver_configures_centimetres() {
    let r = run(LaserDriverConfig { units: Units::Cm, ..test_config() }, |_| {}, 5, no_hook(), 60);
    assert_eq!(r.scans.len(), 5);
    assert_eq!(r.bench.borrow().lms.units(), Units::Cm);
    for scan in &r.scans {
        assert_eq!(scan.range_max_m, Units::Cm.range_max_m());
        assert!((scan.ranges_m[30] - 0.73).abs() < 1e-5, "{}", scan.ranges_m[30]);
        scan.validate().unwrap();
    }
}

#[test]
fn laser_driver_stops_while_the_scanner_is_missing() {
    let prepare = |b: &mut Bench| b.unplug(u64::MAX / 4);
    let r = run(test_config(), prepare, 1, no_hook(), 20);
    assert!(r.scans.is_empty());
    assert_eq!(r.phase, Phase::Stopped);
    assert!(r.statuses.iter().any(|s| s.state() == Ok(LifecycleState::Degraded)));
    assert_eq!(r.statuses.last().unwrap().state(), Ok(LifecycleState::Stopped));
    let opens = r.bench.borrow().open_times_ns.len();
    // 20 s with the delay doubling from 0.25 s to 4 s: a handful of attempts, not a spin.
    assert!((4..=10).contains(&opens), "{opens} open attempts");
}

#[test]
fn laser_driver_reports_status_once_a_second() {
    let r = run(test_config(), |_| {}, 50, no_hook(), 60);
    let running: Vec<&NodeStatus> = r.statuses.iter().filter(|s| s.state() == Ok(LifecycleState::Running)).collect();
    assert!(running.len() >= 4, "{} reports", running.len());
    for w in running.windows(2) {
        let dt = (w[1].stamp_ns - w[0].stamp_ns) as f64 / 1e9;
        assert!(dt <= 1.1, "report gap {dt} s");
        assert_eq!(w[1].seq, w[0].seq + 1);
    }
}

#[test]
fn laser_driver_sets_a_scanner_left_in_a_16_m_mode_back_to_mode_0() {
    let prepare = |b: &mut Bench| b.lms = Lms200Emulator::new().with_measuring_mode(0x04);
    let r = run(test_config(), prepare, 5, no_hook(), 60);
    assert_eq!(r.scans.len(), 5);
    assert_eq!(r.bench.borrow().lms.measuring_mode(), 0x00);
    assert!(r.scans.iter().all(|s| (s.ranges_m[30] - 0.731).abs() < 1e-6));
}

#[test]
fn laser_driver_refuses_a_scanner_it_cannot_set_to_mode_0_and_names_the_mode() {
    let prepare = |b: &mut Bench| {
        b.lms = Lms200Emulator::new().with_measuring_mode(0x04).with_installation_password(*b"OWNERPW1")
    };
    let r = run(test_config(), prepare, 1, no_hook(), 20);
    assert!(r.scans.is_empty(), "nothing decoded in a mode it does not know");
    assert!(r.counters.sessions == 0 && r.counters.failed_attempts >= 2, "{:?}", r.counters);
    let error = r.statuses.iter().rev().map(|s| s.last_error().to_string()).find(|e| !e.is_empty()).unwrap();
    assert!(error.contains("mode 0x04") && error.contains("16 m"), "{error}");
}
