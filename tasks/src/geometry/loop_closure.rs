//! Loop closure: a submap that revisits a place gets a relative-pose factor to the older
//! submap it sees again, so drift accumulated along the chain is pulled back.
//!
//! Every submap leaves a keyframe (its first frame, whose camera is the submap's frame, so a
//! keyframe pair's relative pose is the submaps'). For a new submap:
//! 1. Candidates are keyframes at least `min_submap_gap` submaps older, within
//!    `search_radius_m` (by GPS where both have a fix and GPS is in use, else by the current
//!    estimate), whose place descriptors are within `max_descriptor_distance`; at most
//!    `max_candidates`, most similar first.
//! 2. One network batch holds the new keyframe and its candidates (one call per submap, not
//!    one per pair: onboard it takes the reconstruct task's slot between two batches); each
//!    candidate's metric median depth over the batch's median depth of it gives that pair's
//!    scale, so each relative pose is metric.
//! 3. The result must agree with the current estimate to within a tolerance that grows with
//!    the path flown between the two (the drift the closure is there to fix), which rejects
//!    the network's failures on a wrong match; kept ones become `LoopClosure` factors.

use nalgebra::{Isometry3, Translation3, Vector3};
use std::collections::VecDeque;

use super::frames::{GeometryFrame, check_reconstruction, isometry_of};
use super::pose_graph::{BetweenKind, NodeId, PoseGraph};
use super::report::GeometryReport;
use super::scale::median_depth;
use crate::config::LoopClosureConfig;
use crate::perception::{
    BatchImage, DepthPoseModel, FrameReconstruction, RgbImage, descriptor_distance,
};
use crate::{Error, GeometryError};

/// What a submap leaves for later loop closures.
#[derive(Debug, Clone)]
pub struct Keyframe {
    pub submap: usize,
    pub node: NodeId,
    /// The submap's first frame (its camera is the submap's frame).
    pub frame: GeometryFrame,
    /// Median metric depth of the frame once its batch was scaled.
    pub median_depth_m: f64,
    /// Path flown along the submap chain up to this submap, metres.
    pub path_m: f64,
}

pub struct LoopCloser {
    config: LoopClosureConfig,
    use_gps: bool,
    keyframes: VecDeque<Keyframe>,
    recs: Vec<FrameReconstruction>,
}

impl std::fmt::Debug for LoopCloser {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopCloser")
            .field("keyframes", &self.keyframes.len())
            .finish_non_exhaustive()
    }
}

impl LoopCloser {
    pub fn new(config: &LoopClosureConfig, use_gps: bool) -> Self {
        Self {
            config: config.clone(),
            use_gps,
            keyframes: VecDeque::new(),
            recs: Vec::new(),
        }
    }

    /// Looks for closures from `current` (whose node is already in `graph`), adds the kept
    /// ones as factors, then keeps `current` as a keyframe. Returns the factors added.
    pub fn close(
        &mut self,
        current: Keyframe,
        model: &mut dyn DepthPoseModel,
        graph: &mut PoseGraph,
        report: &mut GeometryReport,
    ) -> Result<usize, Error> {
        let mut added = 0;
        let candidates = if self.config.enabled {
            let (candidates, looked_unlike) = self.candidates(&current, graph)?;
            report.loop_looked_unlike += looked_unlike;
            candidates
        } else {
            Vec::new()
        };
        if !candidates.is_empty() {
            report.loop_candidates += candidates.len() as u64;
            report.loop_batches += 1;
            let olds: Vec<&Keyframe> = candidates.iter().map(|&k| &self.keyframes[k]).collect();
            let measured = match measure(&mut self.recs, &olds, &current, model) {
                Ok(measured) => measured,
                // The whole batch failed: every candidate counts as failed, the run goes on.
                Err(e) => {
                    tracing::debug!("loop batch of submap {}: {e}", current.submap);
                    Vec::new()
                }
            };
            report.loop_failed += (olds.len() - measured.len()) as u64;
            for (old, measured) in olds.iter().zip(measured) {
                let old_from_current = match measured {
                    Ok(pose) => pose,
                    Err(e) => {
                        tracing::debug!(
                            "loop pair submaps {} and {}: {e}",
                            old.submap,
                            current.submap
                        );
                        report.loop_failed += 1;
                        continue;
                    }
                };
                let path = (current.path_m - old.path_m).abs();
                if self.consistent(old.node, current.node, &old_from_current, path, graph)? {
                    graph.add_between(
                        old.node,
                        current.node,
                        old_from_current,
                        BetweenKind::LoopClosure,
                    )?;
                    added += 1;
                    report.loop_kept += 1;
                } else {
                    report.loop_rejected_inconsistent += 1;
                }
            }
        }
        self.keep(current, model);
        Ok(added)
    }

    fn keep(&mut self, keyframe: Keyframe, model: &mut dyn DepthPoseModel) {
        if !self.config.enabled {
            return;
        }
        if self.keyframes.len() >= self.config.max_keyframes as usize
            && let Some(old) = self.keyframes.pop_front()
        {
            model.release_frame(old.frame.stamp_ns);
        }
        model.hold_frame(keyframe.frame.stamp_ns);
        self.keyframes.push_back(keyframe);
    }

