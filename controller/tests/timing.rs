//! The controller as the daemon runs it (schedule, dropout policy, engine) on a simulated clock
//! with scripted scan arrivals: exactly the expected steps, commands and flags, the same on
//! every run, at the rates a real LMS200 gives (9.375 and 10.32 scans/s at 38400 baud, 37.5
//! and 75 at 500 kBd) with jitter, bursts and gaps.

use mmae_controller::config::ControllerConfig;
use mmae_controller::core::{ControllerCore, Missing};
use mmae_controller::schedule::{ScheduleStats, ScheduledController};
use mmae_engine::{Engine, EngineConfig, Mode};
use mmae_ipc::{LaserScan, VelocityCommand, cmd_flags};
use mmae_weights::{Model, ModelKind};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const MS: u64 = 1_000_000;
/// Line time of a 181-value scan telegram at 38400 baud: the scan's age when it arrives.
const LINE_38400_NS: u64 = 96_875_000;
/// The same at 500 kBd.
const LINE_500K_NS: u64 = 7_440_000;
/// One mirror revolution of the LMS200 (75 Hz).
const SWEEP_NS: f64 = 1e9 / 75.0;
/// Where the simulated clock starts (CLOCK_MONOTONIC is never near zero).
const T0: u64 = 1_000 * MS;

fn model() -> Vec<u8> {
    mmae_weights::to_bytes(&Model::random(ModelKind::Smae, false, (32, 6, 24), 11)).unwrap()
}

fn controller(config: ControllerConfig) -> ScheduledController {
    let engine = Engine::load(&model(), EngineConfig::new(Mode::Smae)).unwrap();
    ScheduledController::new(ControllerCore::new(engine, config), T0)
}

/// A corridor-like scan that changes a little with `k`.
fn scan(stamp_ns: u64, seq: u64) -> LaserScan {
    let mut s = LaserScan::new_lms200(stamp_ns, seq);
    s.range_max_m = 10.0;
    for (i, r) in s.ranges_m.iter_mut().enumerate() {
        let phi = ((i as f32) - 90.0).to_radians();
        *r = (1.0 / phi.cos().abs().max(0.1)).min(10.0) + 0.01 * ((seq + i as u64) % 7) as f32;
    }
    s.recount_invalid();
    s
}

/// One scripted arrival: when the scan reaches the controller.
#[derive(Clone)]
struct Arrival {
    at_ns: u64,
    scan: LaserScan,
}

/// One step of the network.
#[derive(Debug, Clone, Copy)]
struct Step {
    at_ns: u64,
    command: VelocityCommand,
    missing: Option<Missing>,
}

/// Runs the controller as the daemon does: it wakes at every arrival (and steps if a step is
/// due) and at every frame deadline, until `until_ns`.
fn simulate(c: &mut ScheduledController, arrivals: &[Arrival], until_ns: u64) -> Vec<Step> {
    let mut arrivals: Vec<&Arrival> = arrivals.iter().collect();
    arrivals.sort_by_key(|a| a.at_ns);
    let mut steps = Vec::new();
    let mut record = |c: &mut ScheduledController, now: u64| {
        if let Some(r) = c.poll(now) {
            steps.push(Step { at_ns: now, command: r.command, missing: r.missing });
        }
    };
    let mut next = arrivals.into_iter().peekable();
    loop {
        let deadline = c.next_deadline_ns();
        let arrival_at = next.peek().map(|a| a.at_ns);
        match arrival_at {
            Some(at) if at <= deadline && at <= until_ns => {
                // Every scan arriving at the same instant is drained before the poll.
                while next.peek().is_some_and(|a| a.at_ns == at) {
                    c.on_scan(&next.next().unwrap().scan);
                }
                record(c, at);
            }
            _ if deadline <= until_ns => record(c, deadline),
            _ => break,
        }
    }
    steps
}

/// Scans of a scanner sending `rate` telegrams a second of `line_ns` each, from `T0`, for
/// `seconds`: scan k is measured at `T0 + k / rate` and arrives a line time later, plus up to
/// `jitter_ns` of delivery delay.
fn stream(rate: f64, line_ns: u64, seconds: f64, jitter_ns: u64, seed: u64) -> Vec<Arrival> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = (seconds * rate) as u64;
    (0..n)
        .map(|k| {
            let stamp = T0 + (k as f64 * 1e9 / rate).round() as u64;
            let delay = if jitter_ns > 0 { rng.random_range(0..jitter_ns) } else { 0 };
            Arrival { at_ns: stamp + line_ns + delay, scan: scan(stamp, k + 1) }
        })
        .collect()
}

