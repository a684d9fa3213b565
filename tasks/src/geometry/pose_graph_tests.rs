#![allow(clippy::unwrap_used)]

//! Tests for the pose graph and the GPS gate on a synthetic lawnmower survey.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::*;
use crate::GeometryError;

#[test]
fn pose_graph_is_send_and_clone() {
    fn check<T: Send + Sync + Clone + std::fmt::Debug>() {}
    check::<PoseGraph>();
}

const DEG: f64 = std::f64::consts::PI / 180.0;
const GPS_SIGMA_M: f64 = 3.0;

/// Lawnmower survey at ~40 m: legs of 10 submaps 10 m apart, 25 m between
/// legs, heading east/west with a yaw wobble and small roll/pitch, camera
/// nadir (z down, x to the drone's right, y to its back).
fn lawnmower(n: usize) -> Vec<Isometry3<f64>> {
    let camera_from_heading_east = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, -1.0, 0.0, //
        -1.0, 0.0, 0.0, //
        0.0, 0.0, -1.0,
    ));
    (0..n)
        .map(|i| {
            let (leg, k) = (i / 10, (i % 10) as f64);
            let (east, heading) = if leg % 2 == 0 {
                (10.0 * k, 0.0)
            } else {
                (90.0 - 10.0 * k, 180.0 * DEG)
            };
            let fi = i as f64;
            let yaw = heading + 8.0 * DEG * (0.7 * fi).sin();
            let tilt = Rotation3::from_euler_angles(
                3.0 * DEG * (0.5 * fi).cos(),
                2.0 * DEG * (0.9 * fi).sin(),
                0.0,
            );
            let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
                * camera_from_heading_east
                * tilt;
            let position = Vector3::new(east, 25.0 * leg as f64, 40.0 + (0.3 * fi).sin());
            Isometry3::from_parts(
                Translation3::from(position),
                UnitQuaternion::from_rotation_matrix(&rotation),
            )
        })
        .collect()
}

/// True relative pose perturbed on the right: 0.5 deg per rotation axis,
/// 2 % of the baseline per translation axis.
fn noisy_relative(a: &Isometry3<f64>, b: &Isometry3<f64>, rng: &mut ChaCha8Rng) -> Isometry3<f64> {
    let a_from_b = a.inverse() * b;
    let baseline = a_from_b.translation.vector.norm();
    let rot = Normal::new(0.0, 0.5 * DEG).unwrap();
    let trans = Normal::new(0.0, 0.02 * baseline.max(1e-3)).unwrap();
    let dtheta = Vector3::from_fn(|_, _| rot.sample(rng));
    let dt = Vector3::from_fn(|_, _| trans.sample(rng));
    a_from_b
        * Isometry3::from_parts(
            Translation3::from(dt),
            UnitQuaternion::from_scaled_axis(dtheta),
        )
}

/// Sigmas that match `noisy_relative`'s noise model for this pose pair.
fn matched_sigmas(a: &Isometry3<f64>, b: &Isometry3<f64>) -> Sigmas6 {
    let t = 0.02 * (a.inverse() * b).translation.vector.norm();
    [0.5 * DEG, 0.5 * DEG, 0.5 * DEG, t, t, t]
}

fn rms_rotation_error_deg(truth: &[Isometry3<f64>], est: &[Isometry3<f64>]) -> f64 {
    let sum: f64 = truth
        .iter()
        .zip(est)
        .map(|(t, e)| (t.rotation.angle_to(&e.rotation) / DEG).powi(2))
        .sum();
    (sum / truth.len() as f64).sqrt()
}

fn gps_noise(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let n = Normal::new(0.0, GPS_SIGMA_M).unwrap();
    Vector3::from_fn(|_, _| n.sample(rng))
}

fn position_rmse(truth: &[Isometry3<f64>], est: &[Vector3<f64>]) -> f64 {
    let sum: f64 = truth
        .iter()
        .zip(est)
        .map(|(t, e)| (t.translation.vector - e).norm_squared())
        .sum();
    (sum / truth.len() as f64).sqrt()
}

