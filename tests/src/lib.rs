//! Helpers of the system tests: finding the built binaries, running them as child processes
//! that die with the test, reading the emulator's reports, and starting the whole stack.
//!
//! Every stack gets its own iceoryx2 service prefix and its own pty folder, so the tests run
//! in parallel.

use std::ffi::OsString;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;

/// The workspace root (the folder of the root `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is inside the workspace").to_path_buf()
}

/// A binary of the workspace, built beside the running test (`target/<profile>/NAME`).
///
/// `cargo nextest run --workspace` and `cargo test --workspace` build every package's binaries
/// before running the tests; running this package alone needs `cargo build --bins` first.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let profile_dir = exe.parent().and_then(Path::parent).expect("the test runs from target/<profile>/deps");
    let path = profile_dir.join(name);
    assert!(
        path.exists(),
        "{} is not built; run the tests with `cargo nextest run --workspace` or `cargo build --bins` first",
        path.display()
    );
    path
}

/// CLOCK_MONOTONIC now, nanoseconds: the clock of the emulator's `mono_ns` and every stamp.
pub fn now_ns() -> u64 {
    mmae_ipc::monotonic_now_ns()
}

/// A child process, killed when dropped; its standard error goes to a log file.
pub struct Daemon {
    /// Short name for messages.
    pub name: String,
    child: Option<Child>,
    /// Where its standard error (and output) goes.
    pub log: PathBuf,
    program: PathBuf,
    args: Vec<OsString>,
}

impl Daemon {
    /// Starts `program args`, logging to `log_dir/NAME.log` (appended, so restarts keep history).
    pub fn start(name: &str, program: &Path, args: &[OsString], log_dir: &Path) -> Daemon {
        let mut d = Daemon {
            name: name.to_owned(),
            child: None,
            log: log_dir.join(format!("{name}.log")),
            program: program.to_path_buf(),
            args: args.to_vec(),
        };
        d.restart();
        d
    }

    /// Starts it again (after a kill) with the same arguments.
    pub fn restart(&mut self) {
        self.kill();
        let log = std::fs::OpenOptions::new().create(true).append(true).open(&self.log).expect("the log file");
        let child = Command::new(&self.program)
            .args(&self.args)
            .stdin(Stdio::null())
            .stdout(log.try_clone().expect("the log file"))
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {}: {e}", self.program.display()));
        self.child = Some(child);
    }

    /// The process id while it runs.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().map(|c| c.id() as i32).expect("the daemon runs")
    }

    /// Sends a signal.
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill sends a signal to our own child.
        unsafe { libc::kill(self.pid(), signal) };
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// SIGTERM and wait for the exit status (SIGKILL after `timeout`).
    pub fn terminate(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let mut child = self.child.take()?;
        // SAFETY: as in `signal`.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Ok(Some(status)) = child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = child.kill();
        let _ = child.wait();
        None
    }

    /// Whether it has exited (and with what).
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child.as_mut().and_then(|c| c.try_wait().ok().flatten())
    }

    /// The log so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.kill();
    }
}

/// `mmae emulate` as a child: its reports are collected, commands go to its standard input.
pub struct Emulator {
    daemon: Daemon,
    stdin: Option<ChildStdin>,
    reports: Arc<Mutex<Vec<Value>>>,
    arrivals: mpsc::Receiver<()>,
    /// The `ready` report: pty paths, TCP address.
    pub ready: Value,
}

impl Emulator {
    /// Starts the emulator with `args` (after `emulate`) and waits for its `ready` report.
    pub fn start(args: &[OsString], log_dir: &Path) -> Emulator {
        let program = binary("mmae");
        let log_path = log_dir.join("emulator.log");
        let log = std::fs::File::create(&log_path).expect("the emulator log");
        let mut child = Command::new(&program)
            .arg("emulate")
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .expect("starting mmae emulate");
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().expect("the emulator's output");
        let reports = Arc::new(Mutex::new(Vec::new()));
        let (tx, arrivals) = mpsc::channel();
        let sink = Arc::clone(&reports);
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if let Ok(v) = serde_json::from_str::<Value>(&line) {
                    sink.lock().expect("reports").push(v);
                    let _ = tx.send(());
                }
            }
        });
        let daemon =
            Daemon { name: "emulator".into(), child: Some(child), log: log_path, program, args: args.to_vec() };
        let mut e = Emulator { daemon, stdin, reports, arrivals, ready: Value::Null };
        e.ready = e.wait_for(Duration::from_secs(20), |r| r["type"] == "ready").expect("the emulator's ready report");
        e
    }

    /// Sends one control line.
    pub fn command(&mut self, line: &str) {
        let stdin = self.stdin.as_mut().expect("the emulator's input");
        writeln!(stdin, "{line}").expect("writing to the emulator");
        stdin.flush().expect("writing to the emulator");
    }

    /// Every report so far.
    pub fn reports(&self) -> Vec<Value> {
        self.reports.lock().expect("reports").clone()
    }

    /// Number of reports so far (a position to search from).
    pub fn mark(&self) -> usize {
        self.reports.lock().expect("reports").len()
    }

    /// The first report after position `from` that satisfies `want`, waiting up to `timeout`.
    pub fn wait_for_after(&self, from: usize, timeout: Duration, want: impl Fn(&Value) -> bool) -> Option<Value> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(v) = self.reports.lock().expect("reports").iter().skip(from).find(|v| want(v)) {
                return Some(v.clone());
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            let _ = self.arrivals.recv_timeout(left.min(Duration::from_millis(50)));
        }
    }

    /// The first report satisfying `want`, from the start.
    pub fn wait_for(&self, timeout: Duration, want: impl Fn(&Value) -> bool) -> Option<Value> {
        self.wait_for_after(0, timeout, want)
    }

    /// The newest status report.
    pub fn last_status(&self) -> Option<Value> {
        self.reports.lock().expect("reports").iter().rev().find(|v| v["type"] == "status").cloned()
    }

    /// The path of a device's pty symlink (`lms_pty` or `arcos_pty`).
    pub fn pty(&self, key: &str) -> PathBuf {
        PathBuf::from(self.ready[key]["path"].as_str().unwrap_or_else(|| panic!("no {key} in {}", self.ready)))
    }

    /// The emulator process.
    pub fn daemon(&mut self) -> &mut Daemon {
        &mut self.daemon
    }
}

