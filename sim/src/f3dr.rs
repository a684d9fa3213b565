//! The simulated F3DR: the renderer's true depth and poses seen through a model of how
//! VGGT-class feed-forward reconstruction errs, so the geometry pipeline meets the problems
//! it meets onboard. Defaults and their sources are in `SimF3drConfig`.
//!
//! The error model, per batch of frames (all parameters in `sim.f3dr`):
//! - **Scale**: a network outputs geometry normalised by the scene (VGGT: mean point
//!   distance), so the batch's unit is the first frame's mean depth, times an unknown factor
//!   `exp(N(0, scale_log_sigma))`. No two batches share a scale.
//! - **Poses** relative to the first frame (exact for it): rotation error an axis-angle with
//!   `rotation_sigma_deg` per axis; translation error `translation_sigma_per_baseline *
//!   |baseline|` per axis, growing with the distance from the first camera. The errors are
//!   an AR(1) process through the batch (`pose_error_correlation` from one frame to the
//!   next), so a batch's poses drift together as a jointly predicted set does, which the
//!   overlap with the next batch cannot average out.
//! - **Intrinsics**: fx and fy of every frame in the batch off by one factor
//!   `exp(N(0, focal_log_sigma))`; the pipeline back-projects with what it is given.
//! - **Depth**: per pixel, multiplicative noise `N(0, depth_sigma_per_range)` (errors grow
//!   with range), up to `1 + flat_noise_gain` times that where the image is flat; per frame,
//!   a scale `exp(N(0, depth_frame_scale_log_sigma))` and a planar tilt `1 + gx x + gy y` in
//!   normalised image coordinates (`gx, gy ~ N(0, depth_tilt_sigma)`), the low-frequency
//!   error that no per-pixel cut removes. At depth edges (a 4-neighbour differs by more than
//!   `edge_threshold` of the depth) the prediction is the mean of the pixel and its
//!   neighbours, as networks blur across discontinuities ("flying pixels");
//!   `outlier_fraction` of pixels, anywhere, are off by up to 1.5x. Where the renderer saw
//!   nothing (NaN) the prediction is NaN with confidence 0.
//! - **No shared view**: a frame not linked to the first through frames sharing at least
//!   `min_shared_view` of their view (a wrong loop-closure match) gets a made-up pose (true
//!   rotation turned by up to `failure_rotation_deg`, a random translation) and its own
//!   depth scale: the network does not know it failed, so its confidence is as usual.
//! - **Confidence** depends only on what a network could see, never on the error drawn:
//!   image texture (the luminance gradient of the image in the batch, half confidence at
//!   `confidence_texture_grey`), depth edges (`edge_confidence`), range beyond the frame's
//!   mean, plus uniform noise of `confidence_noise`. Dropping the lowest percentile removes
//!   flat and edge pixels, which are noisier, but neither outliers nor the per-frame scale
//!   and tilt. (`confidence_source = "oracle_error"` restores the old confidence computed
//!   from the drawn error, for measuring how much that flattered the pipeline.)
//!
//! The noise is seeded by the model's seed and the batch's first and last stamps, so a batch
//! always reconstructs the same way (and a loop-closure pair, which starts with an old
//! keyframe, does not repeat that keyframe's own batch's draws).

use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex, PoisonError};

use crate::config::SimF3drConfig;
use glam::{Mat4, Vec3};
use halo_tasks::Error;
use halo_tasks::perception::{BatchImage, DepthPoseModel, FrameReconstruction, PinholeIntrinsics};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::camera::{Frame, Intrinsics};

mod confidence;
mod depth;
mod overlap;
mod pose;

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
        let c = &self.config;
        let unknown = gauss(&mut rng) * c.scale_log_sigma as f32;
        // Network unit per metre.
        let unit_per_m = unknown.exp() / normal;
        let focal = (gauss(&mut rng) * c.focal_log_sigma as f32).exp();
        let linked = overlap::linked_to_first(&frames, &self.intrinsics, c.min_shared_view);
        let first_from_world = frames[0].world_from_camera.inverse();
        let mut pose_errors = pose::PoseErrors::default();
        out.resize_with(frames.len(), FrameReconstruction::default);
        for (k, ((frame, rec), image)) in frames.iter().zip(out.iter_mut()).zip(images).enumerate()
        {
            let first_from_camera = first_from_world * frame.world_from_camera;
            let (noisy, depth_unit) = if k == 0 {
                (first_from_camera, unit_per_m)
            } else if linked[k] {
                (
                    pose_errors.perturb(c, &first_from_camera, &mut rng),
                    unit_per_m,
                )
            } else {
                // Placed nowhere in the batch, so scaled by nothing in it either.
                let own_scale = (gauss(&mut rng) * c.scale_log_sigma as f32).exp();
                let pose = pose::garbage(c, &first_from_camera, normal, &mut rng);
                (pose, unit_per_m * own_scale)
            };
            let (scale, rotation, translation) = noisy.to_scale_rotation_translation();
            debug_assert!((scale - Vec3::ONE).abs().max_element() < 1e-3);
            let scaled = Mat4::from_rotation_translation(rotation, translation * unit_per_m);
            rec.first_from_camera = scaled.transpose().to_cols_array_2d();
            rec.width = frame.width;
            rec.height = frame.height;
            rec.intrinsics = PinholeIntrinsics {
                fx: self.intrinsics.fx * focal,
                fy: self.intrinsics.fy * focal,
                cx: self.intrinsics.cx,
                cy: self.intrinsics.cy,
            };
            let texture = confidence::Texture::of(
                &image.image,
                frame.width,
                frame.height,
                c.confidence_texture_grey,
            );
            depth::predict(
                c,
                frame,
                &self.intrinsics,
                &texture,
                depth_unit,
                &mut rng,
                rec,
            );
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

#[cfg(test)]
#[path = "f3dr/noise_tests.rs"]
mod noise_tests;

/// The network `[geometry.model]` selects, and for the simulated one the store its frames
/// must be remembered in (it renders the world itself and finds each frame by its stamp).
pub fn f3dr_model(
    setup: &crate::config::SimSetup,
    intrinsics: Intrinsics,
) -> Result<(Box<dyn DepthPoseModel>, Option<FrameStore>), crate::SimError> {
    let config = &setup.halo;
    Ok(match config.geometry.model.backend {
        halo_tasks::config::F3drBackend::Sim => {
            let model = SimF3dr::new(&setup.sim.f3dr, intrinsics, setup.sim.seed ^ 0xf3d7);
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
