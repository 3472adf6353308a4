//! # mmae-dataset
//!
//! Demonstration data sets: laser scans and the velocity commands given at the same instant,
//! recorded at 10 Hz, in a streaming file format with the extension `.mmds`.
//!
//! A file can be appended to one frame at a time by a recorder and read back one frame at a time.
//! Every record carries its own length and CRC, so a file cut short by a crash or damaged on
//! disk still yields every frame before the damage ([`Dataset::read_recovering`]).
//!
//! # File layout
//!
//! All integers are little-endian.
//!
//! | Offset      | Size | Content                                                      |
//! |-------------|------|--------------------------------------------------------------|
//! | 0           | 8    | magic `4D 4D 41 45 44 53 0D 0A` (`"MMAEDS\r\n"`)             |
//! | 8           | 4    | header payload length `L` (u32)                              |
//! | 12          | `L`  | header payload (postcard, see below)                         |
//! | 12 + `L`    | 4    | CRC-32 of the header payload (u32)                           |
//! | 16 + `L`    | ...  | frame records until end of file                              |
//!
//! Each frame record has the same framing: a u32 payload length, the postcard payload, and the
//! u32 CRC-32 of the payload. The CRC is the IEEE/zlib CRC-32 (Python's `zlib.crc32`). The `\r\n`
//! in the magic detects files mangled by a text-mode transfer. Payloads longer than
//! [`MAX_HEADER_LEN`] (header) or [`MAX_FRAME_LEN`] (frame) are refused as damage. There is no
//! trailer: a file that ends exactly between two records reads as a shorter, valid file.
//!
//! Postcard encodes `u16`/`u64`/lengths as unsigned LEB128 varints (7 bits a byte, low group
//! first, high bit set on every byte but the last), `f32`/`f64` as their IEEE bits (4/8 bytes),
//! strings as a varint byte length followed by UTF-8, and `Option` as a `00` byte (none) or a `01`
//! byte followed by the value. Fields follow in declaration order.
//!
//! Header payload ([`Header`]); the version comes first so that a reader can refuse a newer format
//! before trying to decode the rest:
//!
//! | Field                        | Encoding                     |
//! |------------------------------|------------------------------|
//! | `version`                    | varint (currently `01`)      |
//! | `world`                      | string                       |
//! | `sensor.beams`               | varint (181 is `B5 01`)      |
//! | `sensor.angle_min_rad`       | f32                          |
//! | `sensor.angle_increment_rad` | f32                          |
//! | `sensor.range_max_m`         | f32                          |
//! | `sensor.noise_sigma_m`       | f32                          |
//! | `period_s`                   | f32                          |
//! | `source`                     | string                       |
//! | `seed`                       | `00`, or `01` + varint       |
//! | `created_by`                 | string                       |
//!
//! Frame payload ([`Frame`]), 742 bytes for 181 beams:
//!
//! | Payload offset | Size  | Field                                     |
//! |----------------|-------|-------------------------------------------|
//! | 0              | 8     | `stamp_s` (f64)                           |
//! | 8              | 2     | number of beams, varint (`B5 01`)         |
//! | 10             | 724   | `ranges_m`, 181 × f32, beam 0 first       |
//! | 734            | 4     | `linear_mps` (f32)                        |
//! | 738            | 4     | `angular_rps` (f32)                       |
//!
//! Reading the frames from Python, for example:
//!
//! ```text
//! import struct, zlib
//! with open("run.mmds", "rb") as f:
//!     assert f.read(8) == b"MMAEDS\r\n"
//!     records = []
//!     while (head := f.read(4)):
//!         (n,) = struct.unpack("<I", head)
//!         payload = f.read(n)
//!         (crc,) = struct.unpack("<I", f.read(4))
//!         assert zlib.crc32(payload) == crc
//!         records.append(payload)
//! for p in records[1:]:                        # records[0] is the header
//!     (stamp,) = struct.unpack_from("<d", p, 0)
//!     ranges = struct.unpack_from("<181f", p, 10)
//!     linear, angular = struct.unpack_from("<2f", p, 734)
//! ```
//!
//! Beam `i` points at `angle_min_rad + i * angle_increment_rad` in the robot frame
//! (counter-clockwise positive, 0 straight ahead).
//!
//! This crate depends only on serde, postcard, CRC-32 and thiserror, so the laser driver's
//! replay reads data sets without linking the simulator; `mmae_sim::dataset` re-exports it.
#![deny(missing_docs)]

use serde::{Deserialize, Serialize};
use std::fmt;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// Beams in every frame: the LMS200's 181 over 180 degrees, the simulator's laser too.
pub const BEAMS: usize = 181;

/// The 8 bytes every `.mmds` file starts with.
pub const MAGIC: [u8; 8] = *b"MMAEDS\r\n";

/// The format version this build reads and writes.
pub const FORMAT_VERSION: u16 = 1;

/// The file name extension of data sets, without the dot.
pub const EXTENSION: &str = "mmds";

/// Largest header payload accepted, in bytes.
pub const MAX_HEADER_LEN: u32 = 1 << 20;

/// Largest frame payload accepted, in bytes (a 181-beam frame takes 742).
pub const MAX_FRAME_LEN: u32 = 1 << 16;

/// The recording period used by [`Header::new`]: 10 Hz.
pub const DEFAULT_PERIOD_S: f32 = 0.1;

const _: () = assert!(BEAMS <= u16::MAX as usize);
const BEAMS_U16: u16 = BEAMS as u16;

/// The laser that produced the scans.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorInfo {
    /// Number of beams in a scan.
    pub beams: u16,
    /// Direction of beam 0 in the robot frame (radians, counter-clockwise from straight ahead).
    pub angle_min_rad: f32,
    /// Angle between consecutive beams (radians).
    pub angle_increment_rad: f32,
    /// Maximum range; a beam that hits nothing reads this.
    pub range_max_m: f32,
    /// Standard deviation of the Gaussian range noise (0 for an exact laser).
    pub noise_sigma_m: f32,
}

impl SensorInfo {
    /// The SICK LMS200 in 180 degree / 1 degree mode: 181 beams from -90 degrees (right) to +90
    /// degrees (left), 10 m maximum range.
    pub fn lms200(noise_sigma_m: f32) -> Self {
        Self {
            beams: BEAMS_U16,
            angle_min_rad: -std::f32::consts::FRAC_PI_2,
            angle_increment_rad: 1.0f32.to_radians(),
            range_max_m: 10.0,
            noise_sigma_m,
        }
    }
}

/// What a data set is: where and how it was recorded.
// The field order is the wire order; `version` must stay first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Format version, [`FORMAT_VERSION`].
    pub version: u16,
    /// The world it was recorded in (a built-in name or a map path).
    pub world: String,
    /// The laser.
    pub sensor: SensorInfo,
    /// Time between frames in seconds (0.1 at 10 Hz).
    pub period_s: f32,
    /// Free text saying where the data came from, e.g. `"sim demonstrator=short seed=7"` or
    /// `"robot"`.
    pub source: String,
    /// The random seed of a simulated recording.
    pub seed: Option<u64>,
    /// Name and version of the tool that wrote the file.
    pub created_by: String,
}

