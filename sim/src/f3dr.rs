//! The simulated F3DR: the renderer's true depth and poses seen through a model of how
//! VGGT-class feed-forward reconstruction errs, so the geometry pipeline meets the problems
//! it meets onboard.
//!
//! The error model, per batch of frames (all parameters in `sim.f3dr`):
//! - **Scale**: a network outputs geometry normalised by the scene (VGGT: mean point
//!   distance), so the batch's unit is the first frame's mean depth, times an unknown factor
//!   `exp(N(0, scale_log_sigma))`. No two batches share a scale.
//! - **Poses** relative to the first frame (exact for it): rotation error an axis-angle with
//!   `rotation_sigma_deg` per axis; translation error `N(0, translation_sigma_per_baseline *
//!   |baseline|)` per axis, growing with the distance from the first camera.
//! - **Depth**: multiplicative noise `N(0, depth_sigma_per_range)` (errors grow with range);
//!   at depth edges (a 4-neighbour differs by more than `edge_threshold` of the depth) the
//!   prediction is the mean of the pixel and its neighbours, as networks blur across
//!   discontinuities ("flying pixels"); `outlier_fraction` of pixels are off by up to 1.5x.
//!   Where the renderer saw nothing (NaN) the prediction is NaN with confidence 0.
//! - **Confidence** tracks the error: `1 / (1 + (err / (sigma * depth))^2)` plus uniform
//!   noise of `confidence_noise`, so dropping the lowest percentile removes mostly bad pixels.
//! - Intrinsics are the true ones (VGGT's focal estimates are good at this field of view).
//!
//! The noise is seeded by the model's seed and the batch's first and last stamps, so a batch
//! always reconstructs the same way (and a loop-closure pair, which starts with an old
//! keyframe, does not repeat that keyframe's own batch's draws).

use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex, PoisonError};

use glam::{Affine3A, Mat4, Quat, Vec3};
use halo_tasks::Error;
use halo_tasks::config::SimF3drConfig;
use halo_tasks::perception::{BatchImage, DepthPoseModel, FrameReconstruction, PinholeIntrinsics};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

use crate::camera::{Frame, Intrinsics};

/// Rendered frames kept for lookup by stamp: more than any batch spans.
const REMEMBERED_FRAMES: usize = 64;

/// The rendered frames the model can look up, shared with whoever renders them (the model
/// itself is owned by the reconstructor).
#[derive(Debug, Clone, Default)]
pub struct FrameStore(Arc<Mutex<Frames>>);

#[derive(Debug, Default)]
struct Frames {
    recent: VecDeque<Arc<Frame>>,
    /// Loop-closure keyframes, kept past `recent`'s window: only what the model reads
    /// (depth and pose), a third of a whole rendered frame.
    held: BTreeMap<u64, Arc<Frame>>,
}

impl FrameStore {
    /// Keeps a rendered frame so a batch holding its stamp can be reconstructed.
    pub fn remember(&self, frame: Arc<Frame>) {
        let mut frames = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        if frames.recent.len() == REMEMBERED_FRAMES {
            frames.recent.pop_front();
        }
        frames.recent.push_back(frame);
    }

    fn find(&self, stamp_ns: u64) -> Option<Arc<Frame>> {
        let frames = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        frames
            .recent
            .iter()
            .rev()
            .find(|f| f.t_ns == stamp_ns)
            .or_else(|| frames.held.get(&stamp_ns))
            .cloned()
    }

    fn hold(&self, stamp_ns: u64) {
        let mut frames = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let Some(frame) = frames.recent.iter().rev().find(|f| f.t_ns == stamp_ns) else {
            return;
        };
        let slim = Frame {
            width: frame.width,
            height: frame.height,
            t_ns: frame.t_ns,
            world_from_camera: frame.world_from_camera,
            depth_m: frame.depth_m.clone(),
            class: Vec::new(),
            instance: Vec::new(),
            rgb: Vec::new(),
        };
        frames.held.insert(stamp_ns, Arc::new(slim));
    }

    fn release(&self, stamp_ns: u64) {
        let mut frames = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        frames.held.remove(&stamp_ns);
    }

