//! Frontier detection and clustering on the 2-D known/unknown grid, kept up to date frame by
//! frame (HALO's frontier exploration).
//!
//! A frontier cell is a known cell with at least one unknown 4-neighbour. Cells outside the
//! grid do not count as unknown, so the map bounds never look like frontiers. Frontier cells
//! are grouped into 4-connected components; components smaller than `min_cluster_cells` are
//! dropped and the rest are split along their first principal axis until every cell is within
//! `split_radius_m` of its piece's centroid.
//!
//! [`FrontierMap::update`] only looks at the frame's update box U inflated by
//! `search_inflate_cells` (the search box S) and at the clusters it touches, yet gives exactly
//! what [`detect_frontier_clusters`] gives on the whole grid. It retires every cluster with a
//! cell in S, floods every new component with a cell in S to its full extent (retiring every
//! cluster the flood meets) and splits those components afresh. That is enough because:
//! - known-ness changes only inside U and a cell's frontier status reads only the cell and its
//!   4-neighbours, so frontier status changes only inside U+1;
//! - a new component with no cell in S has none in U+2, so none next to a changed cell: it is
//!   an old component unchanged (one that lost or gained cells would touch a changed cell), no
//!   cluster of it was retired, and its old clusters (a function of its cell set) still hold;
//! - so the cells of retired clusters that are still frontier all lie in re-flooded components.
//!
//! Hence the search box is never inflated by less than [`MIN_SEARCH_INFLATE_CELLS`] (2);
//! HALO uses 3. With 1, a component cut next to the box keeps stale pieces (see the test
//! `search_box_is_inflated_by_at_least_two_cells`).

mod cluster;
#[cfg(test)]
mod tests;

use cluster::{flood_frontier, neighbours4, search_box, split_component};

/// The smallest search-box inflation for which incremental updates match a from-scratch
/// detection (see the module docs); smaller `search_inflate_cells` are raised to it.
pub const MIN_SEARCH_INFLATE_CELLS: u32 = 2;

/// Cluster id that no cluster has: marks cells owned by none in [`FrontierMap`].
const NO_CLUSTER: u64 = 0;

/// Read access to the known/unknown grid, which is owned elsewhere.
pub trait KnownCells {
    /// Cells along x.
    fn width(&self) -> u32;
    /// Cells along y.
    fn height(&self) -> u32;
    /// Whether cell `(ix, iy)` has been observed. Only asked for cells inside the grid.
    fn is_known(&self, ix: u32, iy: u32) -> bool;
}

/// Inclusive box of grid cells, the kernels' update-box type.
pub use halo_kernels::CellBox as CellRect;

/// Tuning of frontier clustering (HALO's values by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrontierParams {
    /// Components with fewer frontier cells are dropped as noise.
    pub min_cluster_cells: usize,
    /// A cluster with a cell centre farther than this from its centroid is split.
    pub split_radius_m: f32,
    /// Cells added around each update box before re-detecting (at least
    /// [`MIN_SEARCH_INFLATE_CELLS`] is used).
    pub search_inflate_cells: u32,
    /// [`FrontierMap::clear_near`] drops clusters whose centroid is this close to the vehicle.
    pub clear_radius_m: f32,
}

impl Default for FrontierParams {
    fn default() -> Self {
        Self {
            min_cluster_cells: 3,
            split_radius_m: 5.0,
            search_inflate_cells: 3,
            clear_radius_m: 5.0,
        }
    }
}

/// One frontier cluster: a candidate exploration target.
#[derive(Clone, Debug, PartialEq)]
pub struct FrontierCluster {
    /// Unique over the map's life and increasing with creation; kept while the cluster's cells
    /// stay exactly the same.
    pub id: u64,
    /// Frontier cells `(ix, iy)`, sorted.
    pub cells: Vec<(u32, u32)>,
    /// Mean of the cell centres, in metres.
    pub centroid_m: [f32; 2],
    /// Bounding box of `cells`.
    pub bbox: CellRect,
}

/// What one update changed. A cluster re-detected with exactly its old cells keeps its id and
/// appears in neither list.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FrontierDelta {
    /// Ids of clusters that are gone, ascending.
    pub removed: Vec<u64>,
    /// Ids of clusters that are new, ascending.
    pub added: Vec<u64>,
}

impl FrontierDelta {
    /// True when no cluster came or went.
    pub fn is_empty(&self) -> bool {
        self.removed.is_empty() && self.added.is_empty()
    }
}

