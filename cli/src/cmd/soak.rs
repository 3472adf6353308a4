//! `mmae soak`: the emulated stack under a long run of random faults, each checked for a
//! stop in time and a recovery.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use mmae_ipc::{LaserScan, Services, monotonic_now_ns, node_names, open_scan, open_status};
use mmae_stack::{Programs, RobotLink, Stack, StackOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

/// Runs the emulated stack (the world and model of `mmae demo`: the short corridor and the
/// shipped SMAE; the LMS200 at 38400 baud) and injects --faults faults drawn with --seed from
/// the whole set, one after the other:
///
///   kill-laser-driver, kill-controller, kill-motor-bridge   kill -9; restarted 1 s later, as
///                                                            systemd does (RestartSec=1s)
///   stop-laser-driver, stop-controller, stop-motor-bridge   SIGSTOP, SIGCONT once stopped
///   laser-stall      the LMS200 stops answering (fault lms silent)
///   laser-dazzle     every beam of every sweep reads "not valid" on the line: NaN scans
///                    decoded by the driver (fault lms dazzle)
///   nan-scans        the driver is suspended and a stand-in publisher in this process takes
///                    its place on the scan topic, every beam NaN (a driver or replay that
///                    publishes unmeasured scans)
///   future-scans     as nan-scans, the driver's last scan restamped 1 s ahead every 100 ms (a
///                    driver whose clock sync ran away)
///   serial-garbage   random bytes between telegrams on both lines for 1 s; the stack must
///                    drive through it: a miss is a stop during the garbage
///   laser-hangup     the laser's pty hangs up (USB adapter unplugged), plugged back once
///                    stopped
///   robot-cable-pull the P3-DX's pty hangs up, plugged back once stopped
///   tcp-drop         the emulator drops the bridge's TCP connection to the P3-DX (the bridge
///                    is moved to the emulator's TCP server for it, and back to the pty for a
///                    cable pull; such a move is not a fault)
///
/// After each fault it measures, on CLOCK_MONOTONIC, the time from the injection to the first
/// report of the emulated P3-DX with its motors at zero (a `commanded` stop, or its firmware
/// watchdog engaging), and counts a miss when that exceeds the kind's budget:
///
///   310 ms    the 250 ms of the issue (the bridge's command watchdog, the controller's stale
///             scan limit) + 60 ms for loop passes and scheduling on a loaded machine;
///   370 ms    laser-dazzle: the telegram on the line when the fault comes still carries a clean
///             sweep, the next arrives 106.7 ms + 96.9 ms later, the second dazzled one stops
///             (2 x 106.7 + 96.9 + 60 ms);
///   2060 ms   kill-motor-bridge, stop-motor-bridge, robot-cable-pull, tcp-drop: nothing can
///             command zero, so the robot is left to its firmware watchdog (2 s without a packet,
///             + 60 ms); what is measured is the robot really stopping (the watchdog, or a
///             restarted bridge's resync, whichever comes first).
///
/// Once the fault clears (restart, SIGCONT, plug, fault off) the stack must drive again (a
/// forward command reaching the motors) within 5 s: a recovery. Every fault's record goes to
/// DIR/faults.jsonl, the processes' logs to DIR/logs/, the summary to DIR/summary.json.
///
/// --json prints one object: faults, misses, recoveries, stop_latency_ms {p50, p99, max} (over
/// the faults that must stop the robot), by_kind {KIND: {faults, misses, recoveries,
/// stop_latency_ms {p50, max}}}, and the run's seconds and faults_per_minute. Without it a
/// progress line per fault goes to standard error and a table to standard output. Exits
/// non-zero on any miss or failed recovery.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Number of faults to inject.
    #[arg(long, default_value_t = 1000)]
    faults: u32,
    /// Seed of the draw of faults (the same seed gives the same sequence).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object on standard output at the end.
    #[arg(long)]
    json: bool,
    /// Folder for faults.jsonl (one record per fault), summary.json and the processes' logs.
    #[arg(long, default_value = "soak-out")]
    out: PathBuf,
    /// World: a built-in name or a map file.
    #[arg(long, default_value = "short")]
    world: String,
    /// Weights of the controller (SMAE) [default: the shipped smae.mmae, from weights/shipped/
    /// here, this checkout's, or the installed one].
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Draw only these kinds (comma-separated names as listed above) [default: all].
    #[arg(long, value_delimiter = ',', value_parser = parse_kind)]
    kinds: Vec<Kind>,
}

