//! CPU twin of `shaders/grid_fuse.wgsl`: pixel -> cell map + patch features ->
//! per touched cell pixel count and mean feature, known bits set.
//!
//! Same five passes as the shader. Feature traffic is per (patch, cell) pair:
//! mean_cell = sum(count_pair * feature_patch) / sum(count_pair), summed in
//! ascending patch order like the shader's sorted pairs.

use crate::layout::{FuseParams, PatchCount, TouchedCell};
use crate::types::{CellBox, FusedCells, INVALID_CELL};

/// `BIN_THREADS`: cells of a patch's cell box counted per round.
pub const BIN_THREADS: usize = 256;

/// Reused buffers (the shader's storage buffers), sized on first use.
#[derive(Debug, Default)]
pub struct FuseScratch {
    /// Box-local [pixel count | pair count / fill cursor | pair base].
    cells: Vec<u32>,
    touched: Vec<TouchedCell>,
    pairs: Vec<PatchCount>,
    block_counts: Vec<u32>,
    /// One patch's valid pixels as (ix, iy).
    patch_cells: Vec<(u32, u32)>,
    /// count_pairs' output in patch order: (box-local cell, pair).
    patch_pairs: Vec<(u32, PatchCount)>,
}

/// Inputs of one grid_fuse dispatch.
#[derive(Clone, Copy, Debug)]
pub struct FuseInputs<'a> {
    pub params: FuseParams,
    pub cell_of_pixel: &'a [u32],
    pub bbox: CellBox,
    pub features: &'a [f32],
}

/// Runs all passes. `known` is the grid's one-bit-per-cell mask (ORed into).
pub fn grid_fuse(
    input: &FuseInputs<'_>,
    known: &mut [u32],
    scratch: &mut FuseScratch,
    out: &mut FusedCells,
) {
    let p = &input.params;
    out.clear(p.dim);
    let capacity = input.bbox.area();
    scratch.cells.clear();
    // clear_cells
    scratch.cells.resize(3 * capacity, 0);
    scratch.block_counts.resize(BIN_THREADS, 0);
    scratch.patch_pairs.clear();

    for wid_y in 0..p.patches_y {
        for wid_x in 0..p.patches_x {
            count_pairs(input, (wid_x, wid_y), known, scratch);
        }
    }
    scan_cells(input, scratch);
    scatter_pairs(input, scratch);
    mean_cells(input, scratch, out);
}

/// `bin_patch` with scatter = false (entry point `count_pairs`). The shader
/// recomputes the same distinct pairs in `scatter_pairs` because workgroup
/// memory does not outlive a dispatch; the twin keeps them in `patch_pairs`.
fn count_pairs(input: &FuseInputs<'_>, wid: (u32, u32), known: &mut [u32], s: &mut FuseScratch) {
    let p = &input.params;
    let b = &input.bbox;
    let capacity = b.area();
    let patch = wid.1 * p.patches_x + wid.0;
    let (px0, py0) = (wid.0 * p.patch_w, wid.1 * p.patch_h);
    let (u_end, v_end) = (
        (px0 + p.patch_w).min(p.image_width),
        (py0 + p.patch_h).min(p.image_height),
    );

    // `patch_pixel_cell` for every invocation, kept as (ix, iy) ("registers").
    s.patch_cells.clear();
    let mut patch_box = CellBox::EMPTY;
    for v in py0..v_end {
        let row = (v * p.image_width) as usize;
        for &cell in &input.cell_of_pixel[row + px0 as usize..row + u_end as usize] {
            if cell == INVALID_CELL {
                continue;
            }
            let iy = cell / p.grid_width;
            let ix = cell - iy * p.grid_width;
            if ix < b.min_x || iy < b.min_y || ix > b.max_x || iy > b.max_y {
                continue;
            }
            patch_box.include(ix, iy);
            s.patch_cells.push((ix, iy));
        }
    }
    if patch_box.is_empty() {
        return;
    }
    let pb_w = patch_box.width();
    let pb_cells = patch_box.area() as u32;
    for block in (0..pb_cells).step_by(BIN_THREADS) {
        s.block_counts.fill(0);
        for &(ix, iy) in &s.patch_cells {
            let k = (iy - patch_box.min_y) * pb_w + (ix - patch_box.min_x);
            if k >= block && ((k - block) as usize) < BIN_THREADS {
                s.block_counts[(k - block) as usize] += 1;
            }
        }
        for lid in 0..BIN_THREADS as u32 {
            let count = s.block_counts[lid as usize];
            let k = block + lid;
            if count == 0 || k >= pb_cells {
                continue;
            }
            let (ix, iy) = (patch_box.min_x + k % pb_w, patch_box.min_y + k / pb_w);
            let cell = iy * p.grid_width + ix;
            let local = (iy - b.min_y) as usize * b.width() as usize + (ix - b.min_x) as usize;
            s.cells[local] += count;
            s.cells[capacity + local] += 1;
            known[(cell / 32) as usize] |= 1 << (cell % 32);
            s.patch_pairs.push((
                local as u32,
                PatchCount {
                    patch_id: patch,
                    pixels: count,
                },
            ));
        }
    }
}

