//! [`NodeStatus`]: the health report every daemon publishes about once a second.

use iceoryx2::prelude::ZeroCopySend;

use crate::UnknownValue;
use crate::text::{read_text, write_text};

/// Lifecycle state of a node; stored as `u8` in [`NodeStatus::state`].
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LifecycleState {
    /// Setting up: opening devices and services, loading files.
    Starting = 0,
    /// Doing its job normally.
    Running = 1,
    /// Running, but with reduced function (stale input, reconnecting device, dropped frames).
    Degraded = 2,
    /// Stopped on purpose (shutdown); outputs are in their safe state.
    Stopped = 3,
    /// Stopped by an error it cannot recover from; see [`NodeStatus::last_error`].
    Fault = 4,
}

impl LifecycleState {
    /// Every state, in wire-value order.
    pub const ALL: [LifecycleState; 5] = [
        LifecycleState::Starting,
        LifecycleState::Running,
        LifecycleState::Degraded,
        LifecycleState::Stopped,
        LifecycleState::Fault,
    ];

    /// Short lowercase name for logs.
    pub const fn name(self) -> &'static str {
        match self {
            LifecycleState::Starting => "starting",
            LifecycleState::Running => "running",
            LifecycleState::Degraded => "degraded",
            LifecycleState::Stopped => "stopped",
            LifecycleState::Fault => "fault",
        }
    }
}

impl TryFrom<u8> for LifecycleState {
    type Error = UnknownValue;

    fn try_from(value: u8) -> Result<Self, Self::Error> {
        LifecycleState::ALL
            .get(value as usize)
            .copied()
            .ok_or(UnknownValue { field: "NodeStatus::state", value: value as u64 })
    }
}

/// Health report of one node (daemon).
///
/// The counters are the same for every kind of node so one monitor reads them all; a counter a
/// node has no use for stays 0. They count from the node's start (`started_ns`) and never
/// reset, so a monitor sees a restart as a new `started_ns`.
///
/// Text fields are UTF-8, NUL-padded; a name or message that does not fit is cut at a character
/// boundary, so they need no terminating NUL when full.
///
/// Layout: 192 bytes, alignment 8, no implicit padding; `struct mmae_node_status` in C.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("mmae::NodeStatus")]
pub struct NodeStatus {
    /// Time of the report, CLOCK_MONOTONIC nanoseconds.
    pub stamp_ns: u64,
    /// Sequence number, +1 per report from the same node.
    pub seq: u64,
    /// Time the node started, CLOCK_MONOTONIC nanoseconds.
    pub started_ns: u64,
    /// Main-loop cycles completed.
    pub cycles: u64,
    /// Cycles that overran their period or whose input deadline passed.
    pub missed_deadlines: u64,
    /// Errors seen and handled (bad checksums, decode errors, failed sends).
    pub faults: u64,
    /// Times the node reopened its device or reconnected.
    pub reconnects: u64,
    /// Bytes a protocol decoder discarded while resynchronising.
    pub dropped_bytes: u64,
    /// Messages received (device frames or iceoryx2 samples, whichever is the node's input).
    pub messages_in: u64,
    /// Messages sent (iceoryx2 samples or device commands).
    pub messages_out: u64,
    /// Process id of the node.
    pub pid: u32,
    /// Bit set of [`status_flags`](crate::status_flags).
    pub flags: u32,
    /// [`LifecycleState`] as `u8`.
    pub state: u8,
    /// Explicit padding, always zero.
    pub _pad: [u8; 7],
    /// Node name, e.g. [`node_names::LASER_DRIVER`](crate::node_names::LASER_DRIVER).
    pub node: [u8; NodeStatus::NODE_LEN],
    /// Most recent error message, empty if none.
    pub last_error: [u8; NodeStatus::LAST_ERROR_LEN],
}

const _: () = assert!(
    size_of::<NodeStatus>() == 8 * 10 + 4 + 4 + 1 + 7 + NodeStatus::NODE_LEN + NodeStatus::LAST_ERROR_LEN
        && size_of::<NodeStatus>() == 192
);

impl NodeStatus {
    /// Capacity of [`node`](Self::node), bytes.
    pub const NODE_LEN: usize = 32;
    /// Capacity of [`last_error`](Self::last_error), bytes.
    pub const LAST_ERROR_LEN: usize = 64;

    /// A `Starting` report with zero counters, no error and `node` set from `node_name`
    /// (truncated to 32 bytes at a character boundary).
    pub fn new(node_name: &str, pid: u32, started_ns: u64) -> Self {
        let mut status = Self {
            stamp_ns: started_ns,
            seq: 0,
            started_ns,
            cycles: 0,
            missed_deadlines: 0,
            faults: 0,
            reconnects: 0,
            dropped_bytes: 0,
            messages_in: 0,
            messages_out: 0,
            pid,
            flags: 0,
            state: LifecycleState::Starting as u8,
            _pad: [0; 7],
            node: [0; Self::NODE_LEN],
            last_error: [0; Self::LAST_ERROR_LEN],
        };
        status.set_node_name(node_name);
        status
    }

    /// The state, or which value was not a [`LifecycleState`].
    pub fn state(&self) -> Result<LifecycleState, UnknownValue> {
        LifecycleState::try_from(self.state)
    }

    /// Sets the state.
    pub fn set_state(&mut self, state: LifecycleState) {
        self.state = state as u8;
    }

    /// The node name: text up to the first NUL, cut before any invalid UTF-8.
    pub fn node_name(&self) -> &str {
        read_text(&self.node)
    }

    /// Sets the node name; returns `false` if it had to be truncated.
    pub fn set_node_name(&mut self, name: &str) -> bool {
        write_text(&mut self.node, name)
    }

    /// The last error message: text up to the first NUL, cut before any invalid UTF-8.
    pub fn last_error(&self) -> &str {
        read_text(&self.last_error)
    }

    /// Sets the last error message (empty clears it); returns `false` if it had to be truncated.
    pub fn set_last_error(&mut self, message: &str) -> bool {
        write_text(&mut self.last_error, message)
    }

    /// The report as its 192 bytes.
    pub fn as_bytes(&self) -> &[u8] {
        crate::bytes_of(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_nul_padded_and_cut_at_char_boundaries() {
        let mut status = NodeStatus::new("laser-driver", 42, 7);
        assert_eq!(status.node_name(), "laser-driver");
        assert_eq!(status.node[12], 0);
        assert_eq!(status.state(), Ok(LifecycleState::Starting));

        // 31 ASCII bytes then a 2-byte character: only the ASCII part fits.
        let long = format!("{}é", "a".repeat(31));
        assert!(!status.set_node_name(&long));
        assert_eq!(status.node_name(), "a".repeat(31));

        let exact = "b".repeat(32);
        assert!(status.set_node_name(&exact));
        assert_eq!(status.node_name(), exact);

        assert!(status.set_last_error("serial port /dev/ttyS0 closed"));
        assert_eq!(status.last_error(), "serial port /dev/ttyS0 closed");
        assert!(status.set_last_error(""));
        assert_eq!(status.last_error(), "");
    }

    #[test]
    fn garbage_text_reads_up_to_the_last_valid_utf8() {
        let mut status = NodeStatus::new("x", 1, 1);
        status.node[..4].copy_from_slice(&[b'o', b'k', 0xff, b'z']);
        assert_eq!(status.node_name(), "ok");
        status.state = 200;
        assert_eq!(status.state().unwrap_err().value, 200);
    }
}
