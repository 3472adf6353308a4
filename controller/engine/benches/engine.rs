//! Step latency of the engine at the paper's sizes (905 -> 1358 -> 2082, C1 = 30), per mode,
//! precision and kernel, plus the confidence measure; the streaming read of the same weight
//! bytes the step reads, the bound the step is compared with; and the batched engine's step
//! of 1, 8, 32 and 64 robots (group `batch`, throughput in robot-steps: time per iteration
//! divided by the batch size is the time per robot-step, to compare with `step`).

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use mmae_engine::{BatchEngine, Confidence, Engine, EngineConfig, KernelChoice, Mode, Output, Precision};
use mmae_weights::{Model, ModelKind};

const PAPER: (u32, u32, u32) = (1358, 30, 2082);

fn scans() -> Vec<[f32; 181]> {
    (0..64)
        .map(|k| {
            let mut s = [0f32; 181];
            for (i, r) in s.iter_mut().enumerate() {
                let sin = ((i as f32 - 90.0).to_radians() + 0.01 * k as f32).sin().abs().max(0.1);
                *r = (1.0 / sin).min(10.0);
            }
            s
        })
        .collect()
}

fn read_weights(engine: &Engine) -> u64 {
    let mut acc = [0u64; 4];
    engine.for_each_step_weight(|bytes| {
        let (chunks, rest) = bytes.as_chunks::<32>();
        for c in chunks {
            for (k, a) in acc.iter_mut().enumerate() {
                *a = a.wrapping_add(u64::from_le_bytes(c[8 * k..8 * k + 8].try_into().unwrap()));
            }
        }
        acc[0] = rest.iter().fold(acc[0], |s, b| s.wrapping_add(u64::from(*b)));
    });
    acc.iter().fold(0, |s, a| s.wrapping_add(*a))
}

fn bench(c: &mut Criterion) {
    let mmae = Model::random(ModelKind::Mmae, false, PAPER, 1);
    let smae = Model::random(ModelKind::Smae, false, PAPER, 2);
    let scans = scans();
    let mut kernels = vec![KernelChoice::Portable];
    if mmae_engine::avx2_available() {
        kernels.push(KernelChoice::Avx2);
    }
    let mut group = c.benchmark_group("step");
    group.warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3)).sample_size(40);
    for mode in Mode::ALL {
        let model = if mode == Mode::Smae { &smae } else { &mmae };
        for precision in [Precision::F32, Precision::F16] {
            for &kernel in &kernels {
                for confidence in [None, Some(Confidence::measure_only())] {
                    if confidence.is_some() && kernel == KernelChoice::Portable {
                        continue;
                    }
                    let mut config = EngineConfig::new(mode).with_precision(precision).with_kernel(kernel);
                    config.confidence = confidence;
                    let mut engine = Engine::from_model(model, config).unwrap();
                    group.throughput(Throughput::Bytes(engine.step_weight_bytes() as u64));
                    let name = format!(
                        "{}/{}/{}{}",
                        mode.name(),
                        precision.name(),
                        engine.kernel().name(),
                        if confidence.is_some() { "/confidence" } else { "" }
                    );
                    let mut k = 0;
                    group.bench_function(BenchmarkId::from_parameter(&name), |b| {
                        b.iter(|| {
                            k = (k + 1) % scans.len();
                            engine.push_scan(&scans[k]).unwrap();
                            engine.step()
                        })
                    });
                    // The bound does not depend on the kernel: once per mode, precision and measure.
                    if Some(&kernel) == kernels.last() {
                        group.bench_function(BenchmarkId::from_parameter(format!("{name}/bound")), |b| {
                            b.iter(|| read_weights(std::hint::black_box(&engine)))
                        });
                    }
                }
            }
        }
    }
    group.finish();
}

/// The batched engine: every robot gets its own scan (robots see different corridors) and
/// the whole list is stepped with one pass over the weights.
fn bench_batch(c: &mut Criterion) {
    let mmae = Model::random(ModelKind::Mmae, false, PAPER, 1);
    let smae = Model::random(ModelKind::Smae, false, PAPER, 2);
    let scans = scans();
    let mut group = c.benchmark_group("batch");
    group.warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3)).sample_size(20);
    for mode in Mode::ALL {
        let model = if mode == Mode::Smae { &smae } else { &mmae };
        for precision in [Precision::F32, Precision::F16] {
            for robots in [1usize, 8, 32, 64] {
                let config = EngineConfig::new(mode).with_precision(precision);
                let mut engine = BatchEngine::from_model(model, config, robots).unwrap();
                let list: Vec<usize> = (0..robots).collect();
                let mut out = vec![Output::default(); robots];
                group.throughput(Throughput::Elements(robots as u64));
                let name = format!("{}/{}/{}/{robots}", mode.name(), precision.name(), engine.kernel().name());
                let mut k = 0;
                group.bench_function(BenchmarkId::from_parameter(&name), |b| {
                    b.iter(|| {
                        k += 1;
                        for r in 0..robots {
                            engine.push_scan(r, &scans[(k + r) % scans.len()]).unwrap();
                        }
                        engine.step(&list, &mut out);
                        out[0]
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    // Plots need a registered font; the numbers are what matter here.
    config = Criterion::default().without_plots();
    targets = bench, bench_batch
}
criterion_main!(benches);
