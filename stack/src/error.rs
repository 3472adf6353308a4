//! What can go wrong starting the stack and talking to the emulator.

use std::path::PathBuf;
use std::time::Duration;

/// Starting a process of the stack failed.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// A file or folder could not be made or opened.
    #[error("{what} {}: {source}", path.display())]
    Io {
        /// What was being done.
        what: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The program could not be run.
    #[error("starting {name} ({}): {source}", program.display())]
    Spawn {
        /// The process's short name.
        name: String,
        /// The executable.
        program: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A binary of the stack is not where it is looked for.
    #[error("{} is not built ({hint})", path.display())]
    NotBuilt {
        /// Where it was looked for.
        path: PathBuf,
        /// How to build it.
        hint: &'static str,
    },
    /// The emulator did not say where its devices are in time.
    #[error("the emulator did not report ready within {timeout:?} (see {})", log.display())]
    NotReady {
        /// How long it was given.
        timeout: Duration,
        /// Its log.
        log: PathBuf,
    },
    /// The emulator's ready report lacks a device the stack needs.
    #[error("the emulator's ready report has no {key}: {report}")]
    NoEndpoint {
        /// The missing key.
        key: &'static str,
        /// The report.
        report: String,
    },
}

/// A control line to the emulator failed.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// Its standard input is closed (the emulator exited).
    #[error("writing {line:?} to the emulator: {source}")]
    Write {
        /// The line.
        line: String,
        /// The cause.
        source: std::io::Error,
    },
    /// No reply came.
    #[error("the emulator did not reply to {line:?} within {timeout:?}")]
    NoReply {
        /// The line.
        line: String,
        /// How long the reply was waited for.
        timeout: Duration,
    },
    /// The emulator refused the line.
    #[error("the emulator refused {line:?}: {error}")]
    Refused {
        /// The line.
        line: String,
        /// Its reason.
        error: String,
    },
}
