//! The `.mmae` file: a short header, the postcard-encoded [`Model`] and a CRC-32.
//!
//! # Layout
//!
//! All integers are little-endian.
//!
//! | Offset   | Size | Content                                                     |
//! |----------|------|-------------------------------------------------------------|
//! | 0        | 8    | magic `4D 4D 41 45 57 54 53 0A` (`"MMAEWTS\n"`)             |
//! | 8        | 2    | format version (u16), currently `02 00`; `01 00` is read too |
//! | 10       | 8    | payload length `N` (u64)                                    |
//! | 18       | `N`  | payload: the [`Model`] in postcard                          |
//! | 18 + `N` | 4    | CRC-32 of the payload (u32; IEEE/zlib, Python's `zlib.crc32`) |
//!
//! A file is exactly `22 + N` bytes. The `\n` in the magic detects files mangled by a text-mode
//! transfer.
//!
//! # Payload
//!
//! Postcard writes the fields in declaration order. Unsigned integers, enum variant indices and
//! lengths are LEB128 varints (7 bits a byte, low group first, high bit set on all bytes but the
//! last); `f32` is its 4 IEEE bytes; `bool` is `00`/`01`; a string or `Vec` is a varint length
//! followed by the elements; `Option` is `00`, or `01` followed by the value; a tuple is its
//! elements in order.
//!
//! | Field                                   | Encoding                                      |
//! |-----------------------------------------|-----------------------------------------------|
//! | `kind`                                  | varint: `00` MMAE, `01` SMAE                  |
//! | `frame_dropout`                         | bool                                          |
//! | `beams`                                 | varint (181 is `B5 01`)                       |
//! | `sequence_length`                       | varint                                        |
//! | `max_range_m`                           | f32                                           |
//! | `normalisation`                         | 6 × f32: laser, linear, angular (mean, std)   |
//! | `layers`                                | varint count, then per layer:                 |
//! | &nbsp;&nbsp;`name`                      | string                                        |
//! | &nbsp;&nbsp;`inputs`, `outputs`         | varint, varint                                |
//! | &nbsp;&nbsp;`activation`                | varint: `00` sigmoid, `01` linear             |
//! | &nbsp;&nbsp;`tied_to`                   | `00`, or `01` + varint                        |
//! | &nbsp;&nbsp;`weights`                   | matrix (below)                                |
//! | &nbsp;&nbsp;`bias`                      | varint count + f32s                           |
//! | `metadata.dataset_digests`              | varint count + strings                        |
//! | `metadata.seed`                         | varint                                        |
//! | `metadata.hyperparameters`              | varint count + (string, string)               |
//! | `metadata.epochs`                       | varint                                        |
//! | `metadata.validation_errors`            | varint count + (string, f32)                  |
//! | `metadata.tool_version`                 | string                                        |
//! | `metadata.created_unix_s`               | varint                                        |
//!
//! A weight matrix (version 2) is tagged with its element type:
//!
//! | Tag  | Then                                                                           |
//! |------|--------------------------------------------------------------------------------|
//! | `00` | f32: varint count + f32s                                                       |
//! | `01` | f16: varint byte count (2 per weight) + IEEE half-precision weights, each 2 bytes little-endian |
//!
//! A matrix is written as f16 exactly when each of its weights is a half-precision number
//! ([`crate::Layer::element_type`]), which `mmae weights compact` arranges where the commands
//! allow; reading widens each half exactly to `f32`, so nothing is lost either way. The CRC
//! covers the payload in both forms, and a loaded model passes [`Model::validate`] whatever its
//! matrices were stored as.
//!
//! # Version 1
//!
//! Version 1 files (every matrix f32) are read as they are: their layers' `weights` are a
//! varint count + f32s with no tag. Saving always writes version 2.
//!
//! Encoding is deterministic, so saving a loaded version 2 file reproduces it byte for byte.

use alloc::vec::Vec;
use core::fmt;

use crate::model::Model;
use crate::validate::ModelError;

/// First 8 bytes of every `.mmae` file.
pub const MAGIC: [u8; 8] = *b"MMAEWTS\n";
/// The format version this build writes (it reads this and [`FORMAT_VERSION_F32_ONLY`]).
pub const FORMAT_VERSION: u16 = 2;
/// The first version, every matrix f32 and untagged; still read.
pub const FORMAT_VERSION_F32_ONLY: u16 = 1;
/// Bytes before the payload: magic, version, payload length.
pub const HEADER_LEN: usize = 18;
/// Bytes after the payload: the CRC-32.
pub const TRAILER_LEN: usize = 4;

