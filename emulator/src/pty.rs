//! The emulator's side of a pseudo-terminal: the device end of an emulated serial cable.
//!
//! A client (the laser driver, the motor bridge, an ARIA program) opens the pty's slave as it
//! would open `/dev/ttyUSB0`. The emulator reads and writes the master without blocking: bytes
//! it writes while nobody listens are lost once the kernel buffer is full, as on a real line.
//! The emulator holds a slave descriptor itself, so the line stays in raw mode and the master
//! reads nothing (instead of failing) between clients.
//!
//! Unplugging is [`hang_up`](PtyPort::hang_up): the pty is closed, so the client's reads fail
//! as on a pulled USB adapter, and the symlink disappears as `/dev/ttyUSB0` does;
//! [`plug_in`](PtyPort::plug_in) makes a new pty at the same symlink.

use std::fs::File;
use std::io::{self, Read, Write};
use std::os::fd::{AsRawFd, FromRawFd};
use std::path::{Path, PathBuf};

use nix::fcntl::{FcntlArg, FdFlag, OFlag, fcntl};
use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};

/// One pseudo-terminal with an optional stable symlink to its slave.
#[derive(Debug)]
pub struct PtyPort {
    symlink: Option<PathBuf>,
    open: Option<OpenPty>,
}

#[derive(Debug)]
struct OpenPty {
    master: File,
    /// Held so the line keeps its settings and the master does not fail between clients.
    _slave: File,
    slave_path: PathBuf,
}

impl PtyPort {
    /// Opens a pty; with `symlink`, that path is made a symlink to the slave (an existing
    /// symlink there is replaced; any other file is an error, never overwritten).
    pub fn open(symlink: Option<&Path>) -> io::Result<PtyPort> {
        let mut port = PtyPort { symlink: symlink.map(Path::to_path_buf), open: None };
        port.plug_in()?;
        Ok(port)
    }

    /// The path a client opens: the symlink if one was asked for, else the slave device.
    pub fn path(&self) -> Option<&Path> {
        match (&self.symlink, &self.open) {
            (Some(link), Some(_)) => Some(link),
            (None, Some(open)) => Some(&open.slave_path),
            (_, None) => None,
        }
    }

    /// The slave device (`/dev/pts/N`) while plugged in.
    pub fn slave_path(&self) -> Option<&Path> {
        self.open.as_ref().map(|o| o.slave_path.as_path())
    }

    /// Whether the pty exists (not hung up).
    pub fn is_plugged_in(&self) -> bool {
        self.open.is_some()
    }

    /// Reads what the client wrote, without waiting: `Ok(0)` when nothing is there or the port
    /// is hung up.
    pub fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let Some(open) = &mut self.open else { return Ok(0) };
        match open.master.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock || e.kind() == io::ErrorKind::Interrupted => Ok(0),
            // EIO: no slave open; cannot happen while we hold one, but is not an error of ours.
            Err(e) if e.raw_os_error() == Some(libc::EIO) => Ok(0),
            Err(e) => Err(e),
        }
    }

    /// Writes bytes towards the client without waiting; returns how many the line took (the
    /// rest is lost, as on a serial line nobody reads). Nothing is written while hung up.
    pub fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        let Some(open) = &mut self.open else { return Ok(0) };
        let mut written = 0;
        while written < bytes.len() {
            match open.master.write(&bytes[written..]) {
                Ok(0) => break,
                Ok(n) => written += n,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) if e.raw_os_error() == Some(libc::EIO) => break,
                Err(e) => return Err(e),
            }
        }
        Ok(written)
    }

    /// The rate the client set on its end of the line (its termios output speed), `None` when
    /// hung up. A pty carries bytes at any rate; an emulated device compares this with its own
    /// rate to behave like a device at another rate (it hears garbage, the client too).
    pub fn host_baud(&self) -> Option<u32> {
        let open = self.open.as_ref()?;
        // SAFETY: termios2 is plain data; TCGETS2 fills it. On a pty master Linux answers with
        // the slave's settings, which are the client's.
        let mut t2: libc::termios2 = unsafe { std::mem::zeroed() };
        let rc = unsafe { libc::ioctl(open.master.as_raw_fd(), libc::TCGETS2, &mut t2) };
        (rc == 0).then_some(t2.c_ospeed)
    }

    /// Unplugs the line: closes the pty (the client's reads and writes fail) and removes the
    /// symlink.
    pub fn hang_up(&mut self) {
        self.open = None;
        if let Some(link) = &self.symlink {
            let _ = remove_symlink(link);
        }
    }

    /// Plugs a new pty in (after [`hang_up`](Self::hang_up)); the symlink points at it. A no-op
    /// when plugged in.
    pub fn plug_in(&mut self) -> io::Result<()> {
        if self.open.is_some() {
            return Ok(());
        }
        let open = open_pty()?;
        if let Some(link) = &self.symlink {
            remove_symlink(link)?;
            std::os::unix::fs::symlink(&open.slave_path, link).map_err(|e| {
                io::Error::new(
                    e.kind(),
                    format!("making {} a symlink to {}: {e}", link.display(), open.slave_path.display()),
                )
            })?;
        }
        self.open = Some(open);
        Ok(())
    }
}

