//! The whole emulated stack ([`Stack`]: the emulator, the laser driver, the controller and the
//! motor bridge) or the part that drives a simulator's robot ([`SimulatorStack`]: the bridge
//! and the controller on MobileSim or AMRISim), each under an iceoryx2 service prefix and in a
//! folder of its own, so stacks run side by side and never talk to a robot's services.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::Duration;

use serde_json::Value;

use crate::emulator::Emulator;
use crate::error::StartError;
use crate::process::Daemon;
use crate::programs::{Programs, Role};

/// How the motor bridge reaches the emulated P3-DX.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotLink {
    /// The pty, as the robot's serial port.
    Pty,
    /// The emulator's TCP server, as MobileSim's port 8101.
    Tcp,
}

impl RobotLink {
    /// `pty` or `tcp`.
    pub fn name(self) -> &'static str {
        match self {
            RobotLink::Pty => "pty",
            RobotLink::Tcp => "tcp",
        }
    }
}

/// What [`Stack::launch`] starts.
#[derive(Debug, Clone)]
pub struct StackOptions {
    /// World: a built-in name or a map file.
    pub world: String,
    /// Start pose (x m, y m, theta degrees); `None`: the world's first.
    pub start: Option<[f64; 3]>,
    /// Laser range noise, metres.
    pub noise: f64,
    /// Controller mode: `zci`, `pgci` or `smae`.
    pub mode: String,
    /// Controller weights.
    pub weights: PathBuf,
    /// Start the controller (false: something else, such as teleop, commands the robot).
    pub controller: bool,
    /// The laser driver's line rate, bits per second (38400 or 500000).
    pub lms_baud: u32,
    /// The emulated scanner's output timing: `next-sweep` or `free-line`.
    pub lms_output: String,
    /// Seconds between the emulator's status reports.
    pub status_period_s: f64,
    /// iceoryx2 service prefix of every process.
    pub prefix: String,
    /// How the bridge reaches the robot (the emulator serves the pty and TCP either way).
    pub robot_link: RobotLink,
    /// Folder of the processes' logs; `None`: the stack's own temporary folder.
    pub logs: Option<PathBuf>,
    /// More arguments for `mmae emulate`.
    pub emulator_args: Vec<OsString>,
}

impl Default for StackOptions {
    /// The short corridor, the shipped SMAE (`weights/shipped/smae.mmae`, relative to the
    /// working folder), the LMS200 at 38400 baud on the next sweep, status every 0.1 s.
    fn default() -> Self {
        Self {
            world: "short".into(),
            start: None,
            noise: 0.0,
            mode: "smae".into(),
            weights: shipped_smae(),
            controller: true,
            lms_baud: 38400,
            lms_output: "next-sweep".into(),
            status_period_s: 0.1,
            prefix: format!("stack-{}", std::process::id()),
            robot_link: RobotLink::Pty,
            logs: None,
            emulator_args: Vec::new(),
        }
    }
}

/// The shipped SMAE's file; where it is looked for first if it is nowhere (the controller
/// then says so, naming the path).
fn shipped_smae() -> PathBuf {
    use mmae_weights::shipped::{SHIPPED_DIR, Shipped};
    mmae_weights::shipped::path(Shipped::Smae)
        .unwrap_or_else(|_| Path::new(SHIPPED_DIR).join(Shipped::Smae.file_name()))
}

/// The emulator and the three daemons, running: stopped in order (controller, bridge, driver,
/// emulator) by [`stop`](Stack::stop) or when dropped.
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
    /// The stack's temporary folder (the ptys; the logs unless elsewhere).
    pub dir: tempfile::TempDir,
    /// Folder of the logs.
    pub logs_dir: PathBuf,
    robot_link: RobotLink,
    programs: Programs,
}

