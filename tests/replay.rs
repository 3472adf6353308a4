//! Replay: a recorded stream of scans, with the times they arrived, through the controller core
//! on a simulated clock gives bit-identical commands on every run, and the same commands as
//! the committed golden file on every machine with the same CPU features.
//!
//! `fixtures/replay-short.scans` was recorded from the real stack (emulator, laser driver,
//! controller, motor bridge) in the short corridor: every scan the laser driver published, with
//! its arrival time at a subscriber. The core ticks every 100 ms on the simulated clock, each
//! tick with the newest scan that had arrived since the previous one, as the daemon does.
//!
//! The golden files pin the commands of the paper-recipe SMAE (`weights/paper-recipe/smae.mmae`), not the
//! shipped one: any fixed model serves to detect a change of the core or the engine, and this
//! one keeps the goldens from changing when the shipped models are retrained. Beside that change
//! detector, `..._what_the_rules_say` and `..._the_training_means` check ticks whose commands
//! are derived by hand, which a regenerated golden file cannot hide.
//!
//! To record the stream and the golden files anew (after a change that is meant to change the
//! commands): `MMAE_REGENERATE_REPLAY=1 cargo nextest run -p mmae-system-tests -E 'binary(replay)'`.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use mmae_controller::config::ControllerConfig;
use mmae_controller::core::ControllerCore;
use mmae_engine::{Engine, EngineConfig, KernelChoice, Mode};
use mmae_ipc::{LaserScan, cmd_flags};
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

/// The commands of the controller core running the paper-recipe SMAE over the stream, one line
/// per tick.
fn replay(stream: &[(u64, LaserScan)], kernel: KernelChoice) -> String {
    let weights = workspace_root().join("weights/paper-recipe/smae.mmae");
    replay_with(stream, Engine::load_path(&weights, EngineConfig::new(Mode::Smae).with_kernel(kernel)).unwrap())
}

