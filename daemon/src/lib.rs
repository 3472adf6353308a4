//! # mmae-daemon
//!
//! What every mmae daemon (`mmae-laser-driver`, `mmae-controller`, `mmae-motor-bridge`) does
//! around its loop; outside clients of the messages (`mmae-ipc`) do not need it: logging, the
//! configuration file, the stop signal, the exit status, the systemd notifier of the loop
//! ([`Notifier`]: watchdog pings and status lines without allocating, from one socket opened at
//! start), the loops' timers ([`Period`], [`Every`]), and locking memory ([`realtime`]).
#![deny(missing_docs)]

pub mod period;
pub mod realtime;

pub use period::{Every, Period};

use std::ffi::OsStr;
use std::fmt::Write;
use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context;

use mmae_ipc::{Services, ServicesError};

/// Logs to standard error for the journal: the level from `RUST_LOG` (info by default), colours
/// only on a terminal. A second call (a daemon run in-process twice) keeps the first setup.
pub fn init_logging() {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_target(false)
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .try_init();
}

/// The exit status of a daemon's run: an error is logged and told to systemd (`STATUS=`).
pub fn exit_code(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Status(&format!("failed: {e:#}"))]);
            ExitCode::FAILURE
        }
    }
}

/// A flag that SIGTERM and SIGINT raise; the loop checks it, puts its outputs in their safe
/// state and returns.
pub fn stop_on_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    Ok(stop)
}

/// The configuration: parsed from `explicit` if given, else from `default_path` if that file
/// exists, else the defaults. Errors name the file.
pub fn load_config<C: Default>(
    explicit: Option<&Path>,
    default_path: &str,
    parse: impl FnOnce(&str) -> anyhow::Result<C>,
) -> anyhow::Result<C> {
    let path: Option<PathBuf> = match explicit {
        Some(p) => Some(p.to_path_buf()),
        None => Path::new(default_path).exists().then(|| PathBuf::from(default_path)),
    };
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
            parse(&text).with_context(|| format!("in {}", p.display()))
        }
        None => Ok(C::default()),
    }
}

/// The service names under `prefix` (empty: the robot's own names).
pub fn services(prefix: &str) -> Result<Services, ServicesError> {
    if prefix.is_empty() { Ok(Services::production()) } else { Services::new(prefix) }
}

/// The systemd notify protocol (`sd_notify(3)`) without allocation on the send path, for loops
/// that must not allocate: `NOTIFY_SOCKET` is read once, one unbound datagram socket is opened
/// once, `WATCHDOG=1` leaves from a static byte string at most every
/// [`WATCHDOG_EVERY_NS`](Notifier::WATCHDOG_EVERY_NS), and `STATUS=` lines are written into a
/// fixed buffer inside the notifier, at most every [`STATUS_EVERY_NS`](Notifier::STATUS_EVERY_NS)
/// through [`status`](Notifier::status).
///
/// Every time is the caller's clock (nanoseconds of a monotonic clock), so tests drive the rate
/// limits with a simulated one. Without `NOTIFY_SOCKET` (not started by systemd) every call is a
/// no-op that returns `false`. Sends never block: a full socket queue loses the message (counted
/// in [`failures`](Notifier::failures)), and the next ping goes out a watchdog interval later.
///
/// ```
/// use mmae_daemon::Notifier;
/// let mut notifier = Notifier::from_env();
/// notifier.ready("running");
/// let now_ns = mmae_ipc::monotonic_now_ns();
/// notifier.watchdog(now_ns); // every pass of the loop; sent at most every 250 ms
/// notifier.status_with(now_ns, |w| write!(w, "{} scans", 42)); // formatted only when due
/// notifier.stopping("stopped");
/// ```
pub struct Notifier {
    target: Option<Target>,
    watchdog_every: Every,
    status_every: Every,
    message: FixedText<{ Notifier::MESSAGE_CAPACITY }>,
    sent: u64,
    failures: u64,
}

struct Target {
    socket: UnixDatagram,
    address: SocketAddr,
}

impl std::fmt::Debug for Notifier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Notifier")
            .field("enabled", &self.is_enabled())
            .field("sent", &self.sent)
            .field("failures", &self.failures)
            .finish()
    }
}

impl Notifier {
    /// Least time between two `WATCHDOG=1` pings, nanoseconds (250 ms, a quarter of the
    /// shortest `WatchdogSec=` of the units, 1 s).
    pub const WATCHDOG_EVERY_NS: u64 = 250_000_000;
    /// Least time between two `STATUS=` lines sent by [`status`](Self::status), nanoseconds.
    pub const STATUS_EVERY_NS: u64 = 1_000_000_000;
    /// Largest message, bytes: a longer `STATUS=` text is cut at a character boundary.
    pub const MESSAGE_CAPACITY: usize = 512;