/// Allowance above a budget for a bridge loop pass (10 ms), the emulator's loop (1 ms) and
/// scheduling delays of a loaded machine; the same as the system tests'.
const MARGIN_MS: f64 = 60.0;
/// The budget: the bridge's command watchdog, the controller's stale limit.
const STOP_MS: f64 = 250.0;
/// A telegram interval and a line time at 38400 baud, the second dazzled scan stops.
const DAZZLE_STOP_MS: f64 = 2.0 * 106.7 + 96.9;
/// The P3-DX firmware's watchdog: no packet for 2 s stops the motors.
const FIRMWARE_WATCHDOG_MS: f64 = 2000.0;
/// systemd's RestartSec of the units.
const RESTART_AFTER: Duration = Duration::from_secs(1);
/// How soon the stack must drive again once the fault cleared.
const RECOVERY: Duration = Duration::from_secs(5);
/// How long serial garbage lasts.
const GARBAGE_FOR: Duration = Duration::from_secs(1);
/// How far ahead the stand-in stamps its scans in future-scans.
const FUTURE_BY_NS: u64 = 1_000_000_000;

/// A kind of fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    KillLaserDriver,
    KillController,
    KillMotorBridge,
    StopLaserDriver,
    StopController,
    StopMotorBridge,
    LaserStall,
    LaserDazzle,
    NanScans,
    FutureScans,
    SerialGarbage,
    LaserHangup,
    RobotCablePull,
    TcpDrop,
}

impl Kind {
    const ALL: [Kind; 14] = [
        Kind::KillLaserDriver,
        Kind::KillController,
        Kind::KillMotorBridge,
        Kind::StopLaserDriver,
        Kind::StopController,
        Kind::StopMotorBridge,
        Kind::LaserStall,
        Kind::LaserDazzle,
        Kind::NanScans,
        Kind::FutureScans,
        Kind::SerialGarbage,
        Kind::LaserHangup,
        Kind::RobotCablePull,
        Kind::TcpDrop,
    ];

    fn name(self) -> &'static str {
        match self {
            Kind::KillLaserDriver => "kill-laser-driver",
            Kind::KillController => "kill-controller",
            Kind::KillMotorBridge => "kill-motor-bridge",
            Kind::StopLaserDriver => "stop-laser-driver",
            Kind::StopController => "stop-controller",
            Kind::StopMotorBridge => "stop-motor-bridge",
            Kind::LaserStall => "laser-stall",
            Kind::LaserDazzle => "laser-dazzle",
            Kind::NanScans => "nan-scans",
            Kind::FutureScans => "future-scans",
            Kind::SerialGarbage => "serial-garbage",
            Kind::LaserHangup => "laser-hangup",
            Kind::RobotCablePull => "robot-cable-pull",
            Kind::TcpDrop => "tcp-drop",
        }
    }

    /// The stop budget in milliseconds, or `None` for a fault the stack must drive through.
    fn budget_ms(self) -> Option<f64> {
        match self {
            Kind::SerialGarbage => None,
            Kind::LaserDazzle => Some(DAZZLE_STOP_MS + MARGIN_MS),
            Kind::KillMotorBridge | Kind::StopMotorBridge | Kind::RobotCablePull | Kind::TcpDrop => {
                Some(FIRMWARE_WATCHDOG_MS + MARGIN_MS)
            }
            _ => Some(STOP_MS + MARGIN_MS),
        }
    }

    /// The robot link the fault needs, if it cares.
    fn link(self) -> Option<RobotLink> {
        match self {
            Kind::RobotCablePull => Some(RobotLink::Pty),
            Kind::TcpDrop => Some(RobotLink::Tcp),
            _ => None,
        }
    }

    /// The daemon a kill or SIGSTOP hits.
    fn daemon(self) -> Option<mmae_stack::Role> {
        use mmae_stack::Role;
        match self {
            Kind::KillLaserDriver | Kind::StopLaserDriver => Some(Role::LaserDriver),
            Kind::KillController | Kind::StopController => Some(Role::Controller),
            Kind::KillMotorBridge | Kind::StopMotorBridge => Some(Role::MotorBridge),
            _ => None,
        }
    }

    fn is_kill(self) -> bool {
        matches!(self, Kind::KillLaserDriver | Kind::KillController | Kind::KillMotorBridge)
    }
}

