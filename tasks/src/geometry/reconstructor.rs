//! The incremental mapper: F3DR batches -> scaled submaps -> pose graph -> metric frames.
//!
//! Submap `b`'s frame is the first camera of batch `b`. For `b >= 1` that camera is the
//! first overlap frame, which batch `b - 1` also placed: its pose there is the F3DR
//! between-factor. Colored ICP aligns the current submap's first frame to the previous
//! submap's last (started from that factor) and, when the gate keeps it, adds a parallel
//! factor. The GPS fix at the submap's first frame, if the chi-square gate passes it, is a
//! position prior. Levenberg-Marquardt runs after every submap.
//!
//! Each submap's first frame is a keyframe for loop closure ([`LoopCloser`]). Its search
//! runs on the next frame that completes no batch, so one push runs at most one network
//! batch (onboard the reconstruct task's deadline holds one, not two).

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Vector3};

use super::batcher::{Batch, Batcher};
use super::cloud::PointCloud;
use super::frames::{
    GeometryFrame, MetricFrame, check_reconstruction, confidence_threshold, isometry_of,
    point_in_camera,
};
use super::gps_gate::{GpsDecision, GpsFix, GpsGate, GpsGateParams};
use super::icp::{ColoredIcpParams, IcpGate, IcpStage, Verdict, accept, colored_icp};
use super::loop_closure::{Keyframe, LoopCloser};
use super::pose_graph::{BetweenKind, NodeId, PoseGraph, PoseGraphParams};
use super::report::GeometryReport;
use super::scale::{ScaleEstimator, median_depth, median_depth_ratio_over};
use crate::config::GeometryConfig;
use crate::perception::{BatchImage, DepthPoseModel, FrameReconstruction, RgbImage};
use crate::{Error, GeometryError};

/// Points in the world and their RGB colours, index for index.
pub type ColoredPoints = (Vec<Point3<f64>>, Vec<[u8; 3]>);

/// A frame's sparse coloured points, kept for the evaluation cloud.
#[derive(Debug, Clone)]
struct StoredFrame {
    stamp_ns: u64,
    submap_from_camera: Isometry3<f64>,
    points_in_camera: Vec<[f32; 3]>,
    colors: Vec<[u8; 3]>,
}

#[derive(Debug)]
struct Submap {
    node: NodeId,
    frames: Vec<StoredFrame>,
    /// The estimated `world_from_camera` (GPS and IMU) of its first frame.
    first_estimate: Isometry3<f64>,
}

/// What the previous batch leaves for the next: its overlap frames' poses and metric depth,
/// and the ICP target cloud of its last frame.
#[derive(Debug, Default)]
struct Carry {
    /// (stamp, previous submap_from_camera, metric depth) of each overlap frame.
    frames: Vec<(u64, Isometry3<f64>, Vec<f32>)>,
    icp_target: Option<PointCloud>,
}

/// Sigmas (rotation rad x3, translation m x3) of the factor that bridges a failed batch: the
/// estimate's attitude (IMU) and position (GPS, a few metres) errors, generously.
const BRIDGE_SIGMAS: [f64; 6] = [0.05, 0.05, 0.05, 5.0, 5.0, 5.0];

/// Builds the metric map from gated frames.
pub struct Reconstructor {
    config: GeometryConfig,
    model: Box<dyn DepthPoseModel>,
    batcher: Batcher<GeometryFrame>,
    scale: ScaleEstimator,
    graph: PoseGraph,
    gate: GpsGate,
    icp_params: ColoredIcpParams,
    icp_gate: IcpGate,
    submaps: Vec<Submap>,
    carry: Carry,
    recs: Vec<FrameReconstruction>,
    report: GeometryReport,
    /// `world_from_camera` of the very first frame, before any submap (the anchor).
    first_hint: Option<Isometry3<f64>>,
    /// The current submap's pose along the chain of F3DR relative poses alone (for scale).
    chain: Isometry3<f64>,
    loops: LoopCloser,
    /// The newest keyframe, until a push without a batch closes its loops.
    pending_loop: Option<Keyframe>,
    /// Path flown along the submap chain, metres (the loop gate's drift grows with it).
    path_m: f64,
    /// The estimated `world_from_camera` of the frames still in the batcher, by stamp: what
    /// ties a submap to the previous one when the batch between them failed.
    estimates: VecDeque<(u64, Isometry3<f64>)>,
}

