//! Lockstep trials give the per-trial runner's results bit for bit, on a mix of worlds, modes,
//! noise, missing frames (window, stream, random) and the controller core's dropout policy.

use mmae_engine::{Mode, Precision};
use mmae_eval::lockstep::run_batched;
use mmae_eval::paths::{default_weights, load_model};
use mmae_eval::progress::Progress;
use mmae_eval::{Job, Missing, MissingIn, Runner, TrialRecord, Unwatched, run_jobs, trial_seed};
use mmae_sim::{Body, Pose, World};

fn same(a: &[TrialRecord], b: &[TrialRecord]) {
    assert_eq!(a.len(), b.len());
    for (k, (a, b)) in a.iter().zip(b).enumerate() {
        assert_eq!(a.end, b.end, "trial {k}");
        assert_eq!(a.time_s.to_bits(), b.time_s.to_bits(), "trial {k}: {} s and {} s", a.time_s, b.time_s);
        assert_eq!(a.distance_m.to_bits(), b.distance_m.to_bits(), "trial {k}");
        assert_eq!(a.turn_reversals_per_min.to_bits(), b.turn_reversals_per_min.to_bits(), "trial {k}");
        assert_eq!(a.success, b.success, "trial {k}");
        assert_eq!(a.trajectory, b.trajectory, "trial {k}");
    }
}

#[test]
fn lockstep_trials_are_the_single_runners_bit_for_bit() {
    let worlds: Vec<World> = ["short", "curved", "long"].iter().map(|n| World::builtin(n).unwrap()).collect();
    let smae = load_model(&default_weights(Mode::Smae).unwrap()).unwrap();
    let mmae = load_model(&default_weights(Mode::Zci).unwrap()).unwrap();
    // (world, mode, noise, missing, dropout policy, precision)
    let settings = [
        (0, Mode::Smae, 0.0, Missing::None, false, Precision::F32),
        (1, Mode::Zci, 0.1, Missing::None, false, Precision::F32),
        (2, Mode::Pgci, 0.5, Missing::Random { probability: 0.2 }, false, Precision::F32),
        (0, Mode::Smae, 0.0, Missing::case("middle3", MissingIn::Window), false, Precision::F32),
        (1, Mode::Smae, 0.01, Missing::case("newest", MissingIn::Stream), true, Precision::F32),
        (0, Mode::Pgci, 0.0, Missing::Random { probability: 0.4 }, true, Precision::F16),
        (2, Mode::Smae, 1.0, Missing::None, false, Precision::F16),
    ];
    let mut jobs = Vec::new();
    for (k, &(w, mode, noise, missing, policy, precision)) in settings.iter().enumerate() {
        for (p, &start) in worlds[w].start_poses.iter().take(2).enumerate() {
            jobs.push(Job {
                grid: &worlds[w].grid,
                model: if mode == Mode::Smae { &smae } else { &mmae },
                mode,
                precision,
                confidence: None,
                missing,
                dropout_policy: policy,
                noise_sigma_m: noise,
                dynamics: k % 2 == 1,
                body: if p == 0 { Body::P3DX } else { Body::STAGE },
                // The governor after the batched engine and inside the controller core.
                safety: (k + p) % 2 == 1,
                // Caps of different lengths, so trials leave the batch at different ticks.
                cap_s: 15.0 + 5.0 * ((k + p) % 3) as f64,
                start,
                seed: trial_seed(7, p),
                trajectory_stride: 3,
            });
        }
    }
    // One trial starts in a wall: it ends at its first tick, before any step, in both runners.
    let grid = &worlds[1].grid;
    let wall = (0..grid.height() as i64)
        .flat_map(|j| (0..grid.width() as i64).map(move |i| (i, j)))
        .find(|&(i, j)| grid.is_occupied(i, j))
        .expect("the curved corridor has walls");
    let (origin, res) = (grid.origin(), grid.resolution());
    let start =
        Pose { x: origin.x + (wall.0 as f64 + 0.5) * res, y: origin.y + (wall.1 as f64 + 0.5) * res, theta: 0.0 };
    jobs.push(Job { grid, start, ..jobs[2] });
    let progress = Progress::hidden();
    let single = run_jobs(&jobs, Runner::Single, 2, &progress, &Unwatched).unwrap();
    let lockstep = run_jobs(&jobs, Runner::Lockstep, 2, &progress, &Unwatched).unwrap();
    same(&single, &lockstep);
    // A batch smaller than the run, refilled as trials end, on one and on three threads.
    same(&single, &run_batched(&jobs, 1, 3, &progress, &Unwatched).unwrap().0);
    let (records, stats) = run_batched(&jobs, 3, 5, &progress, &Unwatched).unwrap();
    same(&single, &records);
    // The engine-alone trials went through the batched engines, the dropout policy's not.
    assert!(stats.batched_steps > 0 && stats.batched_steps < stats.robot_steps, "{stats:?}");
    // The mix ends in more than one way, at different ticks: the trial in the wall at once,
    // the others at their caps of 15, 20 and 25 s.
    let walled = single.last().expect("the trial in the wall");
    assert!(walled.collided() && walled.time_s < 0.5, "{:?} at {} s", walled.end, walled.time_s);
    assert!(single.iter().any(|t| !t.collided()));
    assert!(single.iter().map(|t| t.time_s.to_bits()).collect::<std::collections::HashSet<_>>().len() > 2);
}