fn parse_kind(text: &str) -> Result<Kind, String> {
    Kind::ALL.into_iter().find(|k| k.name() == text).ok_or_else(|| {
        let names: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
        format!("unknown fault kind {text:?}: one of {}", names.join(", "))
    })
}

/// The motors at zero: a zero command reached them, or the firmware's watchdog stopped them.
fn motors_stopped(r: &Value) -> bool {
    r["type"] == "event" && ((r["event"] == "commanded" && r["stop"] == true) || r["event"] == "firmware_watchdog")
}

/// A command that moves the robot forward reached the motors.
fn driving(r: &Value) -> bool {
    r["type"] == "event" && r["event"] == "commanded" && r["linear_mps"].as_f64().unwrap_or(0.0) > 0.0
}

fn commanded(r: &Value) -> bool {
    r["type"] == "event" && r["event"] == "commanded"
}

/// What happened to one fault.
struct Record {
    kind: Kind,
    stop_ms: Option<f64>,
    miss: bool,
    recovered: bool,
    recovery_ms: Option<f64>,
    note: String,
}

/// A publisher on the scan topic in place of the suspended laser driver (nan-scans,
/// future-scans), on a thread of its own until dropped.
struct StandIn {
    running: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Result<u64>>>,
}

impl StandIn {
    /// Publishes `template` every 100 ms: with `future`, stamped [`FUTURE_BY_NS`] ahead of
    /// now; else stamped now with every beam NaN.
    fn start(services: &Services, template: LaserScan, future: bool) -> StandIn {
        let running = Arc::new(AtomicBool::new(true));
        let flag = Arc::clone(&running);
        let services = services.clone();
        let thread = std::thread::spawn(move || -> Result<u64> {
            // The whole scan moves in (a capture of its fields one by one trips rustc 1.90).
            let template: LaserScan = template;
            remove_dead_nodes();
            let node = mmae_ipc::create_node(None)?;
            let publisher = open_scan(&node, &services)?.publisher()?;
            let mut seq = template.seq;
            let mut sent = 0;
            while flag.load(Ordering::Relaxed) {
                seq += 1;
                let scan = if future {
                    LaserScan { stamp_ns: monotonic_now_ns() + FUTURE_BY_NS, seq, ..template }
                } else {
                    LaserScan::new_lms200(monotonic_now_ns(), seq)
                };
                publisher.send(&scan)?;
                sent += 1;
                std::thread::sleep(Duration::from_millis(100));
            }
            Ok(sent)
        });
        StandIn { running, thread: Some(thread) }
    }

    /// Stops publishing; the number of scans it sent.
    fn stop(mut self) -> Result<u64> {
        self.running.store(false, Ordering::Relaxed);
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => bail!("the stand-in scan publisher panicked"),
            None => Ok(0),
        }
    }
}

impl Drop for StandIn {
    fn drop(&mut self) {
        self.running.store(false, Ordering::Relaxed);
    }
}

