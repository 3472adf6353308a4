//! Writes the seed corpus of every fuzz target into `corpus/<target>/` (or the folder given as
//! the first argument): small, valid inputs made by the project's own writers and encoders, so
//! that each run starts from files and telegrams as the loaders meet them. Nothing here is
//! committed; `run-all.sh` runs this first.

use mmae_driver_bridge::arcos::StandardSip;
use mmae_driver_bridge::arcos::command::{encode_bare, encode_int, id};
use mmae_driver_bridge::lms200::Units;
use mmae_driver_bridge::lms200::scan::encode_scan;
use mmae_sim::dataset::{DatasetWriter, Frame, Header, SensorInfo};
use mmae_sim::grid::Grid;
use mmae_sim::mapserver::{self, ImageFormat};
use mmae_sim::{BEAMS, Pose, ariamap, poses};
use mmae_weights::{Model, ModelKind, to_bytes};
use std::path::PathBuf;
use std::{env, fs};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env::args().nth(1).unwrap_or_else(|| "corpus".to_string()));
    let mut written = 0usize;
    let mut seed = |target: &str, name: &str, bytes: &[u8]| -> std::io::Result<()> {
        let dir = root.join(target);
        fs::create_dir_all(&dir)?;
        fs::write(dir.join(name), bytes)?;
        written += bytes.len();
        Ok(())
    };

    // LMS200: a scan telegram in each unit, as the scanner sends them.
    let ranges: [f32; BEAMS] = std::array::from_fn(|i| 0.5 + (i % 40) as f32 * 0.1);
    for (name, units) in [("scan-mm", Units::Mm), ("scan-cm", Units::Cm)] {
        let mut out = Vec::new();
        encode_scan(&ranges, units, 0x10, &mut out);
        seed("lms200_parse", name, &out)?;
    }

    // ARCOS: the connection handshake and drive commands a client sends, and a SIP.
    let mut out = Vec::new();
    for command in [id::SYNC0, id::SYNC1, id::SYNC2, id::OPEN] {
        encode_bare(command, &mut out);
    }
    encode_int(id::ENABLE, 1, &mut out);
    encode_int(id::VEL, 300, &mut out);
    encode_int(id::SETRV, -40, &mut out);
    seed("arcos_parse", "session", &out)?;
    let mut out = Vec::new();
    StandardSip::default().encode(&mut out);
    seed("arcos_parse", "sip", &out)?;

    // Weights: tiny valid models of both kinds, one with frame dropout.
    for (name, kind, dropout) in [("mmae", ModelKind::Mmae, true), ("smae", ModelKind::Smae, false)] {
        let model = Model::random_sized(kind, dropout, 3, 2, (2, 2, 1), 7);
        seed("weights_load", name, &to_bytes(&model)?)?;
    }

    // Data sets: a header and two frames, as `mmae record` writes them.
    let header = Header::new("corridor", SensorInfo::lms200(0.01), "sim demonstrator=short seed=7", Some(7));
    let mut writer = DatasetWriter::new(Vec::new(), &header)?;
    for k in 0..2 {
        let frame = Frame { stamp_s: 0.1 * k as f64, ranges_m: ranges, linear_mps: 0.3, angular_rps: -0.1 };
        writer.write_frame(&frame)?;
    }
    seed("dataset_read", "two-frames", &writer.finish()?)?;
    seed("dataset_read", "header-only", &DatasetWriter::new(Vec::new(), &header)?.finish()?)?;

    // Maps: a small room with a pillar, saved by the project's writers.
    let (w, h) = (12usize, 9usize);
    let occupied = (0..w * h)
        .map(|c| (c % w, c / w))
        .map(|(i, j)| i == 0 || j == 0 || i == w - 1 || j == h - 1 || (i, j) == (5, 4));
    let grid = Grid::new(w, h, 0.05, glam::DVec2::new(-0.3, -0.2), occupied.collect())?;
    let tmp = env::temp_dir().join(format!("mmae-fuzz-seeds-{}", std::process::id()));
    for (name, format) in [("png", ImageFormat::Png), ("pgm", ImageFormat::Pgm)] {
        let yaml = mapserver::save_as(&grid, &tmp, name, format)?;
        let image = fs::read(yaml.with_extension(name))?;
        let text = fs::read_to_string(&yaml)?;
        seed("mapserver_load", name, &joined(&text, &image))?;
        if format == ImageFormat::Png {
            let scale = text.replace("mode: trinary", "mode: scale");
            seed("mapserver_load", "png-scale", &joined(&scale, &image))?;
        }
    }
    fs::remove_dir_all(&tmp)?;
    let start = Pose::from_degrees(0.1, 0.15, 90.0);
    seed("ariamap_load", "room", ariamap::format(&grid, &[start]).as_bytes())?;

    // Start poses: the paper's complex world's first few.
    seed("poses_parse", "complex", poses::format(&poses::paper_complex_poses()[..4]).as_bytes())?;

    println!("wrote {written} bytes of seeds into {}", root.display());
    Ok(())
}

/// A map_server input of the `mapserver_load` target: the YAML, a NUL byte, the image.
fn joined(yaml: &str, image: &[u8]) -> Vec<u8> {
    let mut out = yaml.as_bytes().to_vec();
    out.push(0);
    out.extend_from_slice(image);
    out
}
