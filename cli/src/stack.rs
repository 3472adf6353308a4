//! Starting the robot stack's processes from this executable: the emulator (`mmae emulate`)
//! and the daemons (`mmae __daemon NAME`, the same code as the installed binaries), for
//! `mmae demo` and `mmae bench stack`.

use std::ffi::OsString;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde_json::Value;

/// One child process of the stack, stopped (SIGTERM, then SIGKILL) when dropped.
pub struct Process {
    /// Short name for messages and the log file.
    pub name: &'static str,
    /// The running process.
    pub child: Child,
}

impl Process {
    /// SIGTERM, then SIGKILL after `grace`.
    pub fn stop(&mut self, grace: Duration) {
        if matches!(self.child.try_wait(), Ok(Some(_))) {
            return;
        }
        // SAFETY: kill only sends a signal to our own child's pid.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(2));
    }
}

/// Starts `mmae __daemon NAME ARGS` with its standard error in `logs/NAME.log`.
pub fn start_daemon(name: &'static str, args: &[OsString], logs: &Path) -> Result<Process> {
    let exe = std::env::current_exe().context("finding the mmae executable")?;
    let log = std::fs::File::create(logs.join(format!("{name}.log")))
        .with_context(|| format!("creating the log of {name} in {}", logs.display()))?;
    let child = Command::new(exe)
        .arg("__daemon")
        .arg(name)
        .args(args)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .with_context(|| format!("starting {name}"))?;
    Ok(Process { name, child })
}

/// `mmae emulate ARGS` with its reports on a channel and its standard error in
/// `logs/emulator.log`; returns once it reported where its devices are.
pub fn start_emulator(args: &[OsString], logs: &Path) -> Result<(Process, Option<ChildStdin>, mpsc::Receiver<Value>)> {
    let exe = std::env::current_exe().context("finding the mmae executable")?;
    let log_path = logs.join("emulator.log");
    let log = std::fs::File::create(&log_path).with_context(|| format!("creating {}", log_path.display()))?;
    let mut child = Command::new(exe)
        .arg("emulate")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(log)
        .spawn()
        .context("starting the emulator")?;
    let stdin = child.stdin.take();
    let reports = read_reports(child.stdout.take().context("the emulator's output")?);
    let process = Process { name: "emulator", child };
    wait_for(&reports, Duration::from_secs(10), |r| r["type"] == "ready")
        .with_context(|| format!("the emulator did not start (see {})", log_path.display()))?;
    Ok((process, stdin, reports))
}

/// The emulator's JSON lines, parsed, on a channel.
pub fn read_reports(stdout: std::process::ChildStdout) -> mpsc::Receiver<Value> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if let Ok(value) = serde_json::from_str::<Value>(&line)
                && tx.send(value).is_err()
            {
                break;
            }
        }
    });
    rx
}

/// The first report satisfying `want` within `timeout`.
pub fn wait_for(reports: &mpsc::Receiver<Value>, timeout: Duration, want: impl Fn(&Value) -> bool) -> Result<Value> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match reports.recv_timeout(left) {
            Ok(v) if want(&v) => return Ok(v),
            Ok(_) => continue,
            Err(_) => bail!("timed out after {timeout:?}"),
        }
    }
}

/// Removes a folder when dropped.
pub struct RemoveDir(pub PathBuf);

impl Drop for RemoveDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
