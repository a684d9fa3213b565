//! Inputs and outputs of the kernels, in host terms.

use glam::Mat4;
use half::f16;

use crate::KernelError;

/// Cell index of a pixel that hit nothing usable.
pub const INVALID_CELL: u32 = u32::MAX;

/// Most embeddings (task + negatives) one relevancy call can score against.
pub const MAX_EMBEDDINGS: usize = 16;

/// Pinhole intrinsics in pixels; pixel (u, v) has its centre at (u + 0.5, v + 0.5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels.
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
}

/// A 2-D grid over world x / y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridGeometry {
    /// World x (metres) of the outer corner of cell (0, 0).
    pub origin_x: f32,
    /// World y (metres) of the outer corner of cell (0, 0).
    pub origin_y: f32,
    /// Edge length of a cell, metres.
    pub cell_size: f32,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
}

impl GridGeometry {
    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// u32 words of a one-bit-per-cell mask (the `known` mask).
    pub fn mask_words(&self) -> usize {
        self.cell_count().div_ceil(32)
    }

    pub(crate) fn validate(&self) -> Result<(), KernelError> {
        if !(self.cell_size.is_finite() && self.cell_size > 0.0) {
            return Err(KernelError::invalid(
                "grid.cell_size",
                "must be finite and > 0",
            ));
        }
        if !(self.origin_x.is_finite() && self.origin_y.is_finite()) {
            return Err(KernelError::invalid("grid.origin", "must be finite"));
        }
        if self.width == 0 || self.height == 0 {
            return Err(KernelError::invalid("grid.width/height", "must be > 0"));
        }
        // Cell indices are u32 with u32::MAX reserved; f32(width) must be exact.
        if self.width > 1 << 24 || self.height > 1 << 24 || self.cell_count() >= u32::MAX as usize {
            return Err(KernelError::invalid(
                "grid.width/height",
                "grid too large for u32 cell indices",
            ));
        }
        Ok(())
    }
}

/// Inclusive box of grid cells; empty when `min_x > max_x`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellBox {
    /// Smallest ix.
    pub min_x: u32,
    /// Smallest iy.
    pub min_y: u32,
    /// Largest ix.
    pub max_x: u32,
    /// Largest iy.
    pub max_y: u32,
}

impl Default for CellBox {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl CellBox {
    /// The box containing nothing (what the GPU atomics start from).
    pub const EMPTY: Self = Self {
        min_x: u32::MAX,
        min_y: u32::MAX,
        max_x: 0,
        max_y: 0,
    };

    /// True when no cell is inside.
    pub fn is_empty(&self) -> bool {
        self.min_x > self.max_x || self.min_y > self.max_y
    }

    /// Cells along x (0 when empty).
    pub fn width(&self) -> u32 {
        if self.is_empty() {
            0
        } else {
            self.max_x - self.min_x + 1
        }
    }

    /// Cells along y (0 when empty).
    pub fn height(&self) -> u32 {
        if self.is_empty() {
            0
        } else {
            self.max_y - self.min_y + 1
        }
    }

    /// Number of cells inside.
    pub fn area(&self) -> usize {
        self.width() as usize * self.height() as usize
    }

    /// Grows the box to hold cell (ix, iy).
    pub fn include(&mut self, ix: u32, iy: u32) {
        self.min_x = self.min_x.min(ix);
        self.min_y = self.min_y.min(iy);
        self.max_x = self.max_x.max(ix);
        self.max_y = self.max_y.max(iy);
    }

    /// Grows the box to hold `other`.
    pub fn merge(&mut self, other: &CellBox) {
        if !other.is_empty() {
            self.include(other.min_x, other.min_y);
            self.include(other.max_x, other.max_y);
        }
    }

    /// Box of the valid cells of a pixel -> cell map (for maps not made by backproject).
    pub fn of_cells(cell_of_pixel: &[u32], grid_width: u32) -> Self {
        let mut b = Self::EMPTY;
        for &cell in cell_of_pixel.iter().filter(|&&c| c != INVALID_CELL) {
            b.include(cell % grid_width, cell / grid_width);
        }
        b
    }

    /// Box-local index of grid cell `cell`, if inside.
    pub fn local_of_cell(&self, cell: u32, grid_width: u32) -> Option<usize> {
        let (ix, iy) = (cell % grid_width, cell / grid_width);
        if self.is_empty()
            || ix < self.min_x
            || iy < self.min_y
            || ix > self.max_x
            || iy > self.max_y
        {
            return None;
        }
        Some((iy - self.min_y) as usize * self.width() as usize + (ix - self.min_x) as usize)
    }
}

/// One depth image with the camera that took it.
#[derive(Clone, Copy, Debug)]
pub struct DepthFrame<'a> {
    /// Row-major `height x width` depth along the optical axis, metres.
    pub depth: &'a [f32],
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Pose: camera frame (x right, y down, z forward) to world.
    pub world_from_camera: Mat4,
    /// Depths beyond this (metres, along the optical axis) are dropped.
    pub max_range: f32,
}

/// Encoder features at patch resolution.
#[derive(Clone, Copy, Debug)]
pub struct FeatureMap<'a> {
    /// Row-major `patches_y x patches_x x dim`.
    pub data: &'a [f32],
    /// Patches along x (must be ceil(image width / patch_w)).
    pub patches_x: u32,
    /// Patches along y (must be ceil(image height / patch_h)).
    pub patches_y: u32,
    /// Feature dimension D.
    pub dim: u32,
    /// Patch width, pixels (default 16).
    pub patch_w: u32,
    /// Patch height, pixels (default 16).
    pub patch_h: u32,
}

