//! Loading and saving ROS map_server maps.

use glam::DVec2;
use mmae_sim::mapserver::{self, MapError};
use mmae_sim::{Grid, Pose};
use std::path::{Path, PathBuf};

fn yaml_text(image: &str, extra: &str) -> String {
    format!(
        "image: {image}\nresolution: 0.1\norigin: [-1.0, 2.0, 0.0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}"
    )
}

fn write_map(dir: &Path, image: &str, extra: &str) -> PathBuf {
    let yaml = dir.join("map.yaml");
    std::fs::write(&yaml, yaml_text(image, extra)).unwrap();
    yaml
}

/// Occupancy of image pixel (x, y), y counted from the top as in the image.
fn occupied_px(grid: &Grid, x: usize, y: usize) -> bool {
    grid.is_occupied(x as i64, (grid.height() - 1 - y) as i64)
}

/// A 3 x 2 P5 image: top row black, mid grey, white; bottom row 205, 206, 89.
fn p5_bytes() -> Vec<u8> {
    let mut bytes = b"P5\n# a comment\n3 2\n255\n".to_vec();
    bytes.extend_from_slice(&[0, 128, 255, 205, 206, 89]);
    bytes
}

#[test]
fn pgm_p5_rows_are_flipped_and_thresholds_applied() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.pgm"), p5_bytes()).unwrap();
    let grid = mapserver::load(&write_map(dir.path(), "m.pgm", "negate: 0\n")).unwrap();
    assert_eq!((grid.width(), grid.height()), (3, 2));
    // Top row: black occupied, grey unknown (occupied), white free.
    assert!(occupied_px(&grid, 0, 0));
    assert!(occupied_px(&grid, 1, 0));
    assert!(!occupied_px(&grid, 2, 0));
    // Bottom row: 205 is just inside the unknown band, 206 just free, 89 just occupied.
    assert!(occupied_px(&grid, 0, 1));
    assert!(!occupied_px(&grid, 1, 1));
    assert!(occupied_px(&grid, 2, 1));
    // The top row of the image is the grid's top row (largest y).
    assert!(!grid.is_occupied(2, 1));
}

#[test]
fn pgm_p2_ascii_with_smaller_maxval() {
    let dir = tempfile::tempdir().unwrap();
    // maxval 15 is scaled to 255: 0 -> 0, 15 -> 255, 8 -> 136 (unknown).
    std::fs::write(dir.path().join("m.pgm"), "P2\n3 1\n15\n0 15 8\n").unwrap();
    let grid = mapserver::load(&write_map(dir.path(), "m.pgm", "negate: 0\n")).unwrap();
    assert_eq!((grid.width(), grid.height()), (3, 1));
    assert!(grid.is_occupied(0, 0));
    assert!(!grid.is_occupied(1, 0));
    assert!(grid.is_occupied(2, 0));
}

#[test]
fn negate_makes_black_free() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.pgm"), p5_bytes()).unwrap();
    for negate in ["negate: 1\n", "negate: true\n"] {
        let grid = mapserver::load(&write_map(dir.path(), "m.pgm", negate)).unwrap();
        assert!(!occupied_px(&grid, 0, 0), "{negate}: black is free");
        assert!(occupied_px(&grid, 2, 0), "{negate}: white is occupied");
        assert!(occupied_px(&grid, 1, 0), "{negate}: grey stays unknown");
    }
}

#[test]
fn thresholds_from_the_yaml_move_the_unknown_band() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.pgm"), p5_bytes()).unwrap();
    let yaml = dir.path().join("map.yaml");
    // Grey 128 has p = 0.498: free below free_thresh 0.5.
    std::fs::write(
        &yaml,
        "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.9\nfree_thresh: 0.5\n",
    )
    .unwrap();
    let grid = mapserver::load(&yaml).unwrap();
    assert!(!occupied_px(&grid, 1, 0));
    // 89 (p = 0.651) is no longer above occupied_thresh 0.9, so it is unknown, still occupied.
    assert!(occupied_px(&grid, 2, 1));
}