impl Header {
    /// A header of the current version, recorded at [`DEFAULT_PERIOD_S`] and created by this
    /// crate; change the public fields for anything else.
    pub fn new(world: impl Into<String>, sensor: SensorInfo, source: impl Into<String>, seed: Option<u64>) -> Self {
        Self {
            version: FORMAT_VERSION,
            world: world.into(),
            sensor,
            period_s: DEFAULT_PERIOD_S,
            source: source.into(),
            seed,
            created_by: concat!("mmae-sim ", env!("CARGO_PKG_VERSION")).to_string(),
        }
    }

    /// Checks that this build can write and read the header: current version, [`BEAMS`] beams,
    /// and sane numbers.
    pub fn validate(&self) -> Result<(), InvalidHeader> {
        if self.version != FORMAT_VERSION {
            return Err(InvalidHeader::UnsupportedVersion { version: self.version });
        }
        if self.sensor.beams != BEAMS_U16 {
            return Err(InvalidHeader::UnsupportedBeamCount { beams: self.sensor.beams });
        }
        let s = &self.sensor;
        let checks: [(&'static str, f32, bool, &'static str); 5] = [
            ("period_s", self.period_s, self.period_s > 0.0, "finite and positive"),
            ("sensor.angle_min_rad", s.angle_min_rad, true, "finite"),
            ("sensor.angle_increment_rad", s.angle_increment_rad, s.angle_increment_rad != 0.0, "finite and non-zero"),
            ("sensor.range_max_m", s.range_max_m, s.range_max_m > 0.0, "finite and positive"),
            ("sensor.noise_sigma_m", s.noise_sigma_m, s.noise_sigma_m >= 0.0, "finite and non-negative"),
        ];
        for (field, value, ok, requirement) in checks {
            if !value.is_finite() || !ok {
                return Err(InvalidHeader::BadValue { field, value: f64::from(value), requirement });
            }
        }
        Ok(())
    }
}

/// Why a [`Header`] cannot be written or read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InvalidHeader {
    /// The format version is not [`FORMAT_VERSION`].
    #[error("format version {version} is not supported (this build handles version {})", FORMAT_VERSION)]
    UnsupportedVersion {
        /// The version found.
        version: u16,
    },
    /// The sensor does not have [`BEAMS`] beams.
    #[error("the sensor has {beams} beams, but frames hold exactly {}", BEAMS)]
    UnsupportedBeamCount {
        /// The beam count found.
        beams: u16,
    },
    /// A number is out of its range.
    #[error("header field {field} = {value} is invalid: it must be {requirement}")]
    BadValue {
        /// The field, e.g. `period_s`.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        requirement: &'static str,
    },
}

/// One scan and the command given at the same time.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Time since the start of the recording (seconds).
    pub stamp_s: f64,
    /// Laser ranges (metres), beam 0 first (see [`SensorInfo`]).
    pub ranges_m: [f32; BEAMS],
    /// Commanded forward speed (m/s).
    pub linear_mps: f32,
    /// Commanded turn rate (rad/s, counter-clockwise positive).
    pub angular_rps: f32,
}

impl Frame {
    /// A frame at time 0 with all ranges and commands zero.
    pub fn zeroed() -> Self {
        Self { stamp_s: 0.0, ranges_m: [0.0; BEAMS], linear_mps: 0.0, angular_rps: 0.0 }
    }

    /// The first field that cannot be stored: a non-finite number or a negative range.
    pub fn first_invalid(&self) -> Option<(FrameField, f64)> {
        if !self.stamp_s.is_finite() {
            return Some((FrameField::Stamp, self.stamp_s));
        }
        if let Some((i, &r)) = self.ranges_m.iter().enumerate().find(|(_, r)| !(r.is_finite() && **r >= 0.0)) {
            return Some((FrameField::Range(i), f64::from(r)));
        }
        if !self.linear_mps.is_finite() {
            return Some((FrameField::Linear, f64::from(self.linear_mps)));
        }
        if !self.angular_rps.is_finite() {
            return Some((FrameField::Angular, f64::from(self.angular_rps)));
        }
        None
    }
}

/// A field of a [`Frame`], to name it in errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameField {
    /// `stamp_s`.
    Stamp,
    /// `ranges_m[i]`.
    Range(usize),
    /// `linear_mps`.
    Linear,
    /// `angular_rps`.
    Angular,
}

impl fmt::Display for FrameField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Stamp => f.write_str("stamp_s"),
            Self::Range(i) => write!(f, "ranges_m[{i}]"),
            Self::Linear => f.write_str("linear_mps"),
            Self::Angular => f.write_str("angular_rps"),
        }
    }
}

/// Which part of a file a record is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// The 8 magic bytes.
    Magic,
    /// The header record.
    Header,
    /// Frame record `i` (0-based).
    Frame(u64),
}

impl fmt::Display for Part {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Magic => f.write_str("magic"),
            Self::Header => f.write_str("header"),
            Self::Frame(i) => write!(f, "frame {i}"),
        }
    }
}

/// Where in a file something went wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file, when known.
    pub path: Option<PathBuf>,
    /// The part of the file.
    pub part: Part,
    /// Byte offset of the start of that part (a record's length field).
    pub offset: u64,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(path) = &self.path {
            write!(f, "{}: ", path.display())?;
        }
        write!(f, "{} at byte {}", self.part, self.offset)
    }
}

fn problem(value: f64) -> &'static str {
    if value.is_finite() { "negative" } else { "not finite" }
}

fn path_prefix(path: &Option<PathBuf>) -> String {
    path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default()
}

fn magic_hint(found: &[u8]) -> &'static str {
    if found.starts_with(b"MMAEDS") { " (line endings were changed; was the file copied in text mode?)" } else { "" }
}

