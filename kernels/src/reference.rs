//! The straightforward per-pixel method, kept as a check on the patch binning
//! and as the benchmark baseline: upsample the patch features to every pixel
//! (nearest), then average the pixels of each cell.

use crate::types::{Backprojection, FeatureMap, FusedCells, INVALID_CELL};

/// Reused buffers: the upsampled `H x W x D` map and per-cell sums.
#[derive(Debug, Default)]
pub struct ReferenceScratch {
    upsampled: Vec<f32>,
    sums: Vec<f32>,
    counts: Vec<u32>,
}

/// Per-pixel mean feature of every touched cell (ascending), like grid_fuse.
pub fn fuse_per_pixel(
    cells: &Backprojection,
    features: &FeatureMap<'_>,
    grid_width: u32,
    scratch: &mut ReferenceScratch,
    out: &mut FusedCells,
) {
    let dim = features.dim as usize;
    let (w, h) = (cells.image_width as usize, cells.image_height as usize);
    // Nearest upsampling: pixel (u, v) takes patch (v / patch_h, u / patch_w).
    scratch.upsampled.resize(w * h * dim, 0.0);
    for v in 0..h {
        for u in 0..w {
            let patch = (v / features.patch_h as usize) * features.patches_x as usize
                + u / features.patch_w as usize;
            let src = &features.data[patch * dim..(patch + 1) * dim];
            let dst = (v * w + u) * dim;
            scratch.upsampled[dst..dst + dim].copy_from_slice(src);
        }
    }
    let b = cells.bbox;
    let area = b.area();
    scratch.sums.clear();
    scratch.sums.resize(area * dim, 0.0);
    scratch.counts.clear();
    scratch.counts.resize(area, 0);
    for (pixel, &cell) in cells.cell_of_pixel.iter().enumerate() {
        if cell == INVALID_CELL {
            continue;
        }
        let Some(local) = b.local_of_cell(cell, grid_width) else {
            continue;
        };
        scratch.counts[local] += 1;
        let sum = &mut scratch.sums[local * dim..(local + 1) * dim];
        for (s, &f) in sum
            .iter_mut()
            .zip(&scratch.upsampled[pixel * dim..(pixel + 1) * dim])
        {
            *s += f;
        }
    }
    out.clear(features.dim);
    for local in 0..area {
        let count = scratch.counts[local];
        if count == 0 {
            continue;
        }
        let bw = b.width() as usize;
        out.cells
            .push((b.min_y + (local / bw) as u32) * grid_width + b.min_x + (local % bw) as u32);
        out.pixels.push(count);
        out.means.extend(
            scratch.sums[local * dim..(local + 1) * dim]
                .iter()
                .map(|s| s / count as f32),
        );
    }
}

/// EMA in the obvious form, on f32 rows addressed by slot.
pub fn ema_per_cell(
    means: &[f32],
    dim: usize,
    slots: &[u32],
    rows: &mut [f32],
    observed: &mut [bool],
    alpha: f32,
) {
    for (t, &slot) in slots.iter().enumerate() {
        let slot = slot as usize;
        for d in 0..dim {
            let m = means[t * dim + d];
            let s = &mut rows[slot * dim + d];
            *s = if observed[slot] {
                (1.0 - alpha) * *s + alpha * m
            } else {
                m
            };
        }
        observed[slot] = true;
    }
}
