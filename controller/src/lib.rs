//! # mmae-controller
//!
//! The controller that drives the robot: every 100 ms it runs the trained autoencoder
//! ([`mmae_engine`]) on the last five laser scans and publishes the velocity command, and when
//! scans go missing it degrades or stops ([`policy`]).
//!
//! - [`core::ControllerCore`]: one tick's decision, no I/O, driven by a time given to it, so
//!   the deterministic tests replay exact scan arrival patterns on a simulated [`clock`];
//! - [`daemon::Daemon`]: the `mmae-controller` process's loop on iceoryx2 (scans in, commands
//!   and status out) with absolute deadlines;
//! - [`config::ControllerConfig`]: every parameter, its unit, default and meaning;
//! - [`cli`]: the `mmae-controller` command line.
#![deny(missing_docs)]

pub mod cli;
pub mod clock;
pub mod config;
pub mod core;
pub mod daemon;
pub mod policy;
