//! The controller daemon's wiring: iceoryx2 in and out, the frame schedule, systemd.
//!
//! The loop waits on an iceoryx2 WaitSet for scans, with a timeout that ends at the next frame
//! deadline, so it never busy-polls. Every scan that arrives goes to the
//! [`ScheduledController`], which refuses a malformed one at once and steps the network as soon
//! as a scan is due (see [`schedule`](crate::schedule)) or at the deadline with a missing
//! frame; each step's command is published at once. After it, off the step's path, each pass
//! pings systemd's watchdog (at most every 250 ms, [`Notifier`]) and once a second publishes the
//! status on iceoryx2 and as systemd's `STATUS=`, both written into fixed buffers: nothing in
//! the loop allocates but iceoryx2's one sample per publish.
//!
//! Every way out of the loop publishes a stop first: the stop signal and an error in
//! [`Daemon::run`], anything else (a panic, an early return) when the daemon is dropped.

use crate::clock::Clock;
use crate::core::{ControllerCore, TickResult};
use crate::schedule::{ScheduleStats, ScheduledController};
use iceoryx2::prelude::*;
use mmae_daemon::{Every, FixedText, Notifier};
use mmae_ipc::{
    LaserScan, LifecycleState, NodeStatus, Publisher, Services, Subscriber, VelocityCommand, create_node, node_names,
    open_cmd_vel, open_scan, open_status, status_flags,
};
use std::fmt::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Errors setting up or running the daemon.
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
    /// Waiting failed.
    #[error("waiting for scans failed: {0}")]
    Wait(String),
}

/// The daemon's iceoryx2 ports.
pub struct Ports {
    /// Keeps the node alive; other processes see it in `Node::list`.
    pub node: Node<ipc::Service>,
    /// Scans in.
    pub scans: Subscriber<LaserScan>,
    /// Commands out.
    pub commands: Publisher<VelocityCommand>,
    /// Status out.
    pub status: Publisher<NodeStatus>,
}

impl Ports {
    /// Opens every service under `services`, with iceoryx2's own signal handling off (the
    /// daemon handles SIGTERM itself, so it can publish a stop first).
    pub fn open(services: &Services) -> Result<Self, DaemonError> {
        let node = create_node(Some(node_names::CONTROLLER)).map_err(|e| DaemonError::Node(e.to_string()))?;
        let scans = open_scan(&node, services)?.subscriber().map_err(|e| DaemonError::Port(e.to_string()))?;
        let commands = open_cmd_vel(&node, services)?.publisher().map_err(|e| DaemonError::Port(e.to_string()))?;
        let status = open_status(&node, services)?.publisher().map_err(|e| DaemonError::Port(e.to_string()))?;
        Ok(Self { node, scans, commands, status })
    }
}

/// How the loop waits for a scan or a timeout: in the daemon an iceoryx2 WaitSet with the scan
/// subscriber attached; tests may put in their own.
pub trait Wait {
    /// Returns once a scan may have arrived or `timeout` has passed.
    fn wait(&self, timeout: Duration) -> Result<(), DaemonError>;
}

impl Wait for WaitSet<ipc::Service> {
    fn wait(&self, timeout: Duration) -> Result<(), DaemonError> {
        self.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
            .map(|_| ())
            .map_err(|e| DaemonError::Wait(format!("{e:?}")))
    }
}

/// The running daemon: ports, the scheduled core, systemd's notifier and counters.
pub struct Daemon<'p, C: Clock> {
    ports: &'p Ports,
    controller: ScheduledController,
    clock: C,
    notifier: Notifier,
    status: NodeStatus,
    messages_in: u64,
    messages_out: u64,
    faults: u64,
    status_every: Every,
    /// Refusals already logged.
    logged_refusals: u64,
    /// A stop was published on the way out.
    stopped: bool,
}

/// What one pass of the loop did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cycle {
    /// Woken (a scan arrived, or the wait timed out) with no step due; nothing published.
    Waited,
    /// The network stepped and this was published.
    Ticked(TickResult),
}

/// The status goes out this often, nanoseconds.
pub const STATUS_EVERY_NS: u64 = 1_000_000_000;

impl<'p, C: Clock> Daemon<'p, C> {
    /// A daemon whose schedule starts now: the first missing frame is due one frame deadline
    /// from now, the first scan steps at once. `notifier` is systemd's
    /// ([`Notifier::from_env`]) or [`Notifier::disabled`].
    pub fn new(ports: &'p Ports, core: ControllerCore, clock: C, notifier: Notifier) -> Self {
        let now = clock.now_ns();
        let status = NodeStatus::new(node_names::CONTROLLER, std::process::id(), now);
        Self {
            ports,
            controller: ScheduledController::new(core, now),
            clock,
            notifier,
            status,
            messages_in: 0,
            messages_out: 0,
            faults: 0,
            status_every: Every::new(STATUS_EVERY_NS),
            logged_refusals: 0,
            stopped: false,
        }
    }