/// Whether `(ix, iy)` is a frontier cell: inside the grid, known, with an unknown in-grid
/// 4-neighbour.
pub fn is_frontier_cell(grid: &impl KnownCells, ix: u32, iy: u32) -> bool {
    let (width, height) = (grid.width(), grid.height());
    ix < width
        && iy < height
        && grid.is_known(ix, iy)
        && neighbours4((ix, iy), width, height).any(|(x, y)| !grid.is_known(x, y))
}

/// From-scratch frontier clusters of the whole grid, each sorted, in sorted order. The
/// reference [`FrontierMap`] is tested against, and what the planner uses at task switches.
/// (The map origin is not an input: it cannot change a partition made from relative distances.)
pub fn detect_frontier_clusters(
    grid: &impl KnownCells,
    params: &FrontierParams,
    cell_m: f32,
) -> Vec<Vec<(u32, u32)>> {
    let (width, height) = (grid.width(), grid.height());
    let mut seen = vec![false; width as usize * height as usize];
    let index = |(ix, iy): (u32, u32)| iy as usize * width as usize + ix as usize;
    let mut clusters = Vec::new();
    for iy in 0..height {
        for ix in 0..width {
            if seen[index((ix, iy))] || !is_frontier_cell(grid, ix, iy) {
                continue;
            }
            seen[index((ix, iy))] = true;
            let component = flood_frontier(grid, (ix, iy), |c| {
                !std::mem::replace(&mut seen[index(c)], true)
            });
            if component.len() >= params.min_cluster_cells {
                clusters.extend(split_component(
                    component,
                    split_radius_cells(params, cell_m),
                ));
            }
        }
    }
    clusters.sort_unstable();
    clusters
}

fn split_radius_cells(params: &FrontierParams, cell_m: f32) -> f64 {
    f64::from(params.split_radius_m) / f64::from(cell_m)
}

/// The frontier clusters of one grid, maintained incrementally from per-frame update boxes.
pub struct FrontierMap {
    params: FrontierParams,
    origin_m: [f32; 2],
    cell_m: f32,
    /// Grid size the per-cell arrays are laid out for; None before the first detection.
    dims: Option<(u32, u32)>,
    /// Id of the cluster each cell belongs to, or [`NO_CLUSTER`]; row-major.
    owner: Vec<u64>,
    /// Pass in which each cell was last flooded, so a pass never clears the whole array.
    flooded_in: Vec<u32>,
    pass: u32,
    /// Sorted by id: ids only grow, so pushing keeps the order.
    clusters: Vec<FrontierCluster>,
    next_id: u64,
}

impl std::fmt::Debug for FrontierMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrontierMap")
            .field("params", &self.params)
            .field("dims", &self.dims)
            .field("clusters", &self.clusters.len())
            .field("next_id", &self.next_id)
            .finish()
    }
}

impl FrontierMap {
    /// An empty map; `origin_m` is the lower-left corner of cell (0, 0), `cell_m` (> 0) the cell
    /// side.
    pub fn new(params: FrontierParams, origin_m: [f32; 2], cell_m: f32) -> Self {
        Self {
            params,
            origin_m,
            cell_m,
            dims: None,
            owner: Vec::new(),
            flooded_in: Vec::new(),
            pass: 0,
            clusters: Vec::new(),
            next_id: NO_CLUSTER + 1,
        }
    }

    /// The parameters the map was made with.
    pub fn params(&self) -> &FrontierParams {
        &self.params
    }

    /// All clusters, by ascending id.
    pub fn clusters(&self) -> &[FrontierCluster] {
        &self.clusters
    }

    /// The cluster with this id, if it still exists.
    pub fn cluster(&self, id: u64) -> Option<&FrontierCluster> {
        self.clusters
            .binary_search_by_key(&id, |c| c.id)
            .ok()
            .and_then(|i| self.clusters.get(i))
    }

    /// Id of the cluster that cell `(ix, iy)` belongs to.
    pub fn cluster_at(&self, ix: u32, iy: u32) -> Option<u64> {
        let (width, height) = self.dims?;
        if ix >= width || iy >= height {
            return None;
        }
        let id = self.owner[iy as usize * width as usize + ix as usize];
        (id != NO_CLUSTER).then_some(id)
    }

    /// Centre of cell `(ix, iy)` in metres.
    pub fn cell_centre_m(&self, ix: u32, iy: u32) -> [f32; 2] {
        [
            self.origin_m[0] + (ix as f32 + 0.5) * self.cell_m,
            self.origin_m[1] + (iy as f32 + 0.5) * self.cell_m,
        ]
    }