/// Stamps of the frames the network stepped with, in order (missing frames left out).
fn used_stamps(steps: &[Step]) -> Vec<u64> {
    steps.iter().filter(|s| s.missing.is_none()).map(|s| s.command.input_stamp_ns).collect()
}

fn spacings_ms(stamps: &[u64]) -> Vec<f64> {
    stamps.windows(2).map(|w| (w[1] - w[0]) as f64 / 1e6).collect()
}

fn flags(steps: &[Step]) -> String {
    steps
        .iter()
        .map(|s| {
            let f = s.command.flags;
            if f & cmd_flags::STOPPED_NO_DATA != 0 {
                'S'
            } else if f & cmd_flags::DEGRADED != 0 {
                'd'
            } else {
                'D'
            }
        })
        .collect()
}

/// What a minute of `arrivals` gives: steps and the schedule's counters.
fn minute(arrivals: &[Arrival]) -> (Vec<Step>, ScheduleStats) {
    let mut c = controller(ControllerConfig::default());
    let until = arrivals.iter().map(|a| a.at_ns).max().unwrap();
    let steps = simulate(&mut c, arrivals, until);
    (steps, *c.stats())
}

#[test]
fn at_9_375_scans_a_second_every_scan_is_used_and_no_frame_is_missing() {
    // 38400 baud, the scanner starting each telegram on the next sweep: 8 sweeps a telegram.
    let arrivals = stream(75.0 / 8.0, LINE_38400_NS, 60.0, 3 * MS, 1);
    let (steps, stats) = minute(&arrivals);
    assert_eq!(stats.frames_missing, 0, "{stats:?}");
    assert_eq!(stats.frames_used, arrivals.len() as u64, "{stats:?}");
    assert!(steps.iter().all(|s| s.missing.is_none()));
    let spacing = spacings_ms(&used_stamps(&steps));
    assert!(spacing.iter().all(|&d| (106.0..107.0).contains(&d)), "{spacing:?}");
    // Each command leaves when its scan arrives, not on a clock of its own.
    for (step, arrival) in steps.iter().zip(&arrivals) {
        assert_eq!(step.at_ns, arrival.at_ns);
        assert_eq!(step.command.input_stamp_ns, arrival.scan.stamp_ns);
    }
    // Driving from the fifth scan on, never degraded.
    assert_eq!(flags(&steps[..8]), "SSSSDDDD");
    assert!(flags(&steps)[4..].chars().all(|f| f == 'D'));
}

#[test]
fn at_10_32_scans_a_second_every_scan_is_used() {
    // 38400 baud, telegrams back to back.
    let arrivals = stream(1e9 / LINE_38400_NS as f64, LINE_38400_NS, 60.0, 3 * MS, 2);
    let (steps, stats) = minute(&arrivals);
    assert_eq!((stats.frames_missing, stats.frames_used), (0, arrivals.len() as u64), "{stats:?}");
    let spacing = spacings_ms(&used_stamps(&steps));
    assert!(spacing.iter().all(|&d| (96.0..98.0).contains(&d)), "{spacing:?}");
    assert!(flags(&steps)[4..].chars().all(|f| f == 'D'));
}

#[test]
fn at_37_5_scans_a_second_every_fourth_scan_is_used() {
    let arrivals = stream(37.5, LINE_500K_NS, 60.0, 2 * MS, 3);
    let (steps, stats) = minute(&arrivals);
    assert_eq!(stats.frames_missing, 0, "{stats:?}");
    let stamps = used_stamps(&steps);
    let spacing = spacings_ms(&stamps);
    assert!(spacing.iter().all(|&d| (106.0..107.0).contains(&d)), "{spacing:?}");
    assert!((stats.frames_used as f64 - arrivals.len() as f64 / 4.0).abs() <= 1.0, "{stats:?}");
}

