#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use nalgebra::{Isometry3, Vector3};

use super::*;
use crate::perception::PinholeIntrinsics;

/// A model that sees a flat floor 10 units below every camera, cameras 1 unit apart along x,
/// and can be told to misbehave on one batch (counted from 0).
#[derive(Default)]
struct Floor {
    drop_frame_in: Option<usize>,
    nan_pose_in: Option<(usize, usize)>,
    batches: usize,
}

impl DepthPoseModel for Floor {
    fn reconstruct(
        &mut self,
        images: &[BatchImage<'_>],
        out: &mut Vec<FrameReconstruction>,
    ) -> Result<(), Error> {
        let batch = self.batches;
        self.batches += 1;
        out.clear();
        for (k, _) in images.iter().enumerate() {
            let mut pose = [[0.0f32; 4]; 4];
            for (i, row) in pose.iter_mut().enumerate() {
                row[i] = 1.0;
            }
            pose[0][3] = k as f32;
            if self.nan_pose_in == Some((batch, k)) {
                pose[1][3] = f32::NAN;
            }
            out.push(FrameReconstruction {
                width: 8,
                height: 6,
                depth: vec![10.0; 48],
                confidence: (0..48).map(|i| i as f32).collect(),
                intrinsics: PinholeIntrinsics {
                    fx: 8.0,
                    fy: 8.0,
                    cx: 4.0,
                    cy: 3.0,
                },
                first_from_camera: pose,
            });
        }
        if self.drop_frame_in == Some(batch) {
            out.pop();
        }
        Ok(())
    }
}

/// Where GPS and the IMU put frame `i`: the truth (2 m apart along x, 20 m up).
fn estimate(i: u64) -> Isometry3<f64> {
    Isometry3::translation(2.0 * i as f64, 0.0, 20.0)
}

fn frame(i: u64) -> GeometryFrame {
    GeometryFrame {
        stamp_ns: i,
        width: 8,
        height: 6,
        rgb: Arc::new(vec![128; 8 * 6 * 3]),
        // Truly 2 m apart: the scale is 2 per unit.
        gps_in_world: Some(Vector3::new(2.0 * i as f64, 0.0, 20.0)),
        descriptor: None,
    }
}

fn config() -> GeometryConfig {
    let mut c = GeometryConfig::default();
    c.icp.enabled = false;
    c.cloud_stride_px = 1;
    c
}

#[test]
fn frames_come_out_metric_per_batch_with_the_lowest_confidence_dropped() {
    let mut r = Reconstructor::new(&config(), Box::<Floor>::default()).unwrap();
    let hint = Isometry3::translation(0.0, 0.0, 20.0);
    let mut out = Vec::new();
    for i in 0..16 {
        out.push(r.push(frame(i), hint).unwrap());
    }
    let sizes: Vec<usize> = out.iter().map(Vec::len).collect();
    assert_eq!(sizes.iter().sum::<usize>(), 16, "{sizes:?}");
    assert_eq!(sizes[9], 10, "the first batch comes out whole");
    let first = &out[9][0];
    let dropped = first.depth_m.iter().filter(|d| d.is_nan()).count();
    assert_eq!(dropped, 12, "25 % of 48 pixels");
    // Depth 10 units at 2 m per unit.
    let kept = first.depth_m.iter().find(|d| d.is_finite()).unwrap();
    assert!((kept - 20.0).abs() < 0.2, "{kept}");
    let report = r.report();
    assert_eq!(
        (report.batches, report.submaps, report.gps_accepted),
        (3, 3, 3)
    );
    let poses = r.camera_poses().unwrap();
    let last = poses.last().unwrap().1.translation.vector;
    assert!(
        (last.x - 30.0).abs() < 0.5,
        "frame 15 near x = 30 m: {last}"
    );
}

#[test]
fn a_batch_the_model_gets_wrong_is_dropped_and_the_next_is_bridged() {
    // Batch 1 (frames 7-12) loses a frame, or has a NaN pose: it is dropped, named, and
    // batch 2, whose first frame only batch 1 had, is tied on by the estimates; the map
    // goes on, metric, to frame 15 near x = 30 m.
    for (model, why) in [
        (
            Floor {
                drop_frame_in: Some(1),
                ..Floor::default()
            },
            "batch 1: the model returned 5 frames for 6 images",
        ),
        (
            Floor {
                nan_pose_in: Some((1, 3)),
                ..Floor::default()
            },
            "batch 1 frame 3: pose is not finite",
        ),
    ] {
        let mut r = Reconstructor::new(&config(), Box::new(model)).unwrap();
        let mut made = 0;
        for i in 0..16 {
            made += r.push(frame(i), estimate(i)).unwrap().len();
        }
        let report = r.report();
        assert_eq!(
            (report.batches, report.batches_failed, report.bridged),
            (2, 1, 1),
            "{report:?}"
        );
        assert_eq!(made, 13, "batch 1's three new frames are lost");
        let failure = report.last_failure.clone().unwrap_or_default();
        assert!(failure.contains(why), "{failure}");
        let last = r
            .camera_poses()
            .unwrap()
            .last()
            .unwrap()
            .1
            .translation
            .vector;
        assert!(
            (last.x - 30.0).abs() < 1.0,
            "frame 15 near x = 30 m: {last}"
        );
    }
}
