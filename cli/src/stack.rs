//! Starting the robot stack's processes from this executable: the emulator (`mmae emulate`)
//! and the daemons (`mmae __daemon NAME`, the same code as the installed binaries), for
//! `mmae demo` and `mmae bench stack`: [`launch`] starts the whole emulated stack,
//! [`launch_on_simulator`] the bridge and controller against MobileSim or AMRISim.

use std::ffi::OsString;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use mmae_emulator::lms200::OutputTiming;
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

/// What [`launch`] starts.
#[derive(Debug, Clone)]
pub struct StackOptions {
    /// World: a built-in name or a map file.
    pub world: String,
    /// Start pose `x,y,theta_degrees`; `None`: the world's first.
    pub start: Option<mmae_sim::Pose>,
    /// Laser range noise, metres.
    pub noise: f64,
    /// Controller mode: `zci`, `pgci` or `smae`.
    pub mode: &'static str,
    /// Controller weights.
    pub weights: PathBuf,
    /// The laser driver's line rate.
    pub lms_baud: LmsBaud,
    /// The emulated scanner's output timing.
    pub lms_output: LmsOutput,
    /// Seconds between the emulator's status reports.
    pub status_period_s: f64,
    /// iceoryx2 service prefix of the daemons.
    pub prefix: String,
}

/// The stack, running: stopped in order (controller, bridge, driver, emulator) by
/// [`stop`](RunningStack::stop) or when dropped.
pub struct RunningStack {
    /// The emulator's JSON reports (none on a simulator: nothing sends any).
    pub reports: mpsc::Receiver<Value>,
    /// The daemons, bridge first.
    pub daemons: Vec<Process>,
    emulator: Option<Process>,
    emulator_stdin: Option<ChildStdin>,
    _ports: Option<RemoveDir>,
}

impl RunningStack {
    /// Stops the controller first, then the bridge (it stops the motors), the driver and the
    /// emulator.
    pub fn stop(&mut self) {
        for name in ["controller", "motor-bridge", "laser-driver"] {
            if let Some(p) = self.daemons.iter_mut().find(|p| p.name == name) {
                p.stop(Duration::from_secs(3));
            }
        }
        if let Some(mut stdin) = self.emulator_stdin.take() {
            let _ = std::io::Write::write_all(&mut stdin, b"quit\n");
        }
        if let Some(emulator) = &mut self.emulator {
            emulator.stop(Duration::from_secs(3));
        }
    }
}

impl Drop for RunningStack {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Starts `mmae emulate` with an LMS200 and a P3-DX on ptys in a temporary folder, then the
/// motor bridge, the laser driver and the controller on them, with their logs in `logs`.
pub fn launch(options: &StackOptions, logs: &Path) -> Result<RunningStack> {
    let ports = std::env::temp_dir().join(format!("mmae-stack-{}-{}", std::process::id(), options.prefix));
    std::fs::create_dir_all(&ports).with_context(|| format!("creating {}", ports.display()))?;
    let remove = RemoveDir(ports.clone());
    let (lms, p3dx) = (ports.join("lms200"), ports.join("p3dx"));
    let mut emulate: Vec<OsString> = vec!["--world".into(), options.world.clone().into()];
    emulate.extend(["--status-period".into(), options.status_period_s.to_string().into()]);
    emulate.extend(["--lms-pty".into(), lms.clone().into(), "--arcos-pty".into(), p3dx.clone().into()]);
    emulate.extend(["--noise".into(), options.noise.to_string().into()]);
    emulate.extend(["--lms-output".into(), options.lms_output.timing().name().into()]);
    emulate.extend(["--service-prefix".into(), options.prefix.clone().into()]);
    if let Some(start) = options.start {
        emulate.extend(["--start".into(), format!("{},{},{}", start.x, start.y, start.theta.to_degrees()).into()]);
    }
    let (emulator, emulator_stdin, reports) = start_emulator(&emulate, logs)?;
    let baud = options.lms_baud.bits_per_second().to_string();
    let daemons = vec![
        start_daemon("motor-bridge", &with_prefix(options, vec!["--port".into(), p3dx.into()]), logs)?,
        start_daemon(
            "laser-driver",
            &with_prefix(options, vec!["--port".into(), lms.into(), "--baud".into(), baud.into()]),
            logs,
        )?,
        start_controller(options, logs)?,
    ];
    Ok(RunningStack { reports, daemons, emulator: Some(emulator), emulator_stdin, _ports: Some(remove) })
}

/// Starts the motor bridge with `--sim-laser` on a running MobileSim or AMRISim at `address`
/// (placing its robot at `options.start` if given), then the controller; no emulator, no laser
/// driver: the simulator's laser comes through the bridge.
pub fn launch_on_simulator(address: &str, options: &StackOptions, logs: &Path) -> Result<RunningStack> {
    let mut bridge: Vec<OsString> = vec!["--port".into(), address.into(), "--sim-laser".into()];
    if let Some(start) = options.start {
        bridge.extend(["--sim-start".into(), format!("{},{},{}", start.x, start.y, start.theta.to_degrees()).into()]);
    }
    let daemons =
        vec![start_daemon("motor-bridge", &with_prefix(options, bridge), logs)?, start_controller(options, logs)?];
    // No reports: the sender is gone, so a reader sees the channel closed at once.
    let (_, reports) = mpsc::channel();
    Ok(RunningStack { reports, daemons, emulator: None, emulator_stdin: None, _ports: None })
}

fn with_prefix(options: &StackOptions, mut args: Vec<OsString>) -> Vec<OsString> {
    args.extend(["--service-prefix".into(), options.prefix.clone().into()]);
    args
}

fn start_controller(options: &StackOptions, logs: &Path) -> Result<Process> {
    let args = vec!["--weights".into(), options.weights.clone().into(), "--mode".into(), options.mode.into()];
    start_daemon("controller", &with_prefix(options, args), logs)
}
