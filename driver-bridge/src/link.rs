//! The byte transport a daemon opens to its device: a serial port or a TCP connection.
//!
//! The P3-DX is reached over a serial port on the robot and over TCP in MobileSim/AMRISim
//! (port 8101), exactly as ARIA programs do; the LMS200 over a serial port (RS-232 or RS-422).
//! A pseudo-terminal of the emulator is a serial port too. Both transports read with a timeout
//! and report a lost device (unplugged adapter, closed pty, closed socket) as an error, so the
//! daemons handle every transport with the same reconnect loop.

use std::fmt;
use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

/// Where a device is: a serial device path or a TCP `host:port`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// A serial device such as `/dev/ttyUSB0` (or a pseudo-terminal).
    Serial(PathBuf),
    /// A TCP server, `host:port`, such as MobileSim's `127.0.0.1:8101`.
    Tcp(String),
}

impl FromStr for Endpoint {
    type Err = String;

    /// A path when it contains `/` or does not end in `:port`; `host:port` otherwise.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        if text.is_empty() {
            return Err("empty device name: give a serial device path or host:port".into());
        }
        if !text.contains('/')
            && let Some((host, port)) = text.rsplit_once(':')
        {
            if host.is_empty() {
                return Err(format!("{text:?}: the host before ':' is missing"));
            }
            port.parse::<u16>().map_err(|_| format!("{text:?}: {port:?} is not a TCP port number"))?;
            return Ok(Endpoint::Tcp(text.to_owned()));
        }
        Ok(Endpoint::Serial(PathBuf::from(text)))
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Endpoint::Serial(path) => write!(f, "{}", path.display()),
            Endpoint::Tcp(address) => write!(f, "tcp://{address}"),
        }
    }
}

/// An open connection to a device.
pub struct Link {
    endpoint: Endpoint,
    inner: Inner,
}

enum Inner {
    Serial(TTYPort),
    Tcp(TcpStream),
}

impl fmt::Debug for Link {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Link").field("endpoint", &self.endpoint).finish_non_exhaustive()
    }
}

impl Link {
    /// Opens the device: a serial port at `baud`, 8 data bits, no parity, 1 stop bit, no flow
    /// control, exclusive; or a TCP connection (with no Nagle delay; `baud` is ignored).
    /// Reads wait at most `read_timeout`.
    pub fn open(endpoint: &Endpoint, baud: u32, read_timeout: Duration) -> io::Result<Link> {
        let inner = match endpoint {
            Endpoint::Serial(path) => {
                let path_text = path.to_string_lossy();
                let port = serialport::new(path_text.as_ref(), baud)
                    .data_bits(serialport::DataBits::Eight)
                    .parity(serialport::Parity::None)
                    .stop_bits(serialport::StopBits::One)
                    .flow_control(serialport::FlowControl::None)
                    .timeout(read_timeout)
                    .open_native()
                    .map_err(|e| io::Error::other(format!("opening {}: {e}", path.display())))?;
                check_rate(&port, baud)?;
                Inner::Serial(port)
            }
            Endpoint::Tcp(address) => {
                let stream = connect_tcp(address, read_timeout.max(Duration::from_millis(500)))?;
                stream.set_nodelay(true)?;
                stream.set_read_timeout(Some(read_timeout.max(Duration::from_millis(1))))?;
                stream.set_write_timeout(Some(Duration::from_secs(1)))?;
                Inner::Tcp(stream)
            }
        };
        Ok(Link { endpoint: endpoint.clone(), inner })
    }

