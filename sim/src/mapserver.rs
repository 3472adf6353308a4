//! ROS map_server maps: a YAML descriptor and a bitmap (PGM or PNG).
//!
//! The descriptor holds `image` (relative to the YAML file's folder, or absolute), `resolution`
//! (metres per pixel), `origin: [x, y, yaw]` (world pose of the lower-left pixel; only a zero yaw
//! is supported), `negate` (0/1 or a boolean; 0 if absent), `occupied_thresh`, `free_thresh` and
//! optionally `mode` (`trinary`, the default, `scale` or `raw`). Other keys are ignored.
//!
//! Every pixel is classified as map_server does it. Its value `v` is the mean of its channels
//! (in `trinary` mode an alpha channel is averaged in with the colour channels, as map_server
//! does; in `scale` and `raw` modes it is left out). With `p = (255 - v) / 255` (or `v / 255`
//! when `negate` is set) the pixel is occupied if `p > occupied_thresh`, free if
//! `p < free_thresh` and unknown otherwise; in `raw` mode only the value 0 (after negation) is
//! free. The grid has no unknown state: **unknown cells count as occupied**, since a robot must
//! not drive where the map does not say it is free.
//!
//! The top row of the image is the top of the map (largest y); the [`Grid`] has row 0 at the
//! bottom, so rows are flipped on load and on save.

use crate::grid::{Grid, GridError};
use glam::DVec2;
use serde_norway::Value;
use std::path::{Path, PathBuf};

/// `occupied_thresh` written by [`save`] (the map_server default).
pub const SAVE_OCCUPIED_THRESH: f64 = 0.65;
/// `free_thresh` written by [`save`] (the map_server default).
pub const SAVE_FREE_THRESH: f64 = 0.196;