impl std::fmt::Debug for Reconstructor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reconstructor")
            .field("submaps", &self.submaps.len())
            .field("report", &self.report)
            .finish()
    }
}

impl Reconstructor {
    pub fn new(config: &GeometryConfig, model: Box<dyn DepthPoseModel>) -> Result<Self, Error> {
        let p = &config.pose_graph;
        let params = PoseGraphParams {
            anchor_sigma: p.anchor_sigma,
            anchor_with_gps: sigmas(
                p.anchor_rotation_sigma_with_gps_rad,
                p.anchor_translation_sigma_with_gps_m,
            ),
            f3dr_sigma: sigmas(p.f3dr_rotation_sigma_rad, p.f3dr_translation_sigma_m),
            icp_sigma: sigmas(p.icp_rotation_sigma_rad, p.icp_translation_sigma_m),
            loop_sigma: sigmas(
                config.loop_closure.rotation_sigma_rad,
                config.loop_closure.translation_sigma_m,
            ),
            gps_sigma_m: gps_sigmas(p),
            gps_huber_k: p.gps_huber_sigmas,
            max_iterations: p.max_iterations as usize,
            ..PoseGraphParams::default()
        };
        let icp = &config.icp;
        let icp_params = ColoredIcpParams {
            lambda_geometric: icp.lambda_geometric,
            stages: icp
                .stages_m
                .iter()
                .map(|&m| IcpStage {
                    voxel_m: m,
                    max_correspondence_m: m,
                    max_iterations: icp.max_iterations as usize,
                })
                .collect(),
            ..ColoredIcpParams::default()
        };
        let icp_gate = IcpGate {
            max_rmse_growth: icp.max_rmse_growth,
            min_information_ratio: icp.min_information_ratio,
            ..IcpGate::default()
        };
        let mut loop_closure = config.loop_closure.clone();
        // Without the graph there is nothing a closure could correct.
        loop_closure.enabled &= config.use_pose_graph;
        Ok(Self {
            loops: LoopCloser::new(&loop_closure, config.use_gps),
            pending_loop: None,
            path_m: 0.0,
            estimates: VecDeque::new(),
            batcher: Batcher::new(
                config.first_batch_frames as usize,
                config.new_frames_per_batch as usize,
                config.overlap_frames as usize,
            )?,
            scale: ScaleEstimator::new(
                config.scale_ema_alpha,
                config.min_scale_baseline_m,
                config.use_gps,
                config.scale_window_frames as usize,
            ),
            graph: PoseGraph::new(params)?,
            gate: GpsGate::new(GpsGateParams {
                probability: p.gps_gate_probability,
                ..GpsGateParams::default()
            })?,
            icp_params,
            icp_gate,
            config: config.clone(),
            model,
            submaps: Vec::new(),
            carry: Carry::default(),
            recs: Vec::new(),
            report: GeometryReport::default(),
            first_hint: None,
            chain: Isometry3::identity(),
        })
    }

    /// Adds a gated frame. `world_from_camera_hint` (GPS + IMU) places the first submap
    /// (and bridges a failed batch). Returns the frames that became metric, if a batch
    /// completed. A batch the network, its output or the scale fails on is dropped and
    /// counted (`batches_failed`): what the network gets wrong is data, not a reason to stop.
    pub fn push(
        &mut self,
        frame: GeometryFrame,
        world_from_camera_hint: Isometry3<f64>,
    ) -> Result<Vec<MetricFrame>, Error> {
        self.first_hint.get_or_insert(world_from_camera_hint);
        self.report.frames += 1;
        let window = (self.config.first_batch_frames + self.config.overlap_frames) as usize;
        while self.estimates.len() >= window.max(1) {
            self.estimates.pop_front();
        }
        self.estimates
            .push_back((frame.stamp_ns, world_from_camera_hint));
        let batch = self.batcher.push(frame);
        // With one new frame per batch there is no free push: the keyframe closes first.
        self.close_pending_loops()?;
        let Some(batch) = batch else {
            return Ok(Vec::new());
        };
        match self.add_batch(&batch) {
            Ok(frames) => Ok(frames),
            Err(e) => {
                self.report.batches_failed += 1;
                tracing::warn!(
                    "F3DR batch {} dropped ({} frames): {e}",
                    batch.index,
                    batch.frames.len()
                );
                self.report.last_failure = Some(e.to_string());
                Ok(Vec::new())
            }
        }
    }

