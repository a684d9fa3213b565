//! What one frame saw, as a planner with a per-frame map of its own needs it: the frame's
//! image-level embedding and, for each cell the frame's depth landed in, how close to the
//! optical axis the cell was seen (VLFM's field-of-view confidence).

use halo_kernels::{Backprojection, FeatureMap, INVALID_CELL, Intrinsics};

/// One fused frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameView {
    /// Unit mean of the frame's patch features: the whole image's embedding (empty when the
    /// features are all zero).
    pub embedding: Vec<f32>,
    /// Grid cells the frame saw, ascending.
    pub cells: Vec<u32>,
    /// Per cell of `cells`, the best field-of-view confidence any of its pixels had.
    pub confidence: Vec<f32>,
}

/// VLFM's floor on the confidence of a cell inside the field of view.
pub const MIN_CONFIDENCE: f32 = 0.25;

/// Every second pixel along each axis: a 1 m cell is ten pixels wide at the default 40 m, and
/// the confidence varies slowly across the image.
const PIXEL_STRIDE: usize = 2;

/// VLFM's field-of-view confidence of a ray at normalised angle `t` from the optical axis
/// (0 on the axis, 1 at the image border): cos^2(t * pi / 2), remapped onto
/// [`MIN_CONFIDENCE`, 1].
pub fn fov_confidence(t: f32) -> f32 {
    let c = (t.clamp(0.0, 1.0) * std::f32::consts::FRAC_PI_2)
        .cos()
        .powi(2);
    MIN_CONFIDENCE + (1.0 - MIN_CONFIDENCE) * c
}

/// The angle of pixel centre `p` from the principal point along one image axis, as a
/// fraction of the half field of view on that side.
fn normalised_angle(p: f32, centre: f32, focal: f32, extent: f32) -> f32 {
    let half = if p >= centre { extent - centre } else { centre };
    if half <= 0.0 || focal <= 0.0 {
        return 1.0;
    }
    ((p - centre).abs() / focal).atan() / (half / focal).atan()
}

/// The view of the frame last back-projected into `back`. A pixel's angle from the optical
/// axis is the larger of its normalised horizontal and vertical angles, so the confidence falls
/// to the floor at the image's border on every side (VLFM's camera looks ahead with a
/// horizontal field of view; a nadir camera's cone is the image rectangle).
pub fn frame_view(
    back: &Backprojection,
    intrinsics: &Intrinsics,
    features: &FeatureMap<'_>,
    grid_width: u32,
) -> FrameView {
    let embedding = mean_embedding(features);
    let b = back.bbox;
    if b.is_empty() || grid_width == 0 {
        return FrameView {
            embedding,
            ..FrameView::default()
        };
    }
    let (w, h) = (back.image_width as usize, back.image_height as usize);
    let column: Vec<f32> = (0..w)
        .map(|u| {
            let t = normalised_angle(u as f32 + 0.5, intrinsics.cx, intrinsics.fx, w as f32);
            fov_confidence(t)
        })
        .collect();
    let row: Vec<f32> = (0..h)
        .map(|v| {
            let t = normalised_angle(v as f32 + 0.5, intrinsics.cy, intrinsics.fy, h as f32);
            fov_confidence(t)
        })
        .collect();
    let box_w = (b.max_x - b.min_x + 1) as usize;
    let box_h = (b.max_y - b.min_y + 1) as usize;
    let mut best = vec![0.0f32; box_w * box_h];
    for v in (0..h).step_by(PIXEL_STRIDE) {
        for u in (0..w).step_by(PIXEL_STRIDE) {
            let cell = back.cell_of_pixel[v * w + u];
            if cell == INVALID_CELL {
                continue;
            }
            let (ix, iy) = (cell % grid_width, cell / grid_width);
            if ix < b.min_x || ix > b.max_x || iy < b.min_y || iy > b.max_y {
                continue;
            }
            let k = (iy - b.min_y) as usize * box_w + (ix - b.min_x) as usize;
            // The larger normalised angle is the smaller confidence (cos^2 falls with it).
            best[k] = best[k].max(column[u].min(row[v]));
        }
    }
    let mut cells = Vec::new();
    let mut confidence = Vec::new();
    for (k, &c) in best.iter().enumerate() {
        if c > 0.0 {
            let (ix, iy) = ((k % box_w) as u32 + b.min_x, (k / box_w) as u32 + b.min_y);
            cells.push(iy * grid_width + ix);
            confidence.push(c);
        }
    }
    FrameView {
        embedding,
        cells,
        confidence,
    }
}

