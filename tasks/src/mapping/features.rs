//! Feature rows stored in square tiles of cells, allocated the first time a frame touches a
//! tile, so memory follows the explored area rather than the map bounds.

use half::f16;
use halo_kernels::{FeatureStore, FeatureView, GridGeometry};

use crate::config::FeatureStorage;

const NO_TILE: u32 = u32::MAX;

/// Rows of `dim` scalars in the precision the config asks for.
#[derive(Debug)]
enum Rows {
    F16(Vec<f16>),
    F32(Vec<f32>),
}

/// Tile table plus the rows themselves; slot = tile's first slot + cell's place in the tile.
#[derive(Debug)]
pub struct FeatureTiles {
    tile_cells: u32,
    tiles_x: u32,
    grid_width: u32,
    dim: usize,
    first_slot_of_tile: Vec<u32>,
    allocated_tiles: usize,
    rows: Rows,
    observed: Vec<bool>,
    /// Tiles beyond this are not allocated (the onboard memory cap); `usize::MAX` = none.
    max_tiles: usize,
    refused_cells: u64,
}

impl FeatureTiles {
    pub fn new(grid: &GridGeometry, tile_cells: u32, dim: usize, storage: FeatureStorage) -> Self {
        let tile_cells = tile_cells.max(1);
        let tiles_x = grid.width.div_ceil(tile_cells);
        let tiles_y = grid.height.div_ceil(tile_cells);
        Self {
            tile_cells,
            tiles_x,
            grid_width: grid.width,
            dim,
            first_slot_of_tile: vec![NO_TILE; (tiles_x * tiles_y) as usize],
            allocated_tiles: 0,
            rows: match storage {
                FeatureStorage::F16 => Rows::F16(Vec::new()),
                FeatureStorage::F32 => Rows::F32(Vec::new()),
            },
            observed: Vec::new(),
            max_tiles: usize::MAX,
            refused_cells: 0,
        }
    }

    /// Caps feature storage at `max_bytes`: tiles that would pass it are refused (their cells
    /// stay known, without features) and counted.
    pub fn with_max_bytes(mut self, max_bytes: usize) -> Self {
        let scalar = match self.rows {
            Rows::F16(_) => 2,
            Rows::F32(_) => 4,
        };
        let per_tile = (self.tile_cells * self.tile_cells) as usize * (self.dim * scalar + 1);
        self.max_tiles = max_bytes / per_tile.max(1);
        self
    }

    pub fn is_capped(&self) -> bool {
        self.max_tiles != usize::MAX
    }

