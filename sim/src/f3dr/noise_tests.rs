//! The error sources a feed-forward network really has: confidence blind to the drawn
//! error, pose errors that drift together, failure on frames that share no view (and the
//! loop-closure gate rejecting what that failure produces).
#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use crate::config::{SimConfidenceSource, SimF3drConfig};
use halo_tasks::config::LoopClosureConfig;
use halo_tasks::geometry::{
    BetweenKind, GeometryFrame, GeometryReport, Keyframe, LoopCloser, NodeId, PoseGraph,
    PoseGraphParams,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::tests::{frame, intrinsics, nadir_at, run, translation};
use super::*;

/// Flat ground 40 m below, every pixel textured alike (a checkerboard of one contrast), so
/// nothing a network sees differs from pixel to pixel.
fn uniform_texture(t_ns: u64, x: f32) -> Arc<Frame> {
    let i = intrinsics();
    let mut f = Frame::new(&i);
    f.t_ns = t_ns;
    f.world_from_camera = nadir_at(x);
    for v in 0..i.height as usize {
        for u in 0..i.width as usize {
            let k = v * i.width as usize + u;
            f.depth_m[k] = 40.0;
            let grey = if (u + v) % 2 == 0 { 100 } else { 120 };
            f.rgb[k] = [grey; 3];
        }
    }
    Arc::new(f)
}

/// (confidence, |error| in metres after the frame's median scale) over the pixels away from
/// the image border (whose texture differs).
fn confidence_and_error(rec: &FrameReconstruction, truth: &Frame) -> Vec<(f32, f32)> {
    let ratio = {
        let mut r: Vec<f32> = rec
            .depth
            .iter()
            .zip(&truth.depth_m)
            .filter(|(p, t)| p.is_finite() && t.is_finite())
            .map(|(p, t)| p / t)
            .collect();
        r.sort_by(f32::total_cmp);
        r[r.len() / 2]
    };
    let (w, h) = (truth.width as usize, truth.height as usize);
    (1..h - 1)
        .flat_map(|v| (1..w - 1).map(move |u| v * w + u))
        .map(|k| {
            (
                rec.confidence[k],
                (rec.depth[k] / ratio - truth.depth_m[k]).abs(),
            )
        })
        .collect()
}

fn correlation(pairs: &[(f32, f32)]) -> f64 {
    let n = pairs.len() as f64;
    let mean = |f: fn(&(f32, f32)) -> f32| pairs.iter().map(|p| f64::from(f(p))).sum::<f64>() / n;
    let (ma, mb) = (mean(|p| p.0), mean(|p| p.1));
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for &(a, b) in pairs {
        let (da, db) = (f64::from(a) - ma, f64::from(b) - mb);
        ab += da * db;
        aa += da * da;
        bb += db * db;
    }
    ab / (aa * bb).sqrt()
}

#[test]
fn confidence_depends_on_what_is_seen_not_on_the_error_drawn() {
    let frames = [frame(1, 0.0)];
    let quiet = SimF3drConfig {
        confidence_noise: 0.0,
        ..SimF3drConfig::default()
    };
    let a = run(&mut SimF3dr::new(&quiet, intrinsics(), 1), &frames);
    let b = run(&mut SimF3dr::new(&quiet, intrinsics(), 2), &frames);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_ne!(
        bits(&a[0].depth),
        bits(&b[0].depth),
        "the seeds draw different errors"
    );
    assert_eq!(
        bits(&a[0].confidence),
        bits(&b[0].confidence),
        "and the same confidence"
    );

    // Over uniformly textured flat ground, confidence and error are unrelated; the oracle's
    // are not (so this could fail).
    let textured = [uniform_texture(1, 0.0)];
    let honest = run(
        &mut SimF3dr::new(&SimF3drConfig::default(), intrinsics(), 4),
        &textured,
    );
    let r = correlation(&confidence_and_error(&honest[0], &textured[0]));
    assert!(
        r.abs() < 0.08,
        "honest confidence correlates {r} with the error"
    );
    let oracle = SimF3drConfig {
        confidence_source: SimConfidenceSource::OracleError,
        ..SimF3drConfig::default()
    };
    let cheat = run(&mut SimF3dr::new(&oracle, intrinsics(), 4), &textured);
    let r = correlation(&confidence_and_error(&cheat[0], &textured[0]));
    assert!(
        r < -0.3,
        "the oracle's confidence correlates only {r} with the error"
    );
}

#[test]
fn flat_image_regions_get_low_confidence_and_more_noise() {
    // Left half textured, right half flat, same flat ground under both.
    let textured = uniform_texture(1, 0.0);
    let mut f = (*textured).clone();
    let w = f.width as usize;
    for (k, px) in f.rgb.iter_mut().enumerate() {
        if k % w >= w / 2 {
            *px = [110; 3];
        }
    }
    let f = Arc::new(f);
    let out = run(
        &mut SimF3dr::new(&SimF3drConfig::default(), intrinsics(), 5),
        &[Arc::clone(&f)],
    );
    let pairs = confidence_and_error(&out[0], &f);
    let inner = w - 2;
    let (left, right): (Vec<_>, Vec<_>) = pairs
        .iter()
        .enumerate()
        .partition(|(k, _)| k % inner < inner / 2 - 2);
    let mean = |s: &[(usize, &(f32, f32))], f: fn(&(f32, f32)) -> f32| {
        s.iter().map(|(_, p)| f(p)).sum::<f32>() / s.len() as f32
    };
    let (conf_l, conf_r) = (mean(&left, |p| p.0), mean(&right, |p| p.0));
    let (err_l, err_r) = (mean(&left, |p| p.1), mean(&right, |p| p.1));
    assert!(conf_l > conf_r + 0.3, "textured {conf_l}, flat {conf_r}");
    assert!(err_r > 1.3 * err_l, "textured {err_l} m, flat {err_r} m");
}

/// Lag-one correlation of the rotation errors of consecutive frames, over many batches of
/// 12 frames 1 m apart (all sharing their view).
fn lag_one_rotation_correlation(config: &SimF3drConfig) -> f64 {
    let mut model = SimF3dr::new(config, intrinsics(), 9);
    let mut pairs = Vec::new();
    for batch in 0..40u64 {
        let frames: Vec<_> = (0..12u64)
            .map(|k| frame(1000 * batch + k + 1, k as f32))
            .collect();
        let out = run(&mut model, &frames);
        let errors: Vec<Vec3> = out[1..]
            .iter()
            .map(|rec| {
                let m = Mat4::from_cols_array_2d(&rec.first_from_camera).transpose();
                let (_, rotation, _) = m.to_scale_rotation_translation();
                rotation.to_scaled_axis()
            })
            .collect();
        for w in errors.windows(2) {
            pairs.extend(w[0].to_array().into_iter().zip(w[1].to_array()));
        }
    }
    correlation(&pairs)
}

#[test]
fn pose_errors_drift_together_through_a_batch() {
    let drifting = lag_one_rotation_correlation(&SimF3drConfig::default());
    assert!(
        drifting > 0.65,
        "lag-one correlation {drifting}, configured 0.8"
    );
    let independent = lag_one_rotation_correlation(&SimF3drConfig {
        pose_error_correlation: 0.0,
        ..SimF3drConfig::default()
    });
    assert!(
        independent.abs() < 0.15,
        "independent errors correlate {independent}"
    );
}

#[test]
fn a_pair_that_shares_no_view_reconstructs_far_from_the_truth() {
    let config = SimF3drConfig::default();
    // 2 m apart: they share almost all of the 61 m footprint. 300 m apart: nothing.
    let near = run(
        &mut SimF3dr::new(&config, intrinsics(), 11),
        &[frame(1, 0.0), frame(2, 2.0)],
    );
    let far = run(
        &mut SimF3dr::new(&config, intrinsics(), 11),
        &[frame(1, 0.0), frame(3, 300.0)],
    );
    // The batch unit from frame 0's depth (its own frame scale is a few percent).
    let unit = |out: &[FrameReconstruction]| out[0].depth[100] / 40.0;
    let near_m = translation(&near[1]) / unit(&near);
    let far_m = translation(&far[1]) / unit(&far);
    assert!(
        (near_m - Vec3::new(2.0, 0.0, 0.0)).length() < 0.3,
        "{near_m}"
    );
    assert!(
        (far_m - Vec3::new(300.0, 0.0, 0.0)).length() > 200.0,
        "{far_m}"
    );
    // With failures off the same far pair is truth plus noise.
    let never_fails = SimF3drConfig {
        min_shared_view: 0.0,
        ..config
    };
    let placed = run(
        &mut SimF3dr::new(&never_fails, intrinsics(), 11),
        &[frame(1, 0.0), frame(3, 300.0)],
    );
    let placed_m = translation(&placed[1]) / unit(&placed);
    assert!(
        (placed_m - Vec3::new(300.0, 0.0, 0.0)).length() < 30.0,
        "{placed_m}"
    );
}

fn isometry(x: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, 0.0, 40.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

/// Submaps 0..=5 100 m apart along x (no two share a view), then submap 6 back over
/// submap 0. With position alone proposing candidates in a wide radius, the pairs from
/// submap 5 to 0 and 1 are the network's failures and the gate must reject them; the
/// revisit from 6 to 0 (and 1, 2, whose views do not reach it) is one real closure.
#[test]
fn the_loop_gate_rejects_what_a_pair_without_a_shared_view_reconstructs() {
    let xs = [0.0, 100.0, 200.0, 300.0, 400.0, 500.0, 1.0];
    let config = LoopClosureConfig {
        search_radius_m: 1000.0,
        max_candidates: 3,
        ..LoopClosureConfig::default()
    };
    let mut model = SimF3dr::new(&SimF3drConfig::default(), intrinsics(), 13);
    let mut graph = PoseGraph::new(PoseGraphParams::default()).unwrap();
    let mut closer = LoopCloser::new(&config, false);
    let mut report = GeometryReport::default();
    let mut path_m = 0.0;
    for (i, &x) in xs.iter().enumerate() {
        let f = frame(i as u64 + 1, x);
        model.remember(Arc::clone(&f));
        let node = graph.add_node(isometry(f64::from(x))).unwrap();
        if i > 0 {
            let previous = f64::from(xs[i - 1]);
            path_m += (f64::from(x) - previous).abs();
            let step = isometry(previous).inverse() * isometry(f64::from(x));
            graph
                .add_between(NodeId(i as u32 - 1), node, step, BetweenKind::F3dr)
                .unwrap();
        }
        let keyframe = Keyframe {
            submap: i,
            node,
            frame: GeometryFrame {
                stamp_ns: f.t_ns,
                width: f.width,
                height: f.height,
                rgb: Arc::new(f.rgb.as_flattened().to_vec()),
                gps_in_world: None,
                descriptor: None,
            },
            median_depth_m: 40.0,
            path_m,
        };
        closer
            .close(keyframe, &mut model, &mut graph, &mut report)
            .unwrap();
    }
    // Submap 4 proposes 0; submap 5 proposes 0 and 1; submap 6 proposes 0, 1 and 2.
    assert_eq!(report.loop_candidates, 6, "{report:?}");
    assert_eq!(report.loop_kept, 1, "only the revisit is real: {report:?}");
    assert_eq!(report.loop_rejected_inconsistent, 5, "{report:?}");
}
