#![allow(clippy::unwrap_used)]

use super::*;
use crate::config::SimConfidenceSource;
use glam::{Affine3A, Quat, Vec3};
use halo_tasks::perception::RgbImage;

pub(super) fn intrinsics() -> Intrinsics {
    Intrinsics {
        width: 64,
        height: 48,
        fx: 41.6,
        fy: 41.6,
        cx: 32.0,
        cy: 24.0,
    }
}

/// A nadir camera at `x` east, 40 m up.
pub(super) fn nadir_at(x: f32) -> Affine3A {
    // Camera z down, x east, y south.
    Affine3A::from_rotation_translation(
        Quat::from_rotation_x(std::f32::consts::PI),
        Vec3::new(x, 0.0, 40.0),
    )
}

/// Flat ground 40 m below with a 10 m tall block in the middle of the image.
pub(super) fn frame(t_ns: u64, x: f32) -> Arc<Frame> {
    let i = intrinsics();
    let mut f = Frame::new(&i);
    f.t_ns = t_ns;
    f.world_from_camera = nadir_at(x);
    for v in 0..i.height as usize {
        for u in 0..i.width as usize {
            let block = (24..40).contains(&u) && (16..32).contains(&v);
            f.depth_m[v * i.width as usize + u] = if block { 30.0 } else { 40.0 };
        }
    }
    f.depth_m[0] = f32::NAN;
    Arc::new(f)
}

pub(super) fn run(model: &mut SimF3dr, frames: &[Arc<Frame>]) -> Vec<FrameReconstruction> {
    for f in frames {
        model.remember(Arc::clone(f));
    }
    let images: Vec<_> = frames
        .iter()
        .map(|f| BatchImage {
            image: RgbImage {
                width: f.width,
                height: f.height,
                data: f.rgb.as_flattened(),
            },
            stamp_ns: f.t_ns,
        })
        .collect();
    let mut out = Vec::new();
    model.reconstruct(&images, &mut out).unwrap();
    out
}

pub(super) fn translation(rec: &FrameReconstruction) -> Vec3 {
    let m = rec.first_from_camera;
    Vec3::new(m[0][3], m[1][3], m[2][3])
}

#[test]
fn without_noise_the_batch_is_the_truth_in_one_unknown_unit() {
    let config = SimF3drConfig {
        rotation_sigma_deg: 0.0,
        translation_sigma_per_baseline: 0.0,
        depth_sigma_per_range: 0.0,
        outlier_fraction: 0.0,
        edge_threshold: 10.0,
        depth_frame_scale_log_sigma: 0.0,
        depth_tilt_sigma: 0.0,
        focal_log_sigma: 0.0,
        ..SimF3drConfig::default()
    };
    let mut model = SimF3dr::new(&config, intrinsics(), 7);
    let frames = [frame(1, 0.0), frame(2, 2.0), frame(3, 4.0)];
    let out = run(&mut model, &frames);
    // One unit for depth and translation alike.
    let unit = out[0].depth[100] / 40.0;
    assert!(
        unit > 0.0 && (unit - 1.0 / 39.0).abs() > 1e-4,
        "a scale no one knows: {unit}"
    );
    for (k, rec) in out.iter().enumerate() {
        assert!((out[k].depth[100] / 40.0 - unit).abs() < 1e-6);
        // Camera x is east: frame k is 2k metres along it.
        let t = translation(rec);
        assert!(
            (t - Vec3::new(2.0 * k as f32 * unit, 0.0, 0.0)).length() < 1e-5,
            "{t}"
        );
        assert!(rec.depth[0].is_nan() && rec.confidence[0] == 0.0);
        assert_eq!(rec.intrinsics.fx, intrinsics().fx);
    }
    assert_eq!(
        out[0].first_from_camera,
        Mat4::IDENTITY.transpose().to_cols_array_2d()
    );
}

#[test]
fn batches_get_different_scales_and_the_same_batch_the_same_noise() {
    let mut model = SimF3dr::new(&SimF3drConfig::default(), intrinsics(), 7);
    let a = run(&mut model, &[frame(1, 0.0), frame(2, 2.0)]);
    let b = run(&mut model, &[frame(5, 0.0), frame(6, 2.0)]);
    let again = run(&mut model, &[frame(1, 0.0), frame(2, 2.0)]);
    // Bit for bit (NaN depths included, which `==` would call unequal).
    let bits = |r: &[FrameReconstruction]| -> Vec<Vec<u32>> {
        r.iter()
            .map(|f| {
                f.depth
                    .iter()
                    .chain(&f.confidence)
                    .map(|v| v.to_bits())
                    .collect()
            })
            .collect()
    };
    assert_eq!(bits(&a), bits(&again));
    assert_eq!(a[1].first_from_camera, again[1].first_from_camera);
    let (ua, ub) = (translation(&a[1]).length(), translation(&b[1]).length());
    assert!((ua / ub - 1.0).abs() > 0.01, "{ua} {ub}");
}