#[test]
fn at_75_scans_a_second_frames_are_93_to_107_ms_apart() {
    let arrivals = stream(75.0, LINE_500K_NS, 60.0, 4 * MS, 4);
    let (steps, stats) = minute(&arrivals);
    assert_eq!(stats.frames_missing, 0, "{stats:?}");
    let spacing = spacings_ms(&used_stamps(&steps));
    let lo = 7.0 * SWEEP_NS / 1e6 - 0.1;
    let hi = 8.0 * SWEEP_NS / 1e6 + 0.1;
    assert!(spacing.iter().all(|&d| (lo..hi).contains(&d)), "{lo}..{hi}: {spacing:?}");
    // The newest scan is the one used: a step comes at the arrival of the scan it uses.
    for step in steps.iter().skip(1) {
        let arrival = arrivals.iter().find(|a| a.scan.stamp_ns == step.command.input_stamp_ns).unwrap();
        assert_eq!(step.at_ns, arrival.at_ns);
    }
    // About every seventh or eighth scan.
    let ratio = arrivals.len() as f64 / stats.frames_used as f64;
    assert!((6.9..=8.1).contains(&ratio), "{ratio}");
    assert!(flags(&steps)[4..].chars().all(|f| f == 'D'));
}

#[test]
fn a_burst_of_scans_uses_the_newest() {
    // At 75 scans/s, the controller is held up for 60 ms: five scans wait, the newest is used.
    let mut arrivals = stream(75.0, LINE_500K_NS, 2.0, 0, 5);
    let held_from = arrivals[40].at_ns;
    let released = held_from + 60 * MS;
    for a in arrivals.iter_mut().filter(|a| a.at_ns >= held_from && a.at_ns < released) {
        a.at_ns = released;
    }
    let mut c = controller(ControllerConfig::default());
    let steps = simulate(&mut c, &arrivals, arrivals.last().unwrap().at_ns);
    let newest_held = arrivals.iter().filter(|a| a.at_ns == released).map(|a| a.scan.stamp_ns).max().unwrap();
    let at_release: Vec<&Step> = steps.iter().filter(|s| s.at_ns == released).collect();
    if let [step] = at_release[..] {
        assert_eq!(step.command.input_stamp_ns, newest_held);
    }
    assert_eq!(c.stats().frames_missing, 0);
    assert!(c.stats().scans_skipped > 0);
}

#[test]
fn a_scan_delayed_past_the_deadline_is_a_missing_frame_and_then_refused() {
    // 10.32 scans/s; scan 10 arrives 60 ms late, after the frame deadline (150 ms after the
    // step with scan 9): a missing frame stands in for it, and when it does come it is older
    // than that frame and is refused. Scan 11 steps on time.
    let mut arrivals = stream(1e9 / LINE_38400_NS as f64, LINE_38400_NS, 3.0, 0, 6);
    arrivals[9].at_ns += 60 * MS;
    let mut c = controller(ControllerConfig::default());
    let steps = simulate(&mut c, &arrivals, arrivals.last().unwrap().at_ns);
    let stats = *c.stats();
    assert_eq!((stats.frames_missing, stats.scans_late), (1, 1), "{stats:?}");
    let missing = steps.iter().position(|s| s.missing.is_some()).unwrap();
    assert_eq!(steps[missing].missing, Some(Missing::NoScan));
    assert_eq!(steps[missing].at_ns, arrivals[8].at_ns + 150 * MS);
    assert_eq!(steps[missing + 1].command.input_stamp_ns, arrivals[10].scan.stamp_ns);
    // Degraded while the missing frame is in the window, then clean again.
    assert_eq!(&flags(&steps)[missing..missing + 6], "dddddD");
    // 40 ms late is within the deadline: used, no frame missing.
    let mut arrivals = stream(1e9 / LINE_38400_NS as f64, LINE_38400_NS, 3.0, 0, 6);
    arrivals[9].at_ns += 40 * MS;
    let (steps, stats) = minute(&arrivals);
    assert_eq!(stats.frames_missing, 0);
    assert_eq!(used_stamps(&steps).len(), arrivals.len());
}