    /// Keyframes held for loop closure.
    pub fn held(&self) -> usize {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .held
            .len()
    }
}

#[derive(Debug)]
pub struct SimF3dr {
    config: SimF3drConfig,
    intrinsics: Intrinsics,
    seed: u64,
    frames: FrameStore,
}

impl SimF3dr {
    pub fn new(config: &SimF3drConfig, intrinsics: Intrinsics, seed: u64) -> Self {
        Self {
            config: config.clone(),
            intrinsics,
            seed,
            frames: FrameStore::default(),
        }
    }

    /// The store to put rendered frames in.
    pub fn store(&self) -> FrameStore {
        self.frames.clone()
    }

    /// Keeps a rendered frame so a batch holding its stamp can be reconstructed.
    pub fn remember(&self, frame: Arc<Frame>) {
        self.frames.remember(frame);
    }

    fn frame_at(&self, stamp_ns: u64) -> Result<Arc<Frame>, Error> {
        self.frames.find(stamp_ns).ok_or_else(|| Error::Inference {
            model: "sim f3dr".to_owned(),
            reason: format!(
                "no rendered frame at t = {stamp_ns} ns (the last {} and the held keyframes \
                 are kept)",
                REMEMBERED_FRAMES
            ),
        })
    }
}

impl DepthPoseModel for SimF3dr {
    fn reconstruct(
        &mut self,
        images: &[BatchImage<'_>],
        out: &mut Vec<FrameReconstruction>,
    ) -> Result<(), Error> {
        let Some(first) = images.first() else {
            return Err(Error::Inference {
                model: "sim f3dr".to_owned(),
                reason: "empty batch".to_owned(),
            });
        };
        let last = images.last().map_or(0, |i| i.stamp_ns);
        let mut rng = ChaCha8Rng::seed_from_u64(
            self.seed ^ first.stamp_ns.rotate_left(17) ^ last.rotate_left(41),
        );
        let frames = images
            .iter()
            .map(|i| self.frame_at(i.stamp_ns))
            .collect::<Result<Vec<_>, _>>()?;
        let normal = mean_depth(&frames[0].depth_m).ok_or_else(|| Error::Inference {
            model: "sim f3dr".to_owned(),
            reason: format!("first frame (t = {} ns) sees nothing", first.stamp_ns),
        })?;
        let unknown: f64 = Normal::new(0.0, self.config.scale_log_sigma)
            .map_err(|e| Error::Inference {
                model: "sim f3dr".to_owned(),
                reason: format!("scale noise: {e}"),
            })?
            .sample(&mut rng);
        // Network unit per metre.
        let unit_per_m = (unknown.exp() / f64::from(normal)) as f32;
        let first_from_world = frames[0].world_from_camera.inverse();
        out.resize_with(frames.len(), FrameReconstruction::default);
        for (k, (frame, rec)) in frames.iter().zip(out.iter_mut()).enumerate() {
            let first_from_camera = first_from_world * frame.world_from_camera;
            let noisy = if k == 0 {
                first_from_camera
            } else {
                self.perturb_pose(&first_from_camera, &mut rng)
            };
            let (scale, rotation, translation) = noisy.to_scale_rotation_translation();
            debug_assert!((scale - Vec3::ONE).abs().max_element() < 1e-3);
            let scaled = Mat4::from_rotation_translation(rotation, translation * unit_per_m);
            rec.first_from_camera = scaled.transpose().to_cols_array_2d();
            rec.width = frame.width;
            rec.height = frame.height;
            rec.intrinsics = PinholeIntrinsics {
                fx: self.intrinsics.fx,
                fy: self.intrinsics.fy,
                cx: self.intrinsics.cx,
                cy: self.intrinsics.cy,
            };
            self.predict_depth(frame, unit_per_m, &mut rng, rec);
        }
        Ok(())
    }

    fn hold_frame(&mut self, stamp_ns: u64) {
        self.frames.hold(stamp_ns);
    }

    fn release_frame(&mut self, stamp_ns: u64) {
        self.frames.release(stamp_ns);
    }
}

impl SimF3dr {
    fn perturb_pose(&self, first_from_camera: &Affine3A, rng: &mut ChaCha8Rng) -> Affine3A {
        let c = &self.config;
        let sigma_rad = c.rotation_sigma_deg.to_radians() as f32;
        let axis_angle = Vec3::new(gauss(rng), gauss(rng), gauss(rng)) * sigma_rad;
        let rotation_error = Quat::from_scaled_axis(axis_angle);
        let (_, rotation, translation) = first_from_camera.to_scale_rotation_translation();
        let sigma_t = c.translation_sigma_per_baseline as f32 * translation.length();
        let translation_error = Vec3::new(gauss(rng), gauss(rng), gauss(rng)) * sigma_t;
        Affine3A::from_rotation_translation(
            (rotation_error * rotation).normalize(),
            translation + translation_error,
        )
    }