/// Errors reading a data set. Each names the file (when known), the part (header or frame
/// index) and the byte offset where that part starts.
#[derive(Debug, thiserror::Error)]
pub enum DatasetReadError {
    /// The file could not be opened.
    #[error("{}: cannot open: {source}", at.path.as_deref().unwrap_or(Path::new("<stream>")).display())]
    Open {
        /// Where.
        at: Location,
        /// The cause.
        source: io::Error,
    },
    /// Reading failed.
    #[error("{at}: read failed: {source}")]
    Io {
        /// Where.
        at: Location,
        /// The cause.
        source: io::Error,
    },
    /// The file does not start with [`MAGIC`].
    #[error("{at}: not a data set: found magic \"{}\", expected \"MMAEDS\\r\\n\"{}", found.escape_ascii(), magic_hint(found))]
    BadMagic {
        /// Where.
        at: Location,
        /// The bytes found instead.
        found: Vec<u8>,
    },
    /// The file ends inside the magic or the header record.
    #[error("{at}: truncated header: needs {needed} bytes, only {available} available")]
    TruncatedHeader {
        /// Where the truncated part starts.
        at: Location,
        /// Bytes the part needs from its start (at least 4 when its length is unreadable).
        needed: u64,
        /// Bytes present from its start to the end of the file.
        available: u64,
    },
    /// The file ends inside a frame record.
    #[error("{at}: truncated frame: needs {needed} bytes, only {available} available")]
    TruncatedFrame {
        /// Where the truncated record starts.
        at: Location,
        /// Bytes the record needs from its start (at least 4 when its length is unreadable).
        needed: u64,
        /// Bytes present from its start to the end of the file.
        available: u64,
    },
    /// A record claims a payload longer than the limit, so its length field is damaged.
    #[error("{at}: record length {len} exceeds the limit of {max} bytes (damaged length field?)")]
    RecordTooLong {
        /// Where.
        at: Location,
        /// The length found.
        len: u32,
        /// The limit.
        max: u32,
    },
    /// A payload does not match its CRC.
    #[error("{at}: CRC mismatch: stored {stored:#010x}, computed {computed:#010x}")]
    CrcMismatch {
        /// Where.
        at: Location,
        /// The CRC in the file.
        stored: u32,
        /// The CRC of the payload read.
        computed: u32,
    },
    /// A payload with a correct CRC is not a valid postcard encoding.
    #[error("{at}: cannot decode: {source}")]
    Decode {
        /// Where.
        at: Location,
        /// The cause.
        source: postcard::Error,
    },
    /// A payload has bytes left over after decoding.
    #[error("{at}: {extra} unexpected bytes after the {}", at.part)]
    TrailingBytes {
        /// Where.
        at: Location,
        /// How many bytes are left over.
        extra: usize,
    },
    /// The header is of another version or has invalid values.
    #[error("{at}: {source}")]
    InvalidHeader {
        /// Where.
        at: Location,
        /// The problem.
        source: InvalidHeader,
    },
    /// A frame's scan does not have the header's number of beams.
    #[error("{at}: scan has {found} beams, the header says {expected}")]
    WrongBeamCount {
        /// Where.
        at: Location,
        /// The header's beam count.
        expected: u16,
        /// The frame's beam count.
        found: usize,
    },
    /// A frame holds a non-finite number or a negative range.
    #[error("{at}: {field} = {value} is {}", problem(*value))]
    InvalidValue {
        /// Where.
        at: Location,
        /// The field.
        field: FrameField,
        /// Its value.
        value: f64,
    },
}

impl DatasetReadError {
    /// Where the error is.
    pub fn location(&self) -> &Location {
        match self {
            Self::Open { at, .. }
            | Self::Io { at, .. }
            | Self::BadMagic { at, .. }
            | Self::TruncatedHeader { at, .. }
            | Self::TruncatedFrame { at, .. }
            | Self::RecordTooLong { at, .. }
            | Self::CrcMismatch { at, .. }
            | Self::Decode { at, .. }
            | Self::TrailingBytes { at, .. }
            | Self::InvalidHeader { at, .. }
            | Self::WrongBeamCount { at, .. }
            | Self::InvalidValue { at, .. } => at,
        }
    }

    fn location_mut(&mut self) -> &mut Location {
        match self {
            Self::Open { at, .. }
            | Self::Io { at, .. }
            | Self::BadMagic { at, .. }
            | Self::TruncatedHeader { at, .. }
            | Self::TruncatedFrame { at, .. }
            | Self::RecordTooLong { at, .. }
            | Self::CrcMismatch { at, .. }
            | Self::Decode { at, .. }
            | Self::TrailingBytes { at, .. }
            | Self::InvalidHeader { at, .. }
            | Self::WrongBeamCount { at, .. }
            | Self::InvalidValue { at, .. } => at,
        }
    }

    /// The index of the frame the error is in, if it is in a frame.
    pub fn frame_index(&self) -> Option<u64> {
        match self.location().part {
            Part::Frame(i) => Some(i),
            Part::Magic | Part::Header => None,
        }
    }

    /// Byte offset of the start of the damaged part.
    pub fn offset(&self) -> u64 {
        self.location().offset
    }

    /// Names the file in the error, for readers opened on a stream.
    pub fn with_path(mut self, path: impl Into<PathBuf>) -> Self {
        self.location_mut().path = Some(path.into());
        self
    }
}

/// Errors writing a data set. Each names the file when known.
#[derive(Debug, thiserror::Error)]
pub enum DatasetWriteError {
    /// The file could not be created.
    #[error("{}: cannot create: {source}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The header cannot be written.
    #[error("{}invalid header: {source}", path_prefix(path))]
    InvalidHeader {
        /// The file, when known.
        path: Option<PathBuf>,
        /// The problem.
        source: InvalidHeader,
    },
    /// A frame holds a non-finite number or a negative range; nothing was written for it.
    #[error("{}frame {frame}: {field} = {value} is {}", path_prefix(path), problem(*value))]
    InvalidFrame {
        /// The file, when known.
        path: Option<PathBuf>,
        /// Index of the frame.
        frame: u64,
        /// The field.
        field: FrameField,
        /// Its value.
        value: f64,
    },
    /// A payload is longer than the format allows (a header with very long text).
    #[error("{}{part} payload is {len} bytes, more than the limit of {max}", path_prefix(path))]
    RecordTooLong {
        /// The file, when known.
        path: Option<PathBuf>,
        /// The record.
        part: Part,
        /// Its payload length.
        len: usize,
        /// The limit.
        max: u32,
    },
    /// Postcard could not encode a record.
    #[error("{}cannot encode {part}: {source}", path_prefix(path))]
    Encode {
        /// The file, when known.
        path: Option<PathBuf>,
        /// The record.
        part: Part,
        /// The cause.
        source: postcard::Error,
    },
    /// Writing failed; the output now ends with a partial record.
    #[error("{}writing {part} at byte {offset}: {source}", path_prefix(path))]
    Io {
        /// The file, when known.
        path: Option<PathBuf>,
        /// The record being written.
        part: Part,
        /// Byte offset of its start.
        offset: u64,
        /// The cause.
        source: io::Error,
    },
    /// Flushing the output failed.
    #[error("{}flushing: {source}", path_prefix(path))]
    Flush {
        /// The file, when known.
        path: Option<PathBuf>,
        /// The cause.
        source: io::Error,
    },
}

/// 64-bit FNV-1a, the content digest of data sets.
#[derive(Clone)]
struct Fnv1a64(u64);

impl Fnv1a64 {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// The wire form of a frame; serde cannot derive fixed arrays this long.
#[derive(Serialize)]
struct FrameRef<'a> {
    stamp_s: f64,
    ranges_m: &'a [f32],
    linear_mps: f32,
    angular_rps: f32,
}

/// Decoded as a `Vec` so that a wrong beam count gets its own error.
#[derive(Deserialize)]
struct FrameWire {
    stamp_s: f64,
    ranges_m: Vec<f32>,
    linear_mps: f32,
    angular_rps: f32,
}

fn frame_ref(frame: &Frame) -> FrameRef<'_> {
    FrameRef {
        stamp_s: frame.stamp_s,
        ranges_m: &frame.ranges_m,
        linear_mps: frame.linear_mps,
        angular_rps: frame.angular_rps,
    }
}

/// Encodes into `buf`, reusing its allocation.
fn encode_into<T: Serialize>(value: &T, buf: &mut Vec<u8>) -> Result<(), postcard::Error> {
    let mut out = std::mem::take(buf);
    out.clear();
    *buf = postcard::to_extend(value, out)?;
    Ok(())
}

