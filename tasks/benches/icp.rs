//! Time per colored-ICP registration against point count.

#![allow(clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use halo_tasks::geometry::cloud::PointCloud;
use halo_tasks::geometry::icp::{ColoredIcpParams, IcpStage, colored_icp};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Textured rolling terrain with `n` points over a square whose side grows
/// with `n` at a fixed ~0.2 m spacing, so density matches HALO's voxel.
fn terrain(n: usize, seed: u64) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let side = (n as f64).sqrt() * 0.2;
    let (points, colors) = (0..n)
        .map(|_| {
            let x = rng.random_range(-side / 2.0..side / 2.0);
            let y = rng.random_range(-side / 2.0..side / 2.0);
            let z = 0.4 * (x / 2.0).sin() * (y / 3.0).cos() + 0.2 * (x / 0.9 + y / 1.3).sin();
            let i = (0.5 + 0.25 * (x * 2.1).sin() * (y * 1.7).cos()) as f32;
            (Point3::new(x, y, z), [i, 0.8 * i + 0.1, 1.0 - i])
        })
        .unzip();
    PointCloud::new(points, colors).expect("synthetic cloud is valid")
}

fn bench(c: &mut Criterion) {
    let truth = Isometry3::new(Vector3::new(0.1, -0.05, 0.02), Vector3::new(0.0, 0.0, 0.01));
    let params = ColoredIcpParams {
        stages: vec![IcpStage {
            voxel_m: 0.2,
            max_correspondence_m: 0.2,
            max_iterations: 30,
        }],
        ..ColoredIcpParams::default()
    };
    registrations(c, "colored_icp_halo_single_stage", &truth, &params);
    registrations(
        c,
        "colored_icp_default_coarse_to_fine",
        &truth,
        &ColoredIcpParams::default(),
    );
}

/// One registration per point count: a second sampling of the terrain, moved by `truth`.
fn registrations(c: &mut Criterion, name: &str, truth: &Isometry3<f64>, params: &ColoredIcpParams) {
    let mut group = c.benchmark_group(name);
    group.sample_size(10);
    for n in [2_000, 8_000, 32_000] {
        let target = terrain(n, 1);
        let source = terrain(n, 2).transformed(&truth.inverse());
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                colored_icp(
                    black_box(&source),
                    black_box(&target),
                    &Isometry3::identity(),
                    params,
                )
                .expect("registers")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
