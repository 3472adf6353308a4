//! Random complex worlds: determinism, connectivity, start poses, feature variety, files.

use glam::DVec2;
use mmae_sim::Grid;
use mmae_sim::generate::{self, FeatureKind, GeneratedWorld, GeneratorConfig, MIN_PASSAGE_M};
use mmae_sim::world::{World, WorldKind};
use std::collections::{BTreeSet, VecDeque};

fn world(seed: u64) -> GeneratedWorld {
    generate::generate(seed, &GeneratorConfig::default())
}

/// Number of free cells 4-connected to `start`, and of free cells in all.
fn reachable(grid: &Grid, start: (i64, i64)) -> (usize, usize) {
    let (w, h) = (grid.width() as i64, grid.height() as i64);
    let mut seen = vec![false; (w * h) as usize];
    let mut queue = VecDeque::from([start]);
    seen[(start.1 * w + start.0) as usize] = true;
    let mut count = 0;
    while let Some((i, j)) = queue.pop_front() {
        count += 1;
        for (ni, nj) in [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)] {
            if !grid.is_occupied(ni, nj) && !seen[(nj * w + ni) as usize] {
                seen[(nj * w + ni) as usize] = true;
                queue.push_back((ni, nj));
            }
        }
    }
    (count, grid.occupancy().iter().filter(|o| !**o).count())
}

#[test]
fn same_seed_same_world_and_different_seeds_differ() {
    let (a, b, c) = (world(7), world(7), world(8));
    assert_eq!(a.grid.occupancy(), b.grid.occupancy());
    assert_eq!(a.start_poses, b.start_poses);
    assert_eq!(a.features, b.features);
    assert_ne!(a.grid.occupancy(), c.grid.occupancy());
}

#[test]
fn default_world_is_forty_metres_square_centred_on_the_origin() {
    let w = world(1);
    assert_eq!((w.grid.width(), w.grid.height()), (800, 800));
    assert_eq!(w.grid.resolution(), 0.05);
    assert_eq!(w.grid.origin(), DVec2::new(-20.0, -20.0));
    let free = w.grid.occupancy().iter().filter(|o| !**o).count() as f64 / (800.0 * 800.0);
    assert!(free > 0.15, "only {:.0}% of the map is free", free * 100.0);
    // Nothing free within the wall margin of the border.
    let margin = (GeneratorConfig::default().wall_margin_m / 0.05) as i64 - 1;
    for j in 0..800 {
        for i in 0..800 {
            if i < margin || j < margin || i >= 800 - margin || j >= 800 - margin {
                assert!(w.grid.is_occupied(i, j), "cell ({i}, {j}) is free inside the margin");
            }
        }
    }
}

#[test]
fn free_space_is_one_connected_region() {
    for seed in 0..6 {
        let w = world(seed);
        let p = w.start_poses[0].position();
        let (reached, free) = reachable(&w.grid, w.grid.cell_of(p));
        assert_eq!(reached, free, "seed {seed}: {} free cells are cut off", free - reached);
    }
}

#[test]
fn start_poses_are_spread_on_free_corridor_centre_lines() {
    for seed in 0..6 {
        let w = world(seed);
        assert_eq!(w.start_poses.len(), 10, "seed {seed}");
        for (k, p) in w.start_poses.iter().enumerate() {
            let c = w.grid.clearance_at(p.position());
            assert!(c >= 0.6, "seed {seed}, pose {k} {p:?}: clearance {c:.3} m");
            // Heading along the corridor: a clear stretch straight ahead.
            let ahead = p.position() + DVec2::from_angle(p.theta) * 1.0;
            assert!(!w.grid.is_occupied_at(ahead), "seed {seed}, pose {k} faces a wall");
        }
        let closest = w
            .start_poses
            .iter()
            .enumerate()
            .flat_map(|(i, a)| w.start_poses[i + 1..].iter().map(move |b| a.distance_to(b)))
            .fold(f64::INFINITY, f64::min);
        assert!(closest > 3.0, "seed {seed}: two start poses only {closest:.2} m apart");
    }
}