/// Errors loading or saving a map.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The YAML file could not be read.
    #[error("cannot read map file {path}: {source}")]
    Read {
        /// The YAML file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The YAML file is not valid YAML or not a mapping.
    #[error("map file {path} is not a valid YAML mapping: {message}")]
    Syntax {
        /// The YAML file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A required field is absent.
    #[error("map file {path} has no '{field}' field")]
    MissingField {
        /// The YAML file.
        path: PathBuf,
        /// The field.
        field: &'static str,
    },
    /// A field has a value that is not allowed.
    #[error("map file {path}: field '{field}' {reason}")]
    InvalidField {
        /// The YAML file.
        path: PathBuf,
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The image named by the YAML file does not exist.
    #[error("map file {path}: image {image} not found")]
    ImageNotFound {
        /// The YAML file.
        path: PathBuf,
        /// The image path, resolved against the YAML file's folder.
        image: PathBuf,
    },
    /// The image exists but could not be decoded.
    #[error("cannot decode map image {image}: {source}")]
    ImageDecode {
        /// The image.
        image: PathBuf,
        /// The cause.
        source: image::ImageError,
    },
    /// The image is in a format or pixel layout that is not supported.
    #[error("map image {image} is not supported: {reason} (expected an 8-bit PGM or PNG)")]
    UnsupportedImage {
        /// The image.
        image: PathBuf,
        /// What is unsupported.
        reason: String,
    },
    /// The image and resolution do not make a valid grid.
    #[error("map file {path} does not make a valid grid: {source}")]
    Grid {
        /// The YAML file.
        path: PathBuf,
        /// The cause.
        source: GridError,
    },
    /// A file could not be written by [`save`].
    #[error("cannot write map file {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The image could not be encoded by [`save`].
    #[error("cannot write map image {path}: {source}")]
    Encode {
        /// The image file.
        path: PathBuf,
        /// The cause.
        source: image::ImageError,
    },
}

/// How pixel values become occupancy (map_server's `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Occupied, free or unknown by the two thresholds; alpha is averaged in.
    Trinary,
    /// As trinary, but values between the thresholds are graded probabilities (occupied here)
    /// and alpha is left out of the mean.
    Scale,
    /// The pixel value is the occupancy itself; only 0 is free.
    Raw,
}

/// The parsed contents of a map_server YAML file.
#[derive(Debug, Clone, PartialEq)]
pub struct MapMeta {
    /// The image path, resolved against the YAML file's folder.
    pub image: PathBuf,
    /// Metres per pixel.
    pub resolution: f64,
    /// World position of the lower-left corner of the lower-left pixel, in metres.
    pub origin: DVec2,
    /// Whether white means occupied.
    pub negate: bool,
    /// Occupancy probability above which a pixel is occupied.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a pixel is free.
    pub free_thresh: f64,
    /// How pixel values are interpreted.
    pub mode: Mode,
}

/// Loads a map_server map (YAML descriptor plus image) into a grid.
pub fn load(yaml: &Path) -> Result<Grid, MapError> {
    let meta = read_meta(yaml)?;
    let (image, has_alpha) = read_image(yaml, &meta.image)?;
    to_grid(&image, has_alpha, &meta, yaml)
}

/// Loads a map from the YAML text and the bytes of its image, as [`load`] does from files (the
/// fuzz target and the tests feed it); `yaml` names the descriptor in errors, and its `image`
/// field names the image in errors only.
pub fn load_from_bytes(text: &str, image: &[u8], yaml: &Path) -> Result<Grid, MapError> {
    let meta = parse_meta(text, yaml)?;
    let reader = image::ImageReader::new(std::io::Cursor::new(image));
    let (image, has_alpha) = decode_image(reader, &meta.image)?;
    to_grid(&image, has_alpha, &meta, yaml)
}

/// Classifies every pixel into the grid (rows flipped).
fn to_grid(image: &image::RgbaImage, has_alpha: bool, meta: &MapMeta, yaml: &Path) -> Result<Grid, MapError> {
    let (width, height) = (image.width() as usize, image.height() as usize);
    let mut occupied = vec![true; width * height];
    for (x, y, pixel) in image.enumerate_pixels() {
        // Image row 0 is the top of the map, grid row 0 the bottom.
        let row = height - 1 - y as usize;
        occupied[row * width + x as usize] = !is_free(pixel.0, has_alpha, meta);
    }
    Grid::new(width, height, meta.resolution, meta.origin, occupied)
        .map_err(|source| MapError::Grid { path: yaml.to_path_buf(), source })
}

/// Reads and checks a map_server YAML file without loading its image.
pub fn read_meta(yaml: &Path) -> Result<MapMeta, MapError> {
    let text = std::fs::read_to_string(yaml).map_err(|source| MapError::Read { path: yaml.to_path_buf(), source })?;
    parse_meta(&text, yaml)
}

/// Parses map_server YAML text; `yaml` names the file in errors and anchors a relative `image`.
pub fn parse_meta(text: &str, yaml: &Path) -> Result<MapMeta, MapError> {
    let path = yaml.to_path_buf();
    let syntax = |message: String| MapError::Syntax { path: path.clone(), message };
    let doc: Value = serde_norway::from_str(text).map_err(|e| syntax(e.to_string()))?;
    if !doc.is_mapping() {
        return Err(syntax("the top level is not a mapping of fields".to_string()));
    }
    let missing = |field| MapError::MissingField { path: path.clone(), field };
    let invalid =
        |field, reason: &str| MapError::InvalidField { path: path.clone(), field, reason: reason.to_string() };
    let number = |field: &'static str| -> Result<f64, MapError> {
        let value = doc.get(field).ok_or_else(|| missing(field))?;
        let v = value.as_f64().ok_or_else(|| invalid(field, "is not a number"))?;
        if v.is_finite() { Ok(v) } else { Err(invalid(field, "is not a finite number")) }
    };

    let image = doc.get("image").ok_or_else(|| missing("image"))?;
    let image =
        image.as_str().filter(|s| !s.trim().is_empty()).ok_or_else(|| invalid("image", "is not a file name"))?;
    let image = Path::new(image.trim());
    let image =
        if image.is_absolute() { image.to_path_buf() } else { yaml.parent().unwrap_or(Path::new("")).join(image) };

    let resolution = number("resolution")?;
    if resolution <= 0.0 {
        return Err(invalid("resolution", &format!("must be positive (metres per pixel), got {resolution}")));
    }

    let origin = doc.get("origin").ok_or_else(|| missing("origin"))?;
    let values: Option<Vec<f64>> = origin
        .as_sequence()
        .map(|s| s.iter().map(|v| v.as_f64().filter(|x| x.is_finite())).collect::<Option<Vec<f64>>>())
        .and_then(|v| v);
    let [x, y, yaw] = values.as_deref().unwrap_or(&[]) else {
        return Err(invalid("origin", "must be [x, y, yaw] with three finite numbers"));
    };
    // A rotated map cannot be represented by an axis-aligned grid.
    if yaw.abs() > 1e-9 {
        return Err(invalid("origin", &format!("has yaw {yaw} rad; only unrotated maps (yaw 0) are supported")));
    }

    let negate = match doc.get("negate") {
        None => false,
        Some(v) => match (v.as_bool(), v.as_i64()) {
            (Some(b), _) => b,
            (_, Some(0)) => false,
            (_, Some(1)) => true,
            _ => return Err(invalid("negate", "must be 0, 1, true or false")),
        },
    };

    let occupied_thresh = number("occupied_thresh")?;
    let free_thresh = number("free_thresh")?;
    if !(0.0..=1.0).contains(&occupied_thresh) {
        return Err(invalid("occupied_thresh", &format!("must lie in 0..1, got {occupied_thresh}")));
    }
    if !(0.0..=1.0).contains(&free_thresh) {
        return Err(invalid("free_thresh", &format!("must lie in 0..1, got {free_thresh}")));
    }
    if free_thresh >= occupied_thresh {
        return Err(invalid(
            "free_thresh",
            &format!("({free_thresh}) must be below occupied_thresh ({occupied_thresh})"),
        ));
    }

    let mode = match doc.get("mode") {
        None => Mode::Trinary,
        Some(v) => match v.as_str().map(str::trim) {
            Some("trinary") => Mode::Trinary,
            Some("scale") => Mode::Scale,
            Some("raw") => Mode::Raw,
            _ => return Err(invalid("mode", "must be 'trinary', 'scale' or 'raw'")),
        },
    };

    Ok(MapMeta { image, resolution, origin: DVec2::new(*x, *y), negate, occupied_thresh, free_thresh, mode })
}

