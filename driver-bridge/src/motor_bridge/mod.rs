//! The `mmae-motor-bridge` daemon as a library: velocity commands from iceoryx2 to a P3-DX over
//! ARCOS, odometry and status back.
//!
//! - [`connection`]: the ARCOS session from the client side (handshake, a robot left open,
//!   lost SIPs) as a state machine without I/O;
//! - [`watchdog`]: whether the newest command may still drive (stamp age, arrival age, a dead
//!   controller, a stop request); [`controller_watch`]: the thread that finds a dead controller;
//! - [`limits`]: velocity and acceleration limits; [`output`]: VEL/RVEL or PULSE each cycle;
//! - [`odom`]: SIP to [`mmae_ipc::Odometry`];
//! - [`sim_laser`]: a simulator's laser packets to [`mmae_ipc::LaserScan`], SIMSTAT to
//!   [`mmae_ipc::GroundTruth`] (with `sim_laser`, for MobileSim/AMRISim);
//! - [`config`]: the TOML configuration; [`daemon`]: the loop that ties them to the link and
//!   iceoryx2; [`cli`]: the `mmae-motor-bridge` command line.
//!
//! Whatever fails, the robot ends up stopped: stale or missing commands and a dead controller
//! make the bridge send zero velocity; a lost link leaves the robot to its firmware watchdog
//! (2 s) while the bridge reconnects; on SIGTERM it sends VEL 0, RVEL 0, ENABLE 0, CLOSE.

pub mod cli;
pub mod config;
pub mod connection;
pub mod controller_watch;
pub mod daemon;
pub mod limits;
pub mod odom;
pub mod output;
pub mod sim_laser;
pub mod watchdog;

pub use config::BridgeConfig;
pub use connection::{Connection, Phase, RobotIdentity};
pub use daemon::{Bridge, DaemonError, Ports};
pub use watchdog::{CommandWatchdog, Decision, StopReason};
