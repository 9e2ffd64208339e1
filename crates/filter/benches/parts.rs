//! Cost of the two steps that dominate an update at K = 100: drawing one subgoal's
//! motion noise and one systematic resampling, each for K = 100 particles.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use t2reward_filter::{GaussianNoise, SystematicResampler};

const K: usize = 100;

fn noise(c: &mut Criterion) {
    let noise = GaussianNoise::new(0.01);
    let mut draws = vec![0.0_f32; K];
    let mut rng = Pcg64Mcg::seed_from_u64(1);
    c.bench_function("filter_parts/noise/K100", |b| {
        b.iter(|| {
            noise.fill(&mut rng, &mut draws);
            black_box(draws[K / 2])
        })
    });
}

fn resampling(c: &mut Criterion) {
    // Weights as a switching filter sees them at rest: most particles on the side the
    // evidence favours, every seventh a switched particle with a small weight.
    let raw: Vec<f64> = (0..K)
        .map(|i| {
            if i % 7 == 0 {
                0.0004
            } else {
                0.01 + i as f64 * 1e-5
            }
        })
        .collect();
    let total: f64 = raw.iter().sum();
    let weights: Vec<f64> = raw.iter().map(|w| w / total).collect();
    let mut resampler = SystematicResampler::new(K);
    let mut u = 0.1_f64;
    c.bench_function("filter_parts/systematic_resampling/K100", |b| {
        b.iter(|| {
            u = (u + 0.37) % 1.0;
            black_box(resampler.resample(black_box(&weights), u).indices[K / 2])
        })
    });
}

criterion_group!(benches, noise, resampling);
criterion_main!(benches);