/// What a stack runs.
#[derive(Debug, Clone)]
pub struct StackOptions {
    /// World name or YAML.
    pub world: String,
    /// Controller mode.
    pub mode: &'static str,
    /// Weights file.
    pub weights: PathBuf,
    /// Seconds between emulator status reports.
    pub status_period_s: f64,
    /// Start the controller (false for teleop).
    pub controller: bool,
    /// The laser driver's line rate.
    pub lms_baud: u32,
    /// The emulated LMS200's output timing: `next-sweep` or `free-line`.
    pub lms_output: &'static str,
}

impl Default for StackOptions {
    fn default() -> Self {
        Self {
            world: "short".into(),
            mode: "smae",
            weights: workspace_root().join("weights/shipped/smae.mmae"),
            status_period_s: 0.1,
            controller: true,
            lms_baud: 38400,
            lms_output: "next-sweep",
        }
    }
}

/// The emulator and the three daemons, under a service prefix of their own.
pub struct Stack {
    /// The iceoryx2 service prefix.
    pub prefix: String,
    /// The emulator.
    pub emulator: Emulator,
    /// `mmae-laser-driver`.
    pub laser_driver: Daemon,
    /// `mmae-controller`, if started.
    pub controller: Option<Daemon>,
    /// `mmae-motor-bridge`.
    pub motor_bridge: Daemon,
    /// Folder of the ptys and logs.
    pub dir: tempfile::TempDir,
}

impl Stack {
    /// Starts everything; `name` makes the service prefix unique to the test.
    pub fn start(name: &str, options: &StackOptions) -> Stack {
        let prefix = format!("systest-{}-{name}", std::process::id());
        let dir = tempfile::tempdir().expect("a temporary folder");
        let lms = dir.path().join("lms200");
        let p3dx = dir.path().join("p3dx");
        let os = |s: &str| OsString::from(s);
        let emulator = Emulator::start(
            &[
                os("--world"),
                os(&options.world),
                os("--lms-pty"),
                lms.clone().into(),
                os("--arcos-pty"),
                p3dx.clone().into(),
                os("--status-period"),
                os(&options.status_period_s.to_string()),
                os("--lms-output"),
                os(options.lms_output),
            ],
            dir.path(),
        );
        let prefix_args = |mut v: Vec<OsString>| {
            v.extend([os("--service-prefix"), os(&prefix)]);
            v
        };
        let motor_bridge = Daemon::start(
            "motor-bridge",
            &binary("mmae-motor-bridge"),
            &prefix_args(vec![os("--port"), p3dx.into()]),
            dir.path(),
        );
        let laser_driver = Daemon::start(
            "laser-driver",
            &binary("mmae-laser-driver"),
            &prefix_args(vec![os("--port"), lms.into(), os("--baud"), os(&options.lms_baud.to_string())]),
            dir.path(),
        );
        let controller = options.controller.then(|| {
            Daemon::start(
                "controller",
                &binary("mmae-controller"),
                &prefix_args(vec![os("--weights"), options.weights.clone().into(), os("--mode"), os(options.mode)]),
                dir.path(),
            )
        });
        Stack { prefix, emulator, laser_driver, controller, motor_bridge, dir }
    }

    /// The logs of every process, for a failure message.
    pub fn logs(&self) -> String {
        let mut text = String::new();
        let mut daemons: Vec<&Daemon> = vec![&self.laser_driver, &self.motor_bridge];
        daemons.extend(self.controller.as_ref());
        daemons.push(&self.emulator.daemon);
        for d in daemons {
            let log = d.log_text();
            let tail: Vec<&str> = log.lines().rev().take(30).collect();
            text.push_str(&format!("--- {} ({}), last lines:\n", d.name, d.log.display()));
            for line in tail.iter().rev() {
                text.push_str(line);
                text.push('\n');
            }
        }
        text
    }

    /// Waits until the robot is driving (a non-zero command reached the emulated motors).
    pub fn wait_until_driving(&self, timeout: Duration) -> Value {
        self.emulator
            .wait_for(timeout, |r| {
                r["type"] == "event" && r["event"] == "commanded" && r["linear_mps"].as_f64().unwrap_or(0.0) > 0.0
            })
            .unwrap_or_else(|| panic!("the robot did not start driving within {timeout:?}\n{}", self.logs()))
    }
}