    /// Brings the clusters up to date after cells inside `update_box` (and nowhere else) changed
    /// known-ness. Work is proportional to the search box plus the clusters it touches. The first
    /// call, or a call with a grid of another size, detects over the whole grid instead.
    pub fn update(&mut self, grid: &impl KnownCells, update_box: CellRect) -> FrontierDelta {
        let (width, height) = (grid.width(), grid.height());
        if self.dims != Some((width, height)) {
            return self.detect_all(grid);
        }
        let inflate = self
            .params
            .search_inflate_cells
            .max(MIN_SEARCH_INFLATE_CELLS);
        match search_box(update_box, inflate, width, height) {
            Some(search) => self.redetect(grid, search),
            None => FrontierDelta::default(),
        }
    }

    /// Re-detects over the whole grid (and adopts its size). Clusters that come out with exactly
    /// the same cells keep their ids.
    pub fn detect_all(&mut self, grid: &impl KnownCells) -> FrontierDelta {
        let (width, height) = (grid.width(), grid.height());
        let mut dropped = Vec::new();
        if self.dims != Some((width, height)) {
            dropped = self.clusters.drain(..).map(|c| c.id).collect();
            let cells = width as usize * height as usize;
            self.owner = vec![NO_CLUSTER; cells];
            self.flooded_in = vec![0; cells];
            self.pass = 0;
            self.dims = Some((width, height));
        }
        if width == 0 || height == 0 {
            return FrontierDelta {
                removed: dropped,
                added: Vec::new(),
            };
        }
        let whole = CellRect {
            min_x: 0,
            min_y: 0,
            max_x: width - 1,
            max_y: height - 1,
        };
        let mut delta = self.redetect(grid, whole);
        delta.removed.extend(dropped);
        delta.removed.sort_unstable();
        delta
    }

    /// Drops the clusters whose centroid is within `clear_radius_m` of `xy_m` (HALO clears the
    /// frontiers the vehicle has reached) and returns how many. Their cells stay frontier cells:
    /// an update that touches their component later re-detects it whole, pieces included.
    pub fn clear_near(&mut self, xy_m: [f32; 2]) -> usize {
        let radius = self.params.clear_radius_m;
        let near = |c: &FrontierCluster| {
            let (dx, dy) = (c.centroid_m[0] - xy_m[0], c.centroid_m[1] - xy_m[1]);
            dx * dx + dy * dy <= radius * radius
        };
        let width = self.dims.map_or(0, |(w, _)| w as usize);
        let mut cleared = 0;
        for c in self.clusters.iter().filter(|c| near(c)) {
            for &(ix, iy) in &c.cells {
                self.owner[iy as usize * width + ix as usize] = NO_CLUSTER;
            }
            cleared += 1;
        }
        self.clusters.retain(|c| !near(c));
        cleared
    }
}

/// A [`KnownCells`] grid as the real system stores it: one bit per cell, row-major, cell `i` at
/// bit `i % 32` of word `i / 32`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BitGrid {
    width: u32,
    height: u32,
    words: Vec<u32>,
}

impl BitGrid {
    /// A `width` x `height` grid with every cell unknown.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            words: vec![0; Self::word_count(width, height)],
        }
    }

    /// Wraps an existing bitmask; None when `words` is not exactly as long as the grid needs.
    pub fn from_words(width: u32, height: u32, words: Vec<u32>) -> Option<Self> {
        (words.len() == Self::word_count(width, height)).then_some(Self {
            width,
            height,
            words,
        })
    }

    /// The bitmask.
    pub fn words(&self) -> &[u32] {
        &self.words
    }

    /// Marks `(ix, iy)` known; returns whether it was unknown. Cells outside the grid are
    /// ignored (false).
    pub fn set_known(&mut self, ix: u32, iy: u32) -> bool {
        let Some((word, bit)) = self.bit_of(ix, iy) else {
            return false;
        };
        let was_unknown = self.words[word] & bit == 0;
        self.words[word] |= bit;
        was_unknown
    }

    /// Word index and bit mask of an in-grid cell.
    fn bit_of(&self, ix: u32, iy: u32) -> Option<(usize, u32)> {
        let cell = (ix < self.width && iy < self.height)
            .then(|| iy as usize * self.width as usize + ix as usize)?;
        Some((cell / 32, 1 << (cell % 32)))
    }

    fn word_count(width: u32, height: u32) -> usize {
        (width as usize * height as usize).div_ceil(32)
    }
}

impl KnownCells for BitGrid {
    fn width(&self) -> u32 {
        self.width
    }

    fn height(&self) -> u32 {
        self.height
    }

    fn is_known(&self, ix: u32, iy: u32) -> bool {
        self.bit_of(ix, iy)
            .is_some_and(|(word, bit)| self.words[word] & bit != 0)
    }
}