/// Why bytes are not a usable model.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file does not start with [`MAGIC`].
    #[error("not an .mmae file: magic bytes {} but expected {}", Bytes(.found), Bytes(&MAGIC))]
    BadMagic {
        /// The first bytes of the file (up to 8).
        found: Vec<u8>,
    },
    /// The version field is neither [`FORMAT_VERSION`] nor [`FORMAT_VERSION_F32_ONLY`].
    #[error(
        "format version {found} is not supported (this build reads versions {} and {})",
        FORMAT_VERSION_F32_ONLY,
        FORMAT_VERSION
    )]
    UnsupportedVersion {
        /// The version found.
        found: u16,
    },
    /// The file ends before the part its header announces.
    #[error("truncated file: the {part} needs {needed} bytes, the file has {found}")]
    Truncated {
        /// `"header"` or `"payload and checksum"`.
        part: &'static str,
        /// Bytes the file needs to hold that part.
        needed: u64,
        /// Bytes the file has.
        found: u64,
    },
    /// The payload does not match its CRC-32.
    #[error("checksum mismatch: the file stores 0x{stored:08x}, the payload hashes to 0x{computed:08x}")]
    Checksum {
        /// The CRC in the file.
        stored: u32,
        /// The CRC of the payload read.
        computed: u32,
    },
    /// The payload has a correct CRC but is not a postcard-encoded model.
    #[error("payload does not decode as a model: {source}")]
    Decode {
        /// The cause.
        source: postcard::Error,
    },
    /// The payload has bytes left over after the model.
    #[error("payload has {count} unexpected bytes after the model")]
    PayloadTrailingBytes {
        /// Bytes left over.
        count: usize,
    },
    /// The file continues after the checksum.
    #[error("{count} unexpected bytes after the checksum")]
    TrailingBytes {
        /// Bytes after the checksum.
        count: u64,
    },
    /// The model decodes but is not consistent.
    #[error("invalid model: {0}")]
    Invalid(#[from] ModelError),
    /// The file cannot be read.
    #[cfg(feature = "std")]
    #[error("cannot read {}: {source}", .path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Why a model cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum SaveError {
    /// The model fails [`Model::validate`]; nothing is written.
    #[error("refusing to save an invalid model: {0}")]
    Invalid(#[from] ModelError),
    /// Postcard cannot encode the model.
    #[error("cannot encode the model: {source}")]
    Encode {
        /// The cause.
        source: postcard::Error,
    },
    /// A file operation failed; the destination is untouched.
    #[cfg(feature = "std")]
    #[error("cannot {action} {}: {source}", .path.display())]
    Io {
        /// What was being done, e.g. `"write temporary file"`.
        action: &'static str,
        /// The file concerned.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Shows bytes as hex and as an escaped string, e.g. `4d 4d ("MM")`.
struct Bytes<'a>(&'a [u8]);

impl fmt::Display for Bytes<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, b) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{b:02x}")?;
        }
        f.write_str(" (\"")?;
        for &b in self.0 {
            write!(f, "{}", core::ascii::escape_default(b))?;
        }
        f.write_str("\")")
    }
}

/// Encodes a valid model as a complete `.mmae` file.
pub fn to_bytes(model: &Model) -> Result<Vec<u8>, SaveError> {
    model.validate()?;
    let payload = crate::wire::encode(model).map_err(|source| SaveError::Encode { source })?;
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len() + TRAILER_LEN);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    Ok(out)
}

