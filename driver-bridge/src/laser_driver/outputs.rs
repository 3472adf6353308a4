//! Where scans and status reports go: iceoryx2 and systemd in the daemon, a recorder in tests.

use iceoryx2::prelude::*;
use mmae_daemon::Notifier;
use mmae_ipc::{
    LaserScan, NodeStatus, Publisher, Services, create_node, monotonic_now_ns, node_names, open_scan, open_status,
};

/// The driver's outputs.
pub trait Outputs {
    /// Publishes a scan.
    fn scan(&mut self, scan: &LaserScan) -> Result<(), String>;
    /// Publishes a status report; `summary` is the same as one line of text.
    fn status(&mut self, status: &NodeStatus, summary: &str) -> Result<(), String>;
    /// Called on every pass of the loop (at least every read timeout): the watchdog ping.
    fn heartbeat(&mut self) {}
}

/// The daemon's outputs: the `scan` and `status` topics, and systemd's notify socket (through
/// a [`Notifier`]: one socket, fixed buffers, no allocation).
pub struct IpcOutputs {
    // Keeps the node alive; other processes see it in `Node::list`.
    _node: Node<ipc::Service>,
    scans: Publisher<LaserScan>,
    status: Publisher<NodeStatus>,
    notifier: Notifier,
}

impl IpcOutputs {
    /// Opens the node (named [`node_names::LASER_DRIVER`], with iceoryx2's signal handling off:
    /// the daemon handles SIGTERM itself) and both publishers; `notifier` is systemd's
    /// ([`Notifier::from_env`]) or [`Notifier::disabled`].
    pub fn open(services: &Services, notifier: Notifier) -> Result<Self, String> {
        let node = create_node(Some(node_names::LASER_DRIVER)).map_err(|e| e.to_string())?;
        let scans = open_scan(&node, services).map_err(|e| e.to_string())?.publisher().map_err(|e| e.to_string())?;
        let status = open_status(&node, services).map_err(|e| e.to_string())?.publisher().map_err(|e| e.to_string())?;
        Ok(Self { _node: node, scans, status, notifier })
    }

    /// Systemd's notifier (READY=1 once the outputs are open).
    pub fn notifier_mut(&mut self) -> &mut Notifier {
        &mut self.notifier
    }
}

impl Outputs for IpcOutputs {
    fn scan(&mut self, scan: &LaserScan) -> Result<(), String> {
        self.scans.send(scan).map(|_| ()).map_err(|e| e.to_string())
    }

    fn status(&mut self, status: &NodeStatus, summary: &str) -> Result<(), String> {
        // The driver reports once per status period and on a change of phase: each goes out.
        self.notifier.status_now(summary);
        self.status.send(status).map(|_| ()).map_err(|e| e.to_string())
    }

    fn heartbeat(&mut self) {
        // The loop passes at least every read timeout; the notifier sends at most every 250 ms.
        self.notifier.watchdog(monotonic_now_ns());
    }
}
