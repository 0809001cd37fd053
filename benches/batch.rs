//! Throughput of the three backends on the default harmonic workload (instance-steps per
//! second; criterion reports time per batch, the throughput line gives instance-steps/s).
//! The GPU group is skipped with a note when no adapter exists.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use prsm::batch::{CpuEngine, Engine, Precision, ReferenceEngine};
use prsm::gpu::GpuEngine;
use prsm::model::{Clearances, Params};
use prsm::scenario::{HarmonicCase, Scenario, StepChoice};
use prsm::simd::SimdEngine;
use prsm::simulate::Instance;

/// `n` default-model harmonic instances (16 kN, 200 Hz) of `cycles` load periods.
fn workload(n: u64, cycles: u32) -> Vec<Instance> {
    let p = Params {
        error_sd: 0.44e-6,
        ..Params::default()
    };
    let h = HarmonicCase {
        settle_cycles: Some(cycles - 1),
        measure_cycles: 1,
        ..HarmonicCase::default()
    };
    (0..n)
        .map(|draw| {
            Instance::new(
                p.clone(),
                Clearances::drawn(&p, 1, draw),
                Scenario::Harmonic(h.clone()),
                StepChoice::AUTO,
                1e-8,
            )
            .unwrap()
        })
        .collect()
}

fn steps(batch: &[Instance]) -> u64 {
    batch.iter().map(|i| i.grid().unwrap().steps).sum()
}

fn bench_engine(c: &mut Criterion, name: &str, e: &dyn Engine, batch: &[Instance]) {
    let mut g = c.benchmark_group(name);
    g.sample_size(10);
    g.throughput(Throughput::Elements(steps(batch)));
    g.bench_function(
        format!(
            "{} instances x {} steps",
            batch.len(),
            batch[0].grid().unwrap().steps
        ),
        |b| b.iter(|| e.run_batch(batch, &|_| {}).unwrap()),
    );
    g.finish();
}

fn gpu_batch(c: &mut Criterion) {
    match GpuEngine::new(None) {
        Ok(e) => {
            let batch = workload(512, 2);
            e.run_batch(&batch[..1], &|_| {}).unwrap(); // compile the pipeline outside the timing
            bench_engine(c, "gpu_batch", &e, &batch);
        }
        Err(err) => eprintln!("gpu_batch skipped: {err}"),
    }
}

fn cpu_batch(c: &mut Criterion) {
    bench_engine(
        c,
        "cpu_batch_f64",
        &CpuEngine {
            precision: Precision::F64,
        },
        &workload(64, 2),
    );
    bench_engine(
        c,
        "cpu_batch_f32",
        &CpuEngine {
            precision: Precision::F32,
        },
        &workload(64, 2),
    );
}

fn cpu_simd_batch(c: &mut Criterion) {
    for (name, precision) in [
        ("cpu_simd_batch_f64", Precision::F64),
        ("cpu_simd_batch_f32", Precision::F32),
    ] {
        bench_engine(c, name, &SimdEngine::new(precision), &workload(64, 2));
    }
}

fn reference(c: &mut Criterion) {
    bench_engine(c, "reference", &ReferenceEngine, &workload(2, 2));
}

criterion_group!(benches, gpu_batch, cpu_batch, cpu_simd_batch, reference);
criterion_main!(benches);
