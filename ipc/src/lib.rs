//! Message types, service names and QoS shared by every mmae process and outside client.
//!
//! The robot's daemons (laser driver, controller, motor bridge) talk over iceoryx2 0.10 shared
//! memory. This crate is what they, the tests and any outside client agree on:
//!
//! - the messages: [`LaserScan`], [`VelocityCommand`], [`Odometry`], [`NodeStatus`] and the
//!   emulator's [`GroundTruth`], each
//!   `#[repr(C)]`, fixed size, no pointers, SI units in the field names, explicit padding, and a
//!   stable iceoryx2 type name; the same structs are in `include/mmae_ipc.h` for C;
//! - the service names ([`services`]), optionally under a prefix ([`Services`]);
//! - the QoS of every service ([`Qos`]), and functions that open each topic with exactly that
//!   QoS ([`open_scan`], [`open_cmd_vel`], [`open_odom`], [`open_status`], [`open_ground_truth`]);
//! - a [`Publisher`] that sends and then notifies, and a [`Subscriber`] with the listener a
//!   WaitSet waits on.
//!
//! # Topics
//!
//! Each topic is a publish-subscribe service plus an event service named `<name>/event`:
//! iceoryx2's publish-subscribe has no wake-up of its own, so [`Publisher::send`] notifies the
//! event service after each message and a subscriber's WaitSet waits on its listener.
//!
//! | service | payload (type name) | publisher | subscribers | QoS |
//! |---|---|---|---|---|
//! | `mmae/scan` | [`LaserScan`] (`mmae::LaserScan`, 760 B) | laser driver | controller, recorders, viewers | [`Qos::SCAN`]: history 1, buffer 8, 2 publishers |
//! | `mmae/cmd_vel` | [`VelocityCommand`] (`mmae::VelocityCommand`, 48 B) | controller, teleop | motor bridge, recorders | [`Qos::CMD_VEL`]: history 0, buffer 4, 2 publishers |
//! | `mmae/cmd_vel_executed` | [`VelocityCommand`] | motor bridge (what it sent to the robot) | recorders, monitors | [`Qos::CMD_VEL`] |
//! | `mmae/odom` | [`Odometry`] (`mmae::Odometry`, 72 B) | motor bridge | recorders, tests | [`Qos::ODOM`]: history 1, buffer 8, 2 publishers |
//! | `mmae/status` | [`NodeStatus`] (`mmae::NodeStatus`, 192 B) | every daemon | monitors, tests | [`Qos::STATUS`]: history 1, buffer 16, 8 publishers |
//! | `mmae/ground_truth` | [`GroundTruth`] (`mmae::GroundTruth`, 328 B) | device emulator (never on a robot) | viewers, tests | [`Qos::GROUND_TRUTH`]: history 1, buffer 8, 2 publishers |
//!
//! All of them admit 8 subscribers and 16 nodes, lend a subscriber 2 samples at once, and overflow
//! safely: a full subscriber queue loses its oldest message, a slow reader never blocks a
//! publisher. Each event service admits one notifier per publisher and one listener per
//! subscriber, event ids up to [`events::MAX_ID`], and reports publishers created, dropped and
//! dead ([`events`]).
//!
//! Every process, Rust or C, must open a service with the same QoS: iceoryx2 fixes it when the
//! first process creates the service, refuses a later open that asks for more, and this crate
//! also refuses a service whose QoS differs at all ([`OpenError::QosMismatch`]). A late
//! subscriber of a topic with history gets the newest message at the publisher's next send, or
//! at once after [`Publisher::update_connections`].
//!
//! # Example
//!
//! A publisher and a subscriber in one process, under a prefix of their own:
//!
//! ```
//! use iceoryx2::prelude::*;
//! use mmae_ipc::{LaserScan, Services, monotonic_now_ns, open_scan, publish_scan};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let node = NodeBuilder::new().create::<ipc::Service>()?;
//! let services = Services::new(&format!("doc-example-{}", std::process::id()))?;
//! let topic = open_scan(&node, &services)?;
//! let subscriber = topic.subscriber()?;
//! let publisher = topic.publisher()?;
//!
//! let mut scan = LaserScan::new_lms200(monotonic_now_ns(), 1);
//! scan.ranges_m.fill(2.5);
//! scan.ranges_m[0] = f32::INFINITY; // no return
//! scan.recount_invalid();
//! publish_scan(&publisher, &scan)?;
//!
//! // The notification is there to wake a WaitSet; take it so the listener is drained.
//! assert_eq!(subscriber.take_events()?.samples, 1);
//! let received = subscriber.receive()?.expect("the scan was sent");
//! assert_eq!(received.as_bytes(), scan.as_bytes());
//! assert_eq!(received.invalid_beams, 1);
//! # Ok(())
//! # }
//! ```
//!
//! A daemon waits with a WaitSet: `waitset.attach_deadline(&subscriber, Duration::from_millis(120))`
//! wakes it for every scan and when none came for 120 ms. `examples/scan_subscriber.rs` does
//! that; `examples/c/` shows a C client.
//!
//! # Allocations per message
//!
//! iceoryx2 0.10 allocates on the heap once per published message, and there is no
//! publish-subscribe send path without it. Every way to get a sample, `loan_uninit()`,
//! `loan()` (which needs `Default`), `send_copy()` and `loan_slice_uninit()`, ends in
//! `SampleMutUninit::new`, which makes a `ChunkMutSharedState` and with it a new reference-counted
//! box (`Rc` for `ipc::Service`, whose thread-safety policy is `SingleThreaded`; `Arc` behind a
//! mutex for `ipc_threadsafe`) in `port/details/chunk_mut_shared_state.rs`. No other port or
//! service type avoids it, and a sample cannot be reused after `send`, which consumes it.
//! The box is freed when the sample is sent (or dropped), so it is one allocation and one
//! free of the same small size per message: bounded time from the thread's malloc cache, no
//! growth.
//!
//! Measured by `tests/allocations.rs` with a counting global allocator, per
//! publish-and-receive cycle after warm-up (x86_64 Linux):
//!
//! | step | allocations | frees |
//! |---|---|---|
//! | `loan_uninit()` | 1 (48 bytes) | 0 |
//! | `write_payload` + `send()` | 0 | 1 (the loan's box) |
//! | `Notifier::notify()` | 0 | 0 |
//! | [`Subscriber::take_events`] (listener `try_wait`) | 0 | 0 |
//! | `receive()` | 0 | 0 |
//! | dropping the received sample | 0 | 0 |
//! | whole cycle with [`publish_scan`] | 1 | 1 |
//!
//! [`publish`] and [`Publisher::send`] take the cheapest path, `loan_uninit()` and
//! `write_payload`: the one unavoidable allocation and one copy of the message. The only
//! allocation-free way to hand data to another process in iceoryx2 0.10 is the blackboard
//! pattern (`EntryHandleMut::update_with_copy`, also measured there: 0 allocations), which keeps
//! only the newest value per key, without queue or history; the controller needs every scan in
//! order, so the topics stay publish-subscribe and a no-allocation check of a loop that
//! publishes must allow exactly this one allocation per message sent.

