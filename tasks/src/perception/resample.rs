//! Resampling between a camera's frames and a network's fixed input size.

use super::image::RgbImage;

/// Source coordinate of destination pixel `i` when `src` pixels span `dst` (pixel centres).
fn source_coord(i: usize, src: usize, dst: usize) -> f32 {
    ((i as f32 + 0.5) * src as f32 / dst as f32 - 0.5).clamp(0.0, (src - 1) as f32)
}

/// Bilinear resize of `image` to `width` x `height`, channels first (`[3, H, W]`), values
/// in [0, 1]. `out` holds `3 * width * height` numbers.
pub fn rgb_to_planar_unit(image: &RgbImage<'_>, width: usize, height: usize, out: &mut [f32]) {
    let (sw, sh) = (image.width as usize, image.height as usize);
    let plane = width * height;
    debug_assert_eq!(out.len(), 3 * plane);
    for y in 0..height {
        let fy = source_coord(y, sh, height);
        let (y0, wy) = (fy.floor() as usize, fy.fract());
        let y1 = (y0 + 1).min(sh - 1);
        for x in 0..width {
            let fx = source_coord(x, sw, width);
            let (x0, wx) = (fx.floor() as usize, fx.fract());
            let x1 = (x0 + 1).min(sw - 1);
            for c in 0..3 {
                let at = |xx: usize, yy: usize| f32::from(image.data[(yy * sw + xx) * 3 + c]);
                let top = at(x0, y0) * (1.0 - wx) + at(x1, y0) * wx;
                let bottom = at(x0, y1) * (1.0 - wx) + at(x1, y1) * wx;
                out[c * plane + y * width + x] = (top * (1.0 - wy) + bottom * wy) / 255.0;
            }
        }
    }
}

/// Nearest-neighbour resize of a per-pixel map (depth, confidence): blending would invent
/// depths between a roof and the ground.
pub fn nearest_resize(
    src: &[f32],
    (sw, sh): (usize, usize),
    (dw, dh): (usize, usize),
    out: &mut Vec<f32>,
) {
    out.clear();
    out.reserve(dw * dh);
    for y in 0..dh {
        let sy = source_coord(y, sh, dh).round() as usize;
        for x in 0..dw {
            let sx = source_coord(x, sw, dw).round() as usize;
            out.push(src[sy * sw + sx]);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn same_size_is_a_copy_and_halving_averages_pairs() {
        // 4x2 image: columns 0..3 with red 0, 100, 200, 250.
        let reds = [0u8, 100, 200, 250];
        let data: Vec<u8> = (0..2)
            .flat_map(|_| reds.iter().flat_map(|r| [*r, 7, 255]))
            .collect();
        let image = RgbImage {
            width: 4,
            height: 2,
            data: &data,
        };
        let mut same = vec![0.0; 3 * 8];
        rgb_to_planar_unit(&image, 4, 2, &mut same);
        assert_eq!(same[1], 100.0 / 255.0);
        assert_eq!(same[8 + 5], 7.0 / 255.0);
        assert_eq!(same[16 + 7], 1.0);
        let mut half = vec![0.0; 3 * 2];
        rgb_to_planar_unit(&image, 2, 1, &mut half);
        assert!((half[0] - 50.0 / 255.0).abs() < 1e-6, "{half:?}");
        assert!((half[1] - 225.0 / 255.0).abs() < 1e-6, "{half:?}");
    }

    #[test]
    fn nearest_resize_keeps_values_and_doubles_blocks() {
        let src = [1.0, 2.0, 3.0, 4.0];
        let mut out = Vec::new();
        nearest_resize(&src, (2, 2), (4, 4), &mut out);
        assert_eq!(&out[..4], &[1.0, 1.0, 2.0, 2.0]);
        assert_eq!(&out[12..], &[3.0, 3.0, 4.0, 4.0]);
        nearest_resize(&out.clone(), (4, 4), (2, 2), &mut out);
        assert_eq!(out, src);
    }
}