#[test]
fn every_feature_kind_appears_and_passages_are_wide_enough() {
    let mut kinds = BTreeSet::new();
    for seed in 0..6 {
        let w = world(seed);
        for f in &w.features {
            kinds.insert(f.kind());
            if let Some(passage) = f.passage_m() {
                assert!(passage >= MIN_PASSAGE_M, "seed {seed}: {f:?}");
            }
            if let generate::Feature::Doorway { at, width_m, .. } = f {
                // The opening really is open in the grid.
                let c = w.grid.clearance_at(*at);
                assert!(c >= width_m / 2.0 - 0.1, "seed {seed}: doorway {f:?} has clearance {c:.2} m");
            }
        }
    }
    for kind in [
        FeatureKind::Corridor,
        FeatureKind::Corner,
        FeatureKind::TJunction,
        FeatureKind::YJunction,
        FeatureKind::SBend,
        FeatureKind::OpenArea,
        FeatureKind::Obstacle,
        FeatureKind::Doorway,
        FeatureKind::Loop,
    ] {
        assert!(kinds.contains(&kind), "{kind:?} never placed in seeds 0..6");
    }
}

#[test]
fn written_world_loads_back_with_grid_and_poses() {
    let w = world(3);
    let dir = tempfile::tempdir().unwrap();
    let yaml = generate::write(&w, &dir.path().join("gen")).unwrap();
    assert_eq!(yaml, dir.path().join("gen/world.yaml"));
    assert!(dir.path().join("gen/world.png").is_file() && dir.path().join("gen/world.poses").is_file());
    let loaded = World::load(&yaml).unwrap();
    assert_eq!(loaded.kind, WorldKind::Map);
    assert_eq!(loaded.name, "world");
    assert_eq!((loaded.grid.width(), loaded.grid.height()), (w.grid.width(), w.grid.height()));
    assert_eq!(loaded.grid.origin(), w.grid.origin());
    assert_eq!(loaded.grid.resolution(), w.grid.resolution());
    assert_eq!(loaded.grid.occupancy(), w.grid.occupancy());
    assert_eq!(loaded.start_poses.len(), w.start_poses.len());
    for (a, b) in loaded.start_poses.iter().zip(&w.start_poses) {
        assert!(a.distance_to(b) < 1e-9 && (a.theta - b.theta).abs() < 1e-9, "{a:?} vs {b:?}");
    }
}

#[test]
fn other_sizes_and_odd_configurations_do_not_panic() {
    let small = GeneratorConfig { width_m: 20.0, height_m: 12.0, features: 12, ..GeneratorConfig::default() };
    let w = generate::generate(5, &small);
    assert_eq!((w.grid.width(), w.grid.height()), (400, 240));
    assert!(!w.start_poses.is_empty());
    let (reached, free) = reachable(&w.grid, w.grid.cell_of(w.start_poses[0].position()));
    assert_eq!(reached, free);

    // Too small for any corridor: solid, no poses.
    let tiny = GeneratorConfig { width_m: 2.0, height_m: 2.0, ..GeneratorConfig::default() };
    let w = generate::generate(1, &tiny);
    assert!(w.grid.occupancy().iter().all(|o| *o));
    assert!(w.start_poses.is_empty());

    let odd = GeneratorConfig {
        width_m: f64::NAN,
        resolution_m: -1.0,
        corridor_width_m: (3.0, 0.2),
        doorway_width_m: (0.1, 0.2),
        obstacle_size_m: (5.0, f64::INFINITY),
        features: 0,
        start_poses: 3,
        ..GeneratorConfig::default()
    };
    let w = generate::generate(2, &odd);
    assert!(w.features.len() <= 2);
    assert!(w.start_poses.len() <= 3);
    for f in &w.features {
        assert!(f.passage_m().is_none_or(|p| p >= MIN_PASSAGE_M), "{f:?}");
    }
}
