//! Replay of a recorded data set in place of the scanner, on a simulated clock, and the daemon
//! replaying one over iceoryx2.

use std::cell::RefCell;
use std::path::Path;
use std::process::{Command, Stdio};
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use mmae_driver_bridge::laser_driver::{Outputs, Replay};
use mmae_ipc::{Clock, LaserScan, LifecycleState, NodeStatus, Services, SimClock, open_scan, scan_flags};
use mmae_dataset::{DatasetWriter, Frame, Header, SensorInfo};

const MS: u64 = 1_000_000;

/// Beam 1 of frame `i`: counts up, so frames can be told apart.
fn beam1(i: usize) -> f32 {
    i as f32 * 0.1
}

/// Writes `frames` frames 0.1 s apart: beam 0 at the sensor's maximum (nothing hit), beam 1
/// counting up.
fn write_dataset(path: &Path, frames: usize) {
    let header = Header::new("test-corridor", SensorInfo::lms200(0.0), "test", Some(1));
    let mut writer = DatasetWriter::create(path, &header).unwrap();
    for i in 0..frames {
        let mut frame = Frame::zeroed();
        frame.stamp_s = 12.0 + i as f64 * 0.1;
        frame.ranges_m = [2.0; 181];
        frame.ranges_m[0] = 10.0;
        frame.ranges_m[1] = beam1(i);
        writer.write_frame(&frame).unwrap();
    }
    writer.finish().unwrap();
}

struct Recorder {
    scans: Rc<RefCell<Vec<LaserScan>>>,
    statuses: Rc<RefCell<Vec<NodeStatus>>>,
    stop: Arc<AtomicBool>,
    stop_after: usize,
}

impl Outputs for Recorder {
    fn scan(&mut self, scan: &LaserScan) -> Result<(), String> {
        self.scans.borrow_mut().push(*scan);
        if self.scans.borrow().len() >= self.stop_after {
            self.stop.store(true, Ordering::Relaxed);
        }
        Ok(())
    }

    fn status(&mut self, status: &NodeStatus, _summary: &str) -> Result<(), String> {
        self.statuses.borrow_mut().push(*status);
        Ok(())
    }
}

fn replay(path: &Path, looping: bool, stop_after: usize) -> (Vec<LaserScan>, Vec<NodeStatus>) {
    let clock = SimClock::new(5_000 * MS);
    let stop = Arc::new(AtomicBool::new(false));
    let scans = Rc::new(RefCell::new(Vec::new()));
    let statuses = Rc::new(RefCell::new(Vec::new()));
    let outputs =
        Recorder { scans: Rc::clone(&scans), statuses: Rc::clone(&statuses), stop: Arc::clone(&stop), stop_after };
    let sleeper = clock.clone();
    let sleep = Box::new(move |d: Duration| sleeper.advance(d.as_nanos() as u64));
    let mut replay = Replay::new(path, looping, outputs, clock, sleep, stop, Duration::from_secs(1));
    replay.run().unwrap();
    drop(replay);
    let s = scans.borrow().clone();
    let t = statuses.borrow().clone();
    (s, t)
}

#[test]
fn laser_driver_replay_paces_frames_by_their_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mmds");
    write_dataset(&path, 25);
    let (scans, statuses) = replay(&path, false, usize::MAX);
    assert_eq!(scans.len(), 25);
    for (i, s) in scans.iter().enumerate() {
        assert_eq!(s.seq, i as u64 + 1);
        assert_eq!(s.ranges_m[1], beam1(i));
        assert_eq!(s.flags, scan_flags::FROM_REPLAY, "10 m is the sensor's maximum: a valid beam");
        assert_eq!(s.range_max_m, 10.0);
        s.validate().unwrap();
    }
    for w in scans.windows(2) {
        let dt = (w[1].stamp_ns - w[0].stamp_ns) as f64 / 1e6;
        assert!((dt - 100.0).abs() < 1e-3, "{dt} ms");
    }
    assert_eq!(statuses.last().unwrap().state(), Ok(LifecycleState::Stopped));
    assert_eq!(statuses.last().unwrap().messages_out, 25);
    assert!(statuses.len() >= 3, "a report at start, about once a second, and at the end");
}

#[test]
fn laser_driver_replay_loops_until_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short.mmds");
    write_dataset(&path, 4);
    let (scans, _) = replay(&path, true, 10);
    assert_eq!(scans.len(), 10);
    let order: Vec<f32> = scans.iter().map(|s| s.ranges_m[1]).collect();
    let expected: Vec<f32> = [0, 1, 2, 3, 0, 1, 2, 3, 0, 1].into_iter().map(beam1).collect();
    assert_eq!(order, expected);
    // The next pass starts one recording period after the last frame: no double frame.
    for w in scans.windows(2) {
        let dt = (w[1].stamp_ns - w[0].stamp_ns) as f64 / 1e6;
        assert!((dt - 100.0).abs() < 1e-3, "{dt} ms");
    }
}

#[test]
fn laser_driver_replay_names_a_missing_file() {
    let clock = SimClock::new(0);
    let stop = Arc::new(AtomicBool::new(false));
    let outputs = Recorder { scans: Rc::default(), statuses: Rc::default(), stop: Arc::clone(&stop), stop_after: 1 };
    let mut replay = Replay::new(
        Path::new("/nonexistent/run.mmds"),
        false,
        outputs,
        clock,
        Box::new(|_| {}),
        stop,
        Duration::from_secs(1),
    );
    let err = replay.run().unwrap_err();
    assert!(err.to_string().contains("/nonexistent/run.mmds"), "{err}");
}

#[test]
fn laser_driver_process_replays_a_data_set() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mmds");
    write_dataset(&path, 15);
    let prefix = format!("test-laser-{}-replay", std::process::id());
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let services = Services::new(&prefix).unwrap();
    let scans = open_scan(&node, &services).unwrap().subscriber().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmae-laser-driver"))
        .arg("--replay")
        .arg(&path)
        .arg("--service-prefix")
        .arg(&prefix)
        .env_remove("NOTIFY_SOCKET")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(15);
    let mut got = Vec::new();
    let status = loop {
        let _ = scans.take_events();
        while let Some(s) = scans.receive().unwrap() {
            got.push(*s);
        }
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("the replay did not finish; {} scans", got.len());
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    while let Some(s) = scans.receive().unwrap() {
        got.push(*s);
    }
    assert!(status.success(), "{status:?}");
    // The subscriber keeps the newest 8, and history 1 hands a late one the last.
    assert!(got.len() >= 8, "{} scans", got.len());
    assert!(got.iter().all(|s| s.flags & scan_flags::FROM_REPLAY != 0));
    assert_eq!(got.last().unwrap().ranges_m[1], beam1(14));
    let clock = mmae_ipc::MonotonicClock;
    assert!(got.last().unwrap().stamp_ns <= clock.now_ns());
}
