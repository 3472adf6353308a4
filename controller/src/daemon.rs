//! The controller daemon's wiring: iceoryx2 in and out, the frame schedule, systemd.
//!
//! The loop waits on an iceoryx2 WaitSet for scans, with a timeout that ends at the next frame
//! deadline, so it never busy-polls. Every scan that arrives goes to the
//! [`ScheduledController`], which steps the network as soon as the scan is due (see
//! [`schedule`](crate::schedule)) or at the deadline with a missing frame; each step's command
//! is published at once (and, once a second, the status).

use crate::clock::Clock;
use crate::core::{ControllerCore, TickResult};
use crate::schedule::{ScheduleStats, ScheduledController};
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

/// The running daemon: ports, the scheduled core and counters.
pub struct Daemon<'p, C: Clock> {
    ports: &'p Ports,
    controller: ScheduledController,
    clock: C,
    status: NodeStatus,
    messages_in: u64,
    messages_out: u64,
    faults: u64,
    last_status_ns: u64,
}

/// What one pass of the loop did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cycle {
    /// Woken (a scan arrived, or the wait timed out) with no step due; nothing published.
    Waited,
    /// The network stepped and this was published.
    Ticked(TickResult),
}

impl<'p, C: Clock> Daemon<'p, C> {
    /// A daemon whose schedule starts now: the first missing frame is due one frame deadline
    /// from now, the first scan steps at once.
    pub fn new(ports: &'p Ports, core: ControllerCore, clock: C) -> Self {
        let now = clock.now_ns();
        let status = NodeStatus::new(node_names::CONTROLLER, std::process::id(), now);
        Self {
            ports,
            controller: ScheduledController::new(core, now),
            clock,
            status,
            messages_in: 0,
            messages_out: 0,
            faults: 0,
            last_status_ns: 0,
        }
    }

    /// The core (for its counters).
    pub fn core(&self) -> &ControllerCore {
        self.controller.core()
    }

    /// The schedule's counters.
    pub fn schedule_stats(&self) -> &ScheduleStats {
        self.controller.stats()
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
        if now.saturating_sub(self.last_status_ns) >= 1_000_000_000 {
            self.publish_status(now, None);
        }
        Some(result)
    }

    /// Waits for a scan or the next frame deadline, whichever comes first, then steps if a
    /// step is due. `waitset` has `ports.scans` attached.
    pub fn cycle(&mut self, waitset: &WaitSet<ipc::Service>) -> Result<Cycle, DaemonError> {
        if let Some(result) = self.poll() {
            return Ok(Cycle::Ticked(result));
        }
        let now = self.clock.now_ns();
        let deadline = self.controller.next_deadline_ns();
        if now < deadline {
            let timeout = Duration::from_nanos(deadline - now);
            waitset
                .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
                .map_err(|e| DaemonError::Wait(format!("{e:?}")))?;
        }
        Ok(self.poll().map_or(Cycle::Waited, Cycle::Ticked))
    }

    /// Publishes the node status.
    pub fn publish_status(&mut self, now: u64, state: Option<LifecycleState>) {
        let s = &mut self.status;
        s.stamp_ns = now;
        s.seq += 1;
        s.cycles = self.controller.core().stats().ticks;
        s.missed_deadlines = self.controller.stats().frames_missing;
        s.faults = self.faults;
        s.messages_in = self.messages_in;
        s.messages_out = self.messages_out;
        let stopped = self.controller.core().is_stopped();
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
        let stop = self.controller.core_mut().stop_command(now);
        let _ = self.ports.commands.send(&stop);
        self.publish_status(now, Some(LifecycleState::Stopped));
    }

    /// A one-line summary for logs and systemd's STATUS=.
    pub fn summary(&self) -> String {
        let s = self.controller.core().stats();
        let q = self.controller.stats();
        format!(
            "{} steps: {} fresh, {} missing (no scan by the deadline {}, stale {}, invalid {}), {} degraded, {} stopped; \
             {} scans received, {} skipped for a newer one, {} late, {} stamped in the future",
            s.ticks,
            s.fresh,
            s.no_scan + s.stale + s.repeated + s.too_many_invalid,
            s.no_scan,
            s.stale,
            s.too_many_invalid,
            s.degraded,
            s.stopped,
            q.scans_received,
            q.scans_skipped,
            q.scans_late,
            q.scans_future
        )
    }
}
