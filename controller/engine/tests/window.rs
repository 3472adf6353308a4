//! The 5-frame window: normalisation, order (oldest first), missing frames as zeros, the
//! start-up zeros, range clamping, rejected scans, the PGCI command feedback, masked steps and
//! reset.

// Index loops read more clearly than zips where several arrays share an index.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{Rng, corridor_scan};
use mmae_engine::{BEAMS, Engine, EngineConfig, LASER_LEN, Mode, ScanError};
use mmae_weights::{Model, ModelKind};

fn model(kind: ModelKind) -> Model {
    Model::random(kind, false, (48, 6, 40), 21)
}

fn engine(mode: Mode) -> (Engine, Model) {
    let m = model(mode.model_kind());
    (Engine::from_model(&m, EngineConfig::new(mode)).unwrap(), m)
}

fn scan(value: f32) -> [f32; BEAMS] {
    [value; BEAMS]
}

fn frame(engine: &Engine, f: usize) -> &[f32] {
    &engine.laser_window()[f * BEAMS..(f + 1) * BEAMS]
}

#[test]
fn scans_enter_normalised_newest_last_and_leave_oldest_first() {
    let (mut e, m) = engine(Mode::Zci);
    let n = m.normalisation;
    assert!(e.laser_window().iter().all(|v| *v == 0.0));
    assert_eq!(e.frames_present(), [false; 5]);

    let mut rng = Rng(7);
    let scans: Vec<[f32; BEAMS]> = (0..7).map(|k| corridor_scan(0.1 * k as f32 - 0.3, 0.05, &mut rng)).collect();
    e.push_scan(&scans[0]).unwrap();
    for b in 0..BEAMS {
        assert_eq!(frame(&e, 4)[b], (scans[0][b] - n.laser_mean) / n.laser_std);
    }
    assert!(e.laser_window()[..4 * BEAMS].iter().all(|v| *v == 0.0), "older slots start as zeros");
    assert_eq!(e.frames_present(), [false, false, false, false, true]);

    for s in &scans[1..] {
        e.push_scan(s).unwrap();
    }
    // Seven pushed: the window holds scans 2..=6, oldest first.
    for f in 0..5 {
        for b in 0..BEAMS {
            assert_eq!(frame(&e, f)[b], (scans[f + 2][b] - n.laser_mean) / n.laser_std);
        }
    }
    assert_eq!(e.frames_present(), [true; 5]);
}

#[test]
fn missing_frames_enter_as_zeros() {
    let (mut e, _) = engine(Mode::Smae);
    e.push_scan(&scan(3.0)).unwrap();
    e.push_missing();
    e.push_scan(&scan(1.0)).unwrap();
    assert!(frame(&e, 3).iter().all(|v| *v == 0.0));
    assert!(frame(&e, 2).iter().all(|v| *v != 0.0));
    assert!(frame(&e, 4).iter().all(|v| *v != 0.0));
    assert_eq!(e.frames_present(), [false, false, true, false, true]);
}

#[test]
fn a_missing_frame_gives_the_output_of_a_frame_at_the_mean() {
    // A scan at exactly the mean range normalises to zeros, the value of a missing frame.
    for mode in Mode::ALL {
        let (mut a, m) = engine(mode);
        let (mut b, _) = engine(mode);
        let mean = scan(m.normalisation.laser_mean);
        let mut rng = Rng(3);
        for k in 0..9 {
            let s = corridor_scan(0.2, 0.1 * k as f32 - 0.4, &mut rng);
            if k % 3 == 1 {
                a.push_missing();
                b.push_scan(&mean).unwrap();
            } else {
                a.push_scan(&s).unwrap();
                b.push_scan(&s).unwrap();
            }
            assert_eq!(a.laser_window(), b.laser_window());
            assert_eq!(a.step(), b.step(), "{mode} frame {k}");
        }
    }
}

#[test]
fn before_five_frames_the_older_slots_are_zeros() {
    for mode in Mode::ALL {
        let (mut fresh, _) = engine(mode);
        let (mut padded, _) = engine(mode);
        for _ in 0..4 {
            padded.push_missing();
        }
        fresh.push_scan(&scan(2.0)).unwrap();
        padded.push_scan(&scan(2.0)).unwrap();
        assert_eq!(fresh.laser_window(), padded.laser_window());
        assert_eq!(fresh.step(), padded.step(), "{mode}");
    }
}

#[test]
fn ranges_beyond_the_maximum_are_clamped_to_it() {
    let (mut e, m) = engine(Mode::Zci);
    e.push_scan(&scan(80.0)).unwrap();
    let expected = (m.max_range_m - m.normalisation.laser_mean) / m.normalisation.laser_std;
    assert!(frame(&e, 4).iter().all(|v| *v == expected));
}