fn estimates(graph: &PoseGraph) -> Vec<Isometry3<f64>> {
    (0..graph.len() as u32)
        .map(|i| graph.world_from_submap(NodeId(i)).unwrap())
        .collect()
}

fn max_rotation_error_deg(truth: &[Isometry3<f64>], est: &[Isometry3<f64>]) -> f64 {
    truth
        .iter()
        .zip(est)
        .map(|(t, e)| t.rotation.angle_to(&e.rotation) / DEG)
        .fold(0.0, f64::max)
}

fn positions(poses: &[Isometry3<f64>]) -> Vec<Vector3<f64>> {
    poses.iter().map(|p| p.translation.vector).collect()
}

struct BatchResult {
    rmse: f64,
    gps_rmse: f64,
    drift_rmse: f64,
    rot_rms: f64,
    rot_max: f64,
    drift_rot_rms: f64,
    report: SolveReport,
}

/// 50-submap survey: F3DR + ICP betweens, optional loop closures between
/// adjacent legs (side overlap), GPS on every submap, one batch solve.
fn batch_run(matched: bool, loops: bool) -> BatchResult {
    batch_run_with(matched, loops, PoseGraphParams::default())
}

fn batch_run_with(matched: bool, loops: bool, params: PoseGraphParams) -> BatchResult {
    let truth = lawnmower(50);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut graph = PoseGraph::new(params).unwrap();
    let add = |graph: &mut PoseGraph, i: usize, j: usize, z, kind| {
        if matched {
            let s = matched_sigmas(&truth[i], &truth[j]);
            graph.add_between_with_sigmas(NodeId(i as u32), NodeId(j as u32), z, s)
        } else {
            graph.add_between(NodeId(i as u32), NodeId(j as u32), z, kind)
        }
        .unwrap()
    };
    let gps: Vec<Vector3<f64>> = truth
        .iter()
        .map(|pose| pose.translation.vector + gps_noise(&mut rng))
        .collect();
    // The first submap starts where its fix says, with the true attitude (an IMU's), as
    // the reconstructor places it.
    let first = Isometry3::from_parts(Translation3::from(gps[0]), truth[0].rotation);
    let mut chained = vec![first];
    graph.add_node(first).unwrap();
    for i in 1..truth.len() {
        let f3dr = noisy_relative(&truth[i - 1], &truth[i], &mut rng);
        let icp = noisy_relative(&truth[i - 1], &truth[i], &mut rng);
        chained.push(chained[i - 1] * f3dr);
        graph.add_node(chained[i]).unwrap();
        add(&mut graph, i - 1, i, f3dr, BetweenKind::F3dr);
        add(&mut graph, i - 1, i, icp, BetweenKind::Icp);
    }
    for (i, fix) in gps.iter().enumerate() {
        graph.add_gps_prior(NodeId(i as u32), *fix).unwrap();
    }
    if loops {
        // Node k of leg l sees node 9-k of leg l+1 (same easting, 25 m north).
        for i in (0..40).step_by(2) {
            let j = (i / 10) * 10 + 19 - i % 10;
            let z = noisy_relative(&truth[i], &truth[j], &mut rng);
            add(&mut graph, i, j, z, BetweenKind::LoopClosure);
        }
    }
    let report = graph.optimize().unwrap();
    let est = estimates(&graph);
    BatchResult {
        rmse: position_rmse(&truth, &positions(&est)),
        gps_rmse: position_rmse(&truth, &gps),
        drift_rmse: position_rmse(&truth, &positions(&chained)),
        rot_rms: rms_rotation_error_deg(&truth, &est),
        rot_max: max_rotation_error_deg(&truth, &est),
        drift_rot_rms: rms_rotation_error_deg(&truth, &chained),
        report,
    }
}

