//! The batched engine gives every robot, bit for bit, the output its own `Engine` gives for
//! the same history: random models of odd sizes and the shipped models, every mode,
//! precision and kernel, with and without the confidence measure, many robots with their own
//! scans, missing and rejected frames, resets, masks, and active lists that shrink, reorder
//! and repeat; the same again with every product split over threads
//! (`BatchEngine::step_parallel`), and with ZCI and PGCI robots in one engine
//! (`BatchEngine::from_model_mmae`).

mod common;

use common::{Rng, corridor_scan, models};
use mmae_engine::{
    BEAMS, BatchEngine, Confidence, Engine, EngineConfig, FRAMES, KernelChoice, Mode, Output, Parallel, Precision,
};
use mmae_weights::{Model, ModelKind};

fn kernels() -> Vec<KernelChoice> {
    let mut k = vec![KernelChoice::Portable];
    if mmae_engine::avx2_available() {
        k.push(KernelChoice::Avx2);
    }
    k
}

/// Every configuration a mode runs in: precision x kernel x confidence (a threshold low
/// enough that some windows are flagged and slowed).
fn configs(mode: Mode) -> Vec<EngineConfig> {
    let mut out = vec![];
    for precision in [Precision::F32, Precision::F16] {
        for kernel in kernels() {
            for confidence in [None, Some(Confidence { threshold: 0.5, min_linear_scale: 0.3 })] {
                let mut c = EngineConfig::new(mode).with_precision(precision).with_kernel(kernel);
                c.confidence = confidence;
                out.push(c);
            }
        }
    }
    out
}

/// Each product split into this many parts, each part on its own scoped thread.
struct Threads(usize);

impl Parallel for Threads {
    fn parts(&self) -> usize {
        self.0
    }

    fn each<T: Send>(&self, items: &mut [T], work: &(dyn Fn(&mut T) + Sync)) {
        assert_eq!(items.len(), self.0, "one item per part");
        std::thread::scope(|s| {
            for item in items.iter_mut() {
                s.spawn(|| work(item));
            }
        });
    }
}

/// Same bits in every field (so NaN and the sign of zero count too).
fn assert_same(got: &Output, want: &Output, what: &dyn Fn() -> String) {
    let bits = |o: &Output| {
        (
            [o.linear_mps, o.angular_rps, o.generated_linear_mps, o.generated_angular_rps].map(f32::to_bits),
            o.confidence.map(f32::to_bits),
            [o.low_confidence, o.clamped, o.rejected],
        )
    };
    assert_eq!(bits(got), bits(want), "{}: batched {got:?}, single {want:?}", what());
}

/// One robot's next input: mostly corridor scans, some missing, some rejected, rarely a reset.
enum Input {
    Scan([f32; BEAMS]),
    Missing,
    Bad([f32; BEAMS]),
    Reset,
}

fn next_input(rng: &mut Rng, pose: &mut (f32, f32)) -> Input {
    pose.0 = (pose.0 + rng.range(-0.08, 0.08)).clamp(-0.8, 0.8);
    pose.1 = (pose.1 + rng.range(-0.1, 0.1)).clamp(-0.7, 0.7);
    let u = rng.unit();
    if u < 0.12 {
        Input::Missing
    } else if u < 0.15 {
        let mut s = corridor_scan(pose.0, pose.1, rng);
        s[(rng.next_u64() % BEAMS as u64) as usize] = -0.5;
        Input::Bad(s)
    } else if u < 0.17 {
        Input::Reset
    } else {
        // Some ranges beyond any model's maximum, to be clamped.
        let mut s = corridor_scan(pose.0, pose.1, rng);
        if rng.unit() < 0.2 {
            s[(rng.next_u64() % BEAMS as u64) as usize] = 80.0;
        }
        Input::Scan(s)
    }
}

/// Runs `robots` robots for `ticks` ticks through one `BatchEngine` and one `Engine` each,
/// and checks every output. Each tick every active robot takes an input; then a list of
/// robots (shrinking as they retire, in a shuffled order, sometimes with a robot twice and
/// sometimes masked) is stepped.
/// How the batched engine of [`check`] is built: its robots, the parts its products are split
/// into (1: not split), and whether it is one MMAE engine for both modes, its robots'
/// modes mixed.
#[derive(Clone, Copy)]
struct Layout {
    robots: usize,
    parts: usize,
    both_modes: bool,
}