/// Decodes the image, widened to RGBA, and tells whether it had an alpha channel.
fn read_image(yaml: &Path, image: &Path) -> Result<(image::RgbaImage, bool), MapError> {
    if !image.is_file() {
        return Err(MapError::ImageNotFound { path: yaml.to_path_buf(), image: image.to_path_buf() });
    }
    let reader = image::ImageReader::open(image)
        .map_err(|e| MapError::ImageDecode { image: image.to_path_buf(), source: image::ImageError::IoError(e) })?;
    decode_image(reader, image)
}

/// Decodes a PNG or PGM, recognised by its contents, widened to RGBA, and tells whether it had
/// an alpha channel; `image` names it in errors.
fn decode_image<R: std::io::BufRead + std::io::Seek>(
    reader: image::ImageReader<R>,
    image: &Path,
) -> Result<(image::RgbaImage, bool), MapError> {
    let unsupported = |reason: String| MapError::UnsupportedImage { image: image.to_path_buf(), reason };
    let reader = reader
        .with_guessed_format()
        .map_err(|e| MapError::ImageDecode { image: image.to_path_buf(), source: image::ImageError::IoError(e) })?;
    match reader.format() {
        Some(image::ImageFormat::Png | image::ImageFormat::Pnm) => {}
        Some(other) => return Err(unsupported(format!("{other:?} images are not read"))),
        None => return Err(unsupported("the file is neither PNG nor PGM".to_string())),
    }
    let decoded = reader.decode().map_err(|source| match source {
        image::ImageError::Unsupported(e) => unsupported(e.to_string()),
        source => MapError::ImageDecode { image: image.to_path_buf(), source },
    })?;
    use image::DynamicImage as D;
    let has_alpha = match &decoded {
        D::ImageLuma8(_) | D::ImageRgb8(_) => false,
        D::ImageLumaA8(_) | D::ImageRgba8(_) => true,
        other => return Err(unsupported(format!("pixel layout {:?}", other.color()))),
    };
    Ok((decoded.to_rgba8(), has_alpha))
}

/// Whether a pixel is free by the map_server rule (unknown and occupied are not).
fn is_free(rgba: [u8; 4], has_alpha: bool, meta: &MapMeta) -> bool {
    classify(pixel_mean(rgba, has_alpha, meta.mode), meta) == Occupancy::Free
}

/// The occupancy state map_server gives a pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Occupancy {
    /// Free space.
    Free,
    /// Occupied.
    Occupied,
    /// Neither (treated as occupied by [`load`]).
    Unknown,
}