impl Stack {
    /// Starts `mmae emulate` with an LMS200 and a P3-DX on ptys (and the P3-DX on TCP too),
    /// then the motor bridge, the laser driver and the controller on them.
    pub fn launch(programs: &Programs, options: &StackOptions) -> Result<Stack, StartError> {
        let dir = tempfile::Builder::new().prefix("mmae-stack-").tempdir().map_err(|source| StartError::Io {
            what: "creating",
            path: std::env::temp_dir(),
            source,
        })?;
        let logs_dir = options.logs.clone().unwrap_or_else(|| dir.path().to_path_buf());
        std::fs::create_dir_all(&logs_dir).map_err(|source| StartError::Io {
            what: "creating",
            path: logs_dir.clone(),
            source,
        })?;
        let (lms, p3dx) = (dir.path().join("lms200"), dir.path().join("p3dx"));
        let os = |s: &str| OsString::from(s);
        let mut emulate: Vec<OsString> = vec![os("--world"), os(&options.world)];
        emulate.extend([os("--status-period"), os(&options.status_period_s.to_string())]);
        emulate.extend([os("--lms-pty"), lms.clone().into(), os("--arcos-pty"), p3dx.into()]);
        // Port 0: the system picks a free one, the ready report says which.
        emulate.extend([os("--arcos-tcp"), os("127.0.0.1:0")]);
        emulate.extend([os("--noise"), os(&options.noise.to_string())]);
        emulate.extend([os("--lms-output"), os(&options.lms_output)]);
        emulate.extend([os("--service-prefix"), os(&options.prefix)]);
        if let Some([x, y, deg]) = options.start {
            emulate.extend([os("--start"), os(&format!("{x},{y},{deg}"))]);
        }
        emulate.extend(options.emulator_args.iter().cloned());
        let emulator = Emulator::start(programs, &emulate, &logs_dir)?;

        let motor_bridge = start_daemon(
            programs,
            Role::MotorBridge,
            &bridge_args(&emulator, options.robot_link, &options.prefix)?,
            &logs_dir,
        )?;
        let lms = emulator.pty("lms_pty")?;
        let driver_args = vec![os("--port"), lms.into(), os("--baud"), os(&options.lms_baud.to_string())];
        let laser_driver =
            start_daemon(programs, Role::LaserDriver, &with_prefix(driver_args, &options.prefix), &logs_dir)?;
        let controller = if options.controller { Some(start_controller(programs, options, &logs_dir)?) } else { None };
        Ok(Stack {
            prefix: options.prefix.clone(),
            emulator,
            laser_driver,
            controller,
            motor_bridge,
            dir,
            logs_dir,
            robot_link: options.robot_link,
            programs: programs.clone(),
        })
    }

    /// The daemon in `role` (`None` for the emulator, or the controller when not started).
    pub fn daemon_mut(&mut self, role: Role) -> Option<&mut Daemon> {
        match role {
            Role::Emulator => None,
            Role::LaserDriver => Some(&mut self.laser_driver),
            Role::Controller => self.controller.as_mut(),
            Role::MotorBridge => Some(&mut self.motor_bridge),
        }
    }

    /// How the bridge reaches the robot now.
    pub fn robot_link(&self) -> RobotLink {
        self.robot_link
    }

    /// Restarts the motor bridge on `link` (SIGTERM first: it stops the motors and closes the
    /// robot's connection, as an operator's `systemctl restart` after a configuration change
    /// does). Nothing happens if it is on `link` already.
    pub fn set_robot_link(&mut self, link: RobotLink) -> Result<(), StartError> {
        if link == self.robot_link {
            return Ok(());
        }
        let args = bridge_args(&self.emulator, link, &self.prefix)?;
        self.motor_bridge.terminate(Duration::from_secs(3));
        let (program, mut argv) = self.programs.command(Role::MotorBridge);
        argv.extend(args);
        self.motor_bridge.replace_command(&program, &argv);
        self.motor_bridge.restart()?;
        self.robot_link = link;
        Ok(())
    }

    /// A daemon that has exited, with its status.
    pub fn first_exited(&mut self) -> Option<(String, ExitStatus)> {
        let mut daemons: Vec<&mut Daemon> = vec![&mut self.motor_bridge, &mut self.laser_driver];
        daemons.extend(self.controller.as_mut());
        daemons.push(self.emulator.daemon());
        daemons.into_iter().find_map(|d| d.exited().map(|s| (d.name.clone(), s)))
    }

    /// The names and process ids of the daemons, for a message.
    pub fn describe(&self) -> String {
        let mut daemons: Vec<&Daemon> = vec![&self.motor_bridge, &self.laser_driver];
        daemons.extend(self.controller.as_ref());
        describe(&daemons)
    }

    /// The last lines of every process's log, for a failure message.
    pub fn logs(&self) -> String {
        let mut daemons: Vec<&Daemon> = vec![&self.laser_driver, &self.motor_bridge];
        daemons.extend(self.controller.as_ref());
        daemons.push(self.emulator.process());
        daemons.iter().map(|d| d.log_tail(30)).collect()
    }