/// Only the ablation's oracle confidence (computed from the drawn error) picks out the bad
/// pixels this sharply; the honest one is tested in `noise_tests`.
#[test]
fn the_oracle_confidence_marks_the_bad_pixels() {
    let config = SimF3drConfig {
        confidence_source: SimConfidenceSource::OracleError,
        // The oracle sees the per-pixel error only; keep the frame's tilt out of the score.
        depth_tilt_sigma: 0.0,
        ..SimF3drConfig::default()
    };
    let mut model = SimF3dr::new(&config, intrinsics(), 3);
    let frames = [frame(1, 0.0)];
    let out = run(&mut model, &frames);
    let rec = &out[0];
    let truth = &frames[0].depth_m;
    let scale = {
        let mut r: Vec<f32> = rec
            .depth
            .iter()
            .zip(truth)
            .filter(|(p, t)| p.is_finite() && t.is_finite())
            .map(|(p, t)| p / t)
            .collect();
        r.sort_by(f32::total_cmp);
        r[r.len() / 2]
    };
    let mut pairs: Vec<(f32, f32)> = rec
        .depth
        .iter()
        .zip(truth)
        .zip(&rec.confidence)
        .filter(|((p, t), _)| p.is_finite() && t.is_finite())
        .map(|((p, t), c)| (*c, (p / scale - t).abs()))
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let quarter = pairs.len() / 4;
    let mean = |s: &[(f32, f32)]| s.iter().map(|p| p.1).sum::<f32>() / s.len() as f32;
    let (dropped, kept) = (mean(&pairs[..quarter]), mean(&pairs[quarter..]));
    assert!(dropped > 3.0 * kept, "dropped {dropped} m, kept {kept} m");
}

#[test]
fn a_stamp_never_rendered_is_an_error_naming_it() {
    let mut model = SimF3dr::new(&SimF3drConfig::default(), intrinsics(), 3);
    model.remember(frame(1, 0.0));
    let rgb = vec![0u8; 64 * 48 * 3];
    let images = [BatchImage {
        image: RgbImage {
            width: 64,
            height: 48,
            data: &rgb,
        },
        stamp_ns: 99,
    }];
    let e = model.reconstruct(&images, &mut Vec::new()).unwrap_err();
    assert!(e.to_string().contains("t = 99 ns"), "{e}");
    assert!(model.reconstruct(&[], &mut Vec::new()).is_err());
}

#[test]
fn a_held_keyframe_outlives_the_window_until_released() {
    let mut model = SimF3dr::new(&SimF3drConfig::default(), intrinsics(), 3);
    model.remember(frame(1, 0.0));
    model.hold_frame(1);
    // An unknown stamp holds nothing.
    model.hold_frame(12345);
    assert_eq!(model.store().held(), 1);
    let later: Vec<Arc<Frame>> = (0..REMEMBERED_FRAMES as u64 + 5)
        .map(|k| frame(100 + k, 2.0 * k as f32))
        .collect();
    for f in &later {
        model.remember(Arc::clone(f));
    }
    let last = later.last().unwrap().t_ns;
    let rgb = vec![0u8; 64 * 48 * 3];
    let image = |stamp_ns| BatchImage {
        image: RgbImage {
            width: 64,
            height: 48,
            data: &rgb,
        },
        stamp_ns,
    };
    // The pair (keyframe, newest) reconstructs from the held depth and pose.
    let mut recs = Vec::new();
    model
        .reconstruct(&[image(1), image(last)], &mut recs)
        .unwrap();
    assert_eq!(recs.len(), 2);
    let unit = translation(&recs[1]).length() / (2.0 * (REMEMBERED_FRAMES as f32 + 4.0));
    assert!(unit > 0.0 && unit.is_finite(), "{unit}");
    model.release_frame(1);
    assert_eq!(model.store().held(), 0);
    let e = model
        .reconstruct(&[image(1), image(last)], &mut Vec::new())
        .unwrap_err();
    assert!(e.to_string().contains("t = 1 ns"), "{e}");
}