/// Mean pixel value as map_server computes it: grey images have one channel, grey-alpha is
/// widened to RGBA; alpha counts in trinary mode only.
pub fn pixel_mean(rgba: [u8; 4], has_alpha: bool, mode: Mode) -> f64 {
    let [r, g, b, a] = rgba.map(f64::from);
    if has_alpha && mode == Mode::Trinary { (r + g + b + a) / 4.0 } else { (r + g + b) / 3.0 }
}

/// Classifies a mean pixel value (0..=255) with the thresholds, negation and mode of `meta`.
pub fn classify(mean: f64, meta: &MapMeta) -> Occupancy {
    if meta.mode == Mode::Raw {
        let value = if meta.negate { 255.0 - mean } else { mean };
        return if value == 0.0 { Occupancy::Free } else { Occupancy::Occupied };
    }
    let p = if meta.negate { mean / 255.0 } else { (255.0 - mean) / 255.0 };
    if p > meta.occupied_thresh {
        Occupancy::Occupied
    } else if p < meta.free_thresh {
        Occupancy::Free
    } else {
        Occupancy::Unknown
    }
}

/// The bitmap format [`save_as`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    /// 8-bit grey PNG (`<stem>.png`).
    Png,
    /// Binary 8-bit PGM (`<stem>.pgm`), as map_server's map_saver writes.
    Pgm,
}

/// Writes `<stem>.png` (8-bit grey, black = occupied, white = free) and `<stem>.yaml` into `dir`
/// (created if needed) and returns the YAML path; [`load`] of it gives back the same grid. The
/// stem may hold ASCII letters, digits, `-`, `_` and `.` (not first).
pub fn save(grid: &Grid, dir: &Path, stem: &str) -> Result<PathBuf, MapError> {
    save_as(grid, dir, stem, ImageFormat::Png)
}

/// As [`save`], with the bitmap in `format`.
pub fn save_as(grid: &Grid, dir: &Path, stem: &str, format: ImageFormat) -> Result<PathBuf, MapError> {
    let extension = match format {
        ImageFormat::Png => "png",
        ImageFormat::Pgm => "pgm",
    };
    let png = dir.join(format!("{stem}.{extension}"));
    let yaml = dir.join(format!("{stem}.yaml"));
    // The stem goes into the YAML unquoted and must not leave `dir`.
    let plain = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
    if stem.is_empty() || stem.starts_with('.') || !stem.chars().all(plain) {
        return Err(MapError::Write {
            path: yaml,
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("map name '{stem}' must be letters, digits, '-', '_' or '.' (not first)"),
            ),
        });
    }
    std::fs::create_dir_all(dir).map_err(|source| MapError::Write { path: dir.to_path_buf(), source })?;
    let (w, h) = (grid.width(), grid.height());
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(MapError::Write {
            path: png,
            source: std::io::Error::other(format!("grid of {w} x {h} cells is too large for an image")),
        });
    };
    let occupancy = grid.occupancy();
    let image = image::GrayImage::from_fn(w32, h32, |x, y| {
        let row = h - 1 - y as usize;
        image::Luma([if occupancy[row * w + x as usize] { 0 } else { 255 }])
    });
    let encoded = match format {
        ImageFormat::Png => image.save_with_format(&png, image::ImageFormat::Png),
        ImageFormat::Pgm => write_pgm(&image, &png),
    };
    encoded.map_err(|source| MapError::Encode { path: png.clone(), source })?;
    let origin = grid.origin();
    // `{:?}` prints the shortest text that parses back to the same f64, so the round trip is exact.
    let text = format!(
        "image: {stem}.{extension}\nresolution: {:?}\norigin: [{:?}, {:?}, 0.0]\nnegate: 0\noccupied_thresh: {SAVE_OCCUPIED_THRESH}\nfree_thresh: {SAVE_FREE_THRESH}\nmode: trinary\n",
        grid.resolution(),
        origin.x,
        origin.y,
    );
    std::fs::write(&yaml, text).map_err(|source| MapError::Write { path: yaml.clone(), source })?;
    Ok(yaml)
}

/// A binary PGM (P5): the image crate's default PNM output is PAM (P7), which map_server's
/// image loader does not read.
fn write_pgm(image: &image::GrayImage, path: &Path) -> Result<(), image::ImageError> {
    use image::ImageEncoder;
    use image::codecs::pnm::{PnmEncoder, PnmSubtype, SampleEncoding};
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    PnmEncoder::new(file).with_subtype(PnmSubtype::Graymap(SampleEncoding::Binary)).write_image(
        image.as_raw(),
        image.width(),
        image.height(),
        image::ExtendedColorType::L8,
    )
}

