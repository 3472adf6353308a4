//! Where scans and status reports go: iceoryx2 and systemd in the daemon, a recorder in tests.

use iceoryx2::prelude::*;
use mmae_ipc::{LaserScan, NodeStatus, Publisher, Services, create_node, node_names, open_scan, open_status};
use sd_notify::NotifyState;
use std::time::{Duration, Instant};

/// The driver's outputs.
pub trait Outputs {
    /// Publishes a scan.
    fn scan(&mut self, scan: &LaserScan) -> Result<(), String>;
    /// Publishes a status report; `summary` is the same as one line of text.
    fn status(&mut self, status: &NodeStatus, summary: &str) -> Result<(), String>;
    /// Called on every pass of the loop (at least every read timeout): the watchdog ping.
    fn heartbeat(&mut self) {}
}

/// The daemon's outputs: the `scan` and `status` topics, and systemd's notify socket.
pub struct IpcOutputs {
    // Keeps the node alive; other processes see it in `Node::list`.
    _node: Node<ipc::Service>,
    scans: Publisher<LaserScan>,
    status: Publisher<NodeStatus>,
    last_ping: Option<Instant>,
}

/// Watchdog pings at most this often: the loop passes every read timeout, far more often than
/// any `WatchdogSec=` needs.
const PING_EVERY: Duration = Duration::from_millis(500);

impl IpcOutputs {
    /// Opens the node (named [`node_names::LASER_DRIVER`], with iceoryx2's signal handling off:
    /// the daemon handles SIGTERM itself) and both publishers.
    pub fn open(services: &Services) -> Result<Self, String> {
        let node = create_node(Some(node_names::LASER_DRIVER)).map_err(|e| e.to_string())?;
        let scans = open_scan(&node, services).map_err(|e| e.to_string())?.publisher().map_err(|e| e.to_string())?;
        let status = open_status(&node, services).map_err(|e| e.to_string())?.publisher().map_err(|e| e.to_string())?;
        Ok(Self { _node: node, scans, status, last_ping: None })
    }
}

impl Outputs for IpcOutputs {
    fn scan(&mut self, scan: &LaserScan) -> Result<(), String> {
        self.scans.send(scan).map(|_| ()).map_err(|e| e.to_string())
    }

    fn status(&mut self, status: &NodeStatus, summary: &str) -> Result<(), String> {
        let _ = sd_notify::notify(&[NotifyState::Status(summary)]);
        self.status.send(status).map(|_| ()).map_err(|e| e.to_string())
    }

    fn heartbeat(&mut self) {
        if self.last_ping.is_none_or(|t| t.elapsed() >= PING_EVERY) {
            let _ = sd_notify::notify(&[NotifyState::Watchdog]);
            self.last_ping = Some(Instant::now());
        }
    }
}
