#![allow(clippy::unwrap_used)]

//! Tests for cloud features and colored ICP on seeded synthetic scenes.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::*;
use crate::geometry::cloud::{CloudIndex, PointCloud};

/// Smooth bands plus a soft checker: gradients at every scale ICP uses.
fn texture(x: f64, y: f64) -> [f32; 3] {
    use std::f64::consts::TAU;
    let smooth = 0.5 + 0.2 * (TAU * x / 3.0).sin() * (TAU * y / 4.0).sin();
    let pattern = 0.12 * (TAU * (x + 0.5 * y) / 1.7).sin() + 0.08 * (TAU * y / 2.3).cos();
    let i = (smooth + pattern).clamp(0.0, 1.0);
    [
        i as f32,
        (0.8 * i + 0.1) as f32,
        (1.0 - i) as f32 * 0.5 + 0.25,
    ]
}

/// Aerial-like terrain: rolling ground, two bumps, two flat-topped boxes.
fn terrain_height(x: f64, y: f64) -> f64 {
    let bump =
        |cx: f64, cy: f64, s: f64, h: f64| h * (-((x - cx).powi(2) + (y - cy).powi(2)) / s).exp();
    let mut z = 0.3 * (x / 2.5).sin() * (y / 3.5).cos()
        + bump(4.0, -3.0, 8.0, 0.8)
        + bump(-5.0, 4.0, 5.0, 1.0);
    if (x - 2.0).abs() < 2.0 && (y - 5.0).abs() < 1.5 {
        z += 1.2;
    }
    if (x + 4.0).abs() < 1.5 && (y + 5.0).abs() < 2.5 {
        z += 0.8;
    }
    z
}

/// Jittered grid over a `side_m` square centred on the origin.
fn scene(side_m: f64, spacing_m: f64, flat: bool, seed: u64) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.003).expect("valid sigma");
    let steps = (side_m / spacing_m) as usize;
    let mut points = Vec::new();
    let mut colors = Vec::new();
    for i in 0..steps {
        for j in 0..steps {
            let x = -side_m / 2.0 + (i as f64 + rng.random_range(0.1..0.9)) * spacing_m;
            let y = -side_m / 2.0 + (j as f64 + rng.random_range(0.1..0.9)) * spacing_m;
            let z = if flat {
                0.0
            } else {
                terrain_height(x, y) + noise.sample(&mut rng)
            };
            points.push(Point3::new(x, y, z));
            colors.push(texture(x, y));
        }
    }
    PointCloud::new(points, colors).expect("synthetic cloud is valid")
}

fn pose(t: [f64; 3], roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_euler_angles(
            roll_deg.to_radians(),
            pitch_deg.to_radians(),
            yaw_deg.to_radians(),
        ),
    )
}

/// (translation error m, rotation error deg) of `estimate` against `truth`.
fn pose_error(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let delta = estimate.inverse() * truth;
    let dt = (estimate.translation.vector - truth.translation.vector).norm();
    (dt, delta.rotation.angle().to_degrees())
}

/// Target and source are independent samplings (different jitter and
/// noise) of one scene; the source is expressed in a frame where
/// `point_in_target = truth * point_in_source`.
fn pair(truth: &Isometry3<f64>, flat: bool) -> (PointCloud, PointCloud) {
    let target = scene(20.0, 0.25, flat, 7);
    let source = scene(20.0, 0.25, flat, 8).transformed(&truth.inverse());
    (source, target)
}

fn halo_single_stage() -> ColoredIcpParams {
    ColoredIcpParams {
        stages: vec![IcpStage {
            voxel_m: 0.2,
            max_correspondence_m: 0.2,
            max_iterations: 30,
        }],
        ..ColoredIcpParams::default()
    }
}

#[test]
fn recovers_known_transform_from_identity() {
    let truth = pose([0.5, -0.3, 0.1], 0.6, -0.8, 3.0);
    let (source, target) = pair(&truth, false);
    let result = colored_icp(
        &source,
        &target,
        &Isometry3::identity(),
        &ColoredIcpParams::default(),
    )
    .expect("registers");
    let (dt, dr) = pose_error(&result.target_from_source, &truth);
    println!(
        "identity start: {dt:.5} m {dr:.5} deg, fitness {:.3} rmse {:.4} iters {}",
        result.fitness, result.inlier_rmse, result.iterations
    );
    assert!(dt < 0.01, "translation error {dt} m");
    assert!(dr < 0.1, "rotation error {dr} deg");
    assert!(result.fitness > 0.9, "fitness {}", result.fitness);
    assert_eq!(
        accept(&result.initial, &result, &IcpGate::default()),
        Verdict::Keep
    );
}