#[test]
fn a_bad_scan_is_reported_and_counts_as_missing() {
    let (mut e, _) = engine(Mode::Zci);
    e.push_scan(&scan(2.0)).unwrap();
    for (beam, value) in [(0, f32::NAN), (90, f32::INFINITY), (180, -0.5), (33, f32::NEG_INFINITY)] {
        let mut s = scan(2.0);
        s[beam] = value;
        match e.push_scan(&s) {
            Err(ScanError::BadRange { beam: b, value: v }) => {
                assert_eq!(b, beam);
                assert!(v.to_bits() == value.to_bits());
            }
            other => panic!("{other:?}"),
        }
        assert!(frame(&e, 4).iter().all(|v| *v == 0.0));
        assert!(!e.frames_present()[4]);
    }
    // The good scan has moved out by one slot per rejected scan.
    assert!(e.frames_present()[0]);
}

#[test]
fn pgci_feeds_back_the_generated_commands_oldest_first() {
    let (mut e, m) = engine(Mode::Pgci);
    let n = m.normalisation;
    let norm = |o: &mmae_engine::Output| {
        [
            (o.generated_linear_mps - n.linear_mean) / n.linear_std,
            (o.generated_angular_rps - n.angular_mean) / n.angular_std,
        ]
    };
    assert_eq!(e.command_window(), [0.0; 10]);
    let mut generated = Vec::new();
    let mut rng = Rng(5);
    for k in 0..6 {
        e.push_scan(&corridor_scan(0.1, 0.1 * k as f32, &mut rng)).unwrap();
        let c = e.command_window();
        assert_eq!(&c[8..], &[0.0, 0.0], "the current command is unknown");
        for slot in 0..4 {
            let age = 4 - slot;
            let expected = if k >= age { generated[k - age] } else { [0.0, 0.0] };
            let got = [c[2 * slot], c[2 * slot + 1]];
            assert!((got[0] - expected[0]).abs() < 1e-5 && (got[1] - expected[1]).abs() < 1e-5, "{k} {slot}");
        }
        generated.push(norm(&e.step()));
    }
    // A frame without a step has no generated command: it feeds back as zero.
    e.push_missing();
    e.push_missing();
    let c = e.command_window();
    assert_eq!(&c[6..8], &[0.0, 0.0]);
    assert!((c[4] - generated[5][0]).abs() < 1e-5);
    // Stepping twice on one window generates the same command once.
    let a = e.step();
    let b = e.step();
    assert_eq!(a, b);
}

#[test]
fn zci_and_smae_see_no_commands() {
    for mode in [Mode::Zci, Mode::Smae] {
        let (mut e, _) = engine(mode);
        for _ in 0..6 {
            e.push_scan(&scan(1.5)).unwrap();
            e.step();
            assert_eq!(e.command_window(), [0.0; 10]);
        }
    }
}

#[test]
fn reset_forgets_everything() {
    for mode in Mode::ALL {
        let (mut e, _) = engine(mode);
        let (mut fresh, _) = engine(mode);
        for k in 0..7 {
            e.push_scan(&scan(1.0 + k as f32)).unwrap();
            e.step();
        }
        e.reset();
        assert!(e.laser_window().iter().all(|v| *v == 0.0));
        assert_eq!(e.laser_window().len(), LASER_LEN);
        assert_eq!(e.frames_present(), [false; 5]);
        assert_eq!(e.command_window(), [0.0; 10]);
        e.push_scan(&scan(2.0)).unwrap();
        fresh.push_scan(&scan(2.0)).unwrap();
        assert_eq!(e.step(), fresh.step());
    }
}

#[test]
fn a_masked_step_sees_empty_slots_and_leaves_the_window_alone() {
    for mode in Mode::ALL {
        let (mut e, _) = engine(mode);
        let (mut holes, _) = engine(mode);
        let mut rng = Rng(11);
        let scans: Vec<[f32; BEAMS]> = (0..5).map(|k| corridor_scan(0.1, 0.05 * k as f32, &mut rng)).collect();
        // `holes` has slots 1..=3 missing in the window it steps on; `e` has them all.
        let mask = [false, true, true, true, false];
        for (slot, s) in scans.iter().enumerate() {
            e.push_scan(s).unwrap();
            if mask[slot] { holes.push_missing() } else { holes.push_scan(s).unwrap() }
        }
        let window = e.laser_window().to_vec();
        let (present, commands) = (e.frames_present(), e.command_window());
        let masked = e.step_masked(mask);
        let reference = holes.step();
        assert_eq!(masked, reference, "{mode}");
        assert_eq!(e.laser_window(), &window[..], "{mode}");
        assert_eq!(e.frames_present(), present);
        assert_eq!(e.command_window(), commands);
        // PGCI feeds back the masked step's command, like any other step's.
        e.push_scan(&scans[0]).unwrap();
        holes.push_scan(&scans[0]).unwrap();
        assert_eq!(e.command_window(), holes.command_window(), "{mode}");
    }
}