    /// The core (for its counters).
    pub fn core(&self) -> &ControllerCore {
        self.controller.core()
    }

    /// The scheduled controller (counters, the last refusal).
    pub fn controller(&self) -> &ScheduledController {
        &self.controller
    }

    /// The schedule's counters.
    pub fn schedule_stats(&self) -> &ScheduleStats {
        self.controller.stats()
    }

    /// Systemd's notifier (READY=1 once the daemon is up).
    pub fn notifier_mut(&mut self) -> &mut Notifier {
        &mut self.notifier
    }

    /// Scans refused so far: malformed, or stamped too far in the future.
    pub fn refused(&self) -> u64 {
        let (q, c) = (self.controller.stats(), self.controller.core().stats());
        q.scans_malformed + q.scans_future + c.malformed + c.future
    }

    /// Hands every scan waiting in iceoryx2 to the schedule (the newest is kept).
    fn drain(&mut self) {
        let _ = self.ports.scans.take_events();
        loop {
            match self.ports.scans.receive() {
                Ok(Some(sample)) => {
                    self.messages_in += 1;
                    self.controller.on_scan(&sample);
                }
                Ok(None) => break,
                Err(_) => {
                    self.faults += 1;
                    break;
                }
            }
        }
    }

    /// Takes the scans waiting and, if a step is due now, steps and publishes its command.
    pub fn poll(&mut self) -> Option<TickResult> {
        self.drain();
        let now = self.clock.now_ns();
        let result = self.controller.poll(now)?;
        match self.ports.commands.send(&result.command) {
            Ok(_) => self.messages_out += 1,
            Err(_) => self.faults += 1,
        }
        Some(result)
    }

    /// One pass of the loop: steps if a step is due, else waits for a scan or the next frame
    /// deadline, whichever comes first, and steps if one is due then; then the
    /// [`housekeeping`](Self::housekeeping).
    pub fn cycle<W: Wait + ?Sized>(&mut self, waiter: &W) -> Result<Cycle, DaemonError> {
        let result = match self.poll() {
            Some(result) => Some(result),
            None => {
                let now = self.clock.now_ns();
                let deadline = self.controller.next_deadline_ns();
                if now < deadline {
                    waiter.wait(Duration::from_nanos(deadline - now))?;
                }
                self.poll()
            }
        };
        self.housekeeping();
        Ok(result.map_or(Cycle::Waited, Cycle::Ticked))
    }

    /// What follows a step, off its path: systemd's watchdog (sent at most every 250 ms) and,
    /// once a second, the status on iceoryx2 and as `STATUS=`, with a warning in the log if
    /// scans were refused since the last.
    pub fn housekeeping(&mut self) {
        let now = self.clock.now_ns();
        self.notifier.watchdog(now);
        if !self.status_every.is_due(now) {
            return;
        }
        self.publish_status(now, None, None);
        let controller = &self.controller;
        self.notifier.status_with(now, |w| write_summary(controller, w));
        let refused = self.refused();
        if refused > self.logged_refusals {
            if let Some(last) = self.controller.last_refusal() {
                tracing::warn!("{} scans refused in the last second; the last: {last}", refused - self.logged_refusals);
            }
            self.logged_refusals = refused;
        }
    }

    /// Runs the loop until `terminate` is set or waiting fails, then publishes a stop (and a
    /// final status: stopped, or failed with the error) and returns.
    pub fn run<W: Wait + ?Sized>(&mut self, waiter: &W, terminate: &AtomicBool) -> Result<(), DaemonError> {
        let mut was_stopped = self.core().is_stopped();
        let result = loop {
            if terminate.load(Ordering::Relaxed) {
                break Ok(());
            }
            match self.cycle(waiter) {
                Ok(Cycle::Waited) => {}
                Ok(Cycle::Ticked(result)) => {
                    let stopped = self.core().is_stopped();
                    if stopped != was_stopped {
                        if stopped {
                            tracing::warn!(missing = ?result.missing, in_window = result.decision.missing_in_window, "too many missing scans: robot stopped");
                        } else {
                            tracing::info!("a full window of fresh scans: driving");
                        }
                        was_stopped = stopped;
                    }
                }
                Err(e) => break Err(e),
            }
        };
        match &result {
            Ok(()) => self.stop(),
            Err(e) => self.publish_stop(LifecycleState::Fault, Some(e)),
        }
        result
    }