fn plain(robots: usize, parts: usize) -> Layout {
    Layout { robots, parts, both_modes: false }
}

/// Steps `layout.robots` robots through `ticks` ticks in one batched engine and in one
/// `Engine` each, comparing every output.
fn check(model: &Model, config: EngineConfig, layout: Layout, ticks: usize, seed: u64, label: &str) {
    let Layout { robots, parts, both_modes } = layout;
    let (mut batch, modes) = if both_modes {
        let mut batch = BatchEngine::from_model_mmae(model, config, robots).unwrap();
        assert_eq!(batch.modes(), &[Mode::Zci, Mode::Pgci]);
        // Robot r in ZCI or PGCI by a hash of the seed, both modes present from two robots up.
        let modes: Vec<Mode> =
            (0..robots).map(|r| if (r as u64 + seed).is_multiple_of(2) { Mode::Zci } else { Mode::Pgci }).collect();
        for (r, &mode) in modes.iter().enumerate() {
            batch.set_mode(r, mode);
            assert_eq!(batch.mode_of(r), mode);
        }
        (batch, modes)
    } else {
        (BatchEngine::from_model(model, config, robots).unwrap(), vec![config.mode; robots])
    };
    let mut singles: Vec<Engine> =
        modes.iter().map(|&mode| Engine::from_model(model, EngineConfig { mode, ..config }).unwrap()).collect();
    assert_eq!(batch.robots(), robots);
    assert_eq!(batch.kernel(), singles[0].kernel());
    let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut poses: Vec<(f32, f32)> = (0..robots).map(|_| (rng.range(-0.5, 0.5), rng.range(-0.3, 0.3))).collect();
    // Robot r retires after `ends[r]` ticks; at least one stays to the end.
    let mut ends: Vec<usize> = (0..robots).map(|_| 1 + (rng.next_u64() as usize) % ticks).collect();
    ends[0] = ticks;
    let mut stepped = 0usize;
    for tick in 0..ticks {
        let mut active: Vec<usize> = (0..robots).filter(|&r| ends[r] > tick).collect();
        for &r in &active {
            match next_input(&mut rng, &mut poses[r]) {
                Input::Scan(s) => {
                    batch.push_scan(r, &s).unwrap();
                    singles[r].push_scan(&s).unwrap();
                }
                Input::Bad(s) => {
                    let got = batch.push_scan(r, &s).unwrap_err();
                    assert_eq!(got, singles[r].push_scan(&s).unwrap_err());
                }
                Input::Missing => {
                    batch.push_missing(r);
                    singles[r].push_missing();
                }
                Input::Reset => {
                    batch.reset(r);
                    singles[r].reset();
                }
            }
            assert_eq!(batch.frames_present(r), singles[r].frames_present());
            assert_eq!(batch.laser_window(r), singles[r].laser_window());
            assert_eq!(batch.command_window(r), singles[r].command_window());
        }
        // A robot may sit out a tick (its window keeps the scan; the next step sees it).
        active.retain(|_| rng.unit() > 0.1);
        for i in (1..active.len()).rev() {
            active.swap(i, (rng.next_u64() as usize) % (i + 1));
        }
        if !active.is_empty() && rng.unit() < 0.15 {
            active.push(active[(rng.next_u64() as usize) % active.len()]);
        }
        let mut out = vec![Output::default(); active.len()];
        let masked = rng.unit() < 0.3;
        let masks: Vec<[bool; FRAMES]> =
            active.iter().map(|_| std::array::from_fn(|_| masked && rng.unit() < 0.35)).collect();
        match (masked, parts) {
            (true, 1) => batch.step_masked(&active, &masks, &mut out),
            (false, 1) => batch.step(&active, &mut out),
            (true, _) => batch.step_masked_parallel(&Threads(parts), &active, &masks, &mut out),
            (false, _) => batch.step_parallel(&Threads(parts), &active, &mut out),
        }
        for (i, (&r, got)) in active.iter().zip(&out).enumerate() {
            let want = if masked { singles[r].step_masked(masks[i]) } else { singles[r].step() };
            assert_same(got, &want, &|| {
                format!(
                    "{label} {} {} {} confidence {} robots {robots} parts {parts}: tick {tick}, robot {r} ({i} of {}), mask {:?}",
                    modes[r].name(),
                    config.precision.name(),
                    singles[r].kernel().name(),
                    config.confidence.is_some(),
                    active.len(),
                    masked.then_some(masks[i]),
                )
            });
        }
        stepped += active.len();
    }
    // Robots sit out about one tick in ten: most of the ticks must have stepped something.
    assert!(stepped >= ticks / 2, "{label}: the test stepped only {stepped} robot-steps in {ticks} ticks");
}

