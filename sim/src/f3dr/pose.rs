//! The network's camera poses: errors that drift together through a batch (it predicts the
//! poses jointly), and made-up poses for frames that share no view with the batch.

use crate::config::SimF3drConfig;
use glam::{Affine3A, Quat, Vec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::gauss;

/// The AR(1) state of one batch's pose errors, in units of their sigmas.
#[derive(Debug, Default)]
pub(super) struct PoseErrors {
    rotation: Option<Vec3>,
    translation: Vec3,
}

fn gauss3(rng: &mut ChaCha8Rng) -> Vec3 {
    Vec3::new(gauss(rng), gauss(rng), gauss(rng))
}

impl PoseErrors {
    /// The next frame's pose with an error correlated `pose_error_correlation` with the
    /// previous frame's (the first perturbed frame draws from the stationary spread).
    pub(super) fn perturb(
        &mut self,
        c: &SimF3drConfig,
        first_from_camera: &Affine3A,
        rng: &mut ChaCha8Rng,
    ) -> Affine3A {
        let rho = c.pose_error_correlation as f32;
        let fresh = (1.0 - rho * rho).max(0.0).sqrt();
        let (new_rotation, new_translation) = (gauss3(rng), gauss3(rng));
        let (rotation_state, translation_state) = match self.rotation {
            None => (new_rotation, new_translation),
            Some(r) => (
                rho * r + fresh * new_rotation,
                rho * self.translation + fresh * new_translation,
            ),
        };
        self.rotation = Some(rotation_state);
        self.translation = translation_state;
        let sigma_rad = c.rotation_sigma_deg.to_radians() as f32;
        let rotation_error = Quat::from_scaled_axis(rotation_state * sigma_rad);
        let (_, rotation, translation) = first_from_camera.to_scale_rotation_translation();
        let sigma_t = c.translation_sigma_per_baseline as f32 * translation.length();
        Affine3A::from_rotation_translation(
            (rotation_error * rotation).normalize(),
            translation + translation_state * sigma_t,
        )
    }
}

/// A pose the network made up for a frame it could not place: the true rotation turned by
/// up to `failure_rotation_deg` about a random axis, a translation of random direction up to
/// `failure_translation_per_depth` mean depths long. Nothing of the true translation is left.
pub(super) fn garbage(
    c: &SimF3drConfig,
    first_from_camera: &Affine3A,
    mean_depth_m: f32,
    rng: &mut ChaCha8Rng,
) -> Affine3A {
    let axis = gauss3(rng).try_normalize().unwrap_or(Vec3::Z);
    let angle = (c.failure_rotation_deg as f32).to_radians() * rng.random::<f32>();
    let (_, rotation, _) = first_from_camera.to_scale_rotation_translation();
    let direction = gauss3(rng).try_normalize().unwrap_or(Vec3::X);
    let length = c.failure_translation_per_depth as f32 * mean_depth_m * rng.random::<f32>();
    Affine3A::from_rotation_translation(
        (Quat::from_axis_angle(axis, angle) * rotation).normalize(),
        direction * length,
    )
}