#![deny(missing_docs)]

pub mod clock;
mod cmd_vel;
mod error;
pub mod flags;
mod ground_truth;
mod node;
mod odom;
mod scan;
pub mod services;
mod status;
mod text;
mod topic;

pub use clock::{Clock, MonotonicClock, SimClock, monotonic_now_ns};
pub use cmd_vel::{ControlMode, VelocityCommand};
pub use error::{
    ConnectionError, OpenError, PublisherError, ReceiveError, SendError, SubscriberError, UnknownValue, WaitError,
};
pub use flags::{FlagsDisplay, cmd_flags, odom_flags, scan_flags, status_flags, truth_flags};
pub use ground_truth::GroundTruth;
pub use node::{NodeError, create_node, iceoryx2_config};
pub use odom::Odometry;
pub use scan::{Beam, LaserScan, ScanError};
pub use services::{Qos, Services, ServicesError, TopicNames};
pub use status::{LifecycleState, NodeStatus};
pub use topic::{
    EventCounts, Ipc, Message, PublishError, Publisher, RawPublisher, Sample, Subscriber, Topic, events, open_cmd_vel,
    open_cmd_vel_executed, open_ground_truth, open_odom, open_scan, open_status, publish, publish_scan,
};

pub(crate) use topic::bytes_of;

/// Names the daemons put in [`NodeStatus::node`].
pub mod node_names {
    /// The LMS200 laser driver.
    pub const LASER_DRIVER: &str = "laser-driver";
    /// The controller running the network.
    pub const CONTROLLER: &str = "controller";
    /// The P3-DX motor bridge.
    pub const MOTOR_BRIDGE: &str = "motor-bridge";
    /// The device emulator.
    pub const EMULATOR: &str = "emulator";
    /// A teleoperation client.
    pub const TELEOP: &str = "teleop";
}