#[test]
fn origin_is_the_lower_left_corner() {
    let dir = tempfile::tempdir().unwrap();
    // 4 x 3 image, all white but the top-right pixel.
    let mut bytes = b"P5\n4 3\n255\n".to_vec();
    bytes.extend_from_slice(&[255, 255, 255, 0, 255, 255, 255, 255, 255, 255, 255, 255]);
    std::fs::write(dir.path().join("m.pgm"), bytes).unwrap();
    let grid = mapserver::load(&write_map(dir.path(), "m.pgm", "")).unwrap();
    assert_eq!(grid.origin(), DVec2::new(-1.0, 2.0));
    assert_eq!(grid.resolution(), 0.1);
    // Origin -1, 2 at 0.1 m/px: the top-right pixel covers [-0.7, -0.6] x [2.2, 2.3].
    assert!(grid.is_occupied_at(DVec2::new(-0.65, 2.25)));
    assert!(!grid.is_occupied_at(DVec2::new(-0.75, 2.25)));
    assert!(!grid.is_occupied_at(DVec2::new(-0.65, 2.15)));
    assert_eq!(grid.cell_of(DVec2::new(-0.95, 2.05)), (0, 0));
    assert!(!grid.is_occupied_at(DVec2::new(-0.95, 2.05)));
    assert!(grid.is_occupied_at(DVec2::new(-1.05, 2.05)), "outside the map is occupied");
}

#[test]
fn png_rgba_averages_channels() {
    let dir = tempfile::tempdir().unwrap();
    let pixels: [[u8; 4]; 4] = [
        [0, 0, 0, 255],       // black: occupied
        [255, 255, 255, 255], // white: free
        [255, 0, 0, 255],     // red: mean 127.5, unknown
        [255, 255, 255, 0],   // transparent white: alpha counts, mean 191.25, unknown
    ];
    let image = image::RgbaImage::from_fn(4, 1, |x, _| image::Rgba(pixels[x as usize]));
    image.save(dir.path().join("m.png")).unwrap();
    let grid = mapserver::load(&write_map(dir.path(), "m.png", "negate: 0\n")).unwrap();
    let occ: Vec<bool> = (0..4).map(|i| grid.is_occupied(i, 0)).collect();
    assert_eq!(occ, [true, false, true, true]);

    // In scale mode alpha is left out: transparent white is free.
    let grid = mapserver::load(&write_map(dir.path(), "m.png", "mode: scale\n")).unwrap();
    assert!(!grid.is_occupied(3, 0));

    // RGB and grey PNGs load too.
    let rgb = image::RgbImage::from_fn(2, 1, |x, _| image::Rgb(if x == 0 { [0, 0, 0] } else { [250, 240, 230] }));
    rgb.save(dir.path().join("rgb.png")).unwrap();
    let grid = mapserver::load(&write_map(dir.path(), "rgb.png", "")).unwrap();
    assert!(grid.is_occupied(0, 0) && !grid.is_occupied(1, 0));
}

#[test]
fn absolute_image_path_is_used_as_is() {
    let dir = tempfile::tempdir().unwrap();
    let other = tempfile::tempdir().unwrap();
    let image = other.path().join("m.pgm");
    std::fs::write(&image, p5_bytes()).unwrap();
    let grid = mapserver::load(&write_map(dir.path(), image.to_str().unwrap(), "")).unwrap();
    assert_eq!(grid.width(), 3);
}

#[test]
fn errors_name_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.pgm"), p5_bytes()).unwrap();
    let yaml = dir.path().join("map.yaml");
    let err_of = |text: &str| {
        std::fs::write(&yaml, text).unwrap();
        mapserver::load(&yaml).unwrap_err()
    };
    let good = yaml_text("m.pgm", "");

    let e = err_of(&good.replace("resolution: 0.1\n", ""));
    assert!(matches!(e, MapError::MissingField { field: "resolution", .. }), "{e}");
    assert!(e.to_string().contains("map.yaml") && e.to_string().contains("resolution"), "{e}");

    let e = err_of(&good.replace("resolution: 0.1", "resolution: -0.1"));
    assert!(matches!(e, MapError::InvalidField { field: "resolution", .. }), "{e}");
    let e = err_of(&good.replace("resolution: 0.1", "resolution: fine"));
    assert!(matches!(e, MapError::InvalidField { field: "resolution", .. }), "{e}");
    let e = err_of(&good.replace("0.196", "-0.1"));
    assert!(matches!(e, MapError::InvalidField { field: "free_thresh", .. }), "{e}");
    let e = err_of(&good.replace("0.196", "0.8"));
    assert!(matches!(e, MapError::InvalidField { field: "free_thresh", .. }), "{e}");
    let e = err_of(&good.replace("[-1.0, 2.0, 0.0]", "[-1.0, 2.0, 1.57]"));
    assert!(matches!(e, MapError::InvalidField { field: "origin", .. }) && e.to_string().contains("yaw"), "{e}");
    let e = err_of(&format!("{good}mode: colourful\n"));
    assert!(matches!(e, MapError::InvalidField { field: "mode", .. }), "{e}");
    let e = err_of("image: m.pgm\nresolution: [0.1\n");
    assert!(matches!(e, MapError::Syntax { .. }) && e.to_string().contains("map.yaml"), "{e}");

    let e = err_of(&yaml_text("nowhere.pgm", ""));
    assert!(matches!(e, MapError::ImageNotFound { .. }) && e.to_string().contains("nowhere.pgm"), "{e}");

    std::fs::write(dir.path().join("bad.pgm"), b"P5\n3 2\n255\n\x00").unwrap();
    let e = err_of(&yaml_text("bad.pgm", ""));
    assert!(matches!(e, MapError::ImageDecode { .. }) && e.to_string().contains("bad.pgm"), "{e}");

    std::fs::write(dir.path().join("text.png"), b"this is not an image at all").unwrap();
    let e = err_of(&yaml_text("text.png", ""));
    assert!(matches!(e, MapError::UnsupportedImage { .. } | MapError::ImageDecode { .. }), "{e}");

    let mut p16 = b"P5\n1 1\n65535\n".to_vec();
    p16.extend_from_slice(&[0, 0]);
    std::fs::write(dir.path().join("deep.pgm"), p16).unwrap();
    let e = err_of(&yaml_text("deep.pgm", ""));
    assert!(matches!(e, MapError::UnsupportedImage { .. }) && e.to_string().contains("deep.pgm"), "{e}");

    let e = mapserver::load(&dir.path().join("absent.yaml")).unwrap_err();
    assert!(matches!(e, MapError::Read { .. }) && e.to_string().contains("absent.yaml"), "{e}");
}