    fn estimate_of(&self, stamp_ns: u64) -> Option<Isometry3<f64>> {
        self.estimates
            .iter()
            .find(|(s, _)| *s == stamp_ns)
            .map(|(_, pose)| *pose)
    }

    /// Solves the graph; a failure is counted and the estimates stay as they were.
    fn solve(&mut self) {
        match self.graph.optimize() {
            Ok(report) => self.report.count_solve(report.iterations as u64),
            Err(e) => {
                self.report.solves_failed += 1;
                tracing::warn!("pose graph solve failed, keeping the estimates: {e}");
                self.report.last_failure = Some(e.to_string());
            }
        }
    }

    /// Runs the loop search the newest keyframe is still waiting for (at the end of a run).
    pub fn close_pending_loops(&mut self) -> Result<(), Error> {
        let Some(keyframe) = self.pending_loop.take() else {
            return Ok(());
        };
        let added = self.loops.close(
            keyframe,
            self.model.as_mut(),
            &mut self.graph,
            &mut self.report,
        )?;
        if added > 0 && self.config.use_pose_graph {
            self.solve();
        }
        Ok(())
    }

    pub fn report(&self) -> GeometryReport {
        let mut r = self.report.clone();
        let c = self.gate.counts();
        r.gps_accepted = c.accepted as u64;
        r.gps_rejected_outliers = c.rejected_outliers as u64;
        r.gps_dropouts = c.dropouts as u64;
        r
    }

    /// Every stored point in the world with the current estimates, and its colour.
    pub fn world_cloud(&self) -> Result<ColoredPoints, Error> {
        let (mut points, mut colors) = (Vec::new(), Vec::new());
        for submap in &self.submaps {
            let world_from_submap = self.graph.world_from_submap(submap.node)?;
            for f in &submap.frames {
                let world_from_camera = world_from_submap * f.submap_from_camera;
                for p in &f.points_in_camera {
                    let p = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                    points.push(world_from_camera * p);
                }
                colors.extend_from_slice(&f.colors);
            }
        }
        Ok((points, colors))
    }

    /// `(stamp, world_from_camera)` of every frame placed so far, in capture order.
    pub fn camera_poses(&self) -> Result<Vec<(u64, Isometry3<f64>)>, Error> {
        let mut out = Vec::new();
        for submap in &self.submaps {
            let world_from_submap = self.graph.world_from_submap(submap.node)?;
            for f in &submap.frames {
                out.push((f.stamp_ns, world_from_submap * f.submap_from_camera));
            }
        }
        Ok(out)
    }