/// The length and CRC fields around a payload.
fn record_fields(payload: &[u8], max: u32) -> Option<([u8; 4], [u8; 4])> {
    let len = u32::try_from(payload.len()).ok().filter(|&len| len <= max)?;
    Some((len.to_le_bytes(), crc32fast::hash(payload).to_le_bytes()))
}

/// Streams frames into a `.mmds` file.
///
/// Dropping the writer without [`finish`](Self::finish) loses any flush error.
pub struct DatasetWriter<W: Write> {
    out: W,
    path: Option<PathBuf>,
    frames: u64,
    bytes: u64,
    fnv: Fnv1a64,
    buf: Vec<u8>,
}

impl<W: Write> DatasetWriter<W> {
    /// Writes the magic and `header` to `writer`.
    pub fn new(writer: W, header: &Header) -> Result<Self, DatasetWriteError> {
        Self::start(writer, header, None)
    }

    fn start(out: W, header: &Header, path: Option<PathBuf>) -> Result<Self, DatasetWriteError> {
        if let Err(source) = header.validate() {
            return Err(DatasetWriteError::InvalidHeader { path, source });
        }
        let mut w = Self { out, path, frames: 0, bytes: 0, fnv: Fnv1a64::new(), buf: Vec::new() };
        w.put(Part::Magic, &[&MAGIC])?;
        if let Err(source) = encode_into(header, &mut w.buf) {
            return Err(DatasetWriteError::Encode { path: w.path, part: Part::Header, source });
        }
        w.put_record(Part::Header, MAX_HEADER_LEN)?;
        Ok(w)
    }

    /// Appends one frame. A frame with a non-finite number or a negative range is refused and
    /// nothing is written, so the writer stays usable.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), DatasetWriteError> {
        let part = Part::Frame(self.frames);
        if let Some((field, value)) = frame.first_invalid() {
            return Err(DatasetWriteError::InvalidFrame { path: self.path.clone(), frame: self.frames, field, value });
        }
        if let Err(source) = encode_into(&frame_ref(frame), &mut self.buf) {
            return Err(DatasetWriteError::Encode { path: self.path.clone(), part, source });
        }
        self.put_record(part, MAX_FRAME_LEN)?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the payload in `self.buf` as a record.
    fn put_record(&mut self, part: Part, max: u32) -> Result<(), DatasetWriteError> {
        let payload = std::mem::take(&mut self.buf);
        let result = match record_fields(&payload, max) {
            Some((len, crc)) => self.put(part, &[&len, &payload, &crc]),
            None => Err(DatasetWriteError::RecordTooLong { path: self.path.clone(), part, len: payload.len(), max }),
        };
        self.buf = payload;
        result
    }

    fn put(&mut self, part: Part, pieces: &[&[u8]]) -> Result<(), DatasetWriteError> {
        let offset = self.bytes;
        for piece in pieces {
            if let Err(source) = self.out.write_all(piece) {
                return Err(DatasetWriteError::Io { path: self.path.clone(), part, offset, source });
            }
            self.fnv.update(piece);
            self.bytes += piece.len() as u64;
        }
        Ok(())
    }

    /// Number of frames written so far.
    pub fn frames_written(&self) -> u64 {
        self.frames
    }

    /// Number of bytes written so far, magic and header included.
    pub fn bytes_written(&self) -> u64 {
        self.bytes
    }

    /// The digest of everything written so far; after the last frame it equals
    /// [`Dataset::digest`] of the same data.
    pub fn digest(&self) -> String {
        self.fnv.hex()
    }

    /// The output.
    pub fn get_ref(&self) -> &W {
        &self.out
    }

    /// Flushes and returns the output.
    pub fn finish(mut self) -> Result<W, DatasetWriteError> {
        if let Err(source) = self.out.flush() {
            return Err(DatasetWriteError::Flush { path: self.path, source });
        }
        Ok(self.out)
    }
}

impl<W: Write> fmt::Debug for DatasetWriter<W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("DatasetWriter")
            .field("path", &self.path)
            .field("frames_written", &self.frames)
            .field("bytes_written", &self.bytes)
            .finish_non_exhaustive()
    }
}

impl DatasetWriter<BufWriter<File>> {
    /// Creates (or truncates) the file at `path` and writes the magic and `header`.
    pub fn create(path: impl AsRef<Path>, header: &Header) -> Result<Self, DatasetWriteError> {
        let path = path.as_ref();
        if let Err(source) = header.validate() {
            return Err(DatasetWriteError::InvalidHeader { path: Some(path.to_path_buf()), source });
        }
        let file =
            File::create(path).map_err(|source| DatasetWriteError::Create { path: path.to_path_buf(), source })?;
        Self::start(BufWriter::new(file), header, Some(path.to_path_buf()))
    }
}

/// What came of reading one record.
enum RawRecord {
    /// The input ended before the record started.
    End,
    /// The payload is in the buffer; the record was this many bytes.
    Complete(u64),
    Truncated {
        needed: u64,
        available: u64,
    },
    TooLong {
        len: u32,
    },
    CrcMismatch {
        stored: u32,
        computed: u32,
    },
}