    fn predict_depth(
        &self,
        frame: &Frame,
        unit_per_m: f32,
        rng: &mut ChaCha8Rng,
        rec: &mut FrameReconstruction,
    ) {
        let c = &self.config;
        let (w, h) = (frame.width as usize, frame.height as usize);
        let truth = &frame.depth_m;
        rec.depth.clear();
        rec.confidence.clear();
        rec.depth.reserve(truth.len());
        rec.confidence.reserve(truth.len());
        let sigma = c.depth_sigma_per_range as f32;
        let edge = c.edge_threshold as f32;
        for v in 0..h {
            for u in 0..w {
                let d = truth[v * w + u];
                if !(d.is_finite() && d > 0.0) {
                    rec.depth.push(f32::NAN);
                    rec.confidence.push(0.0);
                    continue;
                }
                let mut sum = d;
                let mut count = 1.0;
                let mut at_edge = false;
                for (du, dv) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (nu, nv) = (u as i64 + du, v as i64 + dv);
                    if nu < 0 || nv < 0 || nu >= w as i64 || nv >= h as i64 {
                        continue;
                    }
                    let n = truth[nv as usize * w + nu as usize];
                    if n.is_finite() && n > 0.0 {
                        at_edge |= (n - d).abs() > edge * d;
                        sum += n;
                        count += 1.0;
                    }
                }
                let mut predicted = if at_edge { sum / count } else { d };
                predicted *= 1.0 + sigma * gauss(rng);
                if rng.random::<f64>() < c.outlier_fraction {
                    predicted *= rng.random_range(0.67f32..1.5);
                }
                let error = (predicted - d).abs();
                let scale = (sigma * d).max(1e-6);
                let confidence = 1.0 / (1.0 + (error / scale).powi(2))
                    + c.confidence_noise as f32 * rng.random::<f32>();
                rec.depth.push(predicted * unit_per_m);
                rec.confidence.push(confidence);
            }
        }
    }
}

fn gauss(rng: &mut ChaCha8Rng) -> f32 {
    StandardNormal.sample(rng)
}

fn mean_depth(depth: &[f32]) -> Option<f32> {
    let (sum, n) = depth
        .iter()
        .filter(|d| d.is_finite() && **d > 0.0)
        .fold((0.0f64, 0u32), |(s, n), d| (s + f64::from(*d), n + 1));
    (n > 0).then(|| (sum / f64::from(n)) as f32)
}

#[cfg(test)]
#[path = "f3dr_tests.rs"]
mod tests;

/// The network `[geometry.model]` selects, and for the simulated one the store its frames
/// must be remembered in (it renders the world itself and finds each frame by its stamp).
pub fn f3dr_model(
    config: &halo_tasks::config::HaloConfig,
    intrinsics: Intrinsics,
) -> Result<(Box<dyn DepthPoseModel>, Option<FrameStore>), crate::SimError> {
    Ok(match config.geometry.model.backend {
        halo_tasks::config::F3drBackend::Sim => {
            let model = SimF3dr::new(&config.sim.f3dr, intrinsics, config.sim.seed ^ 0xf3d7);
            let store = model.store();
            (Box::new(model), Some(store))
        }
        halo_tasks::config::F3drBackend::Tract => (
            Box::new(halo_tasks::perception::TractF3dr::load(
                &config.geometry.model.tract,
            )?),
            None,
        ),
    })
}