/// Decodes and validates a complete `.mmae` file.
pub fn from_bytes(bytes: &[u8]) -> Result<Model, LoadError> {
    let len = bytes.len() as u64;
    let magic_len = bytes.len().min(MAGIC.len());
    if bytes[..magic_len] != MAGIC[..magic_len] {
        return Err(LoadError::BadMagic { found: bytes[..magic_len].to_vec() });
    }
    // The version is read before the rest of the header so that a newer format with a
    // different header is reported as such rather than as damage.
    let version = match bytes.get(8..10) {
        Some(v) => u16::from_le_bytes([v[0], v[1]]),
        None => FORMAT_VERSION,
    };
    if version != FORMAT_VERSION && version != FORMAT_VERSION_F32_ONLY {
        return Err(LoadError::UnsupportedVersion { found: version });
    }
    let Some(length) = bytes.get(10..HEADER_LEN) else {
        return Err(LoadError::Truncated { part: "header", needed: HEADER_LEN as u64, found: len });
    };
    let mut length_bytes = [0u8; 8];
    length_bytes.copy_from_slice(length);
    let payload_len = u64::from_le_bytes(length_bytes);
    let needed = payload_len.saturating_add((HEADER_LEN + TRAILER_LEN) as u64);
    if len < needed {
        return Err(LoadError::Truncated { part: "payload and checksum", needed, found: len });
    }
    // `needed <= len`, so these fit in usize.
    let payload_end = HEADER_LEN + payload_len as usize;
    let payload = &bytes[HEADER_LEN..payload_end];
    let mut crc_bytes = [0u8; 4];
    crc_bytes.copy_from_slice(&bytes[payload_end..payload_end + TRAILER_LEN]);
    let stored = u32::from_le_bytes(crc_bytes);
    let computed = crc32fast::hash(payload);
    if stored != computed {
        return Err(LoadError::Checksum { stored, computed });
    }
    if len > needed {
        return Err(LoadError::TrailingBytes { count: len - needed });
    }
    let decoded = if version == FORMAT_VERSION_F32_ONLY {
        postcard::take_from_bytes::<Model>(payload)
    } else {
        crate::wire::decode(payload)
    };
    let (model, rest) = decoded.map_err(|source| LoadError::Decode { source })?;
    if !rest.is_empty() {
        return Err(LoadError::PayloadTrailingBytes { count: rest.len() });
    }
    model.validate()?;
    Ok(model)
}

#[cfg(feature = "std")]
mod io {
    use std::format;
    use std::fs::{self, File, OpenOptions};
    use std::io::Write;
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicU32, Ordering};

    use super::{LoadError, SaveError, from_bytes, to_bytes};
    use crate::model::Model;

    /// Reads and validates a `.mmae` file.
    pub fn load_path(path: impl AsRef<Path>) -> Result<Model, LoadError> {
        let path = path.as_ref();
        let bytes = fs::read(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
        from_bytes(&bytes)
    }

    /// Validates a model and writes it to `path`, replacing any file there.
    ///
    /// The bytes go to a temporary file in the same folder, are flushed to disk and the file is
    /// then renamed over `path`, so `path` holds either the old or the new model, never part of
    /// one.
    pub fn save_path(path: impl AsRef<Path>, model: &Model) -> Result<(), SaveError> {
        let path = path.as_ref();
        let bytes = to_bytes(model)?;
        let (mut file, tmp) = create_temp(path)?;
        let written = file.write_all(&bytes).and_then(|()| file.sync_all());
        drop(file);
        if let Err(source) = written {
            let _ = fs::remove_file(&tmp);
            return Err(SaveError::Io { action: "write temporary file", path: tmp, source });
        }
        if let Err(source) = fs::rename(&tmp, path) {
            let _ = fs::remove_file(&tmp);
            return Err(SaveError::Io { action: "rename temporary file to", path: path.to_path_buf(), source });
        }
        sync_parent(path);
        Ok(())
    }

    /// Distinguishes temporary files of concurrent saves within one process.
    static COUNTER: AtomicU32 = AtomicU32::new(0);

    fn create_temp(path: &Path) -> Result<(File, PathBuf), SaveError> {
        let Some(name) = path.file_name() else {
            return Err(SaveError::Io {
                action: "save to",
                path: path.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path does not name a file"),
            });
        };
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let mut attempt = 0;
        loop {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let tmp = dir.join(format!(".{}.{}-{n}.tmp", name.to_string_lossy(), std::process::id()));
            match OpenOptions::new().write(true).create_new(true).open(&tmp) {
                Ok(file) => return Ok((file, tmp)),
                // A stale file from a crashed run with the same pid: try the next name.
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt < 16 => {
                    attempt += 1;
                }
                Err(source) => {
                    return Err(SaveError::Io { action: "create temporary file", path: tmp, source });
                }
            }
        }
    }

    /// Makes the rename itself durable; best effort, as not every platform can sync a folder.
    fn sync_parent(path: &Path) {
        #[cfg(unix)]
        {
            let dir = match path.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            if let Ok(d) = File::open(dir) {
                let _ = d.sync_all();
            }
        }
        #[cfg(not(unix))]
        let _ = path;
    }
}

#[cfg(feature = "std")]
pub use io::{load_path, save_path};
