//! Cost of one `SubgoalFilter::update` (motion, likelihood, estimate, resampling) for
//! K in {100, 1000} particles and N in {1, 4, 8} subgoals, every subgoal observed, with
//! the paper's model and with the service's default (regime switching, calibrated
//! likelihood).

#![allow(clippy::expect_used)]

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use t2reward_filter::{FilterConfig, Observation, SubgoalFilter};

fn update(c: &mut Criterion) {
    for (model, base) in [
        ("paper", FilterConfig::paper()),
        ("default", FilterConfig::default()),
    ] {
        update_with(c, model, &base);
    }
}

fn update_with(c: &mut Criterion, model: &str, base: &FilterConfig) {
    let mut group = c.benchmark_group(format!("filter_update/{model}"));
    for k in [100, 1000] {
        for n in [1, 4, 8] {
            let config = FilterConfig {
                particles: k,
                seed: 42,
                ..base.clone()
            };
            let h0: Vec<bool> = (0..n).map(|i| i % 2 == 0).collect();
            let mut filter = SubgoalFilter::new(&config, &h0).expect("valid configuration");
            // Two alternating frames: half the subgoals look satisfied, half not, and
            // the pattern flips, so the particle cloud keeps moving as in a real run.
            let mut frames = [Observation::new(n), Observation::new(n)];
            for (f, obs) in frames.iter_mut().enumerate() {
                for i in 0..n {
                    let satisfied = (i + f) % 2 == 0;
                    let (d0, d1) = if satisfied { (0.4, 0.02) } else { (0.02, 0.4) };
                    obs.set(i, d0, d1).expect("valid distances");
                }
            }
            let mut frame = 0_usize;
            group.throughput(Throughput::Elements(1));
            group.bench_function(BenchmarkId::new(format!("K{k}"), format!("N{n}")), |b| {
                b.iter(|| {
                    frame = frame.wrapping_add(1);
                    let obs = &frames[(frame / 16) % 2];
                    black_box(filter.update(black_box(obs)).map(|h| h[0]))
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, update);
criterion_main!(benches);