/// Entry point `scatter_pairs`: each pair goes to its cell's next free place.
fn scatter_pairs(input: &FuseInputs<'_>, s: &mut FuseScratch) {
    let capacity = input.bbox.area();
    for &(local, pair) in &s.patch_pairs {
        let local = local as usize;
        let slot = s.cells[capacity + local];
        s.cells[capacity + local] += 1;
        let base = s.cells[2 * capacity + local];
        s.pairs[(base + slot) as usize] = pair;
    }
}

/// `scan_cells`: ascending touched list, pair offsets, fill cursors reset.
fn scan_cells(input: &FuseInputs<'_>, s: &mut FuseScratch) {
    let capacity = input.bbox.area();
    let b = &input.bbox;
    let grid_width = input.params.grid_width;
    s.touched.clear();
    let mut pair_total = 0u32;
    for i in 0..capacity {
        let pixels = s.cells[i];
        if pixels > 0 {
            let n_pairs = s.cells[capacity + i];
            let w = b.width() as usize;
            let cell = (b.min_y + (i / w) as u32) * grid_width + b.min_x + (i % w) as u32;
            s.touched.push(TouchedCell {
                cell,
                pixels,
                pair_start: pair_total,
                pair_count: n_pairs,
            });
            s.cells[2 * capacity + i] = pair_total;
            s.cells[capacity + i] = 0;
            pair_total += n_pairs;
        }
    }
    s.pairs.clear();
    s.pairs.resize(pair_total as usize, PatchCount::default());
}

/// `mean_cells`: per touched cell, pairs in patch order, weighted mean.
fn mean_cells(input: &FuseInputs<'_>, s: &mut FuseScratch, out: &mut FusedCells) {
    let dim = input.params.dim as usize;
    out.means.resize(s.touched.len() * dim, 0.0);
    for (t, tc) in s.touched.iter().enumerate() {
        out.cells.push(tc.cell);
        out.pixels.push(tc.pixels);
        let pairs = &mut s.pairs[tc.pair_start as usize..(tc.pair_start + tc.pair_count) as usize];
        // Already ascending here (patches run in order); kept to mirror the shader.
        pairs.sort_unstable_by_key(|pc| pc.patch_id);
        let mean = &mut out.means[t * dim..(t + 1) * dim];
        mean.fill(0.0);
        for pc in pairs.iter() {
            let weight = pc.pixels as f32;
            let feature =
                &input.features[pc.patch_id as usize * dim..(pc.patch_id as usize + 1) * dim];
            for (acc, &f) in mean.iter_mut().zip(feature) {
                *acc += weight * f;
            }
        }
        let inv_pixels = 1.0 / tc.pixels as f32;
        for acc in mean.iter_mut() {
            *acc *= inv_pixels;
        }
    }
}