#[test]
fn a_stalled_stream_stops_the_robot_250_ms_after_the_last_scan_and_drives_again() {
    // 9.375 scans/s; nothing for one second after scan 20, then the stream resumes.
    let mut arrivals = stream(75.0 / 8.0, LINE_38400_NS, 6.0, 0, 7);
    let last_before = arrivals[19].at_ns;
    arrivals.retain(|a| a.at_ns <= last_before || a.at_ns > last_before + 1_000 * MS);
    let mut c = controller(ControllerConfig::default());
    let steps = simulate(&mut c, &arrivals, arrivals.last().unwrap().at_ns);
    let after: Vec<&Step> = steps.iter().filter(|s| s.at_ns > last_before).collect();
    // The first deadline 150 ms after the last step: a missing frame, degraded; the second,
    // one period later, stops; then a stop every 100 ms until scans return.
    assert_eq!(after[0].at_ns - last_before, 150 * MS);
    assert!(after[0].command.flags & cmd_flags::DEGRADED != 0);
    assert_eq!(after[1].at_ns - last_before, 250 * MS);
    assert!(after[1].command.flags & cmd_flags::STOPPED_NO_DATA != 0);
    assert_eq!((after[1].command.linear_mps, after[1].command.angular_rps), (0.0, 0.0));
    let stops: Vec<u64> = after
        .iter()
        .take_while(|s| s.missing.is_some())
        .skip(1)
        .map(|s| s.at_ns)
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| w[1] - w[0])
        .collect();
    assert!(stops.iter().all(|&d| d == 100 * MS), "{stops:?}");
    // Scans again: the window is acceptable from the third fresh frame, and the robot drives
    // after three acceptable frames, with a full window of fresh scans.
    let resumed = after.iter().position(|s| s.missing.is_none()).unwrap();
    assert_eq!(&flags(&after.iter().map(|s| **s).collect::<Vec<_>>())[resumed..resumed + 6], "SSSSDD");
}

#[test]
fn a_stale_stamp_and_a_garbage_scan_are_missing_frames() {
    // A stricter staleness limit than the default: a scan 120 ms old when used is stale.
    let config = ControllerConfig { stale_after_s: 0.12, ..ControllerConfig::default() };
    let mut arrivals = stream(75.0 / 8.0, LINE_38400_NS, 1.2, 0, 8);
    // Scan 6 arrives 30 ms later than the others; scan 8 is more than 20 % NaN.
    arrivals[5].at_ns += 30 * MS;
    for r in arrivals[7].scan.ranges_m.iter_mut().take(40) {
        *r = f32::NAN;
    }
    arrivals[7].scan.recount_invalid();
    let mut c = controller(config);
    let steps = simulate(&mut c, &arrivals, arrivals.last().unwrap().at_ns);
    let reasons: Vec<Option<Missing>> = steps.iter().map(|s| s.missing).collect();
    assert_eq!(reasons[5], Some(Missing::Stale), "{reasons:?}");
    assert_eq!(reasons[7], Some(Missing::TooManyInvalid), "{reasons:?}");
    assert_eq!(reasons.iter().filter(|r| r.is_some()).count(), 2, "{reasons:?}");
    // Degraded from the stale frame on, while a missing frame is in the window.
    let f = flags(&steps);
    assert_eq!(&f[4..6], "Dd");
    assert!(f[6..].chars().all(|c| c == 'd'), "{f}");
}

#[test]
fn a_scan_stamped_in_the_future_is_refused() {
    let mut arrivals = stream(75.0 / 8.0, LINE_38400_NS, 1.2, 0, 9);
    arrivals[6].scan.stamp_ns = arrivals[6].at_ns + 5_000 * MS;
    let mut c = controller(ControllerConfig::default());
    let steps = simulate(&mut c, &arrivals, arrivals.last().unwrap().at_ns);
    assert_eq!(c.stats().scans_future, 1);
    assert!(steps.iter().all(|s| s.command.input_stamp_ns != arrivals[6].scan.stamp_ns));
    // Refused, it is a missing frame at its deadline, and the next scan steps normally.
    assert_eq!(c.stats().frames_missing, 1);
}

#[test]
fn beams_with_no_return_are_free_space_not_garbage() {
    // Looking down a long corridor in millimetre mode (8 m range), half the beams see nothing.
    let mut arrivals = stream(75.0 / 8.0, LINE_38400_NS, 1.0, 0, 10);
    for a in &mut arrivals {
        for r in a.scan.ranges_m.iter_mut().skip(45).take(90) {
            *r = f32::INFINITY;
        }
        a.scan.recount_invalid();
    }
    let (steps, _) = minute(&arrivals);
    assert!(steps.iter().all(|s| s.missing.is_none()), "{steps:?}");
    assert!(flags(&steps)[4..].chars().all(|f| f == 'D'));
}

