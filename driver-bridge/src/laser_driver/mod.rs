//! The `mmae-laser-driver` daemon as a library: it finds the SICK LMS200 on its serial line,
//! configures it, publishes every scan on iceoryx2, and recovers from a lost scanner.
//!
//! - [`driver`]: the start-up state machine (rate negotiation and probing, status, type,
//!   variant, units, continuous output), streaming, and reconnecting with backoff;
//! - [`config`]: the configuration and its documented defaults;
//! - [`port`]: the transport the driver needs, implemented by [`Link`](crate::link::Link);
//! - [`outputs`]: where scans and status go (iceoryx2 and systemd in the daemon);
//! - [`status`]: the counters and the `NodeStatus` report made of them;
//! - [`replay`]: a recorded data set at real time instead of a scanner;
//! - [`cli`]: the `mmae-laser-driver` command line.
//!
//! The driver takes its clock as a parameter and does every wait through it (and through the
//! connector's `sleep`), so tests run the whole state machine against the emulated scanner with
//! a simulated clock.

pub mod cli;
pub mod config;
pub mod driver;
pub mod outputs;
pub mod port;
pub mod replay;
pub mod status;

pub use config::LaserDriverConfig;
pub use driver::{LaserDriver, ScannerInfo, SessionError};
pub use outputs::{IpcOutputs, Outputs};
pub use port::{Connector, LinkConnector, Port};
pub use replay::Replay;
pub use status::{Counters, Phase};