fn print_batch(name: &str, r: &BatchResult) {
    println!(
        "{name}: rmse {:.3} m (gps {:.3}, chained {:.3}); rot rms {:.3} max {:.3} deg \
         (chained rms {:.3}); {:?}",
        r.rmse, r.gps_rmse, r.drift_rmse, r.rot_rms, r.rot_max, r.drift_rot_rms, r.report
    );
}

#[test]
fn batch_lawnmower_beats_gps_and_drift() {
    let r = batch_run(true, true);
    print_batch("matched sigmas + loops", &r);
    assert_eq!(r.report.nodes, 50);
    assert_eq!(r.report.factors, 1 + 2 * 49 + 50 + 20);
    assert!(r.report.iterations > 0 && r.report.final_cost < r.report.initial_cost);
    assert!(
        r.rmse < 0.3 * r.gps_rmse,
        "rmse {} vs gps {}",
        r.rmse,
        r.gps_rmse
    );
    assert!(
        r.rmse < 0.5 * r.drift_rmse,
        "rmse {} vs drift {}",
        r.rmse,
        r.drift_rmse
    );
    assert!(r.rot_rms < 1.0, "rotation rms {} deg", r.rot_rms);
    assert!(r.rot_rms < 0.4 * r.drift_rot_rms);

    // Without loop closures rotation about the (straight) legs is barely
    // observable from translation-only GPS, so rotations drift more.
    let r = batch_run(true, false);
    print_batch("matched sigmas, no loops", &r);
    assert!(r.rmse < 0.5 * r.gps_rmse);

    // HALO's default sigmas (0.1 rad / 0.1 m) are loose in rotation and
    // tight in translation for this noise; positions still beat GPS.
    let r = batch_run(false, true);
    print_batch("HALO default sigmas + loops", &r);
    assert!(r.rmse < 0.6 * r.gps_rmse);
}

#[test]
fn with_gps_the_first_fix_does_not_pin_the_map() {
    // An anchor as tight as without GPS holds the whole map at the first submap's noisy
    // fix; letting GPS fix the position gauge averages all fixes.
    let pinned = PoseGraphParams {
        anchor_with_gps: [1e-6; 6],
        ..PoseGraphParams::default()
    };
    for loops in [true, false] {
        let loose = batch_run_with(true, loops, PoseGraphParams::default());
        let tight = batch_run_with(true, loops, pinned.clone());
        print_batch("GPS fixes the gauge", &loose);
        print_batch("pinned at the first fix", &tight);
        assert!(
            loose.rmse < 0.8 * tight.rmse,
            "{} vs {}",
            loose.rmse,
            tight.rmse
        );
    }
}

