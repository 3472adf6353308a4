//! Recording with a learner (DAgger): the learner drives, the demonstrator labels every frame,
//! and takes over before the learner's command would reach a wall.

use mmae_sim::World;
use mmae_sim::dataset::DatasetReader;
use mmae_sim::demonstrator::DemonstratorKind;
use mmae_sim::record::{self, Learner, RecordConfig};
use mmae_sim::robot::VelocityCommand;
use mmae_sim::trial::Observation;

fn config(duration_s: f64) -> RecordConfig {
    RecordConfig { duration_s, seed: 3, demonstrator: Some(DemonstratorKind::Reactive), ..Default::default() }
}

/// A learner that always drives straight ahead reaches the corridor's end wall again and
/// again: the demonstrator takes over each time, the robot never collides, and the frames hold
/// the demonstrator's commands, never the learner's.
#[test]
fn the_demonstrator_takes_over_before_a_learner_drives_into_a_wall() {
    let world = World::resolve("short").unwrap();
    let ahead = VelocityCommand::new(0.4, 0.0);
    let mut straight = |_: &Observation<'_>| ahead;
    let mut learner = Learner::new(&mut straight);
    let (mut driven_by_learner, mut labels_differ) = (0u64, 0u64);
    let mut labels = Vec::new();
    let (summary, bytes) = record::record(&world, &config(300.0), Some(&mut learner), Vec::new(), |tick| {
        if tick.driven == ahead {
            driven_by_learner += 1;
            labels_differ += u64::from(tick.command != ahead);
        }
        labels.push(tick.command);
    })
    .unwrap();
    assert_eq!(summary.collided_s, None);
    assert_eq!(summary.ticks, 3000);
    assert!(summary.takeovers >= 2, "{} takeovers", summary.takeovers);
    assert_eq!(summary.learner_ticks, driven_by_learner);
    assert!(summary.learner_ticks > 1500, "the learner drove {} ticks", summary.learner_ticks);
    assert!(labels_differ > 0, "the labels are the demonstrator's");
    // The data set's commands are the labels.
    let mut reader = DatasetReader::open(&bytes[..]).unwrap();
    assert!(reader.header().source.contains("learner=on"), "{}", reader.header().source);
    let mut k = 0;
    while let Some(frame) = reader.next_frame().unwrap() {
        assert_eq!(frame.linear_mps, labels[k].linear_mps as f32);
        assert_eq!(frame.angular_rps, labels[k].angular_rps as f32);
        k += 1;
    }
    assert_eq!(k, 3000);
}

/// A learner that never moves keeps the robot where it started, and the demonstrator's labels
/// still say it would drive on: each label is the demonstrator's next command from the one
/// the robot was given (standing still), one step of its rate limit (0.05 m/s a tick) away.
#[test]
fn a_learner_that_stands_still_gets_the_demonstrators_answers() {
    let world = World::resolve("short").unwrap();
    let mut windows_filled = Vec::new();
    let mut still = |o: &Observation<'_>| {
        windows_filled.push(o.window.iter().filter(|s| s.is_some()).count());
        VelocityCommand::STOP
    };
    let mut learner = Learner::new(&mut still);
    let mut fastest_label = 0.0f64;
    let summary = record::drive_with(&world, &config(20.0), Some(&mut learner), |tick| {
        fastest_label = fastest_label.max(tick.command.linear_mps);
        Ok(true)
    })
    .unwrap();
    assert_eq!((summary.learner_ticks, summary.takeovers), (200, 0));
    assert!(summary.distance_m < 1e-9, "moved {} m", summary.distance_m);
    assert!(
        fastest_label > 0.04 && fastest_label <= 0.05 + 1e-9,
        "the demonstrator would drive on: {fastest_label} m/s"
    );
    assert_eq!(&windows_filled[..6], &[1, 2, 3, 4, 5, 5]);
}