/// The commands of the controller core running `engine` over the stream, one line per tick.
fn replay_with(stream: &[(u64, LaserScan)], engine: Engine) -> String {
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

/// One line of [`replay`]'s output.
#[derive(Debug)]
struct Tick {
    seq: u64,
    linear_mps: f32,
    angular_rps: f32,
    flags: u32,
    missing: String,
}

fn parse_ticks(text: &str) -> Vec<Tick> {
    let hex = |s: &str| u32::from_str_radix(s, 16).unwrap();
    text.lines()
        .map(|line| {
            let f: Vec<&str> = line.split(' ').collect();
            assert_eq!(f.len(), 5, "{line:?}");
            Tick {
                seq: f[0].parse().unwrap(),
                linear_mps: f32::from_bits(hex(f[1])),
                angular_rps: f32::from_bits(hex(f[2])),
                flags: hex(f[3]),
                missing: f[4].to_string(),
            }
        })
        .collect()
}

fn stream() -> Vec<(u64, LaserScan)> {
    let path = fixture("replay-short.scans");
    read_stream(&std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
}

/// The timing of [`replay`] worked out from the arrival times alone: for each tick (50 ms after
/// the first arrival, then every 100 ms, up to 300 ms after the last), whether a scan arrived
/// since the previous tick; and the index of the tick that takes the last scan.
fn fresh_ticks(stream: &[(u64, LaserScan)]) -> (Vec<bool>, usize) {
    let (first, last) = (stream[0].0, stream.last().unwrap().0);
    let times: Vec<u64> =
        (0..).map(|k| first + PERIOD_NS / 2 + k * PERIOD_NS).take_while(|&t| t <= last + 3 * PERIOD_NS).collect();
    let fresh: Vec<bool> = times
        .iter()
        .enumerate()
        .map(|(k, &t)| stream.iter().any(|&(a, _)| a <= t && (k == 0 || a > times[k - 1])))
        .collect();
    let takes_last = times.iter().position(|&t| t >= last).unwrap();
    (fresh, takes_last)
}

/// Ticks of the replay whose commands follow from the rules alone, whatever the network says:
/// the numbering, the start-up, the end of the stream and the velocity limits.
#[test]
fn replayed_ticks_at_start_up_at_the_end_and_at_the_limits_are_what_the_rules_say() {
    let stream = stream();
    let ticks = parse_ticks(&replay(&stream, KernelChoice::Portable));
    let (fresh, takes_last) = fresh_ticks(&stream);
    assert_eq!(ticks.len(), fresh.len());
    // The tick that takes the last scan comes less than 100 ms after it, so the two ticks after
    // it are still within the 300 ms replayed after the last scan, and have no scan.
    assert_eq!(takes_last, ticks.len() - 3, "the last scan is taken {} ticks before the end", ticks.len() - takes_last);
    for (i, (tick, &fresh)) in ticks.iter().zip(&fresh).enumerate() {
        // Commands are numbered from 1, one a tick; a tick with no scan since the previous one
        // is a missing frame, and in this stream nothing else is (scans about 100 ms apart).
        assert_eq!(tick.seq, i as u64 + 1);
        assert_eq!(tick.missing, if fresh { "None" } else { "Some(NoScan)" }, "tick {}", tick.seq);
    }
    assert!(fresh[..=takes_last].iter().all(|&f| f), "every tick while the stream lasts has a scan");
    let stopped = |t: &Tick| (t.linear_mps, t.angular_rps, t.flags) == (0.0, 0.0, cmd_flags::STOPPED_NO_DATA);
    // Start-up: the window starts as five missing frames. With at most 2 missing allowed it is
    // first acceptable at the 3rd fresh scan, and the robot drives once it has been acceptable
    // for 3 ticks in a row (RESUME_TICKS): ticks 1 to 4 are stops, tick 5 (window full) drives.
    assert!(ticks[..4].iter().all(stopped), "{:?}", &ticks[..4]);
    assert!(ticks[4].flags == 0 && ticks[4].linear_mps > 0.0, "{:?}", ticks[4]);
    // The end: the first tick without a scan has one missing frame in the window (at most 2
    // allowed) and the newest missing once (at most 1 allowed): it drives, DEGRADED. The second
    // has the newest missing twice: a stop.
    let [.., degraded, last] = &ticks[..] else { unreachable!() };
    assert!(degraded.flags == cmd_flags::DEGRADED && degraded.linear_mps > 0.0, "{degraded:?}");
    assert!(stopped(last), "{last:?}");
    // Limits 0..0.45 m/s and +-1 rad/s: a command flagged CLAMPED sits exactly on one, and any
    // other is within them.
    let config = ControllerConfig::default();
    let (v_max, w_max) = (config.max_linear_mps, config.max_angular_rps);
    for t in ticks.iter().filter(|t| t.flags & cmd_flags::STOPPED_NO_DATA == 0) {
        let within = (0.0..=v_max).contains(&t.linear_mps) && t.angular_rps.abs() <= w_max;
        let on_a_limit = t.linear_mps == v_max || t.linear_mps == 0.0 || t.angular_rps.abs() == w_max;
        assert!(within && (t.flags & cmd_flags::CLAMPED == 0 || on_a_limit), "{t:?}");
    }
}

/// The same stream through an SMAE whose every weight and bias is zero, so that its command is
/// known without the network: each hidden unit is sigmoid(0) = 0.5 and each output
/// 0 + 0 * 0.5 = 0 whatever the scans, and an output of 0 de-normalises to the training mean.
/// With means of 0.3 m/s and 1.5 rad/s every driving tick sends 0.3 m/s (within the 0.45 m/s
/// limit) and 1 rad/s (1.5 clamped to the limit, flagged CLAMPED).
#[test]
fn replayed_ticks_of_a_network_of_zeros_send_the_training_means() {
    let mut model = mmae_weights::Model::random(mmae_weights::ModelKind::Smae, false, (16, 4, 12), 1);
    for layer in &mut model.layers {
        layer.weights.fill(0.0);
        layer.bias.fill(0.0);
    }
    model.normalisation.linear_mean = 0.3;
    model.normalisation.angular_mean = 1.5;
    let engine = Engine::from_model(&model, EngineConfig::new(Mode::Smae).with_kernel(KernelChoice::Portable)).unwrap();
    let stream = stream();
    let ticks = parse_ticks(&replay_with(&stream, engine));
    let (_, takes_last) = fresh_ticks(&stream);
    let line = |t: &Tick| (t.linear_mps, t.angular_rps, t.flags, t.missing.clone());
    let none = "None".to_string();
    for t in &ticks[..4] {
        assert_eq!(line(t), (0.0, 0.0, cmd_flags::STOPPED_NO_DATA, none.clone()), "start-up, tick {}", t.seq);
    }
    for t in &ticks[4..=takes_last] {
        assert_eq!(line(t), (0.3, 1.0, cmd_flags::CLAMPED, none.clone()), "tick {}", t.seq);
    }
    let no_scan = "Some(NoScan)".to_string();
    assert_eq!(line(&ticks[takes_last + 1]), (0.3, 1.0, cmd_flags::CLAMPED | cmd_flags::DEGRADED, no_scan.clone()));
    assert_eq!(line(&ticks[takes_last + 2]), (0.0, 0.0, cmd_flags::STOPPED_NO_DATA, no_scan));
    assert_eq!(ticks.len(), takes_last + 3);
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
