//! What the driver needs from its transport, so the same state machine runs on a serial port
//! and, in tests, on an in-memory line with a simulated clock.

use std::io;
use std::time::Duration;

use crate::link::{Endpoint, Link};

/// An open line to the scanner.
pub trait Port {
    /// Reads what arrived: `Ok(0)` when nothing came within the read timeout; an error when the
    /// device is lost.
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize>;
    /// Writes all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Changes the host's line rate.
    fn set_baud_rate(&mut self, baud: u32) -> io::Result<()>;
    /// A description for logs.
    fn describe(&self) -> String;
}

/// Opens lines to the scanner and waits between attempts.
pub trait Connector {
    /// The line type.
    type Port: Port;
    /// Opens the line at `baud`.
    fn open(&mut self, baud: u32) -> io::Result<Self::Port>;
    /// Waits; the production connector sleeps, a test's moves its simulated clock.
    fn sleep(&mut self, duration: Duration);
}

impl Port for Link {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        Link::read(self, buf)
    }

    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        Link::write_all(self, bytes)
    }

    fn set_baud_rate(&mut self, baud: u32) -> io::Result<()> {
        Link::set_baud_rate(self, baud)
    }

    fn describe(&self) -> String {
        Link::describe(self)
    }
}

/// The production connector: a [`Link`] to a serial device (or TCP, for a scanner behind a
/// serial server), read with a short timeout so the driver stays responsive.
#[derive(Debug, Clone)]
pub struct LinkConnector {
    /// The device.
    pub endpoint: Endpoint,
    /// How long one read waits for bytes.
    pub read_timeout: Duration,
}

impl Connector for LinkConnector {
    type Port = Link;

    fn open(&mut self, baud: u32) -> io::Result<Link> {
        Link::open(&self.endpoint, baud, self.read_timeout)
    }

    fn sleep(&mut self, duration: Duration) {
        std::thread::sleep(duration);
    }
}
