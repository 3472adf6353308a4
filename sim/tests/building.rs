//! Building worlds: determinism, the start-pose rule, walls with gaps the robot cannot leave
//! through, what they hold, files.

use glam::DVec2;
use mmae_sim::building::poses::{self, FREE_AHEAD_M, WALL_DISTANCE_M};
use mmae_sim::building::{self, BuildingConfig, GeneratedBuilding, MAX_GAP_M};
use mmae_sim::laser::cast_ray;
use mmae_sim::{Body, Grid, Pose, World};
use std::collections::VecDeque;

fn building(seed: u64) -> GeneratedBuilding {
    building::generate(seed, &BuildingConfig::default())
}

/// Distance from `p` to the nearest occupied cell, by looking at every cell within 3 m.
fn nearest_wall_brute(grid: &Grid, p: DVec2) -> f64 {
    let res = grid.resolution();
    let mut best = f64::INFINITY;
    let (ci, cj) = grid.cell_of(p);
    let reach = (3.0 / res) as i64;
    for j in cj - reach..=cj + reach {
        for i in ci - reach..=ci + reach {
            if grid.is_occupied(i, j) {
                let lo = grid.origin() + DVec2::new(i as f64, j as f64) * res;
                let q = DVec2::new(p.x.clamp(lo.x, lo.x + res), p.y.clamp(lo.y, lo.y + res));
                best = best.min(q.distance(p));
            }
        }
    }
    best
}

#[test]
fn same_seed_same_building_and_seeds_differ() {
    let (a, b, c) = (building(5), building(5), building(6));
    assert_eq!(a.grid.occupancy(), b.grid.occupancy());
    assert_eq!(a.start_poses, b.start_poses);
    assert_eq!(a.contents, b.contents);
    assert_ne!(a.grid.occupancy(), c.grid.occupancy());
}

#[test]
fn start_poses_are_in_corridors_away_from_walls_with_room_ahead() {
    for seed in [1, 2, 3, 4] {
        let b = building(seed);
        assert_eq!(b.start_poses.len(), 10, "seed {seed}");
        for pose in &b.start_poses {
            let p = pose.position();
            assert!(b.contents.corridors.iter().any(|c| c.contains(p)), "seed {seed}: {pose:?} is not in a corridor");
            let d = nearest_wall_brute(&b.grid, p);
            assert!((WALL_DISTANCE_M.0..=WALL_DISTANCE_M.1).contains(&d), "seed {seed}: {pose:?} is {d} m from a wall");
            // The P3-DX's footprint, sampled every 2 cm, is free for 5 m straight ahead.
            let body = Body::P3DX;
            let u = DVec2::from_angle(pose.theta);
            let mut s = 0.0;
            while s <= FREE_AHEAD_M {
                for a in 0..=25 {
                    for w in 0..=20 {
                        let along = -body.length_rear_m + body.length_m() * f64::from(a) / 25.0;
                        let across = body.width_m * (f64::from(w) / 20.0 - 0.5);
                        let q = p + u * (s + along) + u.perp() * across;
                        assert!(!b.grid.is_occupied_at(q), "seed {seed}: {pose:?} meets {q} after {s} m");
                    }
                }
                s += 0.02;
            }
        }
    }
}

