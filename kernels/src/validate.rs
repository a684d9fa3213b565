//! Input checks shared by both backends, run before any work so a bad call is
//! an error naming the parameter (and never a GPU fallback).

use crate::KernelError;
use crate::layout::{BackprojectParams, FuseParams, GridGeometry as GpuGrid, Pinhole};
use crate::types::{
    Backprojection, CellSet, DepthFrame, FeatureMap, GridGeometry, MAX_EMBEDDINGS, RelevancyQuery,
};

fn finite(name: &'static str, x: f32) -> Result<(), KernelError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(KernelError::invalid(name, "must be finite"))
    }
}

pub(crate) fn backproject_params(
    frame: &DepthFrame<'_>,
    grid: &GridGeometry,
) -> Result<BackprojectParams, KernelError> {
    grid.validate()?;
    if frame.width == 0 || frame.height == 0 {
        return Err(KernelError::invalid("frame.width/height", "must be > 0"));
    }
    KernelError::check_len(
        "frame.depth",
        frame.depth.len(),
        frame.width as usize * frame.height as usize,
    )?;
    let k = &frame.intrinsics;
    for (name, f) in [("intrinsics.fx", k.fx), ("intrinsics.fy", k.fy)] {
        if !(f.is_finite() && f != 0.0) {
            return Err(KernelError::invalid(name, "must be finite and non-zero"));
        }
    }
    finite("intrinsics.cx", k.cx)?;
    finite("intrinsics.cy", k.cy)?;
    if !frame.world_from_camera.is_finite() {
        return Err(KernelError::invalid("world_from_camera", "must be finite"));
    }
    if frame.max_range.is_nan() || frame.max_range <= 0.0 {
        return Err(KernelError::invalid("max_range", "must be > 0"));
    }
    Ok(BackprojectParams {
        world_from_camera: frame.world_from_camera.to_cols_array_2d(),
        camera: Pinhole::new(k),
        grid: GpuGrid::new(grid),
        image_width: frame.width,
        image_height: frame.height,
        max_range: frame.max_range,
        _pad: 0,
    })
}

pub(crate) fn fuse_params(
    image_width: u32,
    image_height: u32,
    features: &FeatureMap<'_>,
    grid: &GridGeometry,
    known: &[u32],
) -> Result<FuseParams, KernelError> {
    grid.validate()?;
    if features.dim == 0 {
        return Err(KernelError::invalid("features.dim", "D must be > 0"));
    }
    if features.patch_w == 0 || features.patch_h == 0 {
        return Err(KernelError::invalid(
            "features.patch_w/patch_h",
            "patch size must be > 0",
        ));
    }
    if features.patches_x != image_width.div_ceil(features.patch_w) {
        return Err(KernelError::invalid(
            "features.patches_x",
            format!(
                "must be ceil({image_width} / {}) for this image",
                features.patch_w
            ),
        ));
    }
    if features.patches_y != image_height.div_ceil(features.patch_h) {
        return Err(KernelError::invalid(
            "features.patches_y",
            format!(
                "must be ceil({image_height} / {}) for this image",
                features.patch_h
            ),
        ));
    }
    let n = features.patches_x as usize * features.patches_y as usize * features.dim as usize;
    KernelError::check_len("features.data", features.data.len(), n)?;
    KernelError::check_len("known", known.len(), grid.mask_words())?;
    Ok(FuseParams {
        image_width,
        image_height,
        patch_w: features.patch_w,
        patch_h: features.patch_h,
        patches_x: features.patches_x,
        patches_y: features.patches_y,
        dim: features.dim,
        grid_width: grid.width,
        cell_capacity: 0,
        _pad0: 0,
        _pad1: 0,
        _pad2: 0,
    })
}

pub(crate) fn backprojection(
    cells: &Backprojection,
    grid: &GridGeometry,
) -> Result<(), KernelError> {
    let n = cells.image_width as usize * cells.image_height as usize;
    KernelError::check_len("cells.cell_of_pixel", cells.cell_of_pixel.len(), n)?;
    let b = &cells.bbox;
    if !b.is_empty() && (b.max_x >= grid.width || b.max_y >= grid.height) {
        return Err(KernelError::invalid("cells.bbox", "extends past the grid"));
    }
    Ok(())
}

pub(crate) fn alpha(alpha: f32) -> Result<(), KernelError> {
    if (0.0..=1.0).contains(&alpha) {
        Ok(())
    } else {
        Err(KernelError::invalid("alpha", "must be in [0, 1]"))
    }
}

/// Rows = observed.len(); the store must hold rows x dim.
pub(crate) fn store(store_len: usize, observed_len: usize, dim: u32) -> Result<(), KernelError> {
    if dim == 0 {
        return Err(KernelError::invalid("dim", "D must be > 0"));
    }
    KernelError::check_len("store", store_len, observed_len * dim as usize)
}

/// Every slot in range and no slot twice (the GPU updates slots in parallel).
pub(crate) fn slots(slots: &[u32], rows: usize, seen: &mut Vec<u64>) -> Result<(), KernelError> {
    seen.clear();
    seen.resize(rows.div_ceil(64), 0);
    for &slot in slots {
        let s = slot as usize;
        if s >= rows {
            return Err(KernelError::invalid(
                "slots",
                format!("slot {slot} >= {rows} rows"),
            ));
        }
        let (word, bit) = (s / 64, 1u64 << (s % 64));
        if seen[word] & bit != 0 {
            return Err(KernelError::invalid(
                "slots",
                format!("slot {slot} appears twice"),
            ));
        }
        seen[word] |= bit;
    }
    Ok(())
}

pub(crate) fn query(q: &RelevancyQuery<'_>, dim: u32) -> Result<usize, KernelError> {
    let dim = dim as usize;
    KernelError::check_len("query.task", q.task.len(), dim)?;
    if !q.negatives.len().is_multiple_of(dim) {
        return Err(KernelError::invalid(
            "query.negatives",
            format!("length must be a multiple of D = {dim}"),
        ));
    }
    let count = 1 + q.negatives.len() / dim;
    if count > MAX_EMBEDDINGS {
        return Err(KernelError::invalid(
            "query.negatives",
            format!("at most {} negatives", MAX_EMBEDDINGS - 1),
        ));
    }
    finite("query.temperature", q.temperature)?;
    Ok(count)
}

/// Number of cells in the set; every slot must be a row.
pub(crate) fn cell_set(cells: &CellSet<'_>, rows: usize) -> Result<usize, KernelError> {
    match cells {
        CellSet::Slots(slots) => {
            if let Some(bad) = slots.iter().find(|&&s| s as usize >= rows) {
                return Err(KernelError::invalid(
                    "cells",
                    format!("slot {bad} >= {rows} rows"),
                ));
            }
            Ok(slots.len())
        }
        CellSet::Box { bbox, grid_width } => {
            if bbox.is_empty() {
                return Ok(0);
            }
            if bbox.max_x >= *grid_width {
                return Err(KernelError::invalid(
                    "cells.bbox",
                    "extends past grid_width",
                ));
            }
            let last = bbox.max_y as usize * *grid_width as usize + bbox.max_x as usize;
            if last >= rows {
                return Err(KernelError::invalid(
                    "cells.bbox",
                    format!("cell {last} >= {rows} rows"),
                ));
            }
            Ok(bbox.area())
        }
    }
}
