//! The stack launcher of `mmae demo`, `mmae bench stack`, `mmae soak` and `mmae view`: the
//! [`mmae_stack`] crate on this executable (`mmae emulate`, `mmae __daemon NAME`, the same code
//! as the installed binaries), and the command-line values of the emulated LMS200.

use mmae_emulator::lms200::OutputTiming;
pub use mmae_stack::{Daemon, Programs, SimulatorStack, Stack, StackOptions};

/// The LMS200 line rates the emulated stack can run at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LmsBaud {
    /// RS-232: 181 values in 96.9 ms, 9.4-10.3 scans/s.
    #[value(name = "38400")]
    B38400,
    /// RS-422: 7.4 ms a telegram, every sweep of the 75 Hz mirror.
    #[value(name = "500000")]
    B500k,
}

impl LmsBaud {
    /// Bits per second.
    pub fn bits_per_second(self) -> u32 {
        match self {
            LmsBaud::B38400 => 38400,
            LmsBaud::B500k => 500_000,
        }
    }
}

/// The emulator's LMS200 output timing as a command-line value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LmsOutput {
    /// A telegram starts on the first sweep completed after the line is free (9.375 scans/s
    /// at 38400 baud).
    NextSweep,
    /// A telegram starts as soon as the line is free (10.32 scans/s at 38400 baud).
    FreeLine,
}

impl LmsOutput {
    /// The timing.
    pub fn timing(self) -> OutputTiming {
        match self {
            LmsOutput::NextSweep => OutputTiming::NextSweep,
            LmsOutput::FreeLine => OutputTiming::FreeLine,
        }
    }
}
