//! `mmae emulate` as a child: commands (faults, status) go to its standard input, its JSON
//! reports are collected in [`Reports`].

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ChildStdin;
use std::time::Duration;

use serde_json::Value;

use crate::error::{ControlError, StartError};
use crate::process::Daemon;
use crate::programs::{Programs, Role};
use crate::reports::Reports;

/// How long the emulator is given to open its devices and say so.
const READY_TIMEOUT: Duration = Duration::from_secs(20);

/// The running emulator.
pub struct Emulator {
    process: Daemon,
    stdin: Option<ChildStdin>,
    /// Its reports.
    pub reports: Reports,
    /// The `ready` report: pty paths, TCP address.
    pub ready: Value,
}

impl Emulator {
    /// Starts the emulator with `args` (after `emulate`), its standard error in
    /// `log_dir/emulator.log`, and waits for its `ready` report.
    pub fn start(programs: &Programs, args: &[OsString], log_dir: &Path) -> Result<Emulator, StartError> {
        let (program, mut argv) = programs.command(Role::Emulator);
        argv.extend_from_slice(args);
        let mut process = Daemon::not_started(Role::Emulator.name(), &program, &argv, log_dir);
        std::fs::File::create(&process.log).map_err(|source| StartError::Io {
            what: "creating the log",
            path: process.log.clone(),
            source,
        })?;
        let mut child = process.spawn(true)?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take();
        process.set_child(child);
        let Some(stdout) = stdout else {
            return Err(StartError::NotReady { timeout: Duration::ZERO, log: process.log.clone() });
        };
        let reports = Reports::read_from(stdout);
        let ready = reports
            .wait_for_after(0, READY_TIMEOUT, |r| r["type"] == "ready")
            .ok_or_else(|| StartError::NotReady { timeout: READY_TIMEOUT, log: process.log.clone() })?;
        Ok(Emulator { process, stdin, reports, ready })
    }

    /// Sends one control line without waiting for its reply.
    pub fn send(&mut self, line: &str) -> Result<(), ControlError> {
        let write = |stdin: &mut ChildStdin| -> std::io::Result<()> {
            writeln!(stdin, "{line}")?;
            stdin.flush()
        };
        match self.stdin.as_mut() {
            Some(stdin) => write(stdin),
            None => Err(std::io::Error::new(std::io::ErrorKind::BrokenPipe, "the input is closed")),
        }
        .map_err(|source| ControlError::Write { line: line.to_owned(), source })
    }

    /// Sends one control line and waits for the emulator's reply: an error if it refused it.
    pub fn control(&mut self, line: &str) -> Result<Value, ControlError> {
        let timeout = Duration::from_secs(5);
        let mark = self.reports.mark();
        self.send(line)?;
        let reply = self
            .reports
            .wait_for_after(mark, timeout, |r| r["type"] == "reply")
            .ok_or_else(|| ControlError::NoReply { line: line.to_owned(), timeout })?;
        if reply["ok"] == true {
            Ok(reply)
        } else {
            let error = reply["error"].as_str().unwrap_or("no reason given").to_owned();
            Err(ControlError::Refused { line: line.to_owned(), error })
        }
    }

    /// Sends one control line, panicking if the emulator's input is gone (for tests).
    pub fn command(&mut self, line: &str) {
        if let Err(e) = self.send(line) {
            panic!("{e}");
        }
    }

    /// Every report kept so far.
    pub fn reports(&self) -> Vec<Value> {
        self.reports.all()
    }

    /// The position after the newest report (to wait for what comes after it).
    pub fn mark(&self) -> usize {
        self.reports.mark()
    }

    /// The first report at or after position `from` satisfying `want`, waiting up to `timeout`.
    pub fn wait_for_after(&self, from: usize, timeout: Duration, want: impl Fn(&Value) -> bool) -> Option<Value> {
        self.reports.wait_for_after(from, timeout, want)
    }

    /// The first kept report satisfying `want`, from the oldest.
    pub fn wait_for(&self, timeout: Duration, want: impl Fn(&Value) -> bool) -> Option<Value> {
        self.reports.wait_for_after(0, timeout, want)
    }

    /// The newest status report.
    pub fn last_status(&self) -> Option<Value> {
        self.reports.last(|v| v["type"] == "status")
    }

    /// The path of a device's pty symlink (`lms_pty` or `arcos_pty`) from the ready report.
    pub fn pty(&self, key: &'static str) -> Result<PathBuf, StartError> {
        self.ready[key]["path"]
            .as_str()
            .map(PathBuf::from)
            .ok_or_else(|| StartError::NoEndpoint { key, report: self.ready.to_string() })
    }

    /// The address of the P3-DX's TCP server (`arcos_tcp`) from the ready report.
    pub fn tcp_address(&self) -> Result<String, StartError> {
        self.ready["arcos_tcp"]
            .as_str()
            .map(str::to_owned)
            .ok_or_else(|| StartError::NoEndpoint { key: "arcos_tcp", report: self.ready.to_string() })
    }

    /// The emulator process.
    pub fn daemon(&mut self) -> &mut Daemon {
        &mut self.process
    }

    /// The emulator process, to read its log.
    pub fn process(&self) -> &Daemon {
        &self.process
    }

    /// Asks it to quit (closing its devices), then stops it.
    pub fn stop(&mut self, grace: Duration) {
        let _ = self.send("quit");
        self.stdin = None;
        let deadline = std::time::Instant::now() + grace;
        while self.process.is_started() && self.process.exited().is_none() && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        self.process.terminate(grace);
    }
}
