//! The controller core on a simulated clock with scripted scan arrivals: exactly the expected
//! commands and flags, the same on every run.

use mmae_controller::config::ControllerConfig;
use mmae_controller::core::{ControllerCore, Missing};
use mmae_engine::{Engine, EngineConfig, Mode};
use mmae_ipc::{LaserScan, VelocityCommand, cmd_flags};
use mmae_weights::{Model, ModelKind};

const MS: u64 = 1_000_000;
const PERIOD: u64 = 100 * MS;

fn model() -> Vec<u8> {
    mmae_weights::to_bytes(&Model::random(ModelKind::Smae, false, (32, 6, 24), 11)).unwrap()
}

/// A corridor-like scan that changes a little with `k`.
fn scan(stamp_ns: u64, seq: u64, k: u64) -> LaserScan {
    let mut s = LaserScan::new_lms200(stamp_ns, seq);
    s.range_max_m = 10.0;
    for (i, r) in s.ranges_m.iter_mut().enumerate() {
        let phi = ((i as f32) - 90.0).to_radians();
        *r = (1.0 / phi.cos().abs().max(0.1)).min(10.0) + 0.01 * ((k + i as u64) % 7) as f32;
    }
    s.recount_invalid();
    s
}

/// One scripted arrival: the scan's stamp and when it reaches the controller.
struct Arrival {
    stamp_ns: u64,
    at_ns: u64,
    scan: LaserScan,
}

/// Runs ticks at 100 ms, 200 ms, ... handing the core the newest scan that arrived since the
/// previous tick, as the daemon does.
fn run(arrivals: &[Arrival], ticks: u64) -> Vec<(VelocityCommand, Option<Missing>)> {
    let engine = Engine::load(&model(), EngineConfig::new(Mode::Smae)).unwrap();
    let mut core = ControllerCore::new(engine, ControllerConfig::default());
    let mut out = Vec::new();
    for t in 1..=ticks {
        let now = t * PERIOD;
        let newest = arrivals.iter().filter(|a| a.at_ns > now - PERIOD && a.at_ns <= now).last().map(|a| &a.scan);
        let r = core.tick(now, newest);
        out.push((r.command, r.missing));
    }
    out
}

/// Scans stamped 10 ms before each tick and arriving 5 ms before it, except where `edit` says.
fn script(ticks: u64, edit: impl Fn(u64, &mut Vec<Arrival>)) -> Vec<Arrival> {
    let mut v = Vec::new();
    for t in 1..=ticks {
        let stamp = t * PERIOD - 10 * MS;
        v.push(Arrival { stamp_ns: stamp, at_ns: t * PERIOD - 5 * MS, scan: scan(stamp, t, t) });
    }
    for t in 1..=ticks {
        edit(t, &mut v);
    }
    v.sort_by_key(|a| a.at_ns);
    v
}

fn flags(out: &[(VelocityCommand, Option<Missing>)]) -> String {
    out.iter()
        .map(|(c, _)| {
            if c.flags & cmd_flags::STOPPED_NO_DATA != 0 {
                'S'
            } else if c.flags & cmd_flags::DEGRADED != 0 {
                'd'
            } else {
                'D'
            }
        })
        .collect()
}

#[test]
fn on_time_scans_drive_after_one_window() {
    let out = run(&script(8, |_, _| {}), 8);
    assert_eq!(flags(&out), "SSSSDDDD");
    assert!(out.iter().all(|(_, m)| m.is_none()));
    // Stopped commands are zero; driving ones carry the stamp of their scan.
    assert_eq!((out[0].0.linear_mps, out[0].0.angular_rps), (0.0, 0.0));
    assert_eq!(out[4].0.input_stamp_ns, 5 * PERIOD - 10 * MS);
    assert_eq!(out.iter().map(|(c, _)| c.seq).collect::<Vec<_>>(), (1..=8).collect::<Vec<_>>());
}

#[test]
fn a_scan_30_ms_late_is_a_missing_frame_then_a_burst() {
    // Scan 6 arrives 30 ms late: after tick 6, together with scan 7 before tick 7.
    let arrivals = script(10, |t, v| {
        if t == 6 {
            let a = v.iter_mut().find(|a| a.scan.seq == 6).unwrap();
            a.at_ns += 30 * MS;
        }
    });
    let out = run(&arrivals, 10);
    assert_eq!(out[5].1, Some(Missing::NoScan));
    assert_eq!(out[6].1, None, "tick 7 takes the newest of the burst, scan 7");
    assert_eq!(out[6].0.input_stamp_ns, 7 * PERIOD - 10 * MS);
    assert_eq!(flags(&out), "SSSSDddddd");
}

#[test]
fn missing_twice_in_a_row_stops_until_the_window_is_acceptable_again() {
    let arrivals = script(16, |t, v| {
        if t == 7 || t == 8 {
            v.retain(|a| a.scan.seq != t);
        }
    });
    let out = run(&arrivals, 16);
    // Stopped at the second miss; three acceptable ticks later it drives, degraded while the
    // two misses are in the window.
    assert_eq!(flags(&out), "SSSSDDdSSSddDDDD");
    assert!(out[7].0.flags & cmd_flags::STOPPED_NO_DATA != 0);
    assert_eq!((out[7].0.linear_mps, out[7].0.angular_rps), (0.0, 0.0));
}