    const WATCHDOG: &'static [u8] = b"WATCHDOG=1";

    /// A notifier that sends nothing.
    pub fn disabled() -> Self {
        Self {
            target: None,
            watchdog_every: Every::new(Self::WATCHDOG_EVERY_NS),
            status_every: Every::new(Self::STATUS_EVERY_NS),
            message: FixedText::new(),
            sent: 0,
            failures: 0,
        }
    }

    /// The notifier of this process: `NOTIFY_SOCKET` read once, now. Absent, it is
    /// [`disabled`](Self::disabled); unusable (neither an absolute path nor `@` and an abstract
    /// name), a warning is logged and it is disabled.
    pub fn from_env() -> Self {
        match std::env::var_os("NOTIFY_SOCKET") {
            None => Self::disabled(),
            Some(value) => Self::to_socket(&value).unwrap_or_else(|e| {
                tracing::warn!("NOTIFY_SOCKET={}: {e}; not notifying systemd", value.to_string_lossy());
                Self::disabled()
            }),
        }
    }

    /// A notifier sending to `socket`, a value of `NOTIFY_SOCKET`: an absolute path, or `@` and
    /// the name of a socket in the abstract namespace.
    pub fn to_socket(socket: &OsStr) -> std::io::Result<Self> {
        use std::os::unix::ffi::OsStrExt;
        let bytes = socket.as_bytes();
        let address = match bytes.first() {
            Some(b'/') => SocketAddr::from_pathname(socket)?,
            Some(b'@') => {
                use std::os::linux::net::SocketAddrExt;
                SocketAddr::from_abstract_name(&bytes[1..])?
            }
            _ => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    "expected an absolute path or @ and an abstract socket name",
                ));
            }
        };
        let socket = UnixDatagram::unbound()?;
        socket.set_nonblocking(true)?;
        Ok(Self { target: Some(Target { socket, address }), ..Self::disabled() })
    }

    /// Whether messages go anywhere.
    pub fn is_enabled(&self) -> bool {
        self.target.is_some()
    }

    /// Messages sent.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// Messages that could not be sent (queue full, no listener).
    pub fn failures(&self) -> u64 {
        self.failures
    }

    /// `WATCHDOG=1`, if [`WATCHDOG_EVERY_NS`](Self::WATCHDOG_EVERY_NS) has passed since the
    /// last ping (or there was none, or the clock went back); call it on every pass of the loop.
    /// Whether a ping was sent.
    pub fn watchdog(&mut self, now_ns: u64) -> bool {
        if self.target.is_none() || !self.watchdog_every.take(now_ns) {
            return false;
        }
        self.send(Self::WATCHDOG)
    }

    /// `STATUS=text`, if [`STATUS_EVERY_NS`](Self::STATUS_EVERY_NS) has passed since the last
    /// one sent this way. Whether it was sent.
    pub fn status(&mut self, now_ns: u64, text: &str) -> bool {
        self.status_with(now_ns, |w| w.write_str(text))
    }

    /// `STATUS=` and what `write` writes, formatted straight into the notifier's fixed buffer,
    /// and only when a status is due (as for [`status`](Self::status)). Whether it was sent.
    pub fn status_with(&mut self, now_ns: u64, write: impl FnOnce(&mut dyn Write) -> std::fmt::Result) -> bool {
        if self.target.is_none() || !self.status_every.take(now_ns) {
            return false;
        }
        self.compose(&[], write)
    }

    /// `STATUS=text` now, whatever the time since the last (a change of state).
    pub fn status_now(&mut self, text: &str) -> bool {
        self.compose(&[], |w| w.write_str(text))
    }

    /// `READY=1` with `STATUS=text`: start-up is done.
    pub fn ready(&mut self, text: &str) -> bool {
        self.compose(b"READY=1\n", |w| w.write_str(text))
    }

    /// `STOPPING=1` with `STATUS=text`: shutting down.
    pub fn stopping(&mut self, text: &str) -> bool {
        self.compose(b"STOPPING=1\n", |w| w.write_str(text))
    }

    /// Writes `head`, `STATUS=` and the text into the buffer (newlines, which would end the
    /// assignment, become spaces) and sends it.
    fn compose(&mut self, head: &[u8], write: impl FnOnce(&mut dyn Write) -> std::fmt::Result) -> bool {
        if self.target.is_none() {
            return false;
        }
        self.message.clear();
        self.message.push_bytes(head);
        self.message.push_bytes(b"STATUS=");
        let start = self.message.len();
        // A formatting error only ends the text early; what was written is sent.
        let _ = write(&mut self.message);
        self.message.replace_from(start, b'\n', b' ');
        let Some(target) = &self.target else { return false };
        let ok = target.socket.send_to_addr(self.message.as_bytes(), &target.address).is_ok();
        self.count(ok)
    }

    fn send(&mut self, message: &[u8]) -> bool {
        let Some(target) = &self.target else { return false };
        let ok = target.socket.send_to_addr(message, &target.address).is_ok();
        self.count(ok)
    }

    fn count(&mut self, ok: bool) -> bool {
        if ok {
            self.sent += 1;
        } else {
            self.failures += 1;
        }
        ok
    }
}