/// Runs the incremental pipeline (node, F3DR + ICP, gated GPS, LM every
/// submap) and returns (rmse, worst error at an outlier node, counts, graph,
/// decisions).
fn incremental_run(
    truth: &[Isometry3<f64>],
    outliers: &[usize],
    dropouts: &[usize],
    params: PoseGraphParams,
    gate_probability: Option<f64>,
) -> (f64, f64, GpsCounts, PoseGraph, Vec<GpsDecision>) {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut graph = PoseGraph::new(params).unwrap();
    let mut gate = GpsGate::new(GpsGateParams {
        probability: gate_probability.unwrap_or(0.999),
        ..GpsGateParams::default()
    })
    .unwrap();
    let mut decisions = Vec::new();
    for i in 0..truth.len() {
        let node = if i == 0 {
            graph.add_node(truth[0]).unwrap()
        } else {
            let f3dr = noisy_relative(&truth[i - 1], &truth[i], &mut rng);
            let icp = noisy_relative(&truth[i - 1], &truth[i], &mut rng);
            let prev = NodeId(i as u32 - 1);
            let predicted = graph.world_from_submap(prev).unwrap() * f3dr;
            let node = graph.add_node(predicted).unwrap();
            let sigmas = matched_sigmas(&truth[i - 1], &truth[i]);
            for z in [f3dr, icp] {
                graph
                    .add_between_with_sigmas(prev, node, z, sigmas)
                    .unwrap();
            }
            node
        };
        let mut fix = truth[i].translation.vector + gps_noise(&mut rng);
        if outliers.contains(&i) {
            fix += Vector3::new(30.0, -40.0, 0.0); // 50 m multipath jump
        }
        let fix = (!dropouts.contains(&i)).then_some(GpsFix {
            position_in_world: fix,
            sigma_m: Vector3::repeat(GPS_SIGMA_M),
        });
        // Prediction uncertainty: previous optimised pose (~1 m) plus the
        // F3DR step (2 % of 10 m), generously rounded up.
        let cov = Matrix3::from_diagonal_element(2.0f64.powi(2));
        let factors_before = graph.factor_count();
        let decision = match (gate_probability, fix) {
            (Some(_), _) | (None, None) => graph.add_gps_prior_gated(&mut gate, node, fix, &cov),
            // No gate: every fix becomes a prior (Huber / L2 alone).
            (None, Some(fix)) => graph
                .add_gps_prior_with_sigmas(node, fix.position_in_world, fix.sigma_m)
                .map(|()| GpsDecision::Accepted {
                    mahalanobis_sq: f64::NAN,
                    forced: false,
                }),
        }
        .unwrap();
        if decision == GpsDecision::Dropout {
            assert_eq!(
                graph.factor_count(),
                factors_before,
                "dropout added a factor"
            );
        }
        decisions.push(decision);
        graph.optimize().unwrap();
    }
    let est = positions(&estimates(&graph));
    let worst_near_outlier = outliers
        .iter()
        .map(|&i| (truth[i].translation.vector - est[i]).norm())
        .fold(0.0, f64::max);
    let rmse = position_rmse(truth, &est);
    (rmse, worst_near_outlier, gate.counts(), graph, decisions)
}

#[test]
fn gate_rejects_outliers_and_counts_dropouts() {
    let truth = lawnmower(100);
    let outliers = [23, 71]; // 2 %
    let dropouts = [50];
    let (rmse, worst, counts, graph, decisions) = incremental_run(
        &truth,
        &outliers,
        &dropouts,
        PoseGraphParams::default(),
        Some(0.999),
    );
    let (rmse_huber, worst_huber, _, g_h, _) = incremental_run(
        &truth,
        &outliers,
        &dropouts,
        PoseGraphParams::default(),
        None,
    );
    assert_eq!(g_h.gps_prior_count(), 99);
    let l2 = PoseGraphParams {
        gps_huber_k: f64::INFINITY,
        ..PoseGraphParams::default()
    };
    let (rmse_l2, worst_l2, ..) = incremental_run(&truth, &outliers, &dropouts, l2, None);
    let (rmse_clean, ..) = incremental_run(&truth, &[], &[], PoseGraphParams::default(), None);
    println!(
        "incremental rmse / worst error at outlier nodes: gated {rmse:.4} / {worst:.4} m, \
         huber-only {rmse_huber:.4} / {worst_huber:.4} m, l2-only {rmse_l2:.4} / {worst_l2:.4} m, \
         no outliers {rmse_clean:.4} m; counts {counts:?}"
    );
    for &i in &outliers {
        assert!(
            matches!(decisions[i], GpsDecision::RejectedOutlier { .. }),
            "outlier {i}: {:?}",
            decisions[i]
        );
    }
    assert_eq!(decisions[50], GpsDecision::Dropout);
    assert_eq!(
        counts,
        GpsCounts {
            accepted: 97,
            rejected_outliers: 2,
            dropouts: 1,
            forced_accepts: 0
        }
    );
    assert_eq!(graph.gps_prior_count(), 97);
    assert!(rmse < 1.5, "gated rmse {rmse}");
    assert!(
        rmse < rmse_clean + 0.15,
        "gated {rmse} vs clean {rmse_clean}"
    );
    assert!(
        worst < worst_l2,
        "at outliers: gate {worst} vs plain L2 {worst_l2}"
    );
}