    fn add_batch(&mut self, batch: &Batch<GeometryFrame>) -> Result<Vec<MetricFrame>, Error> {
        let what = |k: usize| format!("batch {} frame {k}", batch.index);
        let images: Vec<BatchImage<'_>> = batch
            .frames
            .iter()
            .map(|f| BatchImage {
                image: RgbImage {
                    width: f.width,
                    height: f.height,
                    data: &f.rgb,
                },
                stamp_ns: f.stamp_ns,
            })
            .collect();
        let mut recs = std::mem::take(&mut self.recs);
        self.model.reconstruct(&images, &mut recs)?;
        if recs.len() != batch.frames.len() {
            return Err(GeometryError::ModelOutput {
                what: format!("batch {}", batch.index),
                reason: format!(
                    "the model returned {} frames for {} images",
                    recs.len(),
                    batch.frames.len()
                ),
            }
            .into());
        }
        let mut first_from_camera = Vec::with_capacity(recs.len());
        for (k, rec) in recs.iter_mut().enumerate() {
            check_reconstruction(rec, &what(k))?;
            first_from_camera.push(isometry_of(rec, &what(k))?);
            let threshold = confidence_threshold(
                &rec.depth,
                &rec.confidence,
                self.config.confidence_drop_percentile,
            );
            for (d, c) in rec.depth.iter_mut().zip(&rec.confidence) {
                // NaN confidences fail the comparison: they count as least sure.
                let keep = *c >= threshold && d.is_finite() && *d > 0.0;
                if !keep {
                    *d = f32::NAN;
                }
            }
        }
        let centres: Vec<Vector3<f64>> = first_from_camera
            .iter()
            .map(|p| p.translation.vector)
            .collect();
        let gps: Vec<Option<Vector3<f64>>> = batch.frames.iter().map(|f| f.gps_in_world).collect();
        let overlap_ratio = self.overlap_ratio(batch, &recs);
        let chain_from_first = match self.carried_pose(batch.frames[0].stamp_ns) {
            Some(prev_from_this) => self.chain * prev_from_this,
            None => Isometry3::identity(),
        };
        let fresh = if batch.index == 0 { 0 } else { batch.overlap };
        let (scale, source) = self.scale.next(
            &chain_from_first,
            &centres,
            &gps,
            overlap_ratio,
            fresh,
            self.nominal_scale(&recs[0]),
        )?;
        self.chain = chain_from_first;
        if !(scale.is_finite() && scale > 0.0) {
            self.recs = recs;
            return Err(GeometryError::BadScale {
                what: format!("batch {}", batch.index),
                scale,
            }
            .into());
        }
        self.report.count_scale(source, scale);
        let submap_from_camera: Vec<Isometry3<f64>> = first_from_camera
            .iter()
            .map(|p| {
                Isometry3::from_parts(Translation3::from(p.translation.vector * scale), p.rotation)
            })
            .collect();
        for rec in &mut recs {
            rec.depth.iter_mut().for_each(|d| *d *= scale as f32);
        }

        let node = self.add_node(batch, &recs)?;
        let world_from_submap = self.graph.world_from_submap(node)?;
        let mut out = Vec::with_capacity(batch.frames.len() - fresh);
        let mut stored = Vec::with_capacity(batch.frames.len() - fresh);
        for k in fresh..batch.frames.len() {
            let (frame, rec) = (&batch.frames[k], &recs[k]);
            stored.push(self.sparse_frame(frame, rec, submap_from_camera[k]));
            out.push(MetricFrame {
                stamp_ns: frame.stamp_ns,
                width: rec.width,
                height: rec.height,
                intrinsics: rec.intrinsics,
                depth_m: rec.depth.clone(),
                world_from_camera: world_from_submap * submap_from_camera[k],
            });
        }
        self.submaps.push(Submap {
            node,
            frames: stored,
            first_estimate: self
                .estimate_of(batch.frames[0].stamp_ns)
                .unwrap_or_else(Isometry3::identity),
        });
        self.carry_forward(batch, &recs, &submap_from_camera);
        self.report.batches += 1;
        self.recs = recs;
        Ok(out)
    }

    /// The previous batch's metric depth over this batch's raw depth on the shared frames.
    fn overlap_ratio(
        &self,
        batch: &Batch<GeometryFrame>,
        recs: &[FrameReconstruction],
    ) -> Option<f64> {
        let pairs: Vec<(&[f32], &[f32])> = batch
            .frames
            .iter()
            .take(batch.overlap)
            .zip(recs)
            .filter_map(|(frame, rec)| {
                self.carry
                    .frames
                    .iter()
                    .find(|(s, _, _)| *s == frame.stamp_ns)
                    .map(|(_, _, depth)| (depth.as_slice(), rec.depth.as_slice()))
            })
            .collect();
        median_depth_ratio_over(&pairs, 7)
    }

    fn add_node(
        &mut self,
        batch: &Batch<GeometryFrame>,
        recs: &[FrameReconstruction],
    ) -> Result<NodeId, Error> {
        let first = &batch.frames[0];
        let Some(previous) = self.submaps.last().map(|s| s.node) else {
            let hint = self.first_hint.unwrap_or_else(Isometry3::identity);
            let node = self.graph.add_node(hint)?;
            self.add_gps(node, first.gps_in_world, 0.0)?;
            self.report.submaps += 1;
            self.add_loops(node, first, &recs[0])?;
            return Ok(node);
        };
        // The previous batch placed this submap's first camera; if the batch in between
        // failed, the estimated poses (GPS and IMU) do, loosely.
        let (prev_from_this, bridged) = match self.carried_pose(first.stamp_ns) {
            Some(pose) => (pose, false),
            None => (self.bridge(first)?, true),
        };
        let world_from_prev = self.graph.world_from_submap(previous)?;
        let node = self.graph.add_node(world_from_prev * prev_from_this)?;
        if bridged {
            self.report.bridged += 1;
            self.graph
                .add_between_with_sigmas(previous, node, prev_from_this, BRIDGE_SIGMAS)?;
        } else {
            self.graph
                .add_between(previous, node, prev_from_this, BetweenKind::F3dr)?;
        }
        self.report.submaps += 1;
        if self.config.icp.enabled {
            self.add_icp(previous, node, &batch.frames[0], &recs[0], prev_from_this)?;
        }
        let baseline_m = prev_from_this.translation.vector.norm();
        self.add_gps(node, first.gps_in_world, baseline_m)?;
        self.path_m += baseline_m;
        self.add_loops(node, first, &recs[0])?;
        if self.config.use_pose_graph {
            self.solve();
        }
        Ok(node)
    }