    /// Indices into `keyframes`, most similar first, and how many near ones looked unlike.
    fn candidates(
        &self,
        current: &Keyframe,
        graph: &PoseGraph,
    ) -> Result<(Vec<usize>, u64), Error> {
        let mut looked_unlike = 0;
        let estimate = |node: NodeId| -> Result<Vector3<f64>, Error> {
            Ok(graph.world_from_submap(node)?.translation.vector)
        };
        let here = estimate(current.node)?;
        let mut found = Vec::new();
        for (k, old) in self.keyframes.iter().enumerate() {
            if current.submap < old.submap + self.config.min_submap_gap as usize {
                continue;
            }
            let distance = match (
                self.use_gps,
                current.frame.gps_in_world,
                old.frame.gps_in_world,
            ) {
                (true, Some(a), Some(b)) => (a - b).norm(),
                _ => (here - estimate(old.node)?).norm(),
            };
            if distance > self.config.search_radius_m {
                continue;
            }
            // Without descriptors the position alone proposes (nearest first) and the
            // consistency gate decides.
            let unlike = match (&current.frame.descriptor, &old.frame.descriptor) {
                (Some(a), Some(b)) => match descriptor_distance(a, b) {
                    Some(d) => f64::from(d),
                    None => continue,
                },
                _ => 0.0,
            };
            if unlike <= self.config.max_descriptor_distance {
                found.push(((unlike, distance), k));
            } else {
                looked_unlike += 1;
            }
        }
        found.sort_by(|a, b| a.0.0.total_cmp(&b.0.0).then(a.0.1.total_cmp(&b.0.1)));
        found.truncate(self.config.max_candidates as usize);
        Ok((found.into_iter().map(|(_, k)| k).collect(), looked_unlike))
    }

    fn consistent(
        &self,
        old: NodeId,
        current: NodeId,
        measured: &Isometry3<f64>,
        path_m: f64,
        graph: &PoseGraph,
    ) -> Result<bool, Error> {
        let estimated =
            graph.world_from_submap(old)?.inverse() * graph.world_from_submap(current)?;
        let translation = (measured.translation.vector - estimated.translation.vector).norm();
        let rotation = measured.rotation.angle_to(&estimated.rotation).to_degrees();
        let c = &self.config;
        let keep = translation <= c.gate_translation_m + c.gate_translation_per_path * path_m
            && rotation <= c.gate_rotation_deg;
        if !keep {
            tracing::debug!(
                "loop {old} -> {current} rejected: {translation:.2} m, {rotation:.2} deg off \
                 the estimate after {path_m:.0} m"
            );
        }
        Ok(keep)
    }
}

fn batch_image(k: &Keyframe) -> BatchImage<'_> {
    BatchImage {
        image: RgbImage {
            width: k.frame.width,
            height: k.frame.height,
            data: k.frame.rgb.as_slice(),
        },
        stamp_ns: k.frame.stamp_ns,
    }
}

/// One network batch, the new keyframe first and the candidates after it: per candidate,
/// the metric pose of `current`'s camera in the candidate's, or why it has none. The
/// candidate's metric median depth over the batch's median depth of it is that pair's scale.
/// `Err` when the batch as a whole failed.
fn measure(
    recs: &mut Vec<FrameReconstruction>,
    olds: &[&Keyframe],
    current: &Keyframe,
    model: &mut dyn DepthPoseModel,
) -> Result<Vec<Result<Isometry3<f64>, Error>>, Error> {
    let images: Vec<BatchImage<'_>> = std::iter::once(current)
        .chain(olds.iter().copied())
        .map(batch_image)
        .collect();
    model.reconstruct(&images, recs)?;
    if recs.len() != images.len() {
        return Err(GeometryError::ModelOutput {
            what: format!("loop batch of submap {}", current.submap),
            reason: format!(
                "the model returned {} frames for {} images",
                recs.len(),
                images.len()
            ),
        }
        .into());
    }
    let what = |old: &Keyframe| {
        format!(
            "loop batch of submap {}, keyframe of submap {}",
            current.submap, old.submap
        )
    };
    check_reconstruction(&recs[0], &what(current))?;
    Ok(olds
        .iter()
        .zip(&recs[1..])
        .map(|(old, rec)| {
            let what = what(old);
            check_reconstruction(rec, &what)?;
            let current_from_old = isometry_of(rec, &what)?;
            let median =
                median_depth(&rec.depth, 7).ok_or_else(|| GeometryError::TooLittleData {
                    what: what.clone(),
                    reason: "too little valid depth".to_owned(),
                })?;
            let scale = old.median_depth_m / median;
            if !(scale.is_finite() && scale > 0.0) {
                return Err(GeometryError::BadScale { what, scale }.into());
            }
            let metric = Isometry3::from_parts(
                Translation3::from(current_from_old.translation.vector * scale),
                current_from_old.rotation,
            );
            Ok(metric.inverse())
        })
        .collect())
}

#[cfg(test)]
#[path = "loop_closure_tests.rs"]
mod tests;
