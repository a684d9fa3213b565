//! Solve time of a lawnmower chain (F3DR + ICP betweens, GPS on every
//! submap, a loop closure every 5th submap to the adjacent leg).
//! `cold`: LM from the drifting chained initial guess.
//! `warm`: the graph is already optimised; add one submap and re-solve, which
//! is HALO's per-submap cost.

#![allow(clippy::unwrap_used)]

use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use halo_tasks::geometry::{BetweenKind, NodeId, PoseGraph, PoseGraphParams};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn truth_pose(i: usize) -> Isometry3<f64> {
    let nadir = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, -1.0, 0.0, //
        -1.0, 0.0, 0.0, //
        0.0, 0.0, -1.0,
    ));
    let (leg, k) = (i / 10, (i % 10) as f64);
    let (east, heading) = if leg % 2 == 0 {
        (10.0 * k, 0.0)
    } else {
        (90.0 - 10.0 * k, 180.0 * DEG)
    };
    let yaw = heading + 8.0 * DEG * (0.7 * i as f64).sin();
    let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * nadir;
    Isometry3::from_parts(
        Translation3::new(east, 25.0 * leg as f64, 40.0),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

fn noisy(a: &Isometry3<f64>, b: &Isometry3<f64>, rng: &mut ChaCha8Rng) -> Isometry3<f64> {
    let a_from_b = a.inverse() * b;
    let rot = Normal::new(0.0, 0.5 * DEG).unwrap();
    let trans = Normal::new(0.0, 0.02 * a_from_b.translation.vector.norm()).unwrap();
    let dtheta = Vector3::from_fn(|_, _| rot.sample(rng));
    let dt = Vector3::from_fn(|_, _| trans.sample(rng));
    a_from_b
        * Isometry3::from_parts(
            Translation3::from(dt),
            UnitQuaternion::from_scaled_axis(dtheta),
        )
}

/// Appends submap `i` (initial = previous estimate chained with F3DR).
fn add_submap(graph: &mut PoseGraph, i: usize, rng: &mut ChaCha8Rng) {
    let gps = Normal::new(0.0, 3.0).unwrap();
    let truth = truth_pose(i);
    if i == 0 {
        graph.add_node(truth).unwrap();
    } else {
        let prev = NodeId(i as u32 - 1);
        let f3dr = noisy(&truth_pose(i - 1), &truth, rng);
        let icp = noisy(&truth_pose(i - 1), &truth, rng);
        let initial = graph.world_from_submap(prev).unwrap() * f3dr;
        let node = graph.add_node(initial).unwrap();
        graph
            .add_between(prev, node, f3dr, BetweenKind::F3dr)
            .unwrap();
        graph
            .add_between(prev, node, icp, BetweenKind::Icp)
            .unwrap();
        // Loop closure back to the previous leg at the same easting.
        let (leg, k) = (i / 10, i % 10);
        if leg > 0 && k % 5 == 0 {
            let j = (leg - 1) * 10 + 9 - k;
            let z = noisy(&truth_pose(j), &truth, rng);
            graph
                .add_between(NodeId(j as u32), node, z, BetweenKind::LoopClosure)
                .unwrap();
        }
    }
    let fix = truth.translation.vector + Vector3::from_fn(|_, _| gps.sample(rng));
    graph.add_gps_prior(NodeId(i as u32), fix).unwrap();
}

fn build(n: usize, rng: &mut ChaCha8Rng) -> PoseGraph {
    let mut graph = PoseGraph::new(PoseGraphParams::default()).unwrap();
    for i in 0..n {
        add_submap(&mut graph, i, rng);
    }
    graph
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("pose_graph");
    group.sample_size(10);
    for n in [100usize, 500, 1000] {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let cold = build(n, &mut rng);
        let report = cold.clone().optimize().unwrap();
        eprintln!("n={n}: cold solve {report:?}");
        group.bench_with_input(BenchmarkId::new("cold", n), &n, |b, _| {
            b.iter_batched(
                || cold.clone(),
                |mut g| g.optimize().unwrap(),
                BatchSize::LargeInput,
            )
        });

        let mut warm = build(n - 1, &mut rng);
        warm.optimize().unwrap();
        add_submap(&mut warm, n - 1, &mut rng);
        let report = warm.clone().optimize().unwrap();
        eprintln!("n={n}: warm solve {report:?}");
        group.bench_with_input(BenchmarkId::new("warm_add_one", n), &n, |b, _| {
            b.iter_batched(
                || warm.clone(),
                |mut g| g.optimize().unwrap(),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