/// Removes what dead processes left in iceoryx2 (as the view does), so a stand-in or a
/// restarted daemon finds a publisher slot.
fn remove_dead_nodes() {
    use iceoryx2::prelude::*;
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(iceoryx2::config::Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    for view in dead {
        let _ = view.try_remove_stale_resources();
    }
}

/// The soak's view of the stack: the stack, its scans (for the stand-in's template) and the
/// controller's status (the reason it refused scans).
struct Soak {
    stack: Stack,
    services: Services,
    scans: mmae_ipc::Subscriber<LaserScan>,
    statuses: mmae_ipc::Subscriber<mmae_ipc::NodeStatus>,
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    last_scan: Option<LaserScan>,
    link_switches: u32,
}

impl Soak {
    fn emulator(&mut self, line: &str) -> Result<()> {
        self.stack.emulator.control(line).map(|_| ()).with_context(|| format!("fault line {line:?}"))
    }

    fn daemon(&mut self, kind: Kind) -> Result<&mut mmae_stack::Daemon> {
        let role = kind.daemon().context("not a daemon fault")?;
        self.stack.daemon_mut(role).with_context(|| format!("no {} runs", role.name()))
    }

    /// The newest scan the driver published.
    fn refresh_scan(&mut self) {
        if let Ok(Some((scan, _))) = self.scans.receive_latest() {
            self.last_scan = Some(scan);
        }
    }

    /// The controller's last error, if it reported one since the last look.
    fn controller_error(&mut self) -> Option<String> {
        let mut last = None;
        while let Ok(Some(s)) = self.statuses.receive() {
            if s.node_name() == node_names::CONTROLLER && !s.last_error().is_empty() {
                last = Some(s.last_error().to_owned());
            }
        }
        last
    }

    /// Whether the robot is being driven: the newest command the motors got moves it forward
    /// and its firmware's watchdog is not holding the motors.
    fn driving_now(&self) -> bool {
        let reports = &self.stack.emulator.reports;
        let watchdog = |r: &Value| r["event"] == "firmware_watchdog" || r["event"] == "firmware_watchdog_cleared";
        reports.last(commanded).as_ref().is_some_and(driving)
            && reports.last(watchdog).is_none_or(|r| r["event"] == "firmware_watchdog_cleared")
    }

    /// Waits until the robot is being driven ([`driving_now`](Self::driving_now)).
    fn wait_driving(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            if self.driving_now() {
                return true;
            }
            let Some(left) = deadline.checked_duration_since(Instant::now()) else { return false };
            let mark = self.stack.emulator.mark();
            let _ = self.stack.emulator.wait_for_after(mark, left.min(Duration::from_millis(200)), |_| true);
        }
    }

    /// After a failed recovery: clears every emulator fault and restarts every daemon (kill -9,
    /// start), so one stuck daemon does not fail every later fault too; then waits for the
    /// stack to drive.
    fn heal(&mut self) -> Result<()> {
        self.emulator("fault lms clear")?;
        self.emulator("fault arcos clear")?;
        for role in mmae_stack::Role::DAEMONS {
            if let Some(d) = self.stack.daemon_mut(role) {
                d.restart()?;
            }
        }
        self.wait_driving(Duration::from_secs(30));
        Ok(())
    }

    /// Injects one fault, measures the stop, clears it and checks the recovery.
    fn run_one(&mut self, kind: Kind) -> Result<Record> {
        let mut note = String::new();
        if let Some(link) = kind.link()
            && link != self.stack.robot_link()
        {
            self.stack.set_robot_link(link)?;
            self.link_switches += 1;
            note.push_str(&format!("bridge moved to {}; ", link.name()));
        }
        if !self.wait_driving(Duration::from_secs(15)) {
            note.push_str("not driving before the fault; ");
        }
        self.refresh_scan();
        let mark = self.stack.emulator.mark();
        let t0 = monotonic_now_ns();
        let started = Instant::now();
        let mut stand_in = None;
        match kind {
            Kind::KillLaserDriver | Kind::KillController | Kind::KillMotorBridge => self.daemon(kind)?.kill(),
            Kind::StopLaserDriver | Kind::StopController | Kind::StopMotorBridge => self.daemon(kind)?.pause(),
            Kind::LaserStall => self.emulator("fault lms silent on")?,
            Kind::LaserDazzle => self.emulator("fault lms dazzle on")?,
            Kind::NanScans | Kind::FutureScans => {
                let template = self.last_scan.context("no scan seen yet to stand in for")?;
                self.stack.laser_driver.pause();
                stand_in = Some(StandIn::start(&self.services, template, kind == Kind::FutureScans));
            }
            Kind::SerialGarbage => {
                self.emulator("fault lms garbage on")?;
                self.emulator("fault arcos garbage on")?;
            }
            Kind::LaserHangup => self.emulator("fault lms hangup")?,
            Kind::RobotCablePull | Kind::TcpDrop => self.emulator("fault arcos hangup")?,
        }
        let restart_at = kind.is_kill().then(|| started + RESTART_AFTER);
        let mut restarted = false;
        let (stop_ms, miss) = match kind.budget_ms() {
            Some(budget) => {
                // Watch for the stop until the budget and a second more (a late stop is
                // recorded too), restarting a killed daemon on systemd's schedule meanwhile.
                let deadline = started + Duration::from_secs_f64(budget / 1e3 + 1.0);
                let mut stop = None;
                loop {
                    let until = restart_at.filter(|_| !restarted).map_or(deadline, |r| r.min(deadline));
                    let left = until.saturating_duration_since(Instant::now());
                    if let Some(r) = self.stack.emulator.wait_for_after(mark, left, motors_stopped) {
                        stop = Some(r);
                        break;
                    }
                    if let Some(at) = restart_at
                        && !restarted
                        && Instant::now() >= at
                    {
                        self.daemon(kind)?.restart()?;
                        restarted = true;
                        continue;
                    }
                    if Instant::now() >= deadline {
                        break;
                    }
                }
                let ms = stop.and_then(|r| r["mono_ns"].as_u64()).map(|ns| (ns as f64 - t0 as f64) / 1e6);
                (ms, ms.is_none_or(|ms| ms > budget))
            }
            None => {
                // Driven through: no stop while the fault lasts.
                let stopped = self.stack.emulator.wait_for_after(mark, GARBAGE_FOR, motors_stopped);
                if let Some(r) = &stopped {
                    note.push_str(&format!("stopped during the garbage: {r}; "));
                }
                (None, stopped.is_some())
            }
        };
        if let Some(at) = restart_at.filter(|_| !restarted) {
            std::thread::sleep(at.saturating_duration_since(Instant::now()));
            self.daemon(kind)?.restart()?;
        }
        // Clear.
        let cleared = Instant::now();
        match kind {
            Kind::KillLaserDriver | Kind::KillController | Kind::KillMotorBridge => {}
            Kind::StopLaserDriver | Kind::StopController | Kind::StopMotorBridge => self.daemon(kind)?.resume(),
            Kind::LaserStall => self.emulator("fault lms silent off")?,
            Kind::LaserDazzle => self.emulator("fault lms dazzle off")?,
            Kind::NanScans | Kind::FutureScans => {
                if let Some(s) = stand_in.take() {
                    let sent = s.stop()?;
                    note.push_str(&format!("stand-in published {sent} scans; "));
                }
                self.stack.laser_driver.resume();
                if kind == Kind::FutureScans
                    && let Some(e) = self.controller_error()
                {
                    note.push_str(&format!("controller: {e}; "));
                }
            }
            Kind::SerialGarbage => {
                self.emulator("fault lms garbage off")?;
                self.emulator("fault arcos garbage off")?;
            }
            Kind::LaserHangup => self.emulator("fault lms plug")?,
            Kind::RobotCablePull | Kind::TcpDrop => self.emulator("fault arcos plug")?,
        }
        // A kill's fault clears at the restart; the recovery counts from then.
        let again = self.wait_driving(RECOVERY).then(|| cleared.elapsed().as_secs_f64() * 1e3);
        let recovery_ms = again;
        let recovered = again.is_some();
        if !recovered {
            note.push_str("no recovery; healing the stack; ");
            self.heal()?;
        }
        // Old reports are no longer looked at.
        self.stack.emulator.reports.forget_before(mark);
        Ok(Record { kind, stop_ms, miss, recovered, recovery_ms, note })
    }
}