/// Reads until `buf` is full or the input ends; returns the number of bytes read.
fn read_full<R: Read>(r: &mut R, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match r.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

fn read_record<R: Read>(r: &mut R, buf: &mut Vec<u8>, max: u32) -> io::Result<RawRecord> {
    let mut field = [0u8; 4];
    let got = read_full(r, &mut field)?;
    if got == 0 {
        return Ok(RawRecord::End);
    }
    if got < 4 {
        return Ok(RawRecord::Truncated { needed: 4, available: got as u64 });
    }
    let len = u32::from_le_bytes(field);
    if len > max {
        return Ok(RawRecord::TooLong { len });
    }
    let needed = 8 + u64::from(len);
    buf.clear();
    buf.resize(len as usize, 0);
    let got = read_full(r, buf)?;
    if got < buf.len() {
        return Ok(RawRecord::Truncated { needed, available: 4 + got as u64 });
    }
    let got = read_full(r, &mut field)?;
    if got < 4 {
        return Ok(RawRecord::Truncated { needed, available: 4 + u64::from(len) + got as u64 });
    }
    let stored = u32::from_le_bytes(field);
    let computed = crc32fast::hash(buf);
    if stored != computed {
        return Ok(RawRecord::CrcMismatch { stored, computed });
    }
    Ok(RawRecord::Complete(needed))
}

/// Reads a `.mmds` file one frame at a time.
///
/// After an error or the end of the file the reader is finished: [`next_frame`](Self::next_frame)
/// returns `Ok(None)` and the iterator `None`.
pub struct DatasetReader<R: Read> {
    inner: R,
    header: Header,
    path: Option<PathBuf>,
    offset: u64,
    frames: u64,
    buf: Vec<u8>,
    done: bool,
}

impl<R: Read> DatasetReader<R> {
    /// Reads and checks the magic and the header.
    pub fn open(reader: R) -> Result<Self, DatasetReadError> {
        Self::open_inner(reader, None)
    }

    fn open_inner(mut inner: R, path: Option<PathBuf>) -> Result<Self, DatasetReadError> {
        let at = |part, offset| Location { path: path.clone(), part, offset };
        let mut magic = [0u8; 8];
        let got = read_full(&mut inner, &mut magic)
            .map_err(|source| DatasetReadError::Io { at: at(Part::Magic, 0), source })?;
        if magic[..got] != MAGIC[..got] {
            return Err(DatasetReadError::BadMagic { at: at(Part::Magic, 0), found: magic[..got].to_vec() });
        }
        if got < MAGIC.len() {
            return Err(DatasetReadError::TruncatedHeader {
                at: at(Part::Magic, 0),
                needed: MAGIC.len() as u64,
                available: got as u64,
            });
        }
        let offset = MAGIC.len() as u64;
        let at = at(Part::Header, offset);
        let mut buf = Vec::new();
        let len = match read_record(&mut inner, &mut buf, MAX_HEADER_LEN) {
            Err(source) => return Err(DatasetReadError::Io { at, source }),
            Ok(RawRecord::End) => return Err(DatasetReadError::TruncatedHeader { at, needed: 4, available: 0 }),
            Ok(RawRecord::Truncated { needed, available }) => {
                return Err(DatasetReadError::TruncatedHeader { at, needed, available });
            }
            Ok(RawRecord::TooLong { len }) => {
                return Err(DatasetReadError::RecordTooLong { at, len, max: MAX_HEADER_LEN });
            }
            Ok(RawRecord::CrcMismatch { stored, computed }) => {
                return Err(DatasetReadError::CrcMismatch { at, stored, computed });
            }
            Ok(RawRecord::Complete(len)) => len,
        };
        // The version alone first: a newer header may not decode as this one.
        let version = match postcard::take_from_bytes::<u16>(&buf) {
            Ok((version, _)) => version,
            Err(source) => return Err(DatasetReadError::Decode { at, source }),
        };
        if version != FORMAT_VERSION {
            return Err(DatasetReadError::InvalidHeader { at, source: InvalidHeader::UnsupportedVersion { version } });
        }
        let header = match postcard::take_from_bytes::<Header>(&buf) {
            Ok((header, [])) => header,
            Ok((_, rest)) => return Err(DatasetReadError::TrailingBytes { at, extra: rest.len() }),
            Err(source) => return Err(DatasetReadError::Decode { at, source }),
        };
        if let Err(source) = header.validate() {
            return Err(DatasetReadError::InvalidHeader { at, source });
        }
        Ok(Self { inner, header, path, offset: offset + len, frames: 0, buf, done: false })
    }

    /// Names the file in later errors.
    pub fn with_path(mut self, path: impl Into<PathBuf>) -> Self {
        self.path = Some(path.into());
        self
    }

    /// The header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Number of frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frames
    }

    /// Byte offset of the next record.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// The input.
    pub fn into_inner(self) -> R {
        self.inner
    }

    /// The next frame, or `None` at the end of the file.
    pub fn next_frame(&mut self) -> Result<Option<Frame>, DatasetReadError> {
        if self.done {
            return Ok(None);
        }
        let result = self.read_frame();
        if !matches!(result, Ok(Some(_))) {
            self.done = true;
        }
        result
    }

    fn read_frame(&mut self) -> Result<Option<Frame>, DatasetReadError> {
        let at = Location { path: self.path.clone(), part: Part::Frame(self.frames), offset: self.offset };
        let len = match read_record(&mut self.inner, &mut self.buf, MAX_FRAME_LEN) {
            Err(source) => return Err(DatasetReadError::Io { at, source }),
            Ok(RawRecord::End) => return Ok(None),
            Ok(RawRecord::Truncated { needed, available }) => {
                return Err(DatasetReadError::TruncatedFrame { at, needed, available });
            }
            Ok(RawRecord::TooLong { len }) => {
                return Err(DatasetReadError::RecordTooLong { at, len, max: MAX_FRAME_LEN });
            }
            Ok(RawRecord::CrcMismatch { stored, computed }) => {
                return Err(DatasetReadError::CrcMismatch { at, stored, computed });
            }
            Ok(RawRecord::Complete(len)) => len,
        };
        let wire = match postcard::take_from_bytes::<FrameWire>(&self.buf) {
            Ok((wire, [])) => wire,
            Ok((_, rest)) => return Err(DatasetReadError::TrailingBytes { at, extra: rest.len() }),
            Err(source) => return Err(DatasetReadError::Decode { at, source }),
        };
        let expected = self.header.sensor.beams;
        let ranges_m: [f32; BEAMS] = match wire.ranges_m.as_slice().try_into() {
            Ok(ranges) if wire.ranges_m.len() == usize::from(expected) => ranges,
            _ => return Err(DatasetReadError::WrongBeamCount { at, expected, found: wire.ranges_m.len() }),
        };
        let frame =
            Frame { stamp_s: wire.stamp_s, ranges_m, linear_mps: wire.linear_mps, angular_rps: wire.angular_rps };
        if let Some((field, value)) = frame.first_invalid() {
            return Err(DatasetReadError::InvalidValue { at, field, value });
        }
        self.offset += len;
        self.frames += 1;
        Ok(Some(frame))
    }
}

impl DatasetReader<BufReader<File>> {
    /// Opens the file at `path` and reads its header; errors name the file.
    pub fn open_path(path: impl AsRef<Path>) -> Result<Self, DatasetReadError> {
        let path = path.as_ref().to_path_buf();
        let file = match File::open(&path) {
            Ok(file) => file,
            Err(source) => {
                return Err(DatasetReadError::Open {
                    at: Location { path: Some(path), part: Part::Magic, offset: 0 },
                    source,
                });
            }
        };
        Self::open_inner(BufReader::new(file), Some(path))
    }
}

impl<R: Read> fmt::Debug for DatasetReader<R> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("DatasetReader")
            .field("path", &self.path)
            .field("header", &self.header)
            .field("frames_read", &self.frames)
            .field("offset", &self.offset)
            .field("done", &self.done)
            .finish_non_exhaustive()
    }
}

impl<R: Read> Iterator for DatasetReader<R> {
    type Item = Result<Frame, DatasetReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame().transpose()
    }
}

/// A whole data set in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The header.
    pub header: Header,
    /// The frames, in recording order.
    pub frames: Vec<Frame>,
}

impl Dataset {
    /// An empty data set.
    pub fn new(header: Header) -> Self {
        Self { header, frames: Vec::new() }
    }

