//! Launches the emulated robot stack as child processes, the way `mmae demo`, `mmae bench
//! stack`, `mmae soak` and the system tests run it.
//!
//! [`Stack::launch`] starts `mmae emulate` (the world, an emulated LMS200 and P3-DX on ptys,
//! the P3-DX on TCP too), then the motor bridge, the laser driver and the controller on them.
//! Every stack has its own iceoryx2 service prefix and its own temporary folder for the ptys,
//! so stacks run side by side; each process logs into a file, and dies with the thread that
//! started it. [`Emulator`] sends the emulator's control lines (faults, status) and collects
//! its JSON reports in [`Reports`], which callers wait on after a [`mark`](Reports::mark);
//! [`Daemon`] kills, suspends, continues and restarts a process with its command line.
//! [`Programs`] says where the binaries are: the multi-call `mmae` tool or a folder of the
//! installed binaries (`target/<profile>/` in the tests). [`SimulatorStack`] is the bridge
//! and the controller on MobileSim or AMRISim.
//!
//! ```no_run
//! use std::time::Duration;
//! use mmae_stack::{Programs, Stack, StackOptions};
//!
//! let programs = Programs::this_executable()?;
//! let mut stack = Stack::launch(&programs, &StackOptions::default())?;
//! stack.wait_until_driving(Duration::from_secs(30)).expect("the robot drives");
//! let mark = stack.emulator.mark();
//! stack.emulator.control("fault lms silent on")?;
//! let stop = stack.emulator.wait_for_after(mark, Duration::from_secs(1), |r| r["stop"] == true);
//! println!("stopped: {stop:?}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![deny(missing_docs)]

mod emulator;
mod error;
mod launch;
mod process;
mod programs;
mod reports;

pub use emulator::Emulator;
pub use error::{ControlError, StartError};
pub use launch::{RobotLink, SimulatorStack, Stack, StackOptions};
pub use process::Daemon;
pub use programs::{Programs, Role, built, test_profile_dir};
pub use reports::Reports;
