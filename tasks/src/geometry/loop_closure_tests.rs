#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::{Isometry3, UnitQuaternion};

use super::*;
use crate::geometry::pose_graph::{BetweenKind, PoseGraphParams};
use crate::perception::PinholeIntrinsics;

/// Out along x for 10 submaps 5 m apart, then back 10 m to the side: submap `i`'s true pose.
fn truth(i: usize) -> Isometry3<f64> {
    let (x, y) = if i < 10 {
        (5.0 * i as f64, 0.0)
    } else {
        (5.0 * (19 - i) as f64, 10.0)
    };
    Isometry3::translation(x, y, 0.0)
}

/// A network that knows the true poses (by stamp) and predicts them in its own unit (half a
/// metre), over a floor 10 m below every camera; it can be told to lie or to fail.
#[derive(Default)]
struct Truthful {
    poses: BTreeMap<u64, Isometry3<f64>>,
    /// Added to every predicted translation, metres.
    lie_m: f64,
    fail: bool,
    held: Vec<u64>,
    released: Vec<u64>,
}

const UNIT_PER_M: f64 = 0.5;

impl DepthPoseModel for Truthful {
    fn reconstruct(
        &mut self,
        images: &[BatchImage<'_>],
        out: &mut Vec<FrameReconstruction>,
    ) -> Result<(), Error> {
        if self.fail {
            return Err(Error::Inference {
                model: "truthful".to_owned(),
                reason: "the network fell over".to_owned(),
            });
        }
        let first = self.poses[&images[0].stamp_ns];
        out.clear();
        for (k, image) in images.iter().enumerate() {
            let mut pose = first.inverse() * self.poses[&image.stamp_ns];
            if k > 0 {
                pose.translation.vector.x += self.lie_m;
            }
            pose.translation.vector *= UNIT_PER_M;
            let m = pose.to_homogeneous().cast::<f32>();
            let mut first_from_camera = [[0.0f32; 4]; 4];
            for (r, row) in first_from_camera.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    *v = m[(r, c)];
                }
            }
            out.push(FrameReconstruction {
                width: 16,
                height: 12,
                depth: vec![(10.0 * UNIT_PER_M) as f32; 16 * 12],
                confidence: vec![1.0; 16 * 12],
                intrinsics: PinholeIntrinsics {
                    fx: 8.0,
                    fy: 8.0,
                    cx: 4.0,
                    cy: 3.0,
                },
                first_from_camera,
            });
        }
        Ok(())
    }

    fn hold_frame(&mut self, stamp_ns: u64) {
        self.held.push(stamp_ns);
    }

    fn release_frame(&mut self, stamp_ns: u64) {
        self.released.push(stamp_ns);
    }
}

fn keyframe(i: usize, node: NodeId, descriptor: Option<Vec<f32>>) -> Keyframe {
    Keyframe {
        submap: i,
        node,
        frame: GeometryFrame {
            stamp_ns: i as u64,
            width: 16,
            height: 12,
            rgb: Arc::new(vec![0; 16 * 12 * 3]),
            gps_in_world: None,
            descriptor,
        },
        median_depth_m: 10.0,
        path_m: 5.0 * i as f64,
    }
}

fn model() -> Truthful {
    Truthful {
        poses: (0..20).map(|i| (i as u64, truth(i))).collect(),
        ..Truthful::default()
    }
}

/// Flies the 20 submaps with a chain whose every step turns 0.4 deg too far (yaw drift),
/// closing loops as it goes; returns the last submap's position error and the report.
fn fly(config: &LoopClosureConfig, model: &mut Truthful) -> (f64, GeometryReport) {
    let mut graph = PoseGraph::new(PoseGraphParams::default()).unwrap();
    let mut closer = LoopCloser::new(config, false);
    let mut report = GeometryReport::default();
    let bias = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4_f64.to_radians());
    let mut estimate = truth(0);
    for i in 0..20 {
        let node = if i == 0 {
            graph.add_node(estimate).unwrap()
        } else {
            let mut step = truth(i - 1).inverse() * truth(i);
            step.rotation = bias * step.rotation;
            step.translation.vector = bias * step.translation.vector;
            estimate *= step;
            let node = graph.add_node(estimate).unwrap();
            graph
                .add_between(NodeId(i as u32 - 1), node, step, BetweenKind::F3dr)
                .unwrap();
            node
        };
        closer
            .close(keyframe(i, node, None), model, &mut graph, &mut report)
            .unwrap();
        graph.optimize().unwrap();
        estimate = graph.world_from_submap(node).unwrap();
    }
    let last = graph.world_from_submap(NodeId(19)).unwrap();
    let error = (last.translation.vector - truth(19).translation.vector).norm();
    (error, report)
}