    /// Publishes the node status; `error` (else the last refused scan) becomes its
    /// `last_error`.
    pub fn publish_status(&mut self, now: u64, state: Option<LifecycleState>, error: Option<&dyn fmt::Display>) {
        let refused = self.refused();
        let last_refusal = self.controller.last_refusal();
        let s = &mut self.status;
        s.stamp_ns = now;
        s.seq += 1;
        s.cycles = self.controller.core().stats().ticks;
        s.missed_deadlines = self.controller.stats().frames_missing;
        s.faults = self.faults + refused;
        s.messages_in = self.messages_in;
        s.messages_out = self.messages_out;
        let stopped = self.controller.core().is_stopped();
        s.set_state(state.unwrap_or(if stopped { LifecycleState::Degraded } else { LifecycleState::Running }));
        s.flags = if stopped { status_flags::OUTPUT_SAFE_STOP | status_flags::INPUT_STALE } else { 0 };
        let mut text = FixedText::<{ NodeStatus::LAST_ERROR_LEN }>::new();
        match (error, last_refusal) {
            (Some(e), _) => {
                let _ = write!(text, "{e}");
            }
            (None, Some(r)) => {
                let _ = write!(text, "scan refused: {r}");
            }
            (None, None) => {}
        }
        if !text.is_empty() {
            s.set_last_error(text.as_str());
        }
        if self.ports.status.send(s).is_err() {
            self.faults += 1;
        }
        self.status_every.mark(now);
    }

    /// Publishes a deliberate stop (the zero command flagged STOP) and a final `Stopped` status
    /// (on shutdown).
    pub fn stop(&mut self) {
        self.publish_stop(LifecycleState::Stopped, None);
    }

    fn publish_stop(&mut self, state: LifecycleState, error: Option<&dyn fmt::Display>) {
        let now = self.clock.now_ns();
        let stop = self.controller.core_mut().stop_command(now);
        match self.ports.commands.send(&stop) {
            Ok(_) => self.messages_out += 1,
            Err(_) => self.faults += 1,
        }
        self.publish_status(now, Some(state), error);
        self.notifier.stopping(if error.is_some() { "failed: published a stop" } else { "stopped: published a stop" });
        self.stopped = true;
    }

    /// A one-line summary for logs (the same as systemd's `STATUS=`, which is written into a
    /// fixed buffer instead).
    pub fn summary(&self) -> String {
        let mut line = String::new();
        let _ = write_summary(&self.controller, &mut line);
        line
    }
}

/// A daemon dropped without a stop on the way out (a panic, an early return) publishes one.
impl<C: Clock> Drop for Daemon<'_, C> {
    fn drop(&mut self) {
        if !self.stopped {
            self.publish_stop(LifecycleState::Fault, Some(&"the loop ended without a stop"));
        }
    }
}

