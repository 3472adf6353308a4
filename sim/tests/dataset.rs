//! The data set format through the public API only, as the CLI and the training crate use it.

use mmae_sim::BEAMS;
use mmae_sim::dataset::{Dataset, DatasetReadError, DatasetReader, DatasetWriter, Frame, Header, SensorInfo};

fn frame(i: usize) -> Frame {
    let mut f = Frame::zeroed();
    f.stamp_s = i as f64 * 0.1;
    f.ranges_m = std::array::from_fn(|b| 1.0 + (b % 10) as f32 * 0.5 + i as f32 * 0.001);
    f.linear_mps = 0.4;
    f.angular_rps = 0.01 * i as f32;
    f
}

#[test]
fn streaming_write_then_iterate() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mmds");
    let header = Header::new("endless", SensorInfo::lms200(0.005), "sim demonstrator=short seed=7", Some(7));
    let mut writer = DatasetWriter::create(&path, &header).expect("create");
    for i in 0..50 {
        writer.write_frame(&frame(i)).expect("frame");
    }
    assert_eq!(writer.frames_written(), 50);
    let digest = writer.digest();
    writer.finish().expect("finish");

    let reader = DatasetReader::open_path(&path).expect("open");
    assert_eq!(reader.header(), &header);
    assert_eq!(reader.header().sensor.beams as usize, BEAMS);
    let frames: Vec<Frame> = reader.collect::<Result<_, _>>().expect("frames");
    assert_eq!(frames, (0..50).map(frame).collect::<Vec<_>>());

    let data = Dataset::read(&path).expect("read");
    assert_eq!(data.digest(), digest);
    let copy = dir.path().join("copy.mmds");
    data.write(&copy).expect("write");
    assert_eq!(std::fs::read(&copy).expect("copy"), std::fs::read(&path).expect("original"));
}

#[test]
fn recovering_a_file_cut_mid_frame() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("crashed.mmds");
    let data = Dataset {
        header: Header::new("short", SensorInfo::lms200(0.0), "robot", None),
        frames: (0..10).map(frame).collect(),
    };
    data.write(&path).expect("write");
    let bytes = std::fs::read(&path).expect("read");
    std::fs::write(&path, &bytes[..bytes.len() - 100]).expect("cut");

    assert!(matches!(Dataset::read(&path), Err(DatasetReadError::TruncatedFrame { .. })));
    let (got, damage) = Dataset::read_recovering(&path).expect("header intact");
    assert_eq!(got.frames, data.frames[..9]);
    let damage = damage.expect("damage reported");
    assert_eq!(damage.frame_index(), Some(9));
    assert!(damage.to_string().contains("crashed.mmds: frame 9 at byte"), "{damage}");
}

#[test]
fn stream_errors_can_be_named() {
    let err = DatasetReader::open(&b"MMAEDS"[..]).expect_err("truncated");
    let err = err.with_path("piped.mmds");
    assert!(matches!(err, DatasetReadError::TruncatedHeader { needed: 8, available: 6, .. }));
    assert_eq!(err.to_string(), "piped.mmds: magic at byte 0: truncated header: needs 8 bytes, only 6 available");
}