fn random_models() -> Vec<(String, Model)> {
    let mut out = vec![];
    for (k, sizes) in [(37, 7, 45), (64, 8, 32), (100, 30, 70)].into_iter().enumerate() {
        let seed = 11 + k as u64;
        out.push((format!("random {sizes:?}"), Model::random(ModelKind::Mmae, k == 1, sizes, seed)));
        out.push((format!("random {sizes:?}"), Model::random(ModelKind::Smae, k == 2, sizes, seed + 100)));
    }
    out
}

fn modes(model: &Model) -> &'static [Mode] {
    match model.kind {
        ModelKind::Mmae => &[Mode::Zci, Mode::Pgci],
        ModelKind::Smae => &[Mode::Smae],
    }
}

#[test]
fn random_models_every_mode_precision_kernel_and_batch_size() {
    for (label, model) in random_models() {
        for &mode in modes(&model) {
            for (c, config) in configs(mode).into_iter().enumerate() {
                // Every batch size from 1 to 17, spread over the configurations, on one thread
                // and split in two and three.
                for (robots, parts) in [(1 + c % 17, 1), (17 - c % 17, 2), (5, 3), (9, 1)] {
                    check(&model, config, plain(robots, parts), 40, (robots * 31 + c) as u64, &label);
                }
                if model.kind == ModelKind::Mmae {
                    for (robots, parts) in [(7 + c % 5, 1), (12, 2)] {
                        let layout = Layout { robots, parts, both_modes: true };
                        check(&model, config, layout, 40, (robots * 17 + c) as u64, &label);
                    }
                }
            }
        }
    }
}

#[test]
fn every_batch_size_from_1_to_17() {
    let model = Model::random(ModelKind::Mmae, false, (50, 9, 40), 7);
    for robots in 1..=17 {
        for &mode in &[Mode::Pgci, Mode::Zci] {
            let config = EngineConfig::new(mode).with_confidence(Confidence { threshold: 0.5, min_linear_scale: 0.3 });
            check(&model, config, plain(robots, 1), 25, robots as u64, "random (50, 9, 40)");
        }
    }
}

#[test]
fn lists_longer_than_a_block_of_windows() {
    // 64 windows form a block; 70 robots (and a robot listed twice) span two.
    let model = Model::random(ModelKind::Mmae, false, (40, 6, 24), 5);
    for config in configs(Mode::Pgci) {
        check(&model, config, plain(70, 1), 12, 70, "random (40, 6, 24)");
        check(&model, config, plain(70, 2), 12, 71, "random (40, 6, 24)");
        check(&model, config, Layout { robots: 70, parts: 2, both_modes: true }, 12, 72, "random (40, 6, 24)");
    }
}

#[test]
fn shipped_models_every_mode_precision_and_kernel() {
    for kind in [ModelKind::Mmae, ModelKind::Smae] {
        let (label, model) = models(kind, 3).pop().unwrap();
        for &mode in modes(&model) {
            for (c, config) in configs(mode).into_iter().enumerate() {
                check(&model, config, plain([17, 9, 4, 12][c % 4], 1 + c % 3), 15, c as u64, &label);
                if kind == ModelKind::Mmae {
                    let layout = Layout { robots: [6, 11][c % 2], parts: 1 + c % 2, both_modes: true };
                    check(&model, config, layout, 15, c as u64, &label);
                }
            }
        }
    }
}