#[test]
fn save_then_load_reproduces_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (37, 23);
    let occupied: Vec<bool> = (0..w * h).map(|k| (k * 7919 % 13) < 4 || k % w == 0).collect();
    let grid = Grid::new(w, h, 0.0333333333, DVec2::new(-0.6166666660, 1.1), occupied).unwrap();
    let yaml = mapserver::save(&grid, &dir.path().join("out"), "room").unwrap();
    assert_eq!(yaml, dir.path().join("out/room.yaml"));
    assert!(dir.path().join("out/room.png").is_file());
    let back = mapserver::load(&yaml).unwrap();
    assert_eq!((back.width(), back.height()), (w, h));
    assert_eq!(back.resolution(), grid.resolution());
    assert_eq!(back.origin(), grid.origin());
    assert_eq!(back.occupancy(), grid.occupancy());

    let yaml = mapserver::save_as(&grid, &dir.path().join("out"), "room-pgm", mapserver::ImageFormat::Pgm).unwrap();
    assert!(std::fs::read(dir.path().join("out/room-pgm.pgm")).unwrap().starts_with(b"P5"));
    let back = mapserver::load(&yaml).unwrap();
    assert_eq!((back.origin(), back.occupancy()), (grid.origin(), grid.occupancy()));

    let err = mapserver::save(&grid, dir.path(), "../escape").unwrap_err().to_string();
    assert!(err.contains("../escape"), "{err}");
}

#[test]
fn complex_map_loads_with_free_start_poses() {
    let Some(yaml) = mmae_sim::shared_worlds::complex_yaml_for_test("complex_map_loads_with_free_start_poses") else {
        return;
    };
    let grid = mapserver::load(&yaml).unwrap();
    assert_eq!((grid.width(), grid.height()), (1200, 1200));
    let size = grid.size_m();
    assert!((size.x - 40.0).abs() < 1e-3 && (size.y - 40.0).abs() < 1e-3, "{size}");
    assert!(grid.centre().length() < 0.01, "centre {}", grid.centre());
    // The paper's Table 2 start poses, pose 3 as corrected in the README.
    let poses = [
        Pose::from_degrees(0.0, 0.0, 45.0),
        Pose::from_degrees(-18.5, 0.0, 0.0),
        Pose::from_degrees(16.0, -14.8, 180.0),
        Pose::from_degrees(-3.0, 13.0, 180.0),
        Pose::from_degrees(15.0, 11.0, 135.0),
        Pose::from_degrees(-18.5, 0.0, -45.0),
        Pose::from_degrees(9.0, 2.0, 0.0),
        Pose::from_degrees(3.0, 18.0, -90.0),
        Pose::from_degrees(-11.0, 13.5, 0.0),
        Pose::from_degrees(-3.5, 7.5, 90.0),
    ];
    for (k, pose) in poses.iter().enumerate() {
        let clearance = grid.clearance_at(pose.position());
        eprintln!("pose {}: clearance {clearance:.3} m", k + 1);
        // Pose 7 lies in a narrow passage with about 0.4 m; the others have more.
        assert!(clearance >= 0.35, "pose {}: {pose:?} has clearance {clearance:.3} m", k + 1);
        assert!(!grid.is_occupied_at(pose.position()));
    }
}
