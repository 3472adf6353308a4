//! Laser throughput on the paper's complex map: scans per second on one core.
//!
//! `cargo bench -p mmae-sim --bench laser`. The map is read from `../shared/worlds/`; without
//! it the benchmark says so and measures the built-in `curved` world instead.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mmae_sim::{BEAMS, Laser, LaserConfig, Pose, World};
use rand::{Rng, SeedableRng};
use std::hint::black_box;

const COMPLEX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/worlds/complex.yaml");

fn free_poses(world: &World, n: usize) -> Vec<Pose> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (lo, size) = (world.grid.origin(), world.grid.size_m());
    let mut poses = Vec::with_capacity(n);
    while poses.len() < n {
        let p = Pose::new(
            lo.x + rng.random_range(0.0..size.x),
            lo.y + rng.random_range(0.0..size.y),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        );
        if world.grid.clearance_at(p.position()) > 0.3 {
            poses.push(p);
        }
    }
    poses
}

fn laser(c: &mut Criterion) {
    let world = match World::resolve(COMPLEX) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("complex map not available ({e}); benchmarking the built-in 'curved' world instead");
            World::builtin("curved").expect("built-in")
        }
    };
    let poses = free_poses(&world, 1024);
    let mut group = c.benchmark_group(format!("laser/{}", world.name));
    group.throughput(Throughput::Elements(1));
    for (name, sigma) in [("scan", 0.0), ("scan_noise_0.1", 0.1)] {
        let laser = Laser::new(LaserConfig { noise_sigma_m: sigma, ..Default::default() });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut out = [0.0f32; BEAMS];
        let mut k = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % poses.len();
                laser.scan_noisy(&world.grid, &poses[k], &mut rng, &mut out);
                black_box(&out);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, laser);
criterion_main!(benches);