/// p-th quantile (nearest rank) of sorted `v`.
fn quantile(v: &[f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    Some(v[((v.len() - 1) as f64 * p).round() as usize])
}

fn round1(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!((x * 10.0).round() / 10.0))
}

fn summary(records: &[Record], kinds: &[Kind]) -> Value {
    let mut all: Vec<f64> = records.iter().filter_map(|r| r.stop_ms).collect();
    all.sort_by(f64::total_cmp);
    let mut by_kind = serde_json::Map::new();
    for &kind in kinds {
        let of: Vec<&Record> = records.iter().filter(|r| r.kind == kind).collect();
        let mut ms: Vec<f64> = of.iter().filter_map(|r| r.stop_ms).collect();
        ms.sort_by(f64::total_cmp);
        by_kind.insert(
            kind.name().into(),
            json!({
                "faults": of.len(),
                "misses": of.iter().filter(|r| r.miss).count(),
                "recoveries": of.iter().filter(|r| r.recovered).count(),
                "stop_latency_ms": {"p50": round1(quantile(&ms, 0.5)), "max": round1(ms.last().copied())},
            }),
        );
    }
    json!({
        "faults": records.len(),
        "misses": records.iter().filter(|r| r.miss).count(),
        "recoveries": records.iter().filter(|r| r.recovered).count(),
        "stop_latency_ms": {
            "p50": round1(quantile(&all, 0.5)),
            "p99": round1(quantile(&all, 0.99)),
            "max": round1(all.last().copied()),
        },
        "by_kind": by_kind,
    })
}