fn two_node_graph() -> PoseGraph {
    two_node_graph_with(PoseGraphParams::default())
}

/// Node 1 at node 0's (10, 0, 0) by one F3DR between factor.
fn two_node_graph_with(params: PoseGraphParams) -> PoseGraph {
    let mut graph = PoseGraph::new(params).unwrap();
    let a = graph.add_node(Isometry3::identity()).unwrap();
    let b = graph
        .add_node(Isometry3::translation(10.0, 0.0, 0.0))
        .unwrap();
    graph
        .add_between(
            a,
            b,
            Isometry3::translation(10.0, 0.0, 0.0),
            BetweenKind::F3dr,
        )
        .unwrap();
    graph
}

#[test]
fn bad_input_is_rejected_with_reason() {
    let mut graph = two_node_graph();
    let ok = Isometry3::identity();
    let err = |r: Result<(), crate::Error>| match r {
        Err(crate::Error::Geometry(e)) => e,
        other => panic!("expected a geometry error, got {other:?}"),
    };
    let unknown = |node| GeometryError::UnknownNode { node, nodes: 2 };

    let e = err(graph.add_between(NodeId(0), NodeId(7), ok, BetweenKind::LoopClosure));
    assert_eq!(e, unknown(7));
    let e = err(graph.add_gps_prior(NodeId(7), Vector3::zeros()));
    assert_eq!(e, unknown(7));
    let e = err(graph.world_from_submap(NodeId(2)).map(|_| ()));
    assert_eq!(e, unknown(2));
    let e = err(graph.add_between(NodeId(1), NodeId(1), ok, BetweenKind::Icp));
    assert_eq!(e, GeometryError::SelfLoop { node: 1 });

    let nan = Isometry3::translation(f64::NAN, 0.0, 0.0);
    let e = err(graph.add_between(NodeId(0), NodeId(1), nan, BetweenKind::Icp));
    assert!(
        matches!(&e, GeometryError::NonFinite { what, .. } if what == "measurement between 0 and 1"),
        "{e}"
    );
    let e = err(graph.add_gps_prior(NodeId(1), Vector3::new(0.0, f64::INFINITY, 0.0)));
    assert!(
        matches!(&e, GeometryError::NonFinite { what, .. } if what == "GPS position on node 1"),
        "{e}"
    );
    let e = err(graph.add_node(nan).map(|_| ()));
    assert!(
        matches!(&e, GeometryError::NonFinite { what, .. } if what == "initial pose for node 2"),
        "{e}"
    );

    let bad_sigma = |e: &GeometryError| matches!(e, GeometryError::Parameter { reason, .. } if reason.starts_with("sigma must be > 0"));
    let e = err(graph.add_gps_prior_with_sigma(NodeId(1), Vector3::zeros(), 0.0));
    assert!(bad_sigma(&e), "{e}");
    let e = err(graph.add_between_with_sigmas(
        NodeId(0),
        NodeId(1),
        ok,
        [0.1, 0.1, -1.0, 0.1, 0.1, 0.1],
    ));
    assert!(bad_sigma(&e), "{e}");
    let bad = PoseGraphParams {
        gps_sigma_m: Vector3::new(3.0, 3.0, 0.0),
        ..PoseGraphParams::default()
    };
    let e = err(PoseGraph::new(bad).map(|_| ()));
    assert!(
        bad_sigma(&e)
            && matches!(&e, GeometryError::Parameter { name, .. } if name == "gps_sigma_m"),
        "{e}"
    );
    let bad = PoseGraphParams {
        f3dr_sigma: [0.1, 0.1, 0.1, f64::NAN, 0.1, 0.1],
        ..PoseGraphParams::default()
    };
    assert!(PoseGraph::new(bad).is_err());

    // Nothing above changed the graph: 2 nodes, anchor + 1 between.
    assert_eq!((graph.len(), graph.factor_count()), (2, 2));

    // A node with only a GPS prior has a free rotation: refuse to solve.
    let c = graph
        .add_node(Isometry3::translation(20.0, 0.0, 0.0))
        .unwrap();
    graph
        .add_gps_prior(c, Vector3::new(20.0, 0.0, 0.0))
        .unwrap();
    let e = err(graph.optimize().map(|_| ()));
    assert_eq!(e, GeometryError::NotConnected { node: 2 });
}