fn mean_embedding(features: &FeatureMap<'_>) -> Vec<f32> {
    let dim = features.dim as usize;
    if dim == 0 {
        return Vec::new();
    }
    let mut mean = vec![0.0f32; dim];
    for patch in features.data.chunks_exact(dim) {
        for (m, x) in mean.iter_mut().zip(patch) {
            *m += x;
        }
    }
    if mean.iter().any(|m| !m.is_finite()) || mean.iter().all(|m| *m == 0.0) {
        return Vec::new();
    }
    crate::perception::l2_normalize(&mut mean);
    mean
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use halo_kernels::CellBox;

    use super::*;

    #[test]
    fn confidence_is_one_on_the_axis_and_the_floor_at_the_border() {
        assert!((fov_confidence(0.0) - 1.0).abs() < 1e-6);
        assert!((fov_confidence(1.0) - MIN_CONFIDENCE).abs() < 1e-6);
        // cos^2(pi/4) = 1/2, remapped.
        let half = MIN_CONFIDENCE + (1.0 - MIN_CONFIDENCE) * 0.5;
        assert!((fov_confidence(0.5) - half).abs() < 1e-6);
        assert!(fov_confidence(0.3) > fov_confidence(0.6));
    }

    #[test]
    fn a_cell_at_the_image_centre_is_more_confident_than_one_at_its_edge() {
        // A 8 x 4 image over a 4 x 2 grid: each cell takes a 2 x 2 pixel block.
        let (w, h, grid_w) = (8u32, 4u32, 4u32);
        let cell_of_pixel: Vec<u32> = (0..w * h)
            .map(|p| {
                let (u, v) = (p % w, p / w);
                (v / 2) * grid_w + u / 2
            })
            .collect();
        let back = Backprojection {
            image_width: w,
            image_height: h,
            cell_of_pixel,
            bbox: CellBox {
                min_x: 0,
                min_y: 0,
                max_x: 3,
                max_y: 1,
            },
        };
        let intrinsics = Intrinsics {
            fx: 4.0,
            fy: 4.0,
            cx: 4.0,
            cy: 2.0,
        };
        let data = [1.0, 0.0, 3.0, 0.0];
        let features = FeatureMap {
            data: &data,
            patches_x: 2,
            patches_y: 1,
            dim: 2,
            patch_w: 4,
            patch_h: 4,
        };
        let view = frame_view(&back, &intrinsics, &features, grid_w);
        assert_eq!(view.cells, vec![0, 1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(view.embedding, vec![1.0, 0.0]);
        // Cell 1 (pixels u 2..4) is nearer the axis than cell 0 (u 0..2).
        assert!(view.confidence[1] > view.confidence[0], "{view:?}");
        assert!(
            view.confidence
                .iter()
                .all(|c| (MIN_CONFIDENCE..=1.0).contains(c))
        );
    }

    #[test]
    fn an_empty_frame_sees_no_cells() {
        let back = Backprojection::default();
        let intrinsics = Intrinsics {
            fx: 1.0,
            fy: 1.0,
            cx: 0.5,
            cy: 0.5,
        };
        let features = FeatureMap {
            data: &[0.0, 0.0],
            patches_x: 1,
            patches_y: 1,
            dim: 2,
            patch_w: 1,
            patch_h: 1,
        };
        let view = frame_view(&back, &intrinsics, &features, 4);
        assert!(view.cells.is_empty() && view.embedding.is_empty());
    }
}