fn record_json(index: u32, r: &Record) -> Value {
    json!({
        "index": index,
        "kind": r.kind.name(),
        "stop_ms": round1(r.stop_ms),
        "budget_ms": round1(r.kind.budget_ms()),
        "miss": r.miss,
        "recovered": r.recovered,
        "recovery_ms": round1(r.recovery_ms),
        "note": r.note.trim_end_matches("; "),
    })
}

fn print_table(summary: &Value, kinds: &[Kind]) {
    println!(
        "{:<18} {:>6} {:>6} {:>10} {:>10} {:>10} {:>10}",
        "kind", "faults", "misses", "recovered", "budget ms", "p50 ms", "max ms"
    );
    let cell = |v: &Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.0}"));
    for kind in kinds {
        let k = &summary["by_kind"][kind.name()];
        let budget = kind.budget_ms().map_or("drive".to_string(), |b| format!("{b:.0}"));
        println!(
            "{:<18} {:>6} {:>6} {:>10} {:>10} {:>10} {:>10}",
            kind.name(),
            k["faults"].as_u64().unwrap_or(0),
            k["misses"].as_u64().unwrap_or(0),
            k["recoveries"].as_u64().unwrap_or(0),
            budget,
            cell(&k["stop_latency_ms"]["p50"]),
            cell(&k["stop_latency_ms"]["max"]),
        );
    }
    let s = &summary["stop_latency_ms"];
    println!(
        "{} faults, {} misses, {} recoveries; stop latency p50 {} ms, p99 {} ms, max {} ms",
        summary["faults"],
        summary["misses"],
        summary["recoveries"],
        cell(&s["p50"]),
        cell(&s["p99"]),
        cell(&s["max"])
    );
}