    /// Reads what arrived: `Ok(0)` when nothing came within the read timeout; an error when the
    /// device is lost (hang-up, I/O error, end of stream).
    pub fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let result = match &mut self.inner {
            Inner::Serial(port) => port.read(buf),
            Inner::Tcp(stream) => stream.read(buf),
        };
        match result {
            // A zero-byte read on a serial device or a socket means the other end hung up.
            Ok(0) if !buf.is_empty() => Err(io::Error::new(io::ErrorKind::UnexpectedEof, "the device hung up")),
            Ok(n) => Ok(n),
            Err(e) if matches!(e.kind(), io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock) => Ok(0),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => Ok(0),
            Err(e) => Err(e),
        }
    }

    /// Writes all of `bytes` and waits until they are handed to the device.
    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match &mut self.inner {
            Inner::Serial(port) => {
                port.write_all(bytes)?;
                port.flush()
            }
            Inner::Tcp(stream) => stream.write_all(bytes),
        }
    }

    /// Changes the serial line rate (after the device was told to switch); a no-op on TCP.
    pub fn set_baud_rate(&mut self, baud: u32) -> io::Result<()> {
        match &mut self.inner {
            Inner::Serial(port) => {
                port.set_baud_rate(baud).map_err(|e| io::Error::other(format!("setting {baud} baud: {e}")))?;
                check_rate(port, baud)
            }
            Inner::Tcp(_) => Ok(()),
        }
    }

    /// The serial line rate, `None` on TCP.
    pub fn baud_rate(&self) -> Option<u32> {
        match &self.inner {
            Inner::Serial(port) => port.baud_rate().ok(),
            Inner::Tcp(_) => None,
        }
    }

    /// Discards bytes received but not read yet (serial only; a socket has no such buffer).
    pub fn clear_input(&mut self) -> io::Result<()> {
        match &mut self.inner {
            Inner::Serial(port) => port.clear(serialport::ClearBuffer::Input).map_err(io::Error::other),
            Inner::Tcp(_) => Ok(()),
        }
    }

    /// The endpoint this link was opened on.
    pub fn endpoint(&self) -> &Endpoint {
        &self.endpoint
    }

    /// A description for logs: the endpoint and, for serial ports, the rate.
    pub fn describe(&self) -> String {
        match self.baud_rate() {
            Some(baud) => format!("{} at {baud} baud", self.endpoint),
            None => self.endpoint.to_string(),
        }
    }
}

/// Checks that the port runs at `baud` (within the 2 % a UART tolerates). A rate outside the
/// standard termios table, such as the LMS200's 500000 over RS-422, is set with termios2's
/// BOTHER on Linux; a port or driver that cannot take it reports another rate, or none, and
/// that is an error here rather than a line that only ever hears garbage.
fn check_rate(port: &TTYPort, baud: u32) -> io::Result<()> {
    let actual = port.baud_rate().map_err(|e| io::Error::other(format!("reading back the line rate: {e}")))?;
    if (f64::from(actual) - f64::from(baud)).abs() > 0.02 * f64::from(baud) {
        return Err(io::Error::new(
            io::ErrorKind::Unsupported,
            format!(
                "the serial port does not run at {baud} baud (it reports {actual}); rates outside the standard \
                 termios table need a port and driver that take arbitrary rates (termios2 BOTHER)"
            ),
        ));
    }
    Ok(())
}

/// Connects to the first address `address` resolves to that accepts within `timeout`.
fn connect_tcp(address: &str, timeout: Duration) -> io::Result<TcpStream> {
    use std::net::ToSocketAddrs;
    let mut last = io::Error::new(io::ErrorKind::NotFound, format!("{address} resolves to no address"));
    for addr in address.to_socket_addrs()? {
        match TcpStream::connect_timeout(&addr, timeout) {
            Ok(stream) => return Ok(stream),
            Err(e) => last = io::Error::new(e.kind(), format!("connecting to {addr}: {e}")),
        }
    }
    Err(last)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;

    #[test]
    fn endpoints_parse() {
        assert_eq!("/dev/ttyUSB0".parse(), Ok(Endpoint::Serial("/dev/ttyUSB0".into())));
        assert_eq!("127.0.0.1:8101".parse(), Ok(Endpoint::Tcp("127.0.0.1:8101".into())));
        assert_eq!("robot.local:8101".parse(), Ok(Endpoint::Tcp("robot.local:8101".into())));
        assert_eq!("./ports/a:b".parse(), Ok(Endpoint::Serial("./ports/a:b".into())));
        assert!("host:notaport".parse::<Endpoint>().unwrap_err().contains("not a TCP port"));
        assert!(":8101".parse::<Endpoint>().is_err());
        assert!("".parse::<Endpoint>().is_err());
    }

    #[test]
    fn tcp_reads_time_out_and_report_the_hang_up() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let address = listener.local_addr().unwrap().to_string();
        let mut link = Link::open(&Endpoint::Tcp(address), 9600, Duration::from_millis(20)).unwrap();
        let (mut server, _) = listener.accept().unwrap();
        let mut buf = [0u8; 16];
        assert_eq!(link.read(&mut buf).unwrap(), 0, "nothing sent yet: a timeout, not an error");
        server.write_all(&[0xFA, 0xFB]).unwrap();
        link.write_all(b"hi").unwrap();
        let mut got = [0u8; 2];
        server.read_exact(&mut got).unwrap();
        assert_eq!(&got, b"hi");
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(link.read(&mut buf).unwrap(), 2);
        drop(server);
        let err = loop {
            match link.read(&mut buf) {
                Ok(_) => continue,
                Err(e) => break e,
            }
        };
        assert_eq!(err.kind(), io::ErrorKind::UnexpectedEof);
        assert_eq!(link.baud_rate(), None);
    }
}
