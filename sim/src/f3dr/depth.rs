//! The network's depth for one frame: per-pixel noise that is larger where the image is
//! flat, a per-frame scale and planar tilt (low-frequency error a network makes whole), blur
//! across depth edges, gross outliers, and a confidence from what the image shows.

use crate::config::{SimConfidenceSource, SimF3drConfig};
use halo_tasks::perception::FrameReconstruction;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::confidence::{self, Texture, neighbours};
use super::{gauss, mean_depth};
use crate::camera::{Frame, Intrinsics};

/// Tilt never flips or collapses a depth: a network's depth stays positive.
const MIN_TILT_FACTOR: f32 = 0.5;

pub(super) fn predict(
    c: &SimF3drConfig,
    frame: &Frame,
    intrinsics: &Intrinsics,
    texture: &Texture,
    unit_per_m: f32,
    rng: &mut ChaCha8Rng,
    rec: &mut FrameReconstruction,
) {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let truth = &frame.depth_m;
    rec.depth.clear();
    rec.confidence.clear();
    rec.depth.reserve(truth.len());
    rec.confidence.reserve(truth.len());
    let sigma = c.depth_sigma_per_range as f32;
    let edge = c.edge_threshold as f32;
    let frame_scale = (gauss(rng) * c.depth_frame_scale_log_sigma as f32).exp();
    let tilt = c.depth_tilt_sigma as f32;
    let (gx, gy) = (gauss(rng) * tilt, gauss(rng) * tilt);
    let frame_mean = mean_depth(truth).unwrap_or(1.0);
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
            for (nu, nv) in neighbours(u, v, w, h) {
                let n = truth[nv * w + nu];
                if n.is_finite() && n > 0.0 {
                    at_edge |= (n - d).abs() > edge * d;
                    sum += n;
                    count += 1.0;
                }
            }
            let seen = texture.at(u, v);
            let sigma_here = sigma * (1.0 + c.flat_noise_gain as f32 * (1.0 - seen));
            let mut pixel = if at_edge { sum / count } else { d };
            pixel *= 1.0 + sigma_here * gauss(rng);
            if rng.random::<f64>() < c.outlier_fraction {
                pixel *= rng.random_range(0.67f32..1.5);
            }
            let x = (u as f32 - intrinsics.cx) / intrinsics.fx;
            let y = (v as f32 - intrinsics.cy) / intrinsics.fy;
            let low_frequency = frame_scale * (1.0 + gx * x + gy * y).max(MIN_TILT_FACTOR);
            let confidence = match c.confidence_source {
                SimConfidenceSource::Visible => {
                    confidence::visible(seen, at_edge, d / frame_mean, c)
                }
                SimConfidenceSource::OracleError => {
                    confidence::oracle((pixel - d).abs(), sigma_here * d)
                }
            } + c.confidence_noise as f32 * rng.random::<f32>();
            rec.depth.push(pixel * low_frequency * unit_per_m);
            rec.confidence.push(confidence);
        }
    }
}