#[test]
fn walls_have_gaps_the_laser_sees_through_but_the_robot_cannot_leave_by() {
    let b = building(8);
    let gaps = &b.contents.gaps;
    assert!(gaps.iter().filter(|g| g.outer).count() >= 3, "{} gaps in the outer wall", gaps.len());
    assert!(gaps.iter().all(|g| g.width_m <= MAX_GAP_M && g.width_m > 0.05));
    // Through a gap in the outer wall, a beam leaves the building.
    let o = b.outline;
    let mut seen_through = 0;
    for g in gaps.iter().filter(|g| g.outer) {
        let edges = [
            (g.at.y - o.min.y, -DVec2::Y),
            (o.max.y - g.at.y, DVec2::Y),
            (g.at.x - o.min.x, -DVec2::X),
            (o.max.x - g.at.x, DVec2::X),
        ];
        let (to_face, out) = edges.into_iter().min_by(|a, b| a.0.total_cmp(&b.0)).unwrap();
        if !b.grid.is_occupied_at(g.at) && cast_ray(&b.grid, g.at, out, 5.0) > to_face + 0.5 {
            seen_through += 1;
        }
    }
    assert!(seen_through * 2 >= gaps.iter().filter(|g| g.outer).count(), "{seen_through} gaps seen through");

    // A robot as narrow as the narrowest body (0.381 m) fits nowhere outside: the cells where a
    // disc of its half width is free, reachable from any start pose, all lie inside.
    let r = Body::STAGE.width_m / 2.0;
    let g = &b.grid;
    let res = g.resolution();
    let fits = |i: i64, j: i64| {
        let d = f64::from(g.clearance_cells(i, j)) * res;
        if d < r {
            return false;
        }
        d >= r + res || poses::wall_distance_m(g, g.cell_centre(i, j), r + res) >= r
    };
    let (w, h) = (g.width() as i64, g.height() as i64);
    let mut seen = vec![false; (w * h) as usize];
    let mut reached = 0usize;
    for pose in &b.start_poses {
        let start = g.cell_of(pose.position());
        if seen[(start.1 * w + start.0) as usize] {
            continue;
        }
        assert!(fits(start.0, start.1), "{pose:?}");
        seen[(start.1 * w + start.0) as usize] = true;
        let mut queue = VecDeque::from([start]);
        while let Some((i, j)) = queue.pop_front() {
            reached += 1;
            let c = g.cell_centre(i, j);
            assert!(o.contains(c), "the robot gets out of the building at {c}");
            for (ni, nj) in [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)] {
                if ni >= 0 && nj >= 0 && ni < w && nj < h && !seen[(nj * w + ni) as usize] && fits(ni, nj) {
                    seen[(nj * w + ni) as usize] = true;
                    queue.push_back((ni, nj));
                }
            }
        }
    }
    // The corridors and the rooms behind open doors are reachable: well over the corridors' area.
    let corridors: f64 = b.contents.corridors.iter().map(|c| c.size().x * c.size().y).sum();
    let area = reached as f64 * res * res;
    assert!(area > 0.5 * corridors, "reached {area:.0} m² of {corridors:.0} m² of corridor");
    let rooms_entered = b.contents.rooms.iter().filter(|room| {
        let c = g.cell_of(room.centre());
        (c.0 >= 0 && c.1 >= 0 && c.0 < w && c.1 < h) && {
            let inner = room.grown(-0.6);
            let (lo, hi) = (g.cell_of(inner.min), g.cell_of(inner.max));
            (lo.1..=hi.1).any(|j| (lo.0..=hi.0).any(|i| seen[(j * w + i) as usize]))
        }
    });
    assert!(rooms_entered.count() >= 3, "the robot can enter hardly any room");
}

#[test]
fn buildings_hold_rooms_doors_furniture_alcoves_and_pillars() {
    let (mut open, mut closed, mut alcoves, mut pillars) = (0, 0, 0, 0);
    for seed in 0..6 {
        let b = building(seed);
        let c = &b.contents;
        assert!(c.corridors.len() >= 3 && c.rooms.len() >= 8, "seed {seed}: {c:?}");
        assert!(c.boxes >= c.rooms.len() && c.leg_clusters >= c.rooms.len(), "seed {seed}");
        let size = b.outline.size();
        assert!((30.0..=48.0).contains(&size.x) && (22.0..=34.0).contains(&size.y), "seed {seed}: {size}");
        (open, closed, alcoves, pillars) =
            (open + c.open_doors, closed + c.closed_doors, alcoves + c.alcoves, pillars + c.pillars);
    }
    assert!(open > closed && closed > 0 && alcoves > 0 && pillars > 0, "{open} {closed} {alcoves} {pillars}");
}

#[test]
fn a_written_building_loads_back_with_its_poses() {
    let dir = tempfile::tempdir().unwrap();
    let b = building(2);
    let yaml = mmae_sim::generate::write_map(&b.grid, &b.start_poses, dir.path()).unwrap();
    let world = World::load(&yaml).unwrap();
    assert_eq!(world.grid.occupancy(), b.grid.occupancy());
    assert_eq!(world.start_poses, b.start_poses);
    for p in &world.start_poses {
        assert!(poses::keeps_the_rule(&world.grid, p), "{p:?}");
    }
}

#[test]
fn odd_configurations_do_not_panic() {
    let configs = [
        BuildingConfig { width_m: (12.0, 12.0), height_m: (12.0, 12.0), ..Default::default() },
        BuildingConfig {
            width_m: (f64::NAN, 1e9),
            resolution_m: -1.0,
            gaps_per_m: f64::INFINITY,
            ..Default::default()
        },
        BuildingConfig {
            corridor_width_m: (5.0, 5.0),
            room_width_m: (20.0, 20.0),
            start_poses: 0,
            ..Default::default()
        },
        BuildingConfig { closed_door_probability: 1.0, gaps_per_m: 0.0, ..Default::default() },
    ];
    for (k, config) in configs.iter().enumerate() {
        let b = building::generate(k as u64, config);
        assert!(b.grid.width() > 0, "config {k}");
        for p in &b.start_poses {
            assert!(poses::keeps_the_rule(&b.grid, p), "config {k}: {p:?}");
        }
    }
    let _ = Pose::default();
}
