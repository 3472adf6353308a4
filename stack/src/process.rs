//! One child process of the stack: started with its output in a log file, killed, suspended,
//! continued and restarted with the same command line, and never outliving its parent.

use std::ffi::OsString;
use std::fs::OpenOptions;
use std::io;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::error::StartError;

/// A child process with its command line, so it can be started again after a kill.
///
/// Its standard output and error go to `log` (created at the first start, appended to by
/// restarts, so the history of a soak stays in one file). On Linux the child gets SIGKILL when
/// the thread that started it ends (`PR_SET_PDEATHSIG`), so a crashed or killed parent leaves
/// no daemon behind; dropping a `Daemon` stops it with SIGTERM, then SIGKILL after 2 s.
pub struct Daemon {
    /// Short name for messages and the log file (`NAME.log`).
    pub name: String,
    /// Where its output goes.
    pub log: PathBuf,
    program: PathBuf,
    args: Vec<OsString>,
    child: Option<Child>,
    paused: bool,
}

impl Daemon {
    /// Starts `program args` with its output in `log_dir/NAME.log` (truncated) and its input
    /// closed.
    pub fn start(name: &str, program: &Path, args: &[OsString], log_dir: &Path) -> Result<Daemon, StartError> {
        let mut daemon = Daemon::not_started(name, program, args, log_dir);
        std::fs::File::create(&daemon.log).map_err(|source| StartError::Io {
            what: "creating the log",
            path: daemon.log.clone(),
            source,
        })?;
        daemon.restart()?;
        Ok(daemon)
    }

    /// The daemon, described but not running (its log is not touched).
    pub(crate) fn not_started(name: &str, program: &Path, args: &[OsString], log_dir: &Path) -> Daemon {
        Daemon {
            name: name.to_owned(),
            log: log_dir.join(format!("{name}.log")),
            program: program.to_path_buf(),
            args: args.to_vec(),
            child: None,
            paused: false,
        }
    }

    /// Starts it (again) with the same command line: SIGKILL first if it still runs.
    pub fn restart(&mut self) -> Result<(), StartError> {
        self.kill();
        let child = self.spawn(false)?;
        self.child = Some(child);
        Ok(())
    }

    /// Spawns the command line, standard error into the log; with `piped` its standard input
    /// and output are pipes (the emulator's control input and reports), else its input is
    /// closed and its output goes to the log too.
    pub(crate) fn spawn(&self, piped: bool) -> Result<Child, StartError> {
        let open_log = || {
            OpenOptions::new().create(true).append(true).open(&self.log).map_err(|source| StartError::Io {
                what: "opening the log",
                path: self.log.clone(),
                source,
            })
        };
        let mut command = Command::new(&self.program);
        command.args(&self.args).stderr(open_log()?);
        if piped {
            command.stdin(Stdio::piped()).stdout(Stdio::piped());
        } else {
            command.stdin(Stdio::null()).stdout(open_log()?);
        }
        die_with_parent(&mut command);
        command.spawn().map_err(|source| StartError::Spawn {
            name: self.name.clone(),
            program: self.program.clone(),
            source,
        })
    }

    /// The process id while it runs.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// Whether it has been started and not killed or reaped since.
    pub fn is_started(&self) -> bool {
        self.child.is_some()
    }

    /// Whether it was suspended by [`pause`](Self::pause) and not continued yet.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Sends `signal` (a `libc::SIG*` number) to the process, if it runs.
    pub fn signal(&self, signal: i32) {
        if let Some(pid) = self.pid() {
            // SAFETY: kill only sends a signal, to our own child's pid (not reaped yet, so the
            // pid cannot have been reused).
            unsafe { libc::kill(pid as i32, signal) };
        }
    }

    /// SIGSTOP: the process hangs, as a daemon stuck in a system call or a livelock does.
    pub fn pause(&mut self) {
        self.signal(libc::SIGSTOP);
        self.paused = true;
    }

    /// SIGCONT after [`pause`](Self::pause).
    pub fn resume(&mut self) {
        self.signal(libc::SIGCONT);
        self.paused = false;
    }