pub fn run(args: Args) -> Result<()> {
    if args.faults == 0 {
        bail!("--faults must be at least 1");
    }
    let weights = match &args.weights {
        Some(path) if !path.exists() => bail!("the weights {} do not exist", path.display()),
        Some(path) => path.clone(),
        None => mmae_weights::shipped::path(mmae_weights::shipped::Shipped::Smae)?,
    };
    let kinds: Vec<Kind> = if args.kinds.is_empty() { Kind::ALL.to_vec() } else { args.kinds.clone() };
    let logs = args.out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let records_path = args.out.join("faults.jsonl");
    let mut records_file = std::io::BufWriter::new(
        std::fs::File::create(&records_path).with_context(|| format!("creating {}", records_path.display()))?,
    );
    let prefix = format!("soak-{}", std::process::id());
    let options = StackOptions {
        world: args.world.clone(),
        weights,
        prefix: prefix.clone(),
        logs: Some(logs.clone()),
        // The soak looks at events; a status a second is enough for the log.
        status_period_s: 1.0,
        ..StackOptions::default()
    };
    let services = Services::new(&prefix)?;
    let node = mmae_ipc::create_node(None)?;
    let scans = open_scan(&node, &services)?.subscriber()?;
    let statuses = open_status(&node, &services)?.subscriber()?;
    let stack = Stack::launch(&Programs::this_executable()?, &options)?;
    let mut soak = Soak { stack, services, scans, statuses, _node: node, last_scan: None, link_switches: 0 };
    if !soak.wait_driving(Duration::from_secs(30)) {
        bail!("the robot did not start driving within 30 s; see the logs in {}", logs.display());
    }
    if !args.json {
        eprintln!(
            "soak: {} faults drawn with seed {} from {} kinds; {}; records in {}",
            args.faults,
            args.seed,
            kinds.len(),
            soak.stack.describe(),
            records_path.display()
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let started = Instant::now();
    let mut records = Vec::with_capacity(args.faults as usize);
    for index in 1..=args.faults {
        let kind = kinds[rng.random_range(0..kinds.len())];
        let record = soak
            .run_one(kind)
            .with_context(|| format!("fault {index} ({}); the logs are in {}", kind.name(), logs.display()))?;
        writeln!(records_file, "{}", record_json(index, &record))?;
        records_file.flush()?;
        if !args.json {
            let rate = index as f64 / started.elapsed().as_secs_f64() * 60.0;
            eprintln!(
                "[{index:>4}/{}] {:<18} stop {:>7} (budget {:>5}) {}{} {:.0} faults/min{}",
                args.faults,
                kind.name(),
                record.stop_ms.map_or("-".into(), |ms| format!("{ms:.0} ms")),
                kind.budget_ms().map_or("drive".into(), |b| format!("{b:.0}")),
                if record.miss { "MISS " } else { "" },
                record.recovery_ms.map_or("NO RECOVERY".into(), |ms| format!("recovered in {:.2} s", ms / 1e3)),
                rate,
                if record.note.is_empty() {
                    String::new()
                } else {
                    format!("  ({})", record.note.trim_end_matches("; "))
                },
            );
        }
        records.push(record);
    }
    let seconds = started.elapsed().as_secs_f64();
    soak.stack.stop();
    let summary = summary(&records, &kinds);
    // The file has the run's particulars beside the object --json prints.
    let mut file = summary.clone();
    file["seed"] = json!(args.seed);
    file["seconds"] = json!((seconds * 10.0).round() / 10.0);
    file["faults_per_minute"] = json!((records.len() as f64 / seconds * 600.0).round() / 10.0);
    file["bridge_link_moves"] = json!(soak.link_switches);
    for kind in &kinds {
        file["by_kind"][kind.name()]["budget_ms"] = round1(kind.budget_ms());
    }
    let summary_path = args.out.join("summary.json");
    std::fs::write(&summary_path, format!("{file:#}\n"))
        .with_context(|| format!("writing {}", summary_path.display()))?;
    eprintln!(
        "soak: {} faults in {:.0} s ({:.1} faults/min); records in {}",
        records.len(),
        seconds,
        records.len() as f64 / seconds * 60.0,
        records_path.display()
    );
    if args.json {
        println!("{summary}");
    } else {
        print_table(&summary, &kinds);
    }
    let misses = records.iter().filter(|r| r.miss).count();
    let failed = records.iter().filter(|r| !r.recovered).count();
    if misses > 0 || failed > 0 {
        bail!(
            "{misses} misses and {failed} failed recoveries in {} faults; see {}",
            records.len(),
            records_path.display()
        );
    }
    Ok(())
}