#[cfg(test)]
#[cfg(test)]
mod tests {
    use super::*;

    fn meta(negate: bool, mode: Mode) -> MapMeta {
        MapMeta {
            image: PathBuf::from("m.png"),
            resolution: 0.05,
            origin: DVec2::ZERO,
            negate,
            occupied_thresh: 0.65,
            free_thresh: 0.196,
            mode,
        }
    }

    #[test]
    fn thresholds_split_free_unknown_occupied() {
        let m = meta(false, Mode::Trinary);
        // p = (255 - v) / 255: v = 206 gives 0.192 (free), 205 gives 0.19608 (unknown),
        // 90 gives 0.647 (unknown), 89 gives 0.651 (occupied).
        assert_eq!(classify(255.0, &m), Occupancy::Free);
        assert_eq!(classify(206.0, &m), Occupancy::Free);
        assert_eq!(classify(205.0, &m), Occupancy::Unknown);
        assert_eq!(classify(128.0, &m), Occupancy::Unknown);
        assert_eq!(classify(90.0, &m), Occupancy::Unknown);
        assert_eq!(classify(89.0, &m), Occupancy::Occupied);
        assert_eq!(classify(0.0, &m), Occupancy::Occupied);
    }

    #[test]
    fn negate_swaps_black_and_white() {
        let m = meta(true, Mode::Trinary);
        assert_eq!(classify(0.0, &m), Occupancy::Free);
        assert_eq!(classify(49.0, &m), Occupancy::Free);
        assert_eq!(classify(50.0, &m), Occupancy::Unknown);
        assert_eq!(classify(255.0, &m), Occupancy::Occupied);
    }

    #[test]
    fn alpha_counts_in_trinary_mode_only() {
        assert_eq!(pixel_mean([0, 0, 0, 255], true, Mode::Trinary), 63.75);
        assert_eq!(pixel_mean([0, 0, 0, 255], true, Mode::Scale), 0.0);
        assert_eq!(pixel_mean([30, 60, 90, 0], false, Mode::Trinary), 60.0);
    }

    #[test]
    fn raw_mode_frees_only_zero() {
        let m = meta(false, Mode::Raw);
        assert_eq!(classify(0.0, &m), Occupancy::Free);
        assert_eq!(classify(1.0, &m), Occupancy::Occupied);
        assert_eq!(classify(255.0, &meta(true, Mode::Raw)), Occupancy::Free);
    }

    #[test]
    fn meta_fields_are_checked() {
        let y = Path::new("/maps/a.yaml");
        let ok = "image: a.pgm\nresolution: 0.05\norigin: [-1, 2.5, 0]\nnegate: true\noccupied_thresh: 0.65\nfree_thresh: 0.2\n";
        let m = parse_meta(ok, y).unwrap();
        assert_eq!(m.image, PathBuf::from("/maps/a.pgm"));
        assert_eq!(m.origin, DVec2::new(-1.0, 2.5));
        assert!(m.negate);
        assert_eq!(m.mode, Mode::Trinary);
        let err = |text: &str| parse_meta(text, y).unwrap_err().to_string();
        let e = err(&ok.replace("0.05", "0"));
        assert!(e.contains("resolution") && e.contains("a.yaml"), "{e}");
        assert!(err(&ok.replace("[-1, 2.5, 0]", "[-1, 2.5, 0.3]")).contains("yaw"));
        assert!(err(&ok.replace("[-1, 2.5, 0]", "[-1, 2.5]")).contains("origin"));
        assert!(err(&ok.replace("free_thresh: 0.2", "free_thresh: 0.7")).contains("free_thresh"));
        assert!(err(&ok.replace("0.65", "1.5")).contains("occupied_thresh"));
        assert!(err(&ok.replace("negate: true", "negate: 2")).contains("negate"));
        assert!(err(&format!("{ok}mode: fancy\n")).contains("mode"));
        assert!(err(&ok.replace("image: a.pgm\n", "")).contains("'image'"));
        assert!(matches!(parse_meta("image: [", y), Err(MapError::Syntax { .. })));
        assert!(matches!(parse_meta("- 1\n- 2\n", y), Err(MapError::Syntax { .. })));
        assert_eq!(parse_meta(&format!("{ok}mode: scale\n"), y).unwrap().mode, Mode::Scale);
    }
}