#[test]
fn empty_graph_is_a_noop() {
    let mut graph = PoseGraph::new(PoseGraphParams::default()).unwrap();
    assert!(graph.is_empty());
    let report = graph.optimize().unwrap();
    assert_eq!(report.termination, Termination::NothingToDo);
    assert_eq!((report.nodes, report.factors, report.iterations), (0, 0, 0));
}

#[test]
fn single_anchored_node() {
    let mut graph = PoseGraph::new(PoseGraphParams::default()).unwrap();
    let pose = Isometry3::from_parts(
        Translation3::new(5.0, -3.0, 40.0),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 2.0),
    );
    let id = graph.add_node(pose).unwrap();
    let report = graph.optimize().unwrap();
    assert_eq!(report.termination, Termination::NothingToDo);
    assert_eq!((report.nodes, report.factors), (1, 1));
    // With a GPS prior GPS fixes the position gauge: the node goes to its fix 4 m off, and
    // the translation-only prior leaves its rotation alone.
    graph
        .add_gps_prior(id, Vector3::new(9.0, -3.0, 40.0))
        .unwrap();
    let report = graph.optimize().unwrap();
    assert!(report.final_cost <= report.initial_cost);
    let est = graph.world_from_submap(id).unwrap();
    let fix = Vector3::new(9.0, -3.0, 40.0);
    assert!((est.translation.vector - fix).norm() < 1e-4, "{est}");
    assert!(est.rotation.angle_to(&pose.rotation) < 1e-6);
}

