//! # mmae-controller
//!
//! The controller that drives the robot: on every frame, about 100 ms apart and timed by the
//! scans themselves ([`schedule`]), it runs the trained autoencoder ([`mmae_engine`]) on the last
//! five laser scans and publishes the velocity command, and when scans go missing it degrades
//! or stops ([`policy`]); a safety governor lowers the speed so that the robot could stop before
//! anything in its path ([`safety`]).
//!
//! - [`core::ControllerCore`]: one tick's decision, no I/O, driven by a time given to it, so
//!   the deterministic tests replay exact scan arrival patterns on a simulated [`clock`];
//! - [`schedule::ScheduledController`]: when to step (a fresh scan, or the frame deadline),
//!   in front of the core, without I/O;
//! - [`daemon::Daemon`]: the `mmae-controller` process's loop on iceoryx2 (scans in, commands
//!   and status out);
//! - [`config::ControllerConfig`]: every parameter, its unit, default and meaning;
//! - [`cli`]: the `mmae-controller` command line.
#![deny(missing_docs)]

pub mod args;
pub mod cli;
pub mod clock;
pub mod config;
pub mod core;
pub mod daemon;
pub mod policy;
pub mod safety;
pub mod schedule;
