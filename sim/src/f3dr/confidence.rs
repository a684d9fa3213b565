//! What the simulated network can see of its own reliability: image texture, depth edges and
//! range. Nothing here reads the error the model drew, so dropping low confidences removes
//! the pixels a real network would distrust, not the ones known to be wrong.

use crate::config::SimF3drConfig;
use halo_tasks::perception::RgbImage;

/// Per-pixel texture of the image the network was given: 0 flat, towards 1 well textured.
#[derive(Debug)]
pub(super) struct Texture {
    width: usize,
    /// `None` when the image does not match the frame (a caller that sent no pixels): then
    /// every pixel is middling, as a network would be on a blank image it cannot judge.
    level: Option<Vec<f32>>,
}

/// Texture level where the image gave nothing to judge by.
const UNKNOWN_TEXTURE: f32 = 0.5;

impl Texture {
    /// Mean absolute luminance difference to the 4-neighbours, mapped to `g / (g + g_half)`.
    pub(super) fn of(image: &RgbImage<'_>, width: u32, height: u32, grey_half: f64) -> Self {
        let (w, h) = (width as usize, height as usize);
        if image.width != width || image.height != height || image.data.len() != w * h * 3 {
            return Self {
                width: w,
                level: None,
            };
        }
        let luma: Vec<f32> = image
            .data
            .chunks_exact(3)
            .map(|p| 0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]))
            .collect();
        let half = grey_half as f32;
        let mut level = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let centre = luma[v * w + u];
                let (mut sum, mut n) = (0.0f32, 0.0f32);
                for (nu, nv) in neighbours(u, v, w, h) {
                    sum += (luma[nv * w + nu] - centre).abs();
                    n += 1.0;
                }
                let g = if n > 0.0 { sum / n } else { 0.0 };
                level.push(g / (g + half));
            }
        }
        Self {
            width: w,
            level: Some(level),
        }
    }

    pub(super) fn at(&self, u: usize, v: usize) -> f32 {
        self.level
            .as_ref()
            .map_or(UNKNOWN_TEXTURE, |l| l[v * self.width + u])
    }
}

/// The in-bounds 4-neighbours of `(u, v)`.
pub(super) fn neighbours(
    u: usize,
    v: usize,
    w: usize,
    h: usize,
) -> impl Iterator<Item = (usize, usize)> {
    [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
        .into_iter()
        .filter_map(move |(du, dv)| {
            let (nu, nv) = (u as i64 + du, v as i64 + dv);
            (nu >= 0 && nv >= 0 && nu < w as i64 && nv < h as i64)
                .then_some((nu as usize, nv as usize))
        })
}

/// Confidence from what is visible (before the configured noise): well textured, away from
/// depth edges and no farther than the frame's mean range is surest.
pub(super) fn visible(texture: f32, at_edge: bool, range_over_mean: f32, c: &SimF3drConfig) -> f32 {
    let edge = if at_edge {
        c.edge_confidence as f32
    } else {
        1.0
    };
    let range = (1.0 / range_over_mean.max(1e-6)).min(1.0);
    texture * edge * range
}

/// The old model, for ablation only: the confidence of a pixel whose per-pixel error (the
/// frame's scale and tilt excluded) is `error`, given the noise sigma at its depth.
pub(super) fn oracle(error: f32, sigma_at_depth: f32) -> f32 {
    1.0 / (1.0 + (error / sigma_at_depth.max(1e-6)).powi(2))
}