impl Drop for PtyPort {
    fn drop(&mut self) {
        self.hang_up();
    }
}

fn open_pty() -> io::Result<OpenPty> {
    let pty = nix::pty::openpty(None, None).map_err(io::Error::from)?;
    // SAFETY: openpty returned two new descriptors that nothing else owns.
    let (master, slave) = unsafe { (File::from_raw_fd(pty.master), File::from_raw_fd(pty.slave)) };
    // Close-on-exec: a child started later (a daemon under test) must not inherit the master, or
    // a hang-up would not reach it.
    for fd in [master.as_raw_fd(), slave.as_raw_fd()] {
        fcntl(fd, FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC)).map_err(io::Error::from)?;
    }
    let slave_path = nix::unistd::ttyname(slave.as_raw_fd()).map_err(io::Error::from)?;
    // Raw: no echo, no line editing, no CR/NL translation; binary telegrams pass untouched.
    let mut termios = tcgetattr(slave.as_raw_fd()).map_err(io::Error::from)?;
    cfmakeraw(&mut termios);
    tcsetattr(slave.as_raw_fd(), SetArg::TCSANOW, &termios).map_err(io::Error::from)?;
    let flags = OFlag::from_bits_truncate(fcntl(master.as_raw_fd(), FcntlArg::F_GETFL).map_err(io::Error::from)?);
    fcntl(master.as_raw_fd(), FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK)).map_err(io::Error::from)?;
    Ok(OpenPty { master, _slave: slave, slave_path })
}

/// Removes `path` if it is a symlink; refuses any other kind of file.
fn remove_symlink(path: &Path) -> io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_symlink() => std::fs::remove_file(path),
        Ok(_) => Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            format!("{} exists and is not a symlink; not replacing it", path.display()),
        )),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmae_driver_bridge::link::{Endpoint, Link};
    use std::time::{Duration, Instant};

    fn read_until(link: &mut Link, n: usize) -> io::Result<Vec<u8>> {
        let mut got = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut buf = [0u8; 64];
        while got.len() < n && Instant::now() < deadline {
            let k = link.read(&mut buf)?;
            got.extend_from_slice(&buf[..k]);
        }
        Ok(got)
    }

    #[test]
    fn a_serial_client_talks_through_the_symlink_and_sees_the_hang_up() {
        let dir = tempfile::tempdir().unwrap();
        let link_path = dir.path().join("lms");
        let mut port = PtyPort::open(Some(&link_path)).unwrap();
        assert_eq!(port.path(), Some(link_path.as_path()));
        let endpoint = Endpoint::Serial(link_path.clone());
        let mut client = Link::open(&endpoint, 38400, Duration::from_millis(10)).unwrap();
        assert_eq!(port.host_baud(), Some(38400));
        client.set_baud_rate(500_000).unwrap();
        assert_eq!(port.host_baud(), Some(500_000));

        // Binary bytes, including CR, LF and the control characters a cooked line would eat.
        let bytes = [0x02, 0x00, 0x0d, 0x0a, 0x03, 0x11, 0x13, 0x7f, 0xff];
        client.write_all(&bytes).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        let mut buf = [0u8; 32];
        assert_eq!(port.read(&mut buf).unwrap(), bytes.len());
        assert_eq!(&buf[..bytes.len()], &bytes);
        assert_eq!(port.write(&bytes).unwrap(), bytes.len());
        assert_eq!(read_until(&mut client, bytes.len()).unwrap(), bytes);

        port.hang_up();
        assert!(!link_path.exists(), "the symlink goes with the device");
        let lost = (0..100).find_map(|_| client.read(&mut buf).err());
        assert!(lost.is_some(), "the client's reads fail after the hang-up");

        port.plug_in().unwrap();
        let mut client = Link::open(&endpoint, 9600, Duration::from_millis(10)).unwrap();
        client.write_all(b"again").unwrap();
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(port.read(&mut buf).unwrap(), 5);
    }

    #[test]
    fn refuses_to_replace_a_regular_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("not-a-link");
        std::fs::write(&path, "keep me").unwrap();
        let err = PtyPort::open(Some(&path)).unwrap_err();
        assert!(err.to_string().contains("not a symlink"), "{err}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "keep me");
    }

    #[test]
    fn writes_nobody_reads_are_dropped_not_blocking() {
        let mut port = PtyPort::open(None).unwrap();
        let chunk = [0x55u8; 4096];
        let mut total = 0;
        for _ in 0..64 {
            total += port.write(&chunk).unwrap();
        }
        assert!(total < 64 * 4096, "the kernel buffer filled and the rest was dropped");
    }
}