#[test]
fn a_few_beams_without_a_range_are_entered_as_the_maximum_range() {
    let edit = |value: [f32; 3]| {
        let mut arrivals = stream(75.0 / 8.0, LINE_38400_NS, 0.7, 0, 11);
        arrivals[4].scan.ranges_m[3..6].copy_from_slice(&value);
        arrivals[4].scan.recount_invalid();
        minute(&arrivals).0[4].command
    };
    // No return, no measurement, beyond the scan's range: each enters as the model's 10 m.
    let dirty = edit([f32::INFINITY, f32::NAN, 99.0]);
    let clean = edit([10.0, 10.0, 10.0]);
    assert_eq!(dirty.as_bytes(), clean.as_bytes());
}

#[test]
fn malformed_scans_are_refused_on_arrival_and_the_waiting_scan_is_kept() {
    let mut arrivals = stream(75.0 / 8.0, LINE_38400_NS, 1.2, 0, 14);
    // A negative range, an invalid_beams count that does not match, beams half a degree apart.
    arrivals[3].scan.ranges_m[10] = -1.0;
    arrivals[3].scan.recount_invalid();
    arrivals[5].scan.ranges_m[10] = f32::NAN;
    arrivals[7].scan.angle_increment_rad = 0.5f32.to_radians();
    let mut c = controller(ControllerConfig::default());
    let steps = simulate(&mut c, &arrivals, arrivals.last().unwrap().at_ns);
    assert_eq!(c.stats().scans_malformed, 3);
    for k in [3, 5, 7] {
        assert!(steps.iter().all(|s| s.command.input_stamp_ns != arrivals[k].scan.stamp_ns), "scan {k} used");
    }
    // Each refused scan leaves its frame missing, at the deadline.
    assert_eq!(c.stats().frames_missing, 3);
    assert!(steps.iter().all(|s| s.missing.is_none_or(|m| m == Missing::NoScan)), "{steps:?}");
    assert!(c.last_refusal().unwrap().to_string().contains("angle_increment_rad"));
}

#[test]
fn commands_are_what_the_engine_gives_for_the_same_frames_and_identical_every_run() {
    let mut arrivals = stream(75.0, LINE_500K_NS, 5.0, 5 * MS, 12);
    arrivals.retain(|a| a.scan.seq % 50 != 0);
    let run = || minute(&arrivals).0;
    let (first, second) = (run(), run());
    let bytes = |v: &[Step]| v.iter().flat_map(|s| s.command.as_bytes().to_vec()).collect::<Vec<u8>>();
    assert_eq!(bytes(&first), bytes(&second));
    // An engine fed the same frames directly.
    let mut engine = Engine::load(&model(), EngineConfig::new(Mode::Smae)).unwrap();
    for step in &first {
        match step.missing {
            None => {
                let a = arrivals.iter().find(|a| a.scan.stamp_ns == step.command.input_stamp_ns).unwrap();
                engine.push_scan(&a.scan.ranges_m).unwrap();
            }
            Some(_) => engine.push_missing(),
        }
        let o = engine.step();
        if step.command.flags & cmd_flags::STOPPED_NO_DATA == 0 {
            assert_eq!((step.command.linear_mps, step.command.angular_rps), (o.linear_mps, o.angular_rps));
        }
    }
}

#[test]
fn low_confidence_is_flagged_and_reported_in_0_to_1() {
    let engine_config = EngineConfig::new(Mode::Smae)
        .with_confidence(mmae_engine::Confidence { threshold: 1e-9, min_linear_scale: 0.3 });
    let engine = Engine::load(&model(), engine_config).unwrap();
    let config = ControllerConfig { confidence_threshold: 1e-9, ..ControllerConfig::default() };
    let mut c = ScheduledController::new(ControllerCore::new(engine, config), T0);
    let steps = simulate(&mut c, &stream(75.0 / 8.0, LINE_38400_NS, 0.8, 0, 13), T0 + 800 * MS);
    let last = steps.last().unwrap().command;
    assert!(last.flags & cmd_flags::LOW_CONFIDENCE != 0, "flags {:#x}", last.flags);
    assert!(last.confidence > 0.0 && last.confidence < 1.0, "{}", last.confidence);
}
