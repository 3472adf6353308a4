//! The controller daemon's wiring: iceoryx2 in and out, the 10 Hz schedule, systemd.
//!
//! The loop waits on an iceoryx2 WaitSet for scans, with a timeout that ends at the next
//! absolute tick deadline (`start + k * period`), so it never busy-polls and never drifts.
//! Between ticks it only keeps the newest scan; at each deadline it runs one
//! [`ControllerCore::tick`] and publishes the command (and, once a second, its status).

use crate::clock::Clock;
use crate::core::{ControllerCore, TickResult};
use iceoryx2::prelude::*;
use mmae_ipc::{
    LaserScan, LifecycleState, NodeStatus, Publisher, Services, Subscriber, VelocityCommand, create_node, node_names,
    open_cmd_vel, open_scan, open_status, status_flags,
};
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

/// The running daemon: ports, core, schedule and counters.
pub struct Daemon<'p, C: Clock> {
    ports: &'p Ports,
    core: ControllerCore,
    clock: C,
    period_ns: u64,
    next_deadline_ns: u64,
    /// The newest scan received since the last tick.
    newest: Option<LaserScan>,
    status: NodeStatus,
    missed_deadlines: u64,
    messages_in: u64,
    messages_out: u64,
    faults: u64,
    last_status_ns: u64,
}

/// What one pass of the loop did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cycle {
    /// Woken before the deadline (a scan arrived); nothing published.
    Waited,
    /// A tick ran and published this.
    Ticked(TickResult),
}

impl<'p, C: Clock> Daemon<'p, C> {
    /// A daemon whose first tick is one period from now.
    pub fn new(ports: &'p Ports, core: ControllerCore, clock: C, period_s: f64) -> Self {
        let now = clock.now_ns();
        let period_ns = (period_s * 1e9) as u64;
        let status = NodeStatus::new(node_names::CONTROLLER, std::process::id(), now);
        Self {
            ports,
            core,
            clock,
            period_ns,
            next_deadline_ns: now + period_ns,
            newest: None,
            status,
            missed_deadlines: 0,
            messages_in: 0,
            messages_out: 0,
            faults: 0,
            last_status_ns: 0,
        }
    }

    /// The core (for its counters).
    pub fn core(&self) -> &ControllerCore {
        &self.core
    }

    /// Takes every scan waiting, keeping the newest.
    fn drain(&mut self) {
        let _ = self.ports.scans.take_events();
        loop {
            match self.ports.scans.receive() {
                Ok(Some(sample)) => {
                    self.messages_in += 1;
                    self.newest = Some(*sample);
                }
                Ok(None) => break,
                Err(_) => {
                    self.faults += 1;
                    break;
                }
            }
        }
    }

    /// Runs the tick due at the current deadline and publishes its command.
    pub fn tick_now(&mut self) -> TickResult {
        self.drain();
        let now = self.clock.now_ns();
        let result = self.core.tick(now, self.newest.as_ref());
        self.newest = None;
        match self.ports.commands.send(&result.command) {
            Ok(_) => self.messages_out += 1,
            Err(_) => self.faults += 1,
        }
        // The next deadline on the absolute schedule; deadlines already passed are missed.
        self.next_deadline_ns += self.period_ns;
        while self.next_deadline_ns <= now {
            self.next_deadline_ns += self.period_ns;
            self.missed_deadlines += 1;
        }
        if now.saturating_sub(self.last_status_ns) >= 1_000_000_000 {
            self.publish_status(now, None);
        }
        result
    }

    /// Waits for scans until the next deadline, then ticks. `waitset` has `ports.scans`
    /// attached.
    pub fn cycle(&mut self, waitset: &WaitSet<ipc::Service>) -> Result<Cycle, DaemonError> {
        let now = self.clock.now_ns();
        if now < self.next_deadline_ns {
            let timeout = Duration::from_nanos(self.next_deadline_ns - now);
            waitset
                .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
                .map_err(|e| DaemonError::Wait(format!("{e:?}")))?;
            self.drain();
            if self.clock.now_ns() < self.next_deadline_ns {
                return Ok(Cycle::Waited);
            }
        }
        Ok(Cycle::Ticked(self.tick_now()))
    }

    /// Publishes the node status.
    pub fn publish_status(&mut self, now: u64, state: Option<LifecycleState>) {
        let s = &mut self.status;
        s.stamp_ns = now;
        s.seq += 1;
        s.cycles = self.core.stats().ticks;
        s.missed_deadlines = self.missed_deadlines;
        s.faults = self.faults;
        s.messages_in = self.messages_in;
        s.messages_out = self.messages_out;
        let stopped = self.core.is_stopped();
        s.set_state(state.unwrap_or(if stopped { LifecycleState::Degraded } else { LifecycleState::Running }));
        s.flags = if stopped { status_flags::OUTPUT_SAFE_STOP | status_flags::INPUT_STALE } else { 0 };
        if self.ports.status.send(s).is_err() {
            self.faults += 1;
        }
        self.last_status_ns = now;
    }

    /// Publishes a deliberate stop and a final status (on shutdown).
    pub fn stop(&mut self) {
        let now = self.clock.now_ns();
        let stop = self.core.stop_command(now);
        let _ = self.ports.commands.send(&stop);
        self.publish_status(now, Some(LifecycleState::Stopped));
    }

    /// A one-line summary for logs and systemd's STATUS=.
    pub fn summary(&self) -> String {
        let s = self.core.stats();
        format!(
            "{} ticks: {} fresh, {} missing (none {}, stale {}, repeated {}, invalid {}), {} degraded, {} stopped; {} missed deadlines",
            s.ticks,
            s.fresh,
            s.no_scan + s.stale + s.repeated + s.too_many_invalid,
            s.no_scan,
            s.stale,
            s.repeated,
            s.too_many_invalid,
            s.degraded,
            s.stopped,
            self.missed_deadlines
        )
    }
}
