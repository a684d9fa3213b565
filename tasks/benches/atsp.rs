//! Global tour planning time at typical frontier counts: exact at 5 and 12 clusters,
//! heuristic at 30 and 60, on planner-like costs (distance plus a climbing penalty).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use halo_tasks::planning::atsp::{CostMatrix, SolverOptions, solve_open_path};

/// Seeded, so every run times the same instances.
struct SplitMix64(u64);

impl SplitMix64 {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The robot and `clusters` centroids in a 100 m x 100 m x 20 m box; climbing costs extra.
fn terrain(clusters: usize, seed: u64) -> CostMatrix {
    let mut random = SplitMix64(seed);
    let points: Vec<[f64; 3]> = (0..=clusters)
        .map(|_| {
            [
                100.0 * random.unit(),
                100.0 * random.unit(),
                20.0 * random.unit(),
            ]
        })
        .collect();
    CostMatrix::from_fn(clusters + 1, |i, j| {
        let [a, b] = [points[i], points[j]];
        let distance =
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        distance + 0.5 * (b[2] - a[2]).max(0.0)
    })
    .expect("finite, non-negative costs")
}

fn atsp(c: &mut Criterion) {
    let opts = SolverOptions::default();
    let mut group = c.benchmark_group("solve_open_path");
    for clusters in [5, 12, 30, 60] {
        let m = terrain(clusters, 42);
        group.bench_with_input(BenchmarkId::from_parameter(clusters), &m, |b, m| {
            b.iter(|| solve_open_path(black_box(m), &opts))
        });
    }
    group.finish();
}

criterion_group!(benches, atsp);
criterion_main!(benches);