    /// Waits until a command that moves the robot forward reached the emulated motors.
    pub fn wait_until_driving(&self, timeout: Duration) -> Option<Value> {
        self.emulator.wait_for(timeout, |r| {
            r["type"] == "event" && r["event"] == "commanded" && r["linear_mps"].as_f64().unwrap_or(0.0) > 0.0
        })
    }

    /// Stops the controller first, then the bridge (it stops the motors), the driver and the
    /// emulator.
    pub fn stop(&mut self) {
        if let Some(controller) = &mut self.controller {
            controller.terminate(Duration::from_secs(3));
        }
        self.motor_bridge.terminate(Duration::from_secs(3));
        self.laser_driver.terminate(Duration::from_secs(3));
        self.emulator.stop(Duration::from_secs(3));
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The motor bridge and the controller driving a robot of a running MobileSim or AMRISim: no
/// emulator, no laser driver (the simulator's laser comes through the bridge).
pub struct SimulatorStack {
    /// The iceoryx2 service prefix.
    pub prefix: String,
    /// `mmae-motor-bridge --sim-laser`.
    pub motor_bridge: Daemon,
    /// `mmae-controller`.
    pub controller: Daemon,
}

impl SimulatorStack {
    /// Starts the motor bridge with `--sim-laser` on the simulator at `address` (placing its
    /// robot at `options.start` if given), then the controller, logging into `options.logs`
    /// (required here: there is no temporary folder).
    pub fn launch(programs: &Programs, address: &str, options: &StackOptions) -> Result<SimulatorStack, StartError> {
        let logs = options.logs.clone().unwrap_or_else(std::env::temp_dir);
        let mut bridge: Vec<OsString> = vec!["--port".into(), address.into(), "--sim-laser".into()];
        if let Some([x, y, deg]) = options.start {
            bridge.extend(["--sim-start".into(), format!("{x},{y},{deg}").into()]);
        }
        let motor_bridge = start_daemon(programs, Role::MotorBridge, &with_prefix(bridge, &options.prefix), &logs)?;
        let controller = start_controller(programs, options, &logs)?;
        Ok(SimulatorStack { prefix: options.prefix.clone(), motor_bridge, controller })
    }

    /// A daemon that has exited, with its status.
    pub fn first_exited(&mut self) -> Option<(String, ExitStatus)> {
        [&mut self.motor_bridge, &mut self.controller].into_iter().find_map(|d| d.exited().map(|s| (d.name.clone(), s)))
    }

    /// The names and process ids of the daemons, for a message.
    pub fn describe(&self) -> String {
        describe(&[&self.motor_bridge, &self.controller])
    }

    /// Stops the controller, then the bridge (it stops the motors).
    pub fn stop(&mut self) {
        self.controller.terminate(Duration::from_secs(3));
        self.motor_bridge.terminate(Duration::from_secs(3));
    }
}

impl Drop for SimulatorStack {
    fn drop(&mut self) {
        self.stop();
    }
}

fn describe(daemons: &[&Daemon]) -> String {
    let pid = |d: &Daemon| d.pid().map_or("not running".to_owned(), |p| format!("pid {p}"));
    daemons.iter().map(|d| format!("{} ({})", d.name, pid(d))).collect::<Vec<_>>().join(", ")
}

fn with_prefix(mut args: Vec<OsString>, prefix: &str) -> Vec<OsString> {
    args.extend(["--service-prefix".into(), prefix.into()]);
    args
}

fn bridge_args(emulator: &Emulator, link: RobotLink, prefix: &str) -> Result<Vec<OsString>, StartError> {
    let port: OsString = match link {
        RobotLink::Pty => emulator.pty("arcos_pty")?.into(),
        RobotLink::Tcp => emulator.tcp_address()?.into(),
    };
    Ok(with_prefix(vec!["--port".into(), port], prefix))
}

fn start_daemon(programs: &Programs, role: Role, args: &[OsString], logs: &Path) -> Result<Daemon, StartError> {
    let (program, mut argv) = programs.command(role);
    argv.extend_from_slice(args);
    Daemon::start(role.name(), &program, &argv, logs)
}

fn start_controller(programs: &Programs, options: &StackOptions, logs: &Path) -> Result<Daemon, StartError> {
    let args = vec!["--weights".into(), options.weights.clone().into(), "--mode".into(), options.mode.clone().into()];
    start_daemon(programs, Role::Controller, &with_prefix(args, &options.prefix), logs)
}