#[test]
fn recovers_from_large_offset_coarse_to_fine() {
    let truth = pose([0.5, -0.3, 0.1], 0.6, -0.8, 3.0);
    let (source, target) = pair(&truth, false);
    // 3 m horizontal and 5 deg yaw wrong, on top of the true transform.
    let init = pose([2.4, -1.8, 0.0], 0.0, 0.0, 5.0) * truth;
    let (dt0, dr0) = pose_error(&init, &truth);
    let result =
        colored_icp(&source, &target, &init, &ColoredIcpParams::default()).expect("registers");
    let (dt, dr) = pose_error(&result.target_from_source, &truth);
    println!(
        "offset start {dt0:.2} m {dr0:.2} deg -> {dt:.5} m {dr:.5} deg, iters {}",
        result.iterations
    );
    assert!(dt < 0.01, "translation error {dt} m");
    assert!(dr < 0.1, "rotation error {dr} deg");
}

#[test]
fn colour_constrains_in_plane_motion_on_flat_field() {
    let truth = pose([0.15, 0.0, 0.0], 0.0, 0.0, 0.0);
    let (source, target) = pair(&truth, true);
    let params = halo_single_stage();
    let colored = colored_icp(&source, &target, &Isometry3::identity(), &params).expect("colored");
    let plane =
        point_to_plane_icp(&source, &target, &Isometry3::identity(), &params).expect("plane");
    let (dt_c, dr_c) = pose_error(&colored.target_from_source, &truth);
    let (dt_p, dr_p) = pose_error(&plane.target_from_source, &truth);
    println!(
        "flat: colored {dt_c:.5} m {dr_c:.5} deg (ratio {:.2e}), point-to-plane {dt_p:.5} m {dr_p:.5} deg (ratio {:.2e})",
        colored.information_ratio(),
        plane.information_ratio()
    );
    assert!(
        dt_c < dt_p / 3.0,
        "colored {dt_c} m vs point-to-plane {dt_p} m"
    );
    assert!(dt_c < 0.02, "colored error {dt_c} m");
    assert!(
        dt_p > 0.1,
        "point-to-plane should not see in-plane motion, got {dt_p} m"
    );
    assert!(plane.geometric_information_ratio() < 1e-8);
    assert!(colored.geometric_information_ratio() < 1e-8);
    let gate = IcpGate::default();
    assert!(matches!(
        accept(&plane.initial, &plane, &gate),
        Verdict::Degenerate { .. }
    ));
    assert!(colored.information_ratio() > gate.min_information_ratio);
}

#[test]
fn terrain_is_not_flagged_degenerate() {
    let truth = pose([0.1, 0.05, 0.0], 0.0, 0.0, 0.5);
    let (source, target) = pair(&truth, false);
    let result = point_to_plane_icp(
        &source,
        &target,
        &Isometry3::identity(),
        &halo_single_stage(),
    )
    .expect("registers");
    println!(
        "terrain point-to-plane ratio {:.2e}",
        result.geometric_information_ratio()
    );
    assert!(result.geometric_information_ratio() > IcpGate::default().min_information_ratio);
}

fn reason(result: Result<IcpResult, crate::Error>) -> GeometryError {
    match result {
        Ok(_) => panic!("expected an error"),
        Err(crate::Error::Geometry(reason)) => reason,
        Err(other) => panic!("expected a geometry error, got {other}"),
    }
}

fn too_little(what: &str, reason: &str) -> GeometryError {
    GeometryError::TooLittleData {
        what: what.to_owned(),
        reason: reason.to_owned(),
    }
}

fn non_finite(what: &str) -> GeometryError {
    GeometryError::NonFinite {
        what: what.to_owned(),
        value: "NaN or infinite".to_owned(),
    }
}

