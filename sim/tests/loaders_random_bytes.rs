//! The loaders the fuzz targets in `fuzz/` feed, fed random and mutated bytes on stable, so that
//! CI exercises the same entry points: the `.mmds` reader, the map_server loader from bytes, the
//! ARIA `.map` parser and rasteriser, and the `.poses` reader. None may panic, and what loads
//! must hold the invariants the fuzz targets check.

use glam::DVec2;
use mmae_sim::ariamap::{self, RasterOptions};
use mmae_sim::dataset::{DatasetReader, DatasetWriter, Frame, Header, MAGIC, SensorInfo};
use mmae_sim::grid::Grid;
use mmae_sim::mapserver::{self, ImageFormat};
use mmae_sim::{BEAMS, Pose, poses};
use proptest::prelude::*;
use std::path::Path;

/// Cases per property: a few thousand random inputs each, a second or two in all.
const CASES: u32 = 2000;

/// A real `.mmds` file: a header and three frames.
fn dataset_bytes() -> Vec<u8> {
    let header = Header::new("corridor", SensorInfo::lms200(0.01), "sim seed=3", Some(3));
    let mut writer = DatasetWriter::new(Vec::new(), &header).unwrap();
    for k in 0..3 {
        let ranges: [f32; BEAMS] = std::array::from_fn(|i| 0.2 + ((i + k) % 50) as f32 * 0.1);
        writer
            .write_frame(&Frame { stamp_s: 0.1 * k as f64, ranges_m: ranges, linear_mps: 0.2, angular_rps: 0.1 })
            .unwrap();
    }
    writer.finish().unwrap()
}

/// Recomputes the CRC-32 of every record that fits, so that a mutation reaches the decoders.
fn fit_crcs(bytes: &mut [u8]) {
    let mut at = MAGIC.len();
    while let Some(field) = bytes.get(at..at + 4) {
        let len = u32::from_le_bytes(field.try_into().unwrap()) as usize;
        let Some(end) = (at + 4).checked_add(len).filter(|end| end + 4 <= bytes.len()) else { return };
        let crc = crc32fast::hash(&bytes[at + 4..end]);
        bytes[end..end + 4].copy_from_slice(&crc.to_le_bytes());
        at = end + 4;
    }
}

/// Reads every frame; checks the invariants of the `dataset_read` fuzz target.
fn read_all(bytes: &[u8]) -> Option<u64> {
    let mut reader = DatasetReader::open(bytes).ok()?;
    assert!(reader.header().validate().is_ok());
    loop {
        match reader.next_frame() {
            Ok(Some(frame)) => assert_eq!(frame.first_invalid(), None),
            Ok(None) => {
                assert_eq!(reader.offset(), bytes.len() as u64);
                return Some(reader.frames_read());
            }
            Err(_) => {
                assert!(reader.offset() < bytes.len() as u64);
                return Some(reader.frames_read());
            }
        }
    }
}

/// Byte edits: (position, new value) pairs applied modulo the length.
fn edits() -> impl Strategy<Value = Vec<(usize, u8)>> {
    prop::collection::vec((any::<usize>(), any::<u8>()), 1..8)
}

#[test]
fn dataset_reader_reads_the_real_file_whole() {
    let bytes = dataset_bytes();
    assert_eq!(read_all(&bytes), Some(3));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn dataset_reader_survives_random_bytes(mut bytes in prop::collection::vec(any::<u8>(), 0..2000)) {
        read_all(&bytes);
        // Most random inputs stop at the magic; with it, they reach the record framing.
        let n = bytes.len().min(MAGIC.len());
        bytes[..n].copy_from_slice(&MAGIC[..n]);
        read_all(&bytes);
    }

    #[test]
    fn dataset_reader_survives_edited_files(edits in edits(), cut in any::<usize>()) {
        let mut bytes = dataset_bytes();
        for (at, value) in edits {
            let at = at % bytes.len();
            bytes[at] = value;
        }
        fit_crcs(&mut bytes);
        read_all(&bytes);
        read_all(&bytes[..cut % (bytes.len() + 1)]);
    }
}

/// A small room as the project saves it: (YAML text, image bytes) in `format`.
fn saved_map(format: ImageFormat) -> (String, Vec<u8>, Grid) {
    let (w, h) = (7usize, 5usize);
    let occupied = (0..w * h).map(|c| (c % w, c / w)).map(|(i, j)| i == 0 || j == 0 || (i, j) == (3, 2)).collect();
    let grid = Grid::new(w, h, 0.1, DVec2::new(-1.0, 0.5), occupied).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let yaml = mapserver::save_as(&grid, dir.path(), "room", format).unwrap();
    let extension = match format {
        ImageFormat::Png => "png",
        ImageFormat::Pgm => "pgm",
    };
    let image = std::fs::read(yaml.with_extension(extension)).unwrap();
    (std::fs::read_to_string(&yaml).unwrap(), image, grid)
}