    /// Reads a file; any damage is an error.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, DatasetReadError> {
        let mut reader = DatasetReader::open_path(path)?;
        let frames = reader.by_ref().collect::<Result<Vec<_>, _>>()?;
        Ok(Self { header: reader.header, frames })
    }

    /// Reads a file that may be cut short or damaged: the header must be intact, then every
    /// frame before the first damaged record is returned together with the damage, if any.
    pub fn read_recovering(path: impl AsRef<Path>) -> Result<(Self, Option<DatasetReadError>), DatasetReadError> {
        let mut reader = DatasetReader::open_path(path)?;
        let mut frames = Vec::new();
        let damage = loop {
            match reader.next_frame() {
                Ok(Some(frame)) => frames.push(frame),
                Ok(None) => break None,
                Err(e) => break Some(e),
            }
        };
        Ok((Self { header: reader.header, frames }, damage))
    }

    /// Writes the data set to `writer` and returns it flushed.
    pub fn write_to<W: Write>(&self, writer: W) -> Result<W, DatasetWriteError> {
        let mut w = DatasetWriter::new(writer, &self.header)?;
        for frame in &self.frames {
            w.write_frame(frame)?;
        }
        w.finish()
    }

    /// Writes the data set to a file, replacing it.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), DatasetWriteError> {
        let mut w = DatasetWriter::create(path, &self.header)?;
        for frame in &self.frames {
            w.write_frame(frame)?;
        }
        w.finish()?;
        Ok(())
    }

    /// Content digest: 64-bit FNV-1a over the bytes [`write`](Self::write) produces (magic,
    /// header and frame records with their CRCs), as 16 lowercase hex digits.
    ///
    /// The encoding is deterministic, so this is also the FNV-1a hash of any file this crate
    /// wrote for the same data. It detects accidental changes, not deliberate ones. Invalid
    /// frames are hashed as they are, although [`write`](Self::write) would refuse them.
    pub fn digest(&self) -> String {
        let mut fnv = Fnv1a64::new();
        fnv.update(&MAGIC);
        let mut buf = Vec::new();
        fn record(fnv: &mut Fnv1a64, payload: &[u8]) {
            // Lengths past u32 cannot be written; hash them saturated rather than fail.
            let len = u32::try_from(payload.len()).unwrap_or(u32::MAX);
            fnv.update(&len.to_le_bytes());
            fnv.update(payload);
            fnv.update(&crc32fast::hash(payload).to_le_bytes());
        }
        // Postcard only fails on types it cannot represent or on a full fixed buffer, neither of
        // which applies to these structs written into a Vec.
        encode_into(&self.header, &mut buf).expect("a header always encodes");
        record(&mut fnv, &buf);
        for frame in &self.frames {
            encode_into(&frame_ref(frame), &mut buf).expect("a frame always encodes");
            record(&mut fnv, &buf);
        }
        fnv.hex()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn header() -> Header {
        Header::new("short", SensorInfo::lms200(0.01), "sim demonstrator=short seed=7", Some(7))
    }

    fn frame(i: usize) -> Frame {
        let mut f = Frame::zeroed();
        f.stamp_s = i as f64 * 0.1;
        for (b, r) in f.ranges_m.iter_mut().enumerate() {
            *r = 0.5 + ((b * 7 + i * 13) % 95) as f32 * 0.1;
        }
        f.linear_mps = 0.3 + i as f32 * 0.01;
        f.angular_rps = -0.2 * i as f32;
        f
    }

    fn bytes(dataset: &Dataset) -> Vec<u8> {
        dataset.write_to(Vec::new()).expect("writes")
    }

    fn small() -> Dataset {
        Dataset { header: header(), frames: (0..3).map(frame).collect() }
    }

    fn read_bytes(bytes: &[u8]) -> Result<(Dataset, Option<DatasetReadError>), DatasetReadError> {
        let mut reader = DatasetReader::open(bytes)?;
        let mut frames = Vec::new();
        let damage = loop {
            match reader.next_frame() {
                Ok(Some(f)) => frames.push(f),
                Ok(None) => break None,
                Err(e) => break Some(e),
            }
        };
        Ok((Dataset { header: reader.header().clone(), frames }, damage))
    }

    fn assert_bit_exact(a: &[Frame], b: &[Frame]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert_eq!(x.stamp_s.to_bits(), y.stamp_s.to_bits());
            assert_eq!(x.linear_mps.to_bits(), y.linear_mps.to_bits());
            assert_eq!(x.angular_rps.to_bits(), y.angular_rps.to_bits());
            for (r, s) in x.ranges_m.iter().zip(&y.ranges_m) {
                assert_eq!(r.to_bits(), s.to_bits());
            }
        }
    }

    /// Start offsets of the header and of each frame record, plus the file length.
    fn boundaries(bytes: &[u8]) -> Vec<usize> {
        let mut at = vec![MAGIC.len()];
        let mut pos = MAGIC.len();
        while pos < bytes.len() {
            let len = u32::from_le_bytes(bytes[pos..pos + 4].try_into().expect("4 bytes")) as usize;
            pos += 8 + len;
            at.push(pos);
        }
        at
    }

    /// Replaces the payload of the header record and fixes its framing.
    fn with_header_payload(bytes: &[u8], payload: &[u8]) -> Vec<u8> {
        let b = boundaries(bytes);
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        out.extend_from_slice(payload);
        out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
        out.extend_from_slice(&bytes[b[1]..]);
        out
    }

    fn frame_record(payload: &[u8]) -> Vec<u8> {
        let mut out = (payload.len() as u32).to_le_bytes().to_vec();
        out.extend_from_slice(payload);
        out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
        out
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("run.mmds");
        let mut data = small();
        data.frames[1].ranges_m[3] = f32::MIN_POSITIVE / 2.0; // subnormal
        data.frames[1].angular_rps = -0.0;
        data.write(&path).expect("writes");
        let back = Dataset::read(&path).expect("reads");
        assert_eq!(back.header, data.header);
        assert_bit_exact(&back.frames, &data.frames);
    }

    #[test]
    fn same_frames_give_same_bytes() {
        let a = bytes(&small());
        assert_eq!(a, bytes(&small()));
        let (back, damage) = read_bytes(&a).expect("reads");
        assert!(damage.is_none());
        assert_eq!(bytes(&back), a);
    }

    #[test]
    fn layout_matches_the_documentation() {
        let mut h = header();
        h.world = "w".into();
        h.source = "s".into();
        h.seed = Some(300);
        h.created_by = "t".into();
        let mut data = Dataset::new(h);
        data.frames.push(frame(1));
        let b = bytes(&data);
        assert_eq!(&b[..8], b"MMAEDS\r\n");
        let mut payload = vec![0x01, 0x01, b'w', 0xB5, 0x01];
        for v in [-std::f32::consts::FRAC_PI_2, 1.0f32.to_radians(), 10.0, 0.01, 0.1] {
            payload.extend_from_slice(&v.to_le_bytes());
        }
        payload.extend_from_slice(&[0x01, b's', 0x01, 0xAC, 0x02, 0x01, b't']);
        assert_eq!(&b[8..12], &(payload.len() as u32).to_le_bytes());
        assert_eq!(&b[12..12 + payload.len()], &payload[..]);
        let end = 12 + payload.len();
        assert_eq!(&b[end..end + 4], &crc32fast::hash(&payload).to_le_bytes());

        let f = &b[end + 4..];
        assert_eq!(f.len(), 4 + 742 + 4);
        assert_eq!(&f[..4], &742u32.to_le_bytes());
        let p = &f[4..746];
        assert_eq!(&p[0..8], &frame(1).stamp_s.to_le_bytes());
        assert_eq!(&p[8..10], &[0xB5, 0x01]);
        assert_eq!(&p[10..14], &frame(1).ranges_m[0].to_le_bytes());
        assert_eq!(&p[730..734], &frame(1).ranges_m[180].to_le_bytes());
        assert_eq!(&p[734..738], &frame(1).linear_mps.to_le_bytes());
        assert_eq!(&p[738..742], &frame(1).angular_rps.to_le_bytes());
        assert_eq!(&f[746..], &crc32fast::hash(p).to_le_bytes());
    }

    #[test]
    fn truncation_at_every_offset() {
        let data = small();
        let full = bytes(&data);
        let b = boundaries(&full);
        assert_eq!(b.len(), 5); // header start, 3 frame starts, end
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("cut.mmds");
        for cut in 0..=full.len() {
            let part = &full[..cut];
            if cut < b[1] {
                let err = DatasetReader::open(part).expect_err("truncated header fails");
                let DatasetReadError::TruncatedHeader { at, needed, available } = &err else {
                    panic!("cut {cut}: {err}");
                };
                let (start, want) = if cut < 8 {
                    (0, 8)
                } else if cut < 12 {
                    (8, 4)
                } else {
                    (8, b[1] - 8)
                };
                assert_eq!(
                    (at.offset, *needed, *available),
                    (start as u64, want as u64, (cut - start) as u64),
                    "cut {cut}"
                );
                assert_eq!(at.part, if cut < 8 { Part::Magic } else { Part::Header });
                continue;
            }
            std::fs::write(&path, part).expect("write cut file");
            let (got, damage) = Dataset::read_recovering(&path).expect("header intact");
            let complete = b[2..].iter().filter(|&&end| end <= cut).count();
            assert_bit_exact(&got.frames, &data.frames[..complete]);
            let strict = Dataset::read(&path);
            if b.contains(&cut) {
                assert!(damage.is_none(), "cut {cut} at a record boundary");
                assert!(strict.is_ok());
                continue;
            }
            let err = damage.expect("damage reported");
            let start = b[1 + complete];
            let DatasetReadError::TruncatedFrame { at, needed, available } = &err else {
                panic!("cut {cut}: {err}");
            };
            assert_eq!(at.part, Part::Frame(complete as u64));
            assert_eq!(at.offset, start as u64);
            assert_eq!(at.path.as_deref(), Some(path.as_path()));
            assert_eq!(*available, (cut - start) as u64);
            let want = if cut - start < 4 { 4 } else { b[2 + complete] - start };
            assert_eq!(*needed, want as u64);
            let msg = err.to_string();
            assert!(msg.contains(&format!("frame {complete} at byte {start}")), "{msg}");
            assert!(msg.contains("cut.mmds"), "{msg}");
            assert!(matches!(strict, Err(DatasetReadError::TruncatedFrame { .. })));
        }
    }

    #[test]
    fn any_flipped_byte_in_frame_2_is_caught_at_frame_2() {
        let data = small();
        let full = bytes(&data);
        let b = boundaries(&full);
        for pos in b[3]..b[4] {
            let mut damaged = full.clone();
            damaged[pos] ^= 0xFF;
            let (got, damage) = read_bytes(&damaged).expect("header intact");
            assert_bit_exact(&got.frames, &data.frames[..2]);
            let err = damage.expect("damage found");
            assert_eq!(err.frame_index(), Some(2), "byte {pos}: {err}");
            assert_eq!(err.offset(), b[3] as u64);
            // Past the length field only the CRC can catch it.
            if pos >= b[3] + 4 {
                assert!(matches!(err, DatasetReadError::CrcMismatch { .. }), "byte {pos}: {err}");
            }
        }
    }

    #[test]
    fn flipped_payload_byte_recovers_frames_before() {
        let data = small();
        let mut full = bytes(&data);
        let b = boundaries(&full);
        full[b[3] + 100] ^= 0x01;
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("bad.mmds");
        std::fs::write(&path, &full).expect("write");
        let (got, damage) = Dataset::read_recovering(&path).expect("header intact");
        assert_bit_exact(&got.frames, &data.frames[..2]);
        let err = damage.expect("damage");
        assert!(matches!(err, DatasetReadError::CrcMismatch { .. }));
        let msg = err.to_string();
        assert!(msg.contains("bad.mmds") && msg.contains(&format!("frame 2 at byte {}", b[3])), "{msg}");
        assert!(matches!(Dataset::read(&path), Err(DatasetReadError::CrcMismatch { .. })));
    }

    #[test]
    fn flipped_header_byte_fails_open() {
        let mut full = bytes(&small());
        full[20] ^= 0x10;
        assert!(
            matches!(DatasetReader::open(&full[..]), Err(DatasetReadError::CrcMismatch { at, .. }) if at.part == Part::Header)
        );
    }

    #[test]
    fn bad_magic_shows_the_bytes() {
        let mut full = bytes(&small());
        full[..8].copy_from_slice(b"GIF89a\x00\x01");
        let err = DatasetReader::open(&full[..]).expect_err("fails");
        let DatasetReadError::BadMagic { found, .. } = &err else { panic!("{err}") };
        assert_eq!(found, b"GIF89a\x00\x01");
        assert!(err.to_string().contains("GIF89a\\x00\\x01"), "{err}");

        let mangled: Vec<u8> = b"MMAEDS\n\0\0\0".to_vec();
        let err = DatasetReader::open(&mangled[..]).expect_err("fails");
        assert!(matches!(err, DatasetReadError::BadMagic { .. }));
        assert!(err.to_string().contains("text mode"), "{err}");

        // A wrong prefix shorter than the magic is still a bad magic, not a truncation.
        assert!(matches!(DatasetReader::open(&b"PK"[..]), Err(DatasetReadError::BadMagic { .. })));
        let named = DatasetReader::open(&b"PK"[..]).expect_err("fails").with_path("x.mmds");
        assert!(named.to_string().starts_with("x.mmds: magic at byte 0"), "{named}");
    }

    #[test]
    fn wrong_version_is_refused() {
        let full = bytes(&small());
        let b = boundaries(&full);
        let mut payload = full[12..b[1] - 4].to_vec();
        payload[0] = 2;
        let err = DatasetReader::open(&with_header_payload(&full, &payload)[..]).expect_err("fails");
        assert!(
            matches!(
                err,
                DatasetReadError::InvalidHeader { source: InvalidHeader::UnsupportedVersion { version: 2 }, .. }
            ),
            "{err}"
        );
        // A future version may change the rest of the header; the version still gets reported.
        let err = DatasetReader::open(&with_header_payload(&full, &[0x03, 0xFF, 0xFF])[..]).expect_err("fails");
        assert!(matches!(
            err,
            DatasetReadError::InvalidHeader { source: InvalidHeader::UnsupportedVersion { version: 3 }, .. }
        ));
        assert!(err.to_string().contains("format version 3"), "{err}");

        let mut h = header();
        h.version = 2;
        assert!(matches!(
            DatasetWriter::new(Vec::new(), &h),
            Err(DatasetWriteError::InvalidHeader { source: InvalidHeader::UnsupportedVersion { version: 2 }, .. })
        ));
    }

    #[test]
    fn header_checks() {
        let mut h = header();
        h.sensor.beams = 180;
        assert!(matches!(h.validate(), Err(InvalidHeader::UnsupportedBeamCount { beams: 180 })));
        let mut h = header();
        h.period_s = f32::NAN;
        assert!(matches!(h.validate(), Err(InvalidHeader::BadValue { field: "period_s", .. })));
        let mut h = header();
        h.sensor.noise_sigma_m = -1.0;
        assert!(DatasetWriter::new(Vec::new(), &h).is_err());

        // A header with a good CRC but trailing bytes, or an invalid beam count, is refused.
        let full = bytes(&small());
        let b = boundaries(&full);
        let mut payload = full[12..b[1] - 4].to_vec();
        payload.push(0);
        assert!(matches!(
            DatasetReader::open(&with_header_payload(&full, &payload)[..]),
            Err(DatasetReadError::TrailingBytes { extra: 1, .. })
        ));
        let mut h = header();
        h.sensor.beams = 180;
        let payload = postcard::to_stdvec(&h).expect("encodes");
        assert!(matches!(
            DatasetReader::open(&with_header_payload(&full, &payload)[..]),
            Err(DatasetReadError::InvalidHeader { source: InvalidHeader::UnsupportedBeamCount { beams: 180 }, .. })
        ));
    }

    #[test]
    fn writer_refuses_bad_frames() {
        let mut w = DatasetWriter::new(Vec::new(), &header()).expect("header");
        w.write_frame(&frame(0)).expect("good frame");
        let before = w.bytes_written();
        let mut f = frame(1);
        f.ranges_m[17] = f32::NAN;
        let err = w.write_frame(&f).expect_err("NaN refused");
        assert!(matches!(err, DatasetWriteError::InvalidFrame { frame: 1, field: FrameField::Range(17), .. }), "{err}");
        assert_eq!(err.to_string(), "frame 1: ranges_m[17] = NaN is not finite");
        f.ranges_m[17] = -0.5;
        let err = w.write_frame(&f).expect_err("negative refused");
        assert_eq!(err.to_string(), "frame 1: ranges_m[17] = -0.5 is negative");
        let mut f = frame(1);
        f.angular_rps = f32::INFINITY;
        assert!(matches!(w.write_frame(&f), Err(DatasetWriteError::InvalidFrame { field: FrameField::Angular, .. })));
        let mut f = frame(1);
        f.stamp_s = f64::NAN;
        assert!(matches!(w.write_frame(&f), Err(DatasetWriteError::InvalidFrame { field: FrameField::Stamp, .. })));
        assert_eq!(w.bytes_written(), before);
        w.write_frame(&frame(1)).expect("still usable");
        assert_eq!(w.frames_written(), 2);
        let out = w.finish().expect("finish");
        let (got, damage) = read_bytes(&out).expect("reads");
        assert!(damage.is_none());
        assert_eq!(got.frames.len(), 2);
    }

    #[test]
    fn reader_refuses_bad_frames() {
        let base = bytes(&Dataset::new(header()));
        let f = frame(0);
        let mut short = base.clone();
        short.extend(frame_record(
            &postcard::to_stdvec(&FrameRef { ranges_m: &f.ranges_m[..180], ..frame_ref(&f) }).expect("enc"),
        ));
        let err = read_bytes(&short).expect("header").1.expect("damage");
        assert!(matches!(err, DatasetReadError::WrongBeamCount { expected: 181, found: 180, .. }), "{err}");
        assert_eq!(err.frame_index(), Some(0));

        let mut nan = base.clone();
        nan.extend(frame_record(&postcard::to_stdvec(&frame_ref(&frame(0))).expect("enc")));
        let mut bad = frame(1);
        bad.linear_mps = f32::NAN;
        nan.extend(frame_record(&postcard::to_stdvec(&frame_ref(&bad)).expect("enc")));
        let (got, err) = read_bytes(&nan).expect("header");
        assert_eq!(got.frames.len(), 1);
        let err = err.expect("damage");
        assert!(matches!(err, DatasetReadError::InvalidValue { field: FrameField::Linear, .. }), "{err}");
        assert_eq!(err.frame_index(), Some(1));

        let mut long = base.clone();
        long.extend_from_slice(&(MAX_FRAME_LEN + 1).to_le_bytes());
        assert!(matches!(read_bytes(&long).expect("header").1, Some(DatasetReadError::RecordTooLong { .. })));

        let mut garbage = base;
        garbage.extend(frame_record(&[1, 2, 3]));
        assert!(matches!(read_bytes(&garbage).expect("header").1, Some(DatasetReadError::Decode { .. })));
    }

    #[test]
    fn reader_is_finished_after_an_error() {
        let mut full = bytes(&small());
        let b = boundaries(&full);
        full[b[2] + 50] ^= 0x01;
        let mut reader = DatasetReader::open(&full[..]).expect("header");
        assert!(reader.next().is_some_and(|r| r.is_ok()));
        assert!(reader.next().is_some_and(|r| r.is_err()));
        assert!(reader.next().is_none());
        assert!(matches!(reader.next_frame(), Ok(None)));
    }

    #[test]
    fn missing_file_is_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("none.mmds");
        let err = Dataset::read(&path).expect_err("fails");
        assert!(matches!(err, DatasetReadError::Open { .. }));
        assert!(err.to_string().contains("none.mmds"), "{err}");
    }

    #[test]
    fn digest_is_the_hash_of_the_file() {
        let data = small();
        let full = bytes(&data);
        let mut fnv = Fnv1a64::new();
        fnv.update(&full);
        assert_eq!(data.digest(), fnv.hex());
        assert_eq!(data.digest().len(), 16);
        let mut w = DatasetWriter::new(Vec::new(), &data.header).expect("header");
        for f in &data.frames {
            w.write_frame(f).expect("frame");
        }
        assert_eq!(w.digest(), data.digest());
        let mut other = data.clone();
        other.frames[2].ranges_m[90] += 0.01;
        assert_ne!(other.digest(), data.digest());
        // Reference value of FNV-1a 64 for "a".
        let mut fnv = Fnv1a64::new();
        fnv.update(b"a");
        assert_eq!(fnv.hex(), "af63dc4c8601ec8c");
    }

    fn arb_frame() -> impl Strategy<Value = Frame> {
        let finite32 = prop::num::f32::NORMAL | prop::num::f32::SUBNORMAL | prop::num::f32::ZERO;
        let range = prop_oneof![
            0.0f32..=10.0,
            Just(10.0f32),
            prop::num::f32::POSITIVE.prop_filter("finite", |r| r.is_finite())
        ];
        (prop::num::f64::NORMAL | prop::num::f64::ZERO, prop::collection::vec(range, BEAMS), finite32, finite32)
            .prop_map(|(stamp_s, ranges, linear_mps, angular_rps)| {
                let mut f = Frame::zeroed();
                f.ranges_m.copy_from_slice(&ranges);
                Frame { stamp_s, linear_mps, angular_rps, ..f }
            })
    }

    proptest! {
        #[test]
        fn random_frames_round_trip(
            frames in prop::collection::vec(arb_frame(), 0..12),
            world in ".{0,20}",
            seed in prop::option::of(any::<u64>()),
        ) {
            let mut data = small();
            data.header.world = world;
            data.header.seed = seed;
            data.frames = frames;
            let b = bytes(&data);
            let (back, damage) = read_bytes(&b).expect("reads");
            prop_assert!(damage.is_none());
            prop_assert_eq!(&back.header, &data.header);
            assert_bit_exact(&back.frames, &data.frames);
            prop_assert_eq!(back.digest(), data.digest());
        }
    }
}