    /// SIGKILL and reap (nothing if it is not running).
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
        self.paused = false;
    }

    /// SIGTERM (and SIGCONT, so a suspended process sees it), then SIGKILL if it has not exited
    /// within `grace`; its exit status if it exited by itself.
    pub fn terminate(&mut self, grace: Duration) -> Option<ExitStatus> {
        let mut child = self.child.take()?;
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        // SAFETY: as in `signal`.
        unsafe {
            libc::kill(child.id() as i32, libc::SIGTERM);
            libc::kill(child.id() as i32, libc::SIGCONT);
        }
        self.paused = false;
        let deadline = Instant::now() + grace;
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

    /// Its exit status if it has exited (it stays reapable by [`restart`](Self::restart)).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.as_mut().and_then(|c| c.try_wait().ok().flatten())
    }

    /// The log so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The last `lines` lines of the log, under a heading naming the daemon and the file.
    pub fn log_tail(&self, lines: usize) -> String {
        let log = self.log_text();
        let tail: Vec<&str> = log.lines().rev().take(lines).collect();
        let mut text = format!("--- {} ({}), last lines:\n", self.name, self.log.display());
        for line in tail.iter().rev() {
            text.push_str(line);
            text.push('\n');
        }
        text
    }

    /// Changes the command line the next [`restart`](Self::restart) runs.
    pub(crate) fn replace_command(&mut self, program: &Path, args: &[OsString]) {
        self.program = program.to_path_buf();
        self.args = args.to_vec();
    }

    /// Adopts a child spawned with [`spawn`](Self::spawn) (the emulator, whose pipes its
    /// owner took).
    pub(crate) fn set_child(&mut self, child: Child) {
        self.child = Some(child);
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.terminate(Duration::from_secs(2));
    }
}

/// The child gets SIGKILL when the thread that spawned it ends: a parent that crashes or is
/// killed -9 leaves no daemon driving a robot.
#[cfg(target_os = "linux")]
fn die_with_parent(command: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the child between fork and exec and only makes two
    // async-signal-safe system calls.
    unsafe {
        let parent = libc::getpid();
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(io::Error::last_os_error());
            }
            // The parent may have died before the prctl: then nobody would send the signal.
            if libc::getppid() != parent {
                return Err(io::Error::other("the parent exited while the child started"));
            }
            Ok(())
        });
    }
}

#[cfg(not(target_os = "linux"))]
fn die_with_parent(_command: &mut Command) {}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str, dir: &Path) -> Daemon {
        Daemon::start("sh", Path::new("/bin/sh"), &["-c".into(), script.into()], dir).unwrap()
    }

    #[test]
    fn output_goes_to_the_log_and_restarts_append() {
        let dir = tempfile::tempdir().unwrap();
        let mut d = sh("echo out; echo err >&2", dir.path());
        let deadline = Instant::now() + Duration::from_secs(5);
        while d.exited().is_none() {
            assert!(Instant::now() < deadline);
            std::thread::sleep(Duration::from_millis(5));
        }
        d.restart().unwrap();
        while d.exited().is_none() {
            assert!(Instant::now() < deadline);
            std::thread::sleep(Duration::from_millis(5));
        }
        let log = d.log_text();
        assert_eq!(log.matches("out\n").count(), 2, "{log}");
        assert_eq!(log.matches("err\n").count(), 2, "{log}");
        assert!(d.log_tail(1).contains("sh.log"));
    }

    #[test]
    fn kill_pause_resume_and_terminate() {
        let dir = tempfile::tempdir().unwrap();
        let mut d = sh("trap 'exit 3' TERM; echo trapped; while :; do sleep 0.01; done", dir.path());
        let deadline = Instant::now() + Duration::from_secs(5);
        while !d.log_text().contains("trapped") {
            assert!(Instant::now() < deadline && d.exited().is_none());
            std::thread::sleep(Duration::from_millis(5));
        }
        d.pause();
        // A suspended process still gets SIGTERM: terminate continues it.
        let status = d.terminate(Duration::from_secs(5)).expect("exited on SIGTERM");
        assert_eq!(status.code(), Some(3));
        assert!(!d.is_started());
        d.restart().unwrap();
        let pid = d.pid().unwrap();
        d.kill();
        assert!(d.pid().is_none());
        // SAFETY: signal 0 only checks whether the (reaped) pid exists.
        assert_ne!(unsafe { libc::kill(pid as i32, 0) }, 0, "the killed child is gone");
    }

    #[test]
    fn a_missing_program_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let err = Daemon::start("x", Path::new("/nonexistent/mmae-x"), &[], dir.path()).err().unwrap();
        assert!(err.to_string().contains("/nonexistent/mmae-x"), "{err}");
    }
}