/// Text of at most `N` bytes in a fixed buffer, written with `write!` and never allocating:
/// what does not fit is cut at a character boundary (and [`truncated`](Self::truncated) set).
#[derive(Clone)]
pub struct FixedText<const N: usize> {
    buf: [u8; N],
    len: usize,
    truncated: bool,
}

impl<const N: usize> FixedText<N> {
    /// Empty text.
    pub const fn new() -> Self {
        Self { buf: [0; N], len: 0, truncated: false }
    }

    /// Empties it.
    pub fn clear(&mut self) {
        self.len = 0;
        self.truncated = false;
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        // Only whole characters are ever copied in (push_bytes takes ASCII from this module).
        std::str::from_utf8(&self.buf[..self.len]).unwrap_or_default()
    }

    /// The text as bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }

    /// Length in bytes.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether something written did not fit.
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// Appends ASCII bytes, as many as fit.
    fn push_bytes(&mut self, bytes: &[u8]) {
        debug_assert!(bytes.is_ascii());
        let n = bytes.len().min(N - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&bytes[..n]);
        self.len += n;
        self.truncated |= n < bytes.len();
    }

    /// Replaces every `from` byte (ASCII) at or after `start` by `to` (ASCII).
    fn replace_from(&mut self, start: usize, from: u8, to: u8) {
        for b in &mut self.buf[start.min(self.len)..self.len] {
            if *b == from {
                *b = to;
            }
        }
    }
}

impl<const N: usize> Default for FixedText<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> std::fmt::Debug for FixedText<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Debug::fmt(self.as_str(), f)
    }
}