#[test]
fn bad_inputs_are_errors_with_reasons() {
    let target = scene(6.0, 0.25, false, 3);
    let params = ColoredIcpParams::default();
    let id = Isometry3::identity();

    let empty = PointCloud::default();
    assert_eq!(
        reason(colored_icp(&empty, &target, &id, &params)),
        too_little("colored ICP", "source cloud is empty")
    );
    assert_eq!(
        reason(colored_icp(&target, &empty, &id, &params)),
        too_little("colored ICP", "target cloud is empty")
    );

    let few = PointCloud::new(
        (0..7).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect(),
        vec![[0.5; 3]; 7],
    )
    .expect("valid");
    let why = reason(colored_icp(&target, &few, &id, &halo_single_stage()));
    assert_eq!(
        why,
        too_little(
            "colored ICP",
            "target cloud has 7 points after 0.2 m voxel downsampling, at least 20 are needed"
        )
    );

    let mut nan = target.clone();
    nan.points[12].y = f64::NAN;
    assert_eq!(
        reason(colored_icp(&nan, &target, &id, &params)),
        non_finite("source point 12")
    );
    let Err(crate::Error::Geometry(why)) = PointCloud::new(nan.points.clone(), nan.colors.clone())
    else {
        panic!("NaN accepted by PointCloud::new");
    };
    assert_eq!(why, non_finite("cloud point 12"));

    let mut short = target.clone();
    short.colors.pop();
    let why = reason(colored_icp(&target, &short, &id, &params));
    assert!(
        matches!(&why, GeometryError::Parameter { reason, .. } if reason.contains("colours")),
        "{why}"
    );

    let no_stages = ColoredIcpParams {
        stages: vec![],
        ..params.clone()
    };
    let why = reason(colored_icp(&target, &target, &id, &no_stages));
    assert!(
        matches!(&why, GeometryError::Parameter { reason, .. } if reason.contains("stages")),
        "{why}"
    );
    let bad_lambda = ColoredIcpParams {
        lambda_geometric: 1.5,
        ..params.clone()
    };
    let why = reason(colored_icp(&target, &target, &id, &bad_lambda));
    assert!(
        matches!(&why, GeometryError::Parameter { reason, .. } if reason.contains("lambda")),
        "{why}"
    );

    // No overlap at all: a clear error instead of a silent identity.
    let far = target.transformed(&pose([100.0, 0.0, 0.0], 0.0, 0.0, 0.0));
    let why = reason(colored_icp(&far, &target, &id, &params));
    assert!(
        matches!(&why, GeometryError::TooLittleData { reason, .. } if reason.contains("correspondences")),
        "{why}"
    );
    assert!(evaluate(&empty, &target, &id, 0.2).is_err());
    assert!(evaluate(&target, &target, &id, f64::NAN).is_err());
}

#[test]
fn gate_rejects_fitness_drop_and_rmse_growth_and_keeps_good() {
    let truth = pose([0.2, -0.1, 0.05], 0.0, 0.0, 1.0);
    let (source, target) = pair(&truth, false);
    let good = colored_icp(
        &source,
        &target,
        &Isometry3::identity(),
        &ColoredIcpParams::default(),
    )
    .expect("registers");
    let gate = IcpGate::default();
    assert_eq!(accept(&good.initial, &good, &gate), Verdict::Keep);
    assert!(good.fitness >= good.initial.fitness && good.inlier_rmse < good.initial.inlier_rmse);

    let before = evaluate(&source, &target, &good.target_from_source, 0.2).expect("evaluates");
    let worse = IcpResult {
        fitness: before.fitness - 0.05,
        ..good.clone()
    };
    assert_eq!(
        accept(&before, &worse, &gate),
        Verdict::FitnessDropped {
            before: before.fitness,
            after: worse.fitness
        }
    );
    let noisier = IcpResult {
        fitness: before.fitness,
        inlier_rmse: before.inlier_rmse * 1.3,
        ..good.clone()
    };
    assert!(matches!(
        accept(&before, &noisier, &gate),
        Verdict::RmseGrew { .. }
    ));
    let slightly = IcpResult {
        fitness: before.fitness,
        inlier_rmse: before.inlier_rmse * 1.2,
        ..good
    };
    assert_eq!(accept(&before, &slightly, &gate), Verdict::Keep);
}

#[test]
fn evaluate_counts_inliers() {
    let target = scene(4.0, 0.25, true, 1);
    let half = target.len() / 2;
    let mut source = target.clone();
    source.points.iter_mut().skip(half).for_each(|p| p.z += 1.0);
    let eval = evaluate(&source, &target, &Isometry3::identity(), 0.2).expect("evaluates");
    assert_eq!(eval.correspondences, half);
    assert!((eval.fitness - 0.5).abs() < 1e-12);
    assert!(eval.inlier_rmse < 1e-12);
}