#[test]
fn stale_stamps_and_garbage_scans_are_missing_frames() {
    let arrivals = script(9, |t, v| {
        let a = v.iter_mut().find(|a| a.scan.seq == t).unwrap();
        if t == 6 {
            // Arrives on time but was taken 300 ms ago.
            a.stamp_ns -= 300 * MS;
            a.scan.stamp_ns = a.stamp_ns;
        }
        if t == 8 {
            // More than 20 % of the beams NaN.
            for r in a.scan.ranges_m.iter_mut().take(40) {
                *r = f32::NAN;
            }
        }
    });
    let out = run(&arrivals, 9);
    assert_eq!(out[5].1, Some(Missing::Stale));
    assert_eq!(out[7].1, Some(Missing::TooManyInvalid));
    assert_eq!(flags(&out), "SSSSDdddd");
}

#[test]
fn beams_with_no_return_are_free_space_not_garbage() {
    // Looking down a long corridor in millimetre mode (8 m range), half the beams see nothing.
    let arrivals = script(7, |t, v| {
        let a = v.iter_mut().find(|a| a.scan.seq == t).unwrap();
        for r in a.scan.ranges_m.iter_mut().skip(45).take(90) {
            *r = f32::INFINITY;
        }
    });
    let out = run(&arrivals, 7);
    assert!(out.iter().all(|(_, missing)| missing.is_none()), "{out:?}");
    assert_eq!(flags(&out), "SSSSDDD");
}

#[test]
fn a_few_invalid_beams_are_replaced_by_the_maximum_range() {
    let arrivals = script(6, |t, v| {
        if t == 5 {
            let a = v.iter_mut().find(|a| a.scan.seq == 5).unwrap();
            a.scan.ranges_m[3] = f32::INFINITY;
            a.scan.ranges_m[4] = -1.0;
            a.scan.ranges_m[5] = 99.0;
        }
    });
    let out = run(&arrivals, 6);
    assert_eq!(out[4].1, None);
    // The same as a scan whose beams 3..6 read 10 m.
    let clean = script(6, |t, v| {
        if t == 5 {
            let a = v.iter_mut().find(|a| a.scan.seq == 5).unwrap();
            a.scan.ranges_m[3..6].fill(10.0);
        }
    });
    assert_eq!(run(&clean, 6)[4].0.as_bytes(), out[4].0.as_bytes());
}

#[test]
fn commands_are_what_the_engine_gives_for_the_same_frames_and_identical_every_run() {
    let arrivals = script(20, |t, v| {
        if t % 7 == 0 {
            v.retain(|a| a.scan.seq != t);
        }
    });
    let first = run(&arrivals, 20);
    let second = run(&arrivals, 20);
    let bytes = |v: &[(VelocityCommand, Option<Missing>)]| {
        v.iter().flat_map(|(c, _)| c.as_bytes().to_vec()).collect::<Vec<u8>>()
    };
    assert_eq!(bytes(&first), bytes(&second));
    // An engine fed the same frames directly.
    let mut engine = Engine::load(&model(), EngineConfig::new(Mode::Smae)).unwrap();
    for (t, (cmd, missing)) in first.iter().enumerate() {
        let t = t as u64 + 1;
        if missing.is_none() {
            engine.push_scan(&arrivals.iter().find(|a| a.scan.seq == t).unwrap().scan.ranges_m).unwrap();
        } else {
            engine.push_missing();
        }
        let o = engine.step();
        if cmd.flags & cmd_flags::STOPPED_NO_DATA == 0 {
            assert_eq!((cmd.linear_mps, cmd.angular_rps), (o.linear_mps, o.angular_rps), "tick {t}");
        }
    }
}

#[test]
fn low_confidence_is_flagged_and_reported_in_0_to_1() {
    let engine_config = EngineConfig::new(Mode::Smae)
        .with_confidence(mmae_engine::Confidence { threshold: 1e-9, min_linear_scale: 0.3 });
    let engine = Engine::load(&model(), engine_config).unwrap();
    let config = ControllerConfig { confidence_threshold: 1e-9, ..ControllerConfig::default() };
    let mut core = ControllerCore::new(engine, config);
    let arrivals = script(6, |_, _| {});
    let mut last = None;
    for t in 1..=6u64 {
        let newest = arrivals.iter().find(|a| a.scan.seq == t).map(|a| &a.scan);
        last = Some(core.tick(t * PERIOD, newest).command);
    }
    let c = last.unwrap();
    assert!(c.flags & cmd_flags::LOW_CONFIDENCE != 0, "flags {:#x}", c.flags);
    assert!(c.confidence > 0.0 && c.confidence < 1.0, "{}", c.confidence);
}