impl<const N: usize> std::fmt::Display for FixedText<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl<const N: usize> Write for FixedText<N> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let room = N - self.len;
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        if n < s.len() {
            self.truncated = true;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// A socket bound where systemd's would be, and a notifier sending to it.
    fn listener(dir: &tempfile::TempDir) -> (UnixDatagram, Notifier) {
        let path = dir.path().join("notify");
        let socket = UnixDatagram::bind(&path).unwrap();
        socket.set_nonblocking(true).unwrap();
        (socket, Notifier::to_socket(path.as_os_str()).unwrap())
    }

    /// Every message waiting on `socket`.
    fn received(socket: &UnixDatagram) -> Vec<String> {
        let mut out = Vec::new();
        let mut buf = [0u8; 2048];
        while let Ok(n) = socket.recv(&mut buf) {
            out.push(String::from_utf8(buf[..n].to_vec()).unwrap());
        }
        out
    }

    #[test]
    fn watchdog_pings_are_the_fixed_message_at_most_every_250_ms() {
        let dir = tempfile::tempdir().unwrap();
        let (socket, mut n) = listener(&dir);
        let t0 = 5_000 * MS;
        assert!(n.watchdog(t0));
        assert_eq!(received(&socket), ["WATCHDOG=1"]);
        // Every 10 ms for a second: a ping at 250, 500, 750 and 1000 ms, nothing in between.
        let mut pinged = Vec::new();
        for k in 1..=100 {
            if n.watchdog(t0 + k * 10 * MS) {
                pinged.push(k * 10);
            }
        }
        assert_eq!(pinged, [250, 500, 750, 1000]);
        assert_eq!(received(&socket), ["WATCHDOG=1"; 4]);
        assert!(!n.watchdog(t0 + 1_249 * MS));
        assert!(n.watchdog(t0 + 1_250 * MS));
        // A clock that went back (a test's clock set anew) pings at once rather than never.
        assert!(n.watchdog(t0));
        assert_eq!(received(&socket).len(), 2);
        assert_eq!((n.sent(), n.failures()), (7, 0));
    }

    #[test]
    fn status_lines_come_at_most_once_a_second_from_the_fixed_buffer() {
        let dir = tempfile::tempdir().unwrap();
        let (socket, mut n) = listener(&dir);
        let t0 = 7_000 * MS;
        assert!(n.status(t0, "running"));
        assert!(!n.status(t0 + 999 * MS, "too soon"));
        assert!(n.status_with(t0 + 1_000 * MS, |w| write!(w, "{} scans\n{} steps", 10, 9)));
        let mut formatted = false;
        assert!(!n.status_with(t0 + 1_500 * MS, |w| {
            formatted = true;
            w.write_str("x")
        }));
        assert!(!formatted, "a status that is not due is not even formatted");
        // Changes of state go out at once, and the watchdog keeps its own rate.
        assert!(n.status_now("stopped"));
        assert!(n.watchdog(t0 + 1_500 * MS));
        assert_eq!(received(&socket), ["STATUS=running", "STATUS=10 scans 9 steps", "STATUS=stopped", "WATCHDOG=1"]);

        // A text too long for the buffer is cut at a character boundary.
        let long = "é".repeat(Notifier::MESSAGE_CAPACITY);
        assert!(n.status(t0 + 3_000 * MS, &long));
        let got = received(&socket).pop().unwrap();
        assert!(
            got.len() <= Notifier::MESSAGE_CAPACITY && got.len() >= Notifier::MESSAGE_CAPACITY - 1,
            "{}",
            got.len()
        );
        assert!(got.starts_with("STATUS=é") && got.ends_with('é'));
    }

    #[test]
    fn ready_and_stopping_carry_a_status() {
        let dir = tempfile::tempdir().unwrap();
        let (socket, mut n) = listener(&dir);
        assert!(n.ready("running, waiting for scans"));
        assert!(n.stopping("stopped: published a stop"));
        assert_eq!(
            received(&socket),
            ["READY=1\nSTATUS=running, waiting for scans", "STOPPING=1\nSTATUS=stopped: published a stop"]
        );
    }

    #[test]
    fn an_abstract_socket_is_reached_through_its_at_name() {
        use std::os::linux::net::SocketAddrExt;
        let name = format!("mmae-notify-test-{}", std::process::id());
        let socket = UnixDatagram::bind_addr(&SocketAddr::from_abstract_name(name.as_bytes()).unwrap()).unwrap();
        socket.set_nonblocking(true).unwrap();
        let mut n = Notifier::to_socket(OsStr::new(&format!("@{name}"))).unwrap();
        assert!(n.watchdog(0));
        assert_eq!(received(&socket), ["WATCHDOG=1"]);
    }

    #[test]
    fn without_a_socket_nothing_is_sent_and_a_lost_listener_is_only_counted() {
        let mut n = Notifier::disabled();
        assert!(!n.is_enabled());
        assert!(!n.watchdog(0) && !n.status(0, "x") && !n.ready("x") && !n.stopping("x"));
        assert_eq!((n.sent(), n.failures()), (0, 0));
        for bad in ["", "relative/notify", "vsock:2:1234"] {
            assert!(Notifier::to_socket(OsStr::new(bad)).is_err(), "{bad:?}");
        }
        // The listener went away: the ping fails, is counted, and the rate limit still holds.
        let dir = tempfile::tempdir().unwrap();
        let (socket, mut n) = listener(&dir);
        drop(socket);
        assert!(!n.watchdog(0));
        assert!(!n.watchdog(100 * MS));
        assert!(!n.watchdog(250 * MS));
        assert_eq!((n.sent(), n.failures()), (0, 2));
    }

    #[test]
    fn fixed_text_cuts_at_a_character_boundary() {
        let mut t = FixedText::<5>::new();
        let tail = "çd";
        write!(t, "ab{tail}").unwrap();
        assert_eq!((t.as_str(), t.truncated()), ("abçd", false));
        write!(t, "é").unwrap();
        assert_eq!((t.as_str(), t.len(), t.truncated()), ("abçd", 5, true));
        t.clear();
        assert!(t.is_empty() && !t.truncated());
    }

    #[derive(Debug, Default, PartialEq)]
    struct Config(String);

    #[test]
    fn config_comes_from_the_file_given_the_default_file_or_the_defaults() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("x.toml");
        std::fs::write(&file, "a").unwrap();
        let parse = |t: &str| Ok(Config(t.to_owned()));
        assert_eq!(load_config(Some(&file), "/nonexistent", parse).unwrap(), Config("a".into()));
        assert_eq!(load_config(None, file.to_str().unwrap(), parse).unwrap(), Config("a".into()));
        assert_eq!(load_config(None, "/nonexistent/x.toml", parse).unwrap(), Config::default());
        let missing = dir.path().join("missing.toml");
        let err = load_config(Some(&missing), "/nonexistent", parse).unwrap_err();
        assert!(format!("{err:#}").contains("missing.toml"), "{err:#}");
        let err = load_config::<Config>(Some(&file), "", |_| anyhow::bail!("bad key")).unwrap_err();
        assert!(format!("{err:#}").contains("x.toml: bad key"), "{err:#}");
    }
}