#[test]
fn revisits_close_the_loop_and_pull_the_drift_back() {
    let config = LoopClosureConfig::default();
    let (with_loops, report) = fly(&config, &mut model());
    let off = LoopClosureConfig {
        enabled: false,
        ..config
    };
    let (without, none) = fly(&off, &mut model());
    assert!(report.loop_kept >= 5, "{report:?}");
    assert_eq!(report.loop_failed + report.loop_rejected_inconsistent, 0);
    assert_eq!(none.loop_candidates, 0);
    assert!(without > 2.0, "the drift should show: {without} m");
    assert!(
        with_loops < 0.25 * without,
        "loops left {with_loops} m of {without} m"
    );
}

#[test]
fn a_pair_that_disagrees_with_the_estimate_or_fails_adds_no_factor() {
    let config = LoopClosureConfig::default();
    let mut liar = Truthful {
        lie_m: 30.0,
        ..model()
    };
    let (_, report) = fly(&config, &mut liar);
    assert!(report.loop_candidates > 0);
    assert_eq!(report.loop_kept, 0, "{report:?}");
    assert_eq!(report.loop_rejected_inconsistent, report.loop_candidates);
    let mut broken = Truthful {
        fail: true,
        ..model()
    };
    let (_, report) = fly(&config, &mut broken);
    assert!(report.loop_candidates > 0);
    assert_eq!(report.loop_failed, report.loop_candidates, "{report:?}");
}

#[test]
fn candidates_must_be_old_near_and_look_alike_and_keyframes_are_capped() {
    let config = LoopClosureConfig {
        max_keyframes: 6,
        ..LoopClosureConfig::default()
    };
    let mut graph = PoseGraph::new(PoseGraphParams::default()).unwrap();
    let mut closer = LoopCloser::new(&config, false);
    let mut report = GeometryReport::default();
    let mut model = model();
    // Seven keyframes in one place, the last one looking unlike the others.
    let look = |v: f32| Some(vec![v, (1.0 - v * v).sqrt()]);
    for i in 0..7 {
        let node = graph.add_node(truth(0)).unwrap();
        if i > 0 {
            graph
                .add_between(
                    NodeId(i - 1),
                    node,
                    Isometry3::identity(),
                    BetweenKind::F3dr,
                )
                .unwrap();
        }
        let descriptor = if i == 6 { look(0.0) } else { look(1.0) };
        let mut k = keyframe(0, node, descriptor);
        (k.submap, k.frame.stamp_ns) = (i as usize, u64::from(i));
        model.poses.insert(k.frame.stamp_ns, truth(0));
        closer
            .close(k, &mut model, &mut graph, &mut report)
            .unwrap();
    }
    // Submaps 4 and 5 had 0 and 1 as candidates (4 apart); 6 looks like nothing before it.
    assert_eq!(report.loop_candidates, 3, "{report:?}");
    assert_eq!(report.loop_looked_unlike, 3, "submap 6 against 0, 1 and 2");
    assert_eq!(report.loop_kept, 3);
    assert_eq!(model.held, (0..7).collect::<Vec<u64>>());
    assert_eq!(model.released, vec![0], "the oldest goes past the cap");
    // Far away by the estimate: no candidates at all.
    let far = graph
        .add_node(Isometry3::translation(0.0, 25.0, 0.0))
        .unwrap();
    graph
        .add_between(
            NodeId(6),
            far,
            Isometry3::translation(0.0, 25.0, 0.0),
            BetweenKind::F3dr,
        )
        .unwrap();
    let before = report.loop_candidates;
    let mut k = keyframe(20, far, look(1.0));
    k.frame.stamp_ns = 20;
    model
        .poses
        .insert(20, Isometry3::translation(0.0, 25.0, 0.0));
    closer
        .close(k, &mut model, &mut graph, &mut report)
        .unwrap();
    assert_eq!(report.loop_candidates, before);
}