/// Loads from bytes; checks the invariants of the `mapserver_load` fuzz target.
fn load_map(text: &str, image: &[u8]) {
    let yaml = Path::new("mem/map.yaml");
    let Ok(grid) = mapserver::load_from_bytes(text, image, yaml) else { return };
    let meta = mapserver::parse_meta(text, yaml).unwrap();
    let (w, h) =
        image::ImageReader::new(std::io::Cursor::new(image)).with_guessed_format().unwrap().into_dimensions().unwrap();
    assert_eq!((grid.width(), grid.height()), (w as usize, h as usize));
    assert_eq!((grid.resolution(), grid.origin()), (meta.resolution, meta.origin));
}

#[test]
fn mapserver_from_bytes_matches_the_files() {
    for format in [ImageFormat::Png, ImageFormat::Pgm] {
        let (text, image, grid) = saved_map(format);
        let loaded = mapserver::load_from_bytes(&text, &image, Path::new("mem/room.yaml")).unwrap();
        assert_eq!((loaded.width(), loaded.height()), (grid.width(), grid.height()));
        assert_eq!(loaded.occupancy(), grid.occupancy(), "{format:?}");
        assert_eq!((loaded.resolution(), loaded.origin()), (grid.resolution(), grid.origin()));
    }
}

#[test]
fn mapserver_from_bytes_names_the_files_in_errors() {
    let (text, _, _) = saved_map(ImageFormat::Png);
    let err = mapserver::load_from_bytes(&text, b"GIF89a", Path::new("mem/room.yaml")).unwrap_err();
    assert!(err.to_string().contains("mem/room.png"), "{err}");
    let err = mapserver::load_from_bytes("resolution: 1\n", &[], Path::new("mem/room.yaml")).unwrap_err();
    assert!(err.to_string().contains("mem/room.yaml") && err.to_string().contains("'image'"), "{err}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn mapserver_survives_random_bytes(text in "\\PC{0,200}", image in prop::collection::vec(any::<u8>(), 0..600)) {
        load_map(&text, &image);
        let (yaml, _, _) = saved_map(ImageFormat::Pgm);
        load_map(&yaml, &image);
    }

    #[test]
    fn mapserver_survives_edited_images(edits in edits(), cut in any::<usize>(), png in any::<bool>()) {
        let (text, mut image, _) = saved_map(if png { ImageFormat::Png } else { ImageFormat::Pgm });
        for (at, value) in edits {
            let at = at % image.len();
            image[at] = value;
        }
        load_map(&text, &image);
        load_map(&text, &image[..cut % (image.len() + 1)]);
    }
}

/// Parses, rasterises and finds start poses; checks the invariants of the `ariamap_load` target.
fn load_aria(bytes: &[u8]) {
    let path = Path::new("mem.map");
    let Ok(map) = ariamap::parse(&String::from_utf8_lossy(bytes), path) else { return };
    let Ok(grid) = map.rasterise(&RasterOptions { resolution_m: 0.5, margin_m: 0.5 }, path) else { return };
    for p in &map.points {
        assert!(grid.is_occupied_at(*p), "{p}");
    }
    for pose in map.start_poses(&grid) {
        assert!(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn ariamap_survives_random_bytes(mut bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        load_aria(&bytes);
        let mut with_intro = b"2D-Map\n".to_vec();
        with_intro.append(&mut bytes);
        load_aria(&with_intro);
    }

    #[test]
    fn ariamap_survives_edited_maps(edits in edits()) {
        let (_, _, grid) = saved_map(ImageFormat::Pgm);
        let mut bytes = ariamap::format(&grid, &[Pose::from_degrees(-0.5, 0.8, 30.0)]).into_bytes();
        for (at, value) in edits {
            let at = at % bytes.len();
            bytes[at] = value;
        }
        load_aria(&bytes);
    }

    #[test]
    fn poses_survive_random_text(text in "([-+0-9.eE, #\n]|\\PC){0,300}") {
        let path = Path::new("mem.poses");
        if let Ok(list) = poses::parse(&text, path) {
            prop_assert!(list.iter().all(|p| p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()));
            let again = poses::parse(&poses::format(&list), path).expect("what format writes parses");
            prop_assert_eq!(again.len(), list.len());
        }
    }

    #[test]
    fn poses_written_read_back(list in prop::collection::vec((-1e6f64..1e6, -1e6f64..1e6, -720.0f64..720.0), 0..20)) {
        let list: Vec<Pose> = list.into_iter().map(|(x, y, deg)| Pose::from_degrees(x, y, deg)).collect();
        let path = Path::new("mem.poses");
        let again = poses::parse(&poses::format(&list), path).unwrap();
        prop_assert_eq!(again.len(), list.len());
        for (a, b) in again.iter().zip(&list) {
            prop_assert!((a.x - b.x).abs() <= 5e-4 && (a.y - b.y).abs() <= 5e-4);
        }
    }
}