/// Default encoder patch edge, pixels.
pub const DEFAULT_PATCH: u32 = 16;
/// Default EMA weight of the new frame.
pub const DEFAULT_ALPHA: f32 = 0.1;
/// Default softmax temperature.
pub const DEFAULT_TEMPERATURE: f32 = 100.0;

/// Output of backproject.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Backprojection {
    /// Image width, pixels.
    pub image_width: u32,
    /// Image height, pixels.
    pub image_height: u32,
    /// Per pixel, row-major: cell index or [`INVALID_CELL`].
    pub cell_of_pixel: Vec<u32>,
    /// Box of touched cells.
    pub bbox: CellBox,
}

/// Output of grid_fuse: one entry per touched cell, ascending cell index.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FusedCells {
    /// Touched cells, ascending.
    pub cells: Vec<u32>,
    /// Pixels that fell in each touched cell.
    pub pixels: Vec<u32>,
    /// Mean feature per touched cell, `cells.len() x dim`.
    pub means: Vec<f32>,
    /// D.
    pub dim: u32,
}

impl FusedCells {
    pub(crate) fn clear(&mut self, dim: u32) {
        self.cells.clear();
        self.pixels.clear();
        self.means.clear();
        self.dim = dim;
    }
}

/// Summary of a [`crate::Kernels::fuse_frame`] call (the means went straight into storage).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameSummary {
    /// Box of touched cells.
    pub bbox: CellBox,
    /// Touched cells, ascending.
    pub cells: Vec<u32>,
    /// Pixels per touched cell.
    pub pixels: Vec<u32>,
    /// Storage slot the caller gave each touched cell.
    pub slots: Vec<u32>,
}

/// Feature storage rows, `slot * dim .. slot * dim + dim`.
#[derive(Debug)]
pub enum FeatureStore<'a> {
    /// f32 rows.
    F32(&'a mut [f32]),
    /// f16 rows.
    F16(&'a mut [f16]),
}

/// Read-only feature storage rows.
#[derive(Clone, Copy, Debug)]
pub enum FeatureView<'a> {
    /// f32 rows.
    F32(&'a [f32]),
    /// f16 rows.
    F16(&'a [f16]),
}

impl FeatureStore<'_> {
    /// Read-only view of the same rows.
    pub fn view(&self) -> FeatureView<'_> {
        match self {
            FeatureStore::F32(s) => FeatureView::F32(s),
            FeatureStore::F16(s) => FeatureView::F16(s),
        }
    }
}

impl FeatureView<'_> {
    /// Number of scalars.
    pub fn len(&self) -> usize {
        match self {
            FeatureView::F32(s) => s.len(),
            FeatureView::F16(s) => s.len(),
        }
    }

    /// True when there are no scalars.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Which cells relevancy scores.
#[derive(Clone, Copy, Debug)]
pub enum CellSet<'a> {
    /// These storage slots, in this order.
    Slots(&'a [u32]),
    /// A box of a densely stored grid (slot = cell index `iy * grid_width + ix`),
    /// scored in row-major order within the box.
    Box {
        /// The cells.
        bbox: CellBox,
        /// Width of the dense grid.
        grid_width: u32,
    },
}

/// Relevancy score kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Score {
    /// Task probability under softmax(temperature * cos) against [task, negatives...].
    Softmax,
    /// Cosine against the task only.
    Cosine,
}

/// What to score cells against.
#[derive(Clone, Copy, Debug)]
pub struct RelevancyQuery<'a> {
    /// Task embedding, length D (need not be unit length).
    pub task: &'a [f32],
    /// Negative embeddings, `n x D` row-major, n <= MAX_EMBEDDINGS - 1.
    pub negatives: &'a [f32],
    /// Softmax temperature (default 100).
    pub temperature: f32,
    /// Softmax or plain cosine.
    pub score: Score,
}

/// Sizes the GPU buffers are created for; exceeding one grows that buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capacity {
    /// Pixels per frame.
    pub pixels: usize,
    /// Encoder patches per frame.
    pub patches: usize,
    /// Feature dimension D.
    pub dim: usize,
    /// Grid cells (bounds the frame's cell box and the known mask).
    pub grid_cells: usize,
    /// Touched cells per frame (rows of means / EMA staging).
    pub touched: usize,
}

impl Default for Capacity {
    /// A 640 x 480 frame, 16 px patches, D = 1152, a 300 x 300 grid.
    fn default() -> Self {
        Self {
            pixels: 640 * 480,
            patches: 40 * 30,
            dim: 1152,
            grid_cells: 300 * 300,
            touched: 8192,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_box_basics() {
        let mut b = CellBox::EMPTY;
        assert!(b.is_empty() && b.area() == 0 && b.local_of_cell(0, 10).is_none());
        b.include(3, 4);
        b.include(5, 2);
        assert_eq!((b.width(), b.height(), b.area()), (3, 3, 9));
        assert_eq!(b.local_of_cell(2 * 10 + 3, 10), Some(0));
        assert_eq!(b.local_of_cell(4 * 10 + 5, 10), Some(8));
        assert_eq!(b.local_of_cell(4 * 10 + 6, 10), None);
        assert_eq!(CellBox::of_cells(&[INVALID_CELL, 23, 45], 10), b);
    }

    #[test]
    fn backend_serde_is_lowercase() {
        use crate::Backend;
        for (b, name) in [
            (Backend::Cpu, "\"cpu\""),
            (Backend::Gpu, "\"gpu\""),
            (Backend::Auto, "\"auto\""),
        ] {
            assert_eq!(serde_json::to_string(&b).unwrap(), name);
            assert_eq!(serde_json::from_str::<Backend>(name).unwrap(), b);
        }
    }
}