#[test]
fn between_pulls_the_second_node() {
    // Node 1 starts 2 m and 10 deg off; the between factor fixes it exactly.
    let a_from_b = Isometry3::from_parts(
        Translation3::new(10.0, 0.0, 0.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
    );
    let mut graph = PoseGraph::new(PoseGraphParams::default()).unwrap();
    let a = graph.add_node(Isometry3::identity()).unwrap();
    let b = graph
        .add_node(Isometry3::from_parts(
            Translation3::new(12.0, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 + 10.0 * DEG),
        ))
        .unwrap();
    graph
        .add_between(a, b, a_from_b, BetweenKind::F3dr)
        .unwrap();
    graph.optimize().unwrap();
    let est = graph.world_from_submap(b).unwrap();
    assert!((est.translation.vector - a_from_b.translation.vector).norm() < 1e-6);
    assert!(est.rotation.angle_to(&a_from_b.rotation) < 1e-6);
}

#[test]
fn a_gps_prior_pulls_hardest_along_its_tightest_axis() {
    // One node with two fixes: one where it starts (1 m sigma), one 2 m off both east and
    // up with 1 m sigma east and 4 m up.
    let params = PoseGraphParams {
        gps_huber_k: f64::INFINITY,
        ..PoseGraphParams::default()
    };
    let mut graph = PoseGraph::new(params).unwrap();
    let b = graph
        .add_node(Isometry3::translation(10.0, 0.0, 0.0))
        .unwrap();
    graph
        .add_gps_prior_with_sigma(b, Vector3::new(10.0, 0.0, 0.0), 1.0)
        .unwrap();
    graph
        .add_gps_prior_with_sigmas(b, Vector3::new(12.0, 0.0, 2.0), Vector3::new(1.0, 1.0, 4.0))
        .unwrap();
    graph.optimize().unwrap();
    let t = graph.world_from_submap(b).unwrap().translation.vector;
    // Least squares: east moves 2 * 1/(1+1) = 1 m, up 2 * (1/16)/(1 + 1/16) = 2/17 m.
    assert!((t.x - 11.0).abs() < 1e-3, "{t}");
    assert!((t.z - 2.0 / 17.0).abs() < 1e-3, "{t}");
    assert!(t.y.abs() < 1e-6, "{t}");
}

/// Four submaps on a 40 m square, their betweens exact, every fix `bias` off the truth;
/// the first node starts at `first_start`, the others at the truth.
fn biased_square(bias: Vector3<f64>, first_start: Isometry3<f64>) -> Vec<Isometry3<f64>> {
    let truth: Vec<Isometry3<f64>> = [(0.0, 0.0), (40.0, 0.0), (40.0, 40.0), (0.0, 40.0)]
        .iter()
        .map(|&(x, y)| Isometry3::translation(x, y, 40.0))
        .collect();
    let mut graph = PoseGraph::new(PoseGraphParams::default()).unwrap();
    let ids: Vec<NodeId> = truth
        .iter()
        .enumerate()
        .map(|(i, t)| {
            graph
                .add_node(if i == 0 { first_start } else { *t })
                .unwrap()
        })
        .collect();
    for (w, ids) in truth.windows(2).zip(ids.windows(2)) {
        let a_from_b = w[0].inverse() * w[1];
        graph
            .add_between_with_sigmas(ids[0], ids[1], a_from_b, [1e-3; 6])
            .unwrap();
    }
    for (t, &id) in truth.iter().zip(&ids) {
        graph
            .add_gps_prior(id, t.translation.vector + bias)
            .unwrap();
    }
    graph.optimize().unwrap();
    estimates(&graph)
}

#[test]
fn with_gps_priors_gps_alone_fixes_the_position_gauge() {
    // A fix bias the betweens cannot see moves the whole map with it: the first node is
    // not pinned where it began, and where it began does not matter.
    let bias = Vector3::new(2.0, -1.0, 0.5);
    let truth_start = Isometry3::translation(0.0, 0.0, 40.0);
    let off_start = Isometry3::translation(6.0, 3.0, 41.0);
    let from_truth = biased_square(bias, truth_start);
    let from_off = biased_square(bias, off_start);
    let corners = [(0.0, 0.0), (40.0, 0.0), (40.0, 40.0), (0.0, 40.0)];
    for ((a, b), (x, y)) in from_truth.iter().zip(&from_off).zip(corners) {
        let expected = Vector3::new(x, y, 40.0) + bias;
        assert!(
            (a.translation.vector - expected).norm() < 1e-3,
            "{} vs {expected}",
            a.translation.vector
        );
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-3);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-5);
    }
}

#[test]
fn a_system_the_factorisation_cannot_take_is_an_error_not_a_panic() {
    // Sigmas that pass the checks but whose information overflows: with the start a hair off
    // the measurement the cost is finite while the normal equations hold infinities, and
    // their Cholesky factorisation fails (factrs's own solver panics there; the release
    // build aborts on panic). It must come back as an error, the estimates as they were.
    for tiny in [1e-155, 1e-160] {
        let params = PoseGraphParams {
            f3dr_sigma: [tiny; 6],
            ..PoseGraphParams::default()
        };
        let mut graph = PoseGraph::new(params).unwrap();
        let a = graph.add_node(Isometry3::identity()).unwrap();
        let start = Isometry3::translation(10.0 + 1e-12, 0.0, 0.0);
        let b = graph.add_node(start).unwrap();
        graph
            .add_between(
                a,
                b,
                Isometry3::translation(10.0, 0.0, 0.0),
                BetweenKind::F3dr,
            )
            .unwrap();
        let e = match graph.optimize() {
            Err(crate::Error::Geometry(e)) => e,
            other => panic!("sigma {tiny}: expected a geometry error, got {other:?}"),
        };
        assert!(
            matches!(&e, GeometryError::Solver { reason } if reason.contains("not positive definite")),
            "{tiny}: {e}"
        );
        assert_eq!(graph.world_from_submap(b).unwrap(), start);
    }
}
