//! Replay: a recorded stream of scans, with the times they arrived, through the controller core
//! on a simulated clock gives bit-identical commands on every run, and the same commands as
//! the committed golden file on every machine with the same CPU features.
//!
//! `fixtures/replay-short.scans` was recorded from the real stack (emulator, laser driver,
//! controller, motor bridge) in the short corridor: every scan the laser driver published, with
//! its arrival time at a subscriber. The core ticks every 100 ms on the simulated clock, each
//! tick with the newest scan that had arrived since the previous one, as the daemon does.
//!
//! To record the stream and the golden files anew (after a change that is meant to change the
//! commands): `MMAE_REGENERATE_REPLAY=1 cargo nextest run -p mmae-system-tests -E 'binary(replay)'`.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use mmae_controller::config::ControllerConfig;
use mmae_controller::core::ControllerCore;
use mmae_engine::{Engine, EngineConfig, KernelChoice, Mode};
use mmae_ipc::LaserScan;
use mmae_system_tests::{Stack, StackOptions, now_ns, workspace_root};

const MAGIC: &[u8; 12] = b"MMAEREPLAY1\n";
const RECORD_LEN: usize = 8 + size_of::<LaserScan>();
const PERIOD_NS: u64 = 100_000_000;

fn fixture(name: &str) -> PathBuf {
    workspace_root().join("tests/fixtures").join(name)
}

fn regenerate() -> bool {
    std::env::var_os("MMAE_REGENERATE_REPLAY").is_some()
}

/// Scans with their arrival times, nanoseconds.
fn read_stream(bytes: &[u8]) -> Vec<(u64, LaserScan)> {
    assert_eq!(&bytes[..MAGIC.len()], MAGIC, "not a replay stream");
    let body = &bytes[MAGIC.len()..];
    assert_eq!(body.len() % RECORD_LEN, 0, "the stream is cut short");
    body.chunks_exact(RECORD_LEN)
        .map(|r| {
            let u64_at = |i: usize| u64::from_le_bytes(r[i..i + 8].try_into().unwrap());
            let f32_at = |i: usize| f32::from_le_bytes(r[i..i + 4].try_into().unwrap());
            let s = 8;
            let mut scan = LaserScan::new_lms200(u64_at(s), u64_at(s + 8));
            scan.angle_min_rad = f32_at(s + 16);
            scan.angle_increment_rad = f32_at(s + 20);
            scan.range_max_m = f32_at(s + 24);
            for (i, r) in scan.ranges_m.iter_mut().enumerate() {
                *r = f32_at(s + 28 + 4 * i);
            }
            let tail = s + 28 + 4 * LaserScan::BEAMS;
            scan.flags = u32::from_le_bytes(r[tail..tail + 4].try_into().unwrap());
            scan.invalid_beams = u16::from_le_bytes(r[tail + 4..tail + 6].try_into().unwrap());
            assert_eq!(scan.as_bytes(), &r[8..], "a scan did not read back to its bytes");
            (u64_at(0), scan)
        })
        .collect()
}

/// Records 30 s of scans from the running stack.
fn record_stream() -> Vec<u8> {
    use iceoryx2::prelude::*;
    let stack = Stack::start("replay-record", &StackOptions::default());
    stack.wait_until_driving(Duration::from_secs(30));
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let scans =
        mmae_ipc::open_scan(&node, &mmae_ipc::Services::new(&stack.prefix).unwrap()).unwrap().subscriber().unwrap();
    let mut bytes = MAGIC.to_vec();
    let end = now_ns() + 30_000_000_000;
    while now_ns() < end {
        while let Some(scan) = scans.receive().unwrap() {
            bytes.extend_from_slice(&now_ns().to_le_bytes());
            bytes.extend_from_slice(scan.as_bytes());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    bytes
}

/// The commands of the controller core over the stream, one line per tick.
fn replay(stream: &[(u64, LaserScan)], kernel: KernelChoice) -> String {
    let weights = workspace_root().join("weights/smae.mmae");
    let engine = Engine::load_path(&weights, EngineConfig::new(Mode::Smae).with_kernel(kernel)).unwrap();
    let mut core = ControllerCore::new(engine, ControllerConfig::default());
    let mut out = String::new();
    let mut next = 0;
    let mut tick_ns = stream[0].0 + PERIOD_NS / 2;
    let last = stream.last().unwrap().0 + 3 * PERIOD_NS;
    while tick_ns <= last {
        let mut newest = None;
        while next < stream.len() && stream[next].0 <= tick_ns {
            newest = Some(&stream[next].1);
            next += 1;
        }
        let result = core.tick(tick_ns, newest);
        let c = result.command;
        writeln!(
            out,
            "{} {:08x} {:08x} {:08x} {:?}",
            c.seq,
            c.linear_mps.to_bits(),
            c.angular_rps.to_bits(),
            c.flags,
            result.missing
        )
        .unwrap();
        tick_ns += PERIOD_NS;
    }
    out
}

fn kernels() -> Vec<(KernelChoice, &'static str)> {
    let mut v = vec![(KernelChoice::Portable, "portable")];
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2")
        && std::is_x86_feature_detected!("fma")
        && std::is_x86_feature_detected!("f16c")
    {
        v.push((KernelChoice::Avx2, "avx2"));
    }
    v
}

#[test]
fn replayed_scans_give_bit_identical_commands_and_match_the_golden_file() {
    let stream_path = fixture("replay-short.scans");
    if regenerate() {
        std::fs::create_dir_all(stream_path.parent().unwrap()).unwrap();
        std::fs::write(&stream_path, record_stream()).unwrap();
    }
    let stream = read_stream(&std::fs::read(&stream_path).unwrap_or_else(|e| panic!("{}: {e}", stream_path.display())));
    assert!(stream.len() >= 250, "{} scans", stream.len());
    for (kernel, name) in kernels() {
        let first = replay(&stream, kernel);
        assert_eq!(first, replay(&stream, kernel), "{name}: two replays differ");
        let golden_path = fixture(&format!("replay-short.{name}.golden"));
        if regenerate() {
            std::fs::write(&golden_path, &first).unwrap();
        }
        let golden = std::fs::read_to_string(&golden_path).unwrap_or_else(|e| panic!("{}: {e}", golden_path.display()));
        if first != golden {
            let (i, (got, want)) = first
                .lines()
                .zip(golden.lines())
                .enumerate()
                .find(|(_, (a, b))| a != b)
                .unwrap_or((0, ("(length)", "(length)")));
            panic!("{name}: tick {i} differs from {}: got {got:?}, golden {want:?}", golden_path.display());
        }
        // The stream drives: most ticks move the robot.
        let driving = first.lines().filter(|l| l.ends_with("None") && !l.contains(" 00000000 00000000 ")).count();
        assert!(driving * 2 > first.lines().count(), "{name}: only {driving} driving ticks");
    }
}