    /// The previous submap's first camera to `first`, from the estimated poses: what is
    /// left when the batch between them failed.
    fn bridge(&self, first: &GeometryFrame) -> Result<Isometry3<f64>, Error> {
        let previous = self.submaps.last().map(|s| s.first_estimate);
        match (previous, self.estimate_of(first.stamp_ns)) {
            (Some(world_from_prev), Some(world_from_this)) => {
                Ok(world_from_prev.inverse() * world_from_this)
            }
            _ => Err(GeometryError::BatchOrder {
                batch: self.report.batches,
            }
            .into()),
        }
    }

    /// Makes the new submap `node` (its first frame `first`, metric `rec`) the keyframe
    /// whose loops the next push closes.
    fn add_loops(
        &mut self,
        node: NodeId,
        first: &GeometryFrame,
        rec: &FrameReconstruction,
    ) -> Result<(), Error> {
        let Some(median_depth_m) = median_depth(&rec.depth, 7) else {
            return Ok(());
        };
        let keyframe = Keyframe {
            submap: self.submaps.len(),
            node,
            frame: first.clone(),
            median_depth_m,
            path_m: self.path_m,
        };
        self.close_pending_loops()?;
        self.pending_loop = Some(keyframe);
        Ok(())
    }

    /// The scale that puts the frame's median depth at `nominal_depth_m`.
    fn nominal_scale(&self, rec: &FrameReconstruction) -> f64 {
        median_depth(&rec.depth, 7).map_or(1.0, |median| self.config.nominal_depth_m / median)
    }

    /// Where the previous batch placed a frame it shares with this one.
    fn carried_pose(&self, stamp_ns: u64) -> Option<Isometry3<f64>> {
        self.carry
            .frames
            .iter()
            .find(|(s, _, _)| *s == stamp_ns)
            .map(|(_, pose, _)| *pose)
    }

    fn add_icp(
        &mut self,
        previous: NodeId,
        node: NodeId,
        frame: &GeometryFrame,
        rec: &FrameReconstruction,
        prev_from_this: Isometry3<f64>,
    ) -> Result<(), Error> {
        let Some(target) = self.carry.icp_target.as_ref() else {
            return Ok(());
        };
        let source = self.icp_cloud(frame, rec, &Isometry3::identity());
        self.report.icp_attempted += 1;
        match colored_icp(&source, target, &prev_from_this, &self.icp_params) {
            Ok(result) => match accept(&result.initial, &result, &self.icp_gate) {
                Verdict::Keep => {
                    self.report.icp_kept += 1;
                    self.graph.add_between(
                        previous,
                        node,
                        result.target_from_source,
                        BetweenKind::Icp,
                    )?;
                }
                Verdict::FitnessDropped { .. } => self.report.icp_rejected_fitness += 1,
                Verdict::RmseGrew { .. } => self.report.icp_rejected_rmse += 1,
                Verdict::Degenerate { .. } => self.report.icp_rejected_degenerate += 1,
            },
            // Too few points or no overlap: this pair gets no ICP factor, the run goes on.
            Err(e) => {
                self.report.icp_failed += 1;
                tracing::debug!("icp between submaps {previous} and {node}: {e}");
            }
        }
        Ok(())
    }

