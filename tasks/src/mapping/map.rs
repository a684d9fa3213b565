//! The metric-semantic map: a known/unknown bit grid and tiled per-cell features, updated
//! frame by frame through the kernels crate.

use halo_kernels::{
    Backprojection, CellBox, DepthFrame, FeatureMap, FusedCells, GridGeometry, Intrinsics, Kernels,
};

use super::features::FeatureTiles;
use super::view::{FrameView, frame_view};
use crate::Error;
use crate::config::FeatureStorage;

/// What one frame changed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapUpdate {
    /// Cells the frame's depth landed in (empty when it saw nothing usable).
    pub update_box: CellBox,
    /// Touched cells, ascending.
    pub touched_cells: usize,
    /// Cells known for the first time.
    pub newly_known: usize,
}

/// Known grid + feature grid over fixed bounds.
#[derive(Debug)]
pub struct SemanticMap {
    geometry: GridGeometry,
    known: Vec<u32>,
    known_cells: usize,
    features: FeatureTiles,
    alpha: f32,
    update_boxes: Vec<CellBox>,
    backprojection: Backprojection,
    fused: FusedCells,
    slots: Vec<u32>,
    kept_means: Vec<f32>,
}

impl SemanticMap {
    /// `max_feature_bytes` caps the feature tiles (0 = no cap).
    pub fn new(
        geometry: GridGeometry,
        tile_cells: u32,
        dim: usize,
        storage: FeatureStorage,
        alpha: f32,
        max_feature_bytes: usize,
    ) -> Self {
        let mut features = FeatureTiles::new(&geometry, tile_cells, dim, storage);
        if max_feature_bytes > 0 {
            features = features.with_max_bytes(max_feature_bytes);
        }
        Self {
            known: vec![0; geometry.mask_words()],
            known_cells: 0,
            features,
            geometry,
            alpha,
            update_boxes: Vec::new(),
            backprojection: Backprojection::default(),
            fused: FusedCells::default(),
            slots: Vec::new(),
            kept_means: Vec::new(),
        }
    }

    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    pub fn features(&self) -> &FeatureTiles {
        &self.features
    }

    pub fn known_mask(&self) -> &[u32] {
        &self.known
    }

    pub fn is_known(&self, ix: u32, iy: u32) -> bool {
        let cell = (iy * self.geometry.width + ix) as usize;
        self.known[cell / 32] >> (cell % 32) & 1 == 1
    }

    pub fn known_cells(&self) -> usize {
        self.known_cells
    }

    /// Explored area, m^2.
    pub fn known_area_m2(&self) -> f64 {
        self.known_cells as f64 * f64::from(self.geometry.cell_size).powi(2)
    }

    /// Every frame's update box, oldest first.
    pub fn update_boxes(&self) -> &[CellBox] {
        &self.update_boxes
    }

    /// Feature bytes per explored square metre (tiles are whole, so this includes the part of
    /// each touched tile not yet seen).
    pub fn feature_bytes_per_m2(&self) -> f64 {
        if self.known_cells == 0 {
            return 0.0;
        }
        self.features.bytes() as f64 / self.known_area_m2()
    }

    /// Marks a cell known directly: hand-built maps for the planners' unit tests.
    #[cfg(test)]
    pub(crate) fn mark_known(&mut self, ix: u32, iy: u32) {
        let cell = (iy * self.geometry.width + ix) as usize;
        if self.known[cell / 32] >> (cell % 32) & 1 == 0 {
            self.known[cell / 32] |= 1 << (cell % 32);
            self.known_cells += 1;
        }
    }

    /// The cell containing world point (x, y), if inside the map.
    pub fn cell_of(&self, x: f32, y: f32) -> Option<(u32, u32)> {
        let g = &self.geometry;
        let fx = (x - g.origin_x) / g.cell_size;
        let fy = (y - g.origin_y) / g.cell_size;
        (fx >= 0.0 && fy >= 0.0 && (fx as u32) < g.width && (fy as u32) < g.height)
            .then_some((fx as u32, fy as u32))
    }

    /// World centre of a cell.
    pub fn cell_centre(&self, ix: u32, iy: u32) -> [f32; 2] {
        let g = &self.geometry;
        [
            g.origin_x + (ix as f32 + 0.5) * g.cell_size,
            g.origin_y + (iy as f32 + 0.5) * g.cell_size,
        ]
    }

    /// Back-projects one frame, marks its cells known and folds its patch features into the
    /// cells' moving averages.
    pub fn fuse(
        &mut self,
        kernels: &mut Kernels,
        frame: &DepthFrame<'_>,
        features: &FeatureMap<'_>,
    ) -> Result<MapUpdate, Error> {
        kernels.backproject(frame, &self.geometry, &mut self.backprojection)?;
        let update_box = self.backprojection.bbox;
        if update_box.is_empty() {
            return Ok(MapUpdate::default());
        }
        let before = self.count_known_in(&update_box);
        kernels.grid_fuse(
            &self.backprojection,
            features,
            &self.geometry,
            &mut self.known,
            &mut self.fused,
        )?;
        self.slots.clear();
        self.kept_means.clear();
        let dim = self.features.dim();
        // Only when some cell may be refused by the memory cap are the kept means copied out.
        let capped = self.features.is_capped()
            && self
                .fused
                .cells
                .iter()
                .any(|&c| self.features.slot(c).is_none());
        for (t, &cell) in self.fused.cells.iter().enumerate() {
            if let Some(slot) = self.features.slot_or_allocate(cell) {
                self.slots.push(slot);
                if capped {
                    self.kept_means
                        .extend_from_slice(&self.fused.means[t * dim..(t + 1) * dim]);
                }
            }
        }
        let means = if capped {
            &self.kept_means
        } else {
            &self.fused.means
        };
        let (store, observed) = self.features.store_mut();
        kernels.ema_update(means, dim as u32, &self.slots, store, observed, self.alpha)?;
        let newly_known = self.count_known_in(&update_box) - before;
        self.known_cells += newly_known;
        self.update_boxes.push(update_box);
        Ok(MapUpdate {
            update_box,
            touched_cells: self.fused.cells.len(),
            newly_known,
        })
    }

    /// What the frame last fused saw (call it right after [`Self::fuse`], with that frame's
    /// intrinsics and features).
    pub fn last_frame_view(&self, intrinsics: &Intrinsics, features: &FeatureMap<'_>) -> FrameView {
        frame_view(
            &self.backprojection,
            intrinsics,
            features,
            self.geometry.width,
        )
    }

    fn count_known_in(&self, b: &CellBox) -> usize {
        let mut n = 0;
        for iy in b.min_y..=b.max_y {
            for ix in b.min_x..=b.max_x {
                n += usize::from(self.is_known(ix, iy));
            }
        }
        n
    }
}

impl super::frontiers::KnownCells for SemanticMap {
    fn width(&self) -> u32 {
        self.geometry.width
    }

    fn height(&self) -> u32 {
        self.geometry.height
    }

    fn is_known(&self, ix: u32, iy: u32) -> bool {
        SemanticMap::is_known(self, ix, iy)
    }
}