#[test]
fn paper_sized_random_models_in_a_batch_of_33() {
    for (kind, mode) in [(ModelKind::Mmae, Mode::Pgci), (ModelKind::Smae, Mode::Smae)] {
        let model = common::paper_model(kind, 9);
        for precision in [Precision::F32, Precision::F16] {
            let config = EngineConfig::new(mode).with_precision(precision);
            check(&model, config, plain(33, 1), 6, 33, "paper-sized random");
            check(&model, config, plain(33, 2), 6, 34, "paper-sized random");
        }
    }
}

#[test]
fn one_engine_for_both_mmae_modes_refuses_the_smae_and_other_modes() {
    let mmae = Model::random(ModelKind::Mmae, false, (37, 7, 45), 3);
    let smae = Model::random(ModelKind::Smae, false, (37, 7, 45), 4);
    let err = BatchEngine::from_model_mmae(&smae, EngineConfig::new(Mode::Pgci), 2).unwrap_err();
    assert!(err.to_string().contains("needs an MMAE model"), "{err}");
    let err = BatchEngine::from_model_mmae(&mmae, EngineConfig::new(Mode::Smae), 2).unwrap_err();
    assert!(err.to_string().contains("needs an SMAE model"), "{err}");
    let both = BatchEngine::from_model_mmae(&mmae, EngineConfig::new(Mode::Zci), 2).unwrap();
    assert_eq!((both.mode_of(0), both.mode_of(1)), (Mode::Zci, Mode::Zci));
    let one = BatchEngine::from_model(&mmae, EngineConfig::new(Mode::Pgci), 2).unwrap();
    assert_eq!(one.modes(), &[Mode::Pgci]);
    let refused = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut one = one;
        one.set_mode(0, Mode::Zci);
    }));
    assert!(refused.is_err(), "a PGCI engine must not take a robot in ZCI");
}

#[test]
fn an_empty_list_does_nothing_and_the_engine_reports_its_network() {
    let model = Model::random(ModelKind::Smae, true, (30, 5, 20), 2);
    let config = EngineConfig::new(Mode::Smae);
    let mut batch = BatchEngine::from_model(&model, config, 0).unwrap();
    let single = Engine::from_model(&model, config).unwrap();
    batch.step(&[], &mut []);
    assert_eq!(batch.robots(), 0);
    assert_eq!(batch.hidden_sizes(), single.hidden_sizes());
    assert_eq!(batch.mode(), Mode::Smae);
    assert!(batch.frame_dropout());
    assert_eq!(batch.config(), single.config());
    assert_eq!(batch.max_range_m(), single.max_range_m());
    assert_eq!(batch.normalisation(), single.normalisation());
}

#[test]
fn load_checks_as_the_engine_does() {
    let model = Model::random(ModelKind::Smae, false, (30, 5, 20), 2);
    let err = BatchEngine::from_model(&model, EngineConfig::new(Mode::Pgci), 4).unwrap_err();
    assert!(matches!(err, mmae_engine::EngineError::ModeMismatch { .. }), "{err}");
    let bytes = mmae_weights::to_bytes(&model).unwrap();
    assert_eq!(BatchEngine::load(&bytes, EngineConfig::new(Mode::Smae), 4).unwrap().robots(), 4);
    assert!(BatchEngine::load(&bytes[..10], EngineConfig::new(Mode::Smae), 4).is_err());
}

#[test]
#[should_panic(expected = "robot 3 out of range: the engine has 3 robots")]
fn a_robot_out_of_range_panics_with_its_index() {
    let model = Model::random(ModelKind::Mmae, false, (30, 5, 20), 2);
    let mut batch = BatchEngine::from_model(&model, EngineConfig::new(Mode::Zci), 3).unwrap();
    batch.step(&[0, 3], &mut [Output::default(); 2]);
}

#[test]
#[should_panic(expected = "one output per listed robot")]
fn outputs_must_match_the_list() {
    let model = Model::random(ModelKind::Mmae, false, (30, 5, 20), 2);
    let mut batch = BatchEngine::from_model(&model, EngineConfig::new(Mode::Zci), 3).unwrap();
    batch.step(&[0, 1], &mut [Output::default(); 1]);
}