    fn add_gps(
        &mut self,
        node: NodeId,
        fix: Option<Vector3<f64>>,
        baseline_m: f64,
    ) -> Result<(), Error> {
        if !self.config.use_gps {
            return Ok(());
        }
        let sigma = gps_sigmas(&self.config.pose_graph);
        // The estimate is the previous node (held to about the GPS sigma) plus a relative
        // pose whose error grows with its length.
        let drift = 0.5 + 0.1 * baseline_m;
        let cov = Matrix3::from_diagonal(&sigma.map(|s| s * s + drift * drift));
        let fix = fix
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .map(|p| GpsFix {
                position_in_world: p,
                sigma_m: sigma,
            });
        let decision = self
            .graph
            .add_gps_prior_gated(&mut self.gate, node, fix, &cov)?;
        if let GpsDecision::RejectedOutlier { mahalanobis_sq } = decision {
            tracing::debug!("gps prior on submap {node} rejected (d^2 = {mahalanobis_sq:.1})");
        }
        Ok(())
    }

    fn sparse_frame(
        &self,
        frame: &GeometryFrame,
        rec: &FrameReconstruction,
        submap_from_camera: Isometry3<f64>,
    ) -> StoredFrame {
        let stride = self.config.cloud_stride_px.max(1);
        let (mut points_in_camera, mut colors) = (Vec::new(), Vec::new());
        for v in (stride / 2..rec.height).step_by(stride as usize) {
            for u in (stride / 2..rec.width).step_by(stride as usize) {
                let i = (v * rec.width + u) as usize;
                let d = rec.depth[i];
                if d.is_finite() {
                    let p = point_in_camera(&rec.intrinsics, u, v, d);
                    points_in_camera.push([p.x as f32, p.y as f32, p.z as f32]);
                    colors.push(rgb_at(&frame.rgb, i));
                }
            }
        }
        StoredFrame {
            stamp_ns: frame.stamp_ns,
            submap_from_camera,
            points_in_camera,
            colors,
        }
    }

    /// A denser coloured cloud of one frame for ICP, in the submap's frame.
    fn icp_cloud(
        &self,
        frame: &GeometryFrame,
        rec: &FrameReconstruction,
        submap_from_camera: &Isometry3<f64>,
    ) -> PointCloud {
        let stride = self.config.icp.pixel_stride_px.max(1);
        let (mut points, mut colors) = (Vec::new(), Vec::new());
        for v in (0..rec.height).step_by(stride as usize) {
            for u in (0..rec.width).step_by(stride as usize) {
                let i = (v * rec.width + u) as usize;
                let d = rec.depth[i];
                if d.is_finite() {
                    points.push(
                        submap_from_camera
                            * Point3::from(point_in_camera(&rec.intrinsics, u, v, d)),
                    );
                    let c = rgb_at(&frame.rgb, i);
                    colors.push(c.map(|x| f32::from(x) / 255.0));
                }
            }
        }
        PointCloud {
            points,
            colors,
            normals: Vec::new(),
        }
    }

    fn carry_forward(
        &mut self,
        batch: &Batch<GeometryFrame>,
        recs: &[FrameReconstruction],
        submap_from_camera: &[Isometry3<f64>],
    ) {
        let overlap = self.config.overlap_frames as usize;
        let from = batch.frames.len().saturating_sub(overlap);
        self.carry.frames = (from..batch.frames.len())
            .map(|k| {
                (
                    batch.frames[k].stamp_ns,
                    submap_from_camera[k],
                    recs[k].depth.clone(),
                )
            })
            .collect();
        let last = batch.frames.len() - 1;
        self.carry.icp_target =
            self.config.icp.enabled.then(|| {
                self.icp_cloud(&batch.frames[last], &recs[last], &submap_from_camera[last])
            });
    }
}

/// East, north, up.
fn gps_sigmas(p: &crate::config::PoseGraphConfig) -> Vector3<f64> {
    Vector3::new(
        p.gps_horizontal_sigma_m,
        p.gps_horizontal_sigma_m,
        p.gps_vertical_sigma_m,
    )
}

/// factrs's tangent order: rotation first.
fn sigmas(rotation_rad: f64, translation_m: f64) -> [f64; 6] {
    [
        rotation_rad,
        rotation_rad,
        rotation_rad,
        translation_m,
        translation_m,
        translation_m,
    ]
}

fn rgb_at(rgb: &Arc<Vec<u8>>, pixel: usize) -> [u8; 3] {
    rgb.get(3 * pixel..3 * pixel + 3)
        .map_or([0, 0, 0], |c| [c[0], c[1], c[2]])
}

#[cfg(test)]
#[path = "reconstructor_tests.rs"]
mod tests;