    /// Cells whose feature was dropped because the cap was reached.
    pub fn refused_cells(&self) -> u64 {
        self.refused_cells
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    fn tile_and_offset(&self, cell: u32) -> (usize, u32) {
        let (ix, iy) = (cell % self.grid_width, cell / self.grid_width);
        let t = self.tile_cells;
        let tile = (iy / t) * self.tiles_x + ix / t;
        (tile as usize, (iy % t) * t + ix % t)
    }

    /// The storage row of `cell`, if its tile exists.
    pub fn slot(&self, cell: u32) -> Option<u32> {
        let (tile, offset) = self.tile_and_offset(cell);
        let first = *self.first_slot_of_tile.get(tile)?;
        (first != NO_TILE).then(|| first + offset)
    }

    /// The storage row of `cell`, allocating its tile (zeroed, unobserved) if needed; `None`
    /// when that would pass the memory cap.
    pub fn slot_or_allocate(&mut self, cell: u32) -> Option<u32> {
        let (tile, offset) = self.tile_and_offset(cell);
        if self.first_slot_of_tile[tile] == NO_TILE {
            if self.allocated_tiles >= self.max_tiles {
                self.refused_cells += 1;
                return None;
            }
            let per_tile = (self.tile_cells * self.tile_cells) as usize;
            let first = self.observed.len();
            self.observed.resize(first + per_tile, false);
            let scalars = self.observed.len() * self.dim;
            match &mut self.rows {
                Rows::F16(r) => r.resize(scalars, f16::ZERO),
                Rows::F32(r) => r.resize(scalars, 0.0),
            }
            self.first_slot_of_tile[tile] = first as u32;
            self.allocated_tiles += 1;
        }
        Some(self.first_slot_of_tile[tile] + offset)
    }

    /// Whether the cell has ever received a feature.
    pub fn is_observed(&self, cell: u32) -> bool {
        self.slot(cell).is_some_and(|s| self.observed[s as usize])
    }

    pub fn store_mut(&mut self) -> (FeatureStore<'_>, &mut [bool]) {
        let store = match &mut self.rows {
            Rows::F16(r) => FeatureStore::F16(r),
            Rows::F32(r) => FeatureStore::F32(r),
        };
        (store, &mut self.observed)
    }

    pub fn view(&self) -> (FeatureView<'_>, &[bool]) {
        let view = match &self.rows {
            Rows::F16(r) => FeatureView::F16(r),
            Rows::F32(r) => FeatureView::F32(r),
        };
        (view, &self.observed)
    }

    /// The stored feature of a cell as f32, if observed.
    pub fn feature(&self, cell: u32) -> Option<Vec<f32>> {
        let slot = self.slot(cell).filter(|s| self.observed[*s as usize])? as usize;
        let range = slot * self.dim..(slot + 1) * self.dim;
        Some(match &self.rows {
            Rows::F16(r) => r[range].iter().map(|v| v.to_f32()).collect(),
            Rows::F32(r) => r[range].to_vec(),
        })
    }

    pub fn allocated_tiles(&self) -> usize {
        self.allocated_tiles
    }

    /// Bytes held by feature rows and observed flags.
    pub fn bytes(&self) -> usize {
        let scalar = match self.rows {
            Rows::F16(_) => 2,
            Rows::F32(_) => 4,
        };
        self.observed.len() * (self.dim * scalar + 1) + self.first_slot_of_tile.len() * 4
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_memory_cap_refuses_tiles_past_it() {
        // Two 16 x 16 tiles of D = 4 f16 rows: 2 * 256 * (8 + 1) bytes.
        let mut tiles =
            FeatureTiles::new(&grid(), 16, 4, FeatureStorage::F16).with_max_bytes(2 * 256 * 9);
        assert!(tiles.slot_or_allocate(0).is_some());
        assert!(tiles.slot_or_allocate(16).is_some());
        assert_eq!(tiles.slot_or_allocate(32), None);
        assert_eq!(
            tiles.slot_or_allocate(1),
            Some(1),
            "allocated tiles still take cells"
        );
        assert_eq!((tiles.allocated_tiles(), tiles.refused_cells()), (2, 1));
    }

    fn grid() -> GridGeometry {
        GridGeometry {
            origin_x: 0.0,
            origin_y: 0.0,
            cell_size: 1.0,
            width: 200,
            height: 130,
        }
    }

    #[test]
    fn tiles_are_allocated_on_first_touch_only() {
        let mut tiles = FeatureTiles::new(&grid(), 64, 8, FeatureStorage::F16);
        assert_eq!(tiles.allocated_tiles(), 0);
        assert_eq!(tiles.slot(5), None);
        let a = tiles.slot_or_allocate(5).unwrap();
        let b = tiles.slot_or_allocate(6).unwrap();
        assert_eq!((a, b), (5, 6));
        assert_eq!(tiles.allocated_tiles(), 1);
        // A cell in the last, partial tile (x 192..200, y 128..130).
        let far = 129 * 200 + 199;
        let s = tiles.slot_or_allocate(far).unwrap();
        assert_eq!(tiles.allocated_tiles(), 2);
        // Second tile allocated: its first slot is 64 * 64; the cell is at row 1, column 7 in it.
        assert_eq!(s, 64 * 64 + 64 + 7);
        assert_eq!(tiles.slot(far), Some(s));
        assert!(!tiles.is_observed(far));
    }

    #[test]
    fn distinct_cells_get_distinct_slots() {
        let mut tiles = FeatureTiles::new(&grid(), 16, 1, FeatureStorage::F32);
        let mut seen = std::collections::BTreeSet::new();
        for cell in (0..200 * 130).step_by(7) {
            assert!(
                seen.insert(tiles.slot_or_allocate(cell)),
                "slot reused at cell {cell}"
            );
        }
    }
}