/// The summary line of the counters of `c`.
fn write_summary(c: &ScheduledController, w: &mut dyn Write) -> fmt::Result {
    let s = c.core().stats();
    let q = c.stats();
    write!(
        w,
        "{} steps: {} fresh, {} missing (no scan by the deadline {}, stale {}, too many unmeasured beams {}), \
         {} degraded, {} stopped; {} scans received, {} skipped for a newer one, {} late; refused: {} malformed, \
         {} stamped more than {} ms ahead",
        s.ticks,
        s.fresh,
        s.no_scan + s.stale + s.repeated + s.too_many_invalid + s.malformed + s.future,
        s.no_scan,
        s.stale,
        s.too_many_invalid,
        s.degraded,
        s.stopped,
        q.scans_received,
        q.scans_skipped,
        q.scans_late,
        q.scans_malformed + s.malformed,
        q.scans_future + s.future,
        c.core().config().max_future_stamp_s * 1e3,
    )?;
    if let Some(r) = c.last_refusal() {
        write!(w, " (the last: {r})")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::SimClock;
    use crate::config::ControllerConfig;
    use mmae_engine::{Engine, EngineConfig, Mode};
    use mmae_ipc::{cmd_flags, open_scan, publish_scan};
    use mmae_weights::{Model, ModelKind};

    const MS: u64 = 1_000_000;

    fn core() -> ControllerCore {
        let bytes = mmae_weights::to_bytes(&Model::random(ModelKind::Smae, false, (16, 4, 12), 7)).unwrap();
        ControllerCore::new(Engine::load(&bytes, EngineConfig::new(Mode::Smae)).unwrap(), ControllerConfig::default())
    }

    fn services(test: &str) -> Services {
        Services::new(&format!("daemon-{test}-{}", std::process::id())).unwrap()
    }

    fn scan(stamp_ns: u64, seq: u64) -> LaserScan {
        let mut s = LaserScan::new_lms200(stamp_ns, seq);
        s.range_max_m = 10.0;
        s.ranges_m.fill(2.0);
        s.recount_invalid();
        s
    }

    /// Returns at once, as if a scan had arrived.
    struct NoWait;
    impl Wait for NoWait {
        fn wait(&self, _: Duration) -> Result<(), DaemonError> {
            Ok(())
        }
    }

    /// Fails on the first wait.
    struct Failing;
    impl Wait for Failing {
        fn wait(&self, _: Duration) -> Result<(), DaemonError> {
            Err(DaemonError::Wait("the listener is gone".into()))
        }
    }

    #[test]
    fn an_error_in_the_loop_publishes_a_stop_before_it_returns() {
        let services = services("fail");
        let ports = Ports::open(&services).unwrap();
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let commands = open_cmd_vel(&node, &services).unwrap().subscriber().unwrap();
        let status = open_status(&node, &services).unwrap().subscriber().unwrap();
        let clock = SimClock::new(1_000 * MS);
        let mut daemon = Daemon::new(&ports, core(), clock, Notifier::disabled());
        let err = daemon.run(&Failing, &AtomicBool::new(false)).unwrap_err();
        assert!(err.to_string().contains("the listener is gone"), "{err}");

        let (last, n) = commands.receive_latest().unwrap().expect("a command before the error exit");
        assert_eq!(n, 1);
        assert_ne!(last.flags & cmd_flags::STOP, 0, "flags {:#x}", last.flags);
        assert_eq!((last.linear_mps, last.angular_rps), (0.0, 0.0));
        let (report, _) = status.receive_latest().unwrap().unwrap();
        assert_eq!(report.state(), Ok(LifecycleState::Fault));
        assert!(report.last_error().contains("the listener is gone"), "{}", report.last_error());
        // Dropping it afterwards publishes nothing more.
        drop(daemon);
        assert!(commands.receive().unwrap().is_none());
    }

    #[test]
    fn the_stop_signal_publishes_a_stop_and_a_daemon_dropped_without_one_publishes_it_then() {
        let services = services("drop");
        let ports = Ports::open(&services).unwrap();
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let commands = open_cmd_vel(&node, &services).unwrap().subscriber().unwrap();
        let clock = SimClock::new(1_000 * MS);
        let mut daemon = Daemon::new(&ports, core(), clock.clone(), Notifier::disabled());
        daemon.run(&NoWait, &AtomicBool::new(true)).unwrap();
        let (stop, _) = commands.receive_latest().unwrap().unwrap();
        assert_ne!(stop.flags & cmd_flags::STOP, 0);

        // A panic or an early return between start and stop: the drop publishes it.
        let daemon = Daemon::new(&ports, core(), clock, Notifier::disabled());
        drop(daemon);
        let (stop, _) = commands.receive_latest().unwrap().expect("a stop from the drop");
        assert_ne!(stop.flags & cmd_flags::STOP, 0);
    }

    #[test]
    fn refused_scans_are_counted_in_the_status_and_its_line() {
        let services = services("refuse");
        let ports = Ports::open(&services).unwrap();
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let scans = open_scan(&node, &services).unwrap().publisher().unwrap();
        let status = open_status(&node, &services).unwrap().subscriber().unwrap();
        let clock = SimClock::new(1_000 * MS);
        let mut daemon = Daemon::new(&ports, core(), clock.clone(), Notifier::disabled());

        clock.advance(100 * MS);
        let now = clock.now_ns();
        publish_scan(&scans, &scan(now - 5 * MS, 1)).unwrap();
        assert!(matches!(daemon.cycle(&NoWait).unwrap(), Cycle::Ticked(r) if r.missing.is_none()));

        // invalid_beams wrong: refused on arrival; the next step is the deadline's missing frame.
        clock.advance(100 * MS);
        let mut bad = scan(clock.now_ns() - 5 * MS, 2);
        bad.ranges_m[0] = f32::NAN;
        publish_scan(&scans, &bad).unwrap();
        assert_eq!(daemon.cycle(&NoWait).unwrap(), Cycle::Waited);
        // Stamped a second ahead: refused when it would be used.
        let ahead = scan(clock.now_ns() + 1_000 * MS, 3);
        publish_scan(&scans, &ahead).unwrap();
        assert_eq!(daemon.cycle(&NoWait).unwrap(), Cycle::Waited);
        assert_eq!((daemon.schedule_stats().scans_malformed, daemon.schedule_stats().scans_future), (1, 1));
        assert_eq!(daemon.refused(), 2);

        clock.advance(1_000 * MS);
        let _ = daemon.cycle(&NoWait).unwrap();
        let (report, _) = status.receive_latest().unwrap().unwrap();
        assert_eq!(report.faults, 2);
        assert_eq!(report.messages_in, 3);
        assert!(report.last_error().starts_with("scan refused: laser scan field stamp_ns"), "{}", report.last_error());
        let line = daemon.summary();
        assert!(line.contains("refused: 1 malformed, 1 stamped more than 50 ms ahead"), "{line}");
        assert!(line.contains("(the last: laser scan field stamp_ns is 1000000000 ns in the future"), "{line}");
    }
}