#[test]
fn voxel_downsample_averages_per_voxel_in_order() {
    let cloud = PointCloud::new(
        vec![
            Point3::new(1.1, 0.1, 0.1),
            Point3::new(0.1, 0.1, 0.1),
            Point3::new(0.3, 0.3, 0.3),
            Point3::new(1.3, 0.1, 0.1),
        ],
        vec![
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0],
        ],
    )
    .expect("valid");
    let down = cloud.voxel_downsample(0.5).expect("downsamples");
    assert_eq!(down.len(), 2);
    assert!((down.points[0] - Point3::new(0.2, 0.2, 0.2)).norm() < 1e-12);
    assert!((down.points[1] - Point3::new(1.2, 0.1, 0.1)).norm() < 1e-12);
    assert_eq!(down.colors[0], [0.0, 0.5, 0.5]);
    assert_eq!(down.colors[1], [0.5, 0.0, 0.0]);
    assert!(down.normals.is_empty());
    assert!(cloud.voxel_downsample(0.0).is_err());
    assert!(cloud.voxel_downsample(f64::NAN).is_err());
}

fn tilted_plane_grid(normal: Vector3<f64>) -> PointCloud {
    let normal = normal.normalize();
    let a = normal
        .cross(&Vector3::x())
        .try_normalize(1e-9)
        .unwrap_or_else(|| normal.cross(&Vector3::y()).normalize());
    let b = normal.cross(&a);
    let mut points = Vec::new();
    let mut colors = Vec::new();
    for i in 0..6 {
        for j in 0..6 {
            let (s, t) = (i as f64 * 0.1, j as f64 * 0.1);
            points.push(Point3::from(a * s + b * t + normal * 2.0));
            let x = points.last().map_or(0.0, |p| p.x);
            colors.push([(0.5 + 0.3 * x) as f32; 3]);
        }
    }
    PointCloud::new(points, colors).expect("valid")
}

#[test]
fn plane_normals_are_exact_and_oriented() {
    let mut cloud = tilted_plane_grid(Vector3::z());
    let index = CloudIndex::build(&cloud.points).expect("index");
    let fallbacks = cloud
        .estimate_normals(&index, 0.25, 30, &Vector3::z())
        .expect("normals");
    assert_eq!(fallbacks, 0);
    for n in &cloud.normals {
        assert!((n - Vector3::z()).norm() < 1e-6, "{n:?}");
    }
    cloud
        .estimate_normals(&index, 0.25, 30, &-Vector3::z())
        .expect("normals");
    assert!(
        cloud
            .normals
            .iter()
            .all(|n| (n + Vector3::z()).norm() < 1e-6)
    );

    let tilt = Vector3::new(1.0, -2.0, 3.0).normalize();
    let mut tilted = tilted_plane_grid(tilt);
    let index = CloudIndex::build(&tilted.points).expect("index");
    tilted
        .estimate_normals(&index, 0.25, 30, &Vector3::z())
        .expect("normals");
    assert!(tilted.normals.iter().all(|n| (n - tilt).norm() < 1e-6));
}

#[test]
fn isolated_points_fall_back_to_orientation() {
    let mut cloud = PointCloud::new(
        vec![Point3::origin(), Point3::new(5.0, 0.0, 0.0)],
        vec![[0.5; 3]; 2],
    )
    .expect("valid");
    let index = CloudIndex::build(&cloud.points).expect("index");
    let fallbacks = cloud
        .estimate_normals(&index, 0.4, 30, &Vector3::z())
        .expect("normals");
    assert_eq!(fallbacks, 2);
    assert!(cloud.normals.iter().all(|n| *n == Vector3::z()));
    assert!(
        cloud
            .estimate_normals(&index, 0.4, 2, &Vector3::z())
            .is_err()
    );
    assert!(
        cloud
            .estimate_normals(&index, -1.0, 30, &Vector3::z())
            .is_err()
    );
    assert!(CloudIndex::build(&[]).is_err());
}

#[test]
fn colour_gradient_matches_linear_ramp_in_tangent_plane() {
    // Intensity = 0.5 + 0.3 x on the plane z = 2, so d = (0.3, 0, 0).
    let mut cloud = tilted_plane_grid(Vector3::z());
    let index = CloudIndex::build(&cloud.points).expect("index");
    assert!(
        cloud.estimate_color_gradients(&index, 0.25, 30).is_err(),
        "needs normals first"
    );
    cloud
        .estimate_normals(&index, 0.25, 30, &Vector3::z())
        .expect("normals");
    let gradients = cloud
        .estimate_color_gradients(&index, 0.25, 30)
        .expect("gradients");
    for d in &gradients {
        assert!((d - Vector3::new(0.3, 0.0, 0.0)).norm() < 1e-5, "{d:?}");
    }
}
