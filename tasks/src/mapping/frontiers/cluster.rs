//! Grouping frontier cells: 4-connected components, then HALO's recursive split along the
//! first principal axis until every cell is close enough to its piece's centroid; and the
//! re-detection pass that re-floods the components around an update box.
//!
//! Everything here is a function of the *set* of cells only (never of the order a flood met
//! them in), so the incremental map and the from-scratch reference cut a component into
//! exactly the same pieces.

use std::collections::{BTreeMap, BTreeSet};

use super::{
    CellRect, FrontierCluster, FrontierDelta, FrontierMap, KnownCells, NO_CLUSTER,
    is_frontier_cell, split_radius_cells,
};

/// Sorted cells `(ix, iy)`.
type Cells = Vec<(u32, u32)>;

/// The in-grid 4-neighbours of `(ix, iy)`.
pub(super) fn neighbours4(
    (ix, iy): (u32, u32),
    width: u32,
    height: u32,
) -> impl Iterator<Item = (u32, u32)> {
    let left = ix.checked_sub(1).map(|x| (x, iy));
    let right = (ix.saturating_add(1) < width).then(|| (ix + 1, iy));
    let down = iy.checked_sub(1).map(|y| (ix, y));
    let up = (iy.saturating_add(1) < height).then(|| (ix, iy + 1));
    [left, right, down, up].into_iter().flatten()
}

/// The 4-connected component of frontier cells around `seed`, sorted.
///
/// `claim` is called once per frontier cell the flood reaches (never for `seed`, which the
/// caller has already claimed) and returns false for cells already taken, so the caller owns
/// the visited bookkeeping and can react to each cell (the incremental map retires the old
/// cluster a cell belonged to). The flood is not bounded by any box: it always runs to the
/// component's full extent.
pub(super) fn flood_frontier(
    grid: &impl KnownCells,
    seed: (u32, u32),
    mut claim: impl FnMut((u32, u32)) -> bool,
) -> Vec<(u32, u32)> {
    let (width, height) = (grid.width(), grid.height());
    let mut component = vec![seed];
    let mut next = 0;
    while let Some(&cell) = component.get(next) {
        next += 1;
        for n in neighbours4(cell, width, height) {
            if is_frontier_cell(grid, n.0, n.1) && claim(n) {
                component.push(n);
            }
        }
    }
    component.sort_unstable();
    component
}

/// Splits a sorted component into pieces, each with every cell centre within
/// `split_radius_cells` (in cell units) of the piece's centroid, or a piece that cannot be cut
/// further. Pieces stay sorted. Pieces of any size are kept: the minimum-size filter applies to
/// whole components only, as in HALO, so a split never loses frontier cells.
pub(super) fn split_component(
    cells: Vec<(u32, u32)>,
    split_radius_cells: f64,
) -> Vec<Vec<(u32, u32)>> {
    let mut pieces = Vec::new();
    let mut todo = vec![cells];
    while let Some(piece) = todo.pop() {
        match bisect(&piece, split_radius_cells) {
            Some((low, high)) => {
                todo.push(high);
                todo.push(low);
            }
            None => pieces.push(piece),
        }
    }
    pieces
}

/// Cuts `cells` in two across its first principal axis through the centroid, or None when
/// every cell is within `radius` of the centroid (or the cut would leave one side empty).
///
/// Sums are exact integers (i128), and offsets are kept scaled by the cell count
/// (`n * x - sum_x`), so the result does not depend on the order of `cells` and ties (an
/// isotropic ring, cells exactly on the cut) are decided the same way every time.
fn bisect(cells: &[(u32, u32)], radius: f64) -> Option<(Cells, Cells)> {
    if cells.len() < 2 {
        return None;
    }
    let n = cells.len() as i128;
    let (mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0i128, 0i128, 0i128, 0i128, 0i128);
    for &(x, y) in cells {
        let (x, y) = (i128::from(x), i128::from(y));
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    let scaled_offset = |(x, y): (u32, u32)| {
        let dx = (n * i128::from(x) - sx) as f64;
        let dy = (n * i128::from(y) - sy) as f64;
        (dx, dy)
    };
    let limit = radius * n as f64;
    let too_wide = cells.iter().any(|&c| {
        let (dx, dy) = scaled_offset(c);
        dx * dx + dy * dy > limit * limit
    });
    if !too_wide {
        return None;
    }
    // Covariance scaled by n^2 (the scale does not change the eigenvectors).
    let cxx = (n * sxx - sx * sx) as f64;
    let cxy = (n * sxy - sx * sy) as f64;
    let cyy = (n * syy - sy * sy) as f64;
    let (ax, ay) = principal_axis(cxx, cxy, cyy);
    let (low, high): (Vec<_>, Vec<_>) = cells.iter().partition(|&&c| {
        let (dx, dy) = scaled_offset(c);
        dx * ax + dy * ay < 0.0
    });
    (!low.is_empty() && !high.is_empty()).then_some((low, high))
}

/// Eigenvector of the larger eigenvalue of the symmetric matrix [[cxx, cxy], [cxy, cyy]]
/// (not normalised). An isotropic spread has no preferred axis; x is taken.
fn principal_axis(cxx: f64, cxy: f64, cyy: f64) -> (f64, f64) {
    let half_gap = (cxx - cyy) / 2.0;
    let largest = (cxx + cyy) / 2.0 + (half_gap * half_gap + cxy * cxy).sqrt();
    // Both are eigenvectors for `largest` when non-zero; the longer one is the better
    // conditioned.
    let a = (largest - cyy, cxy);
    let b = (cxy, largest - cxx);
    let norm2 = |(x, y): (f64, f64)| x * x + y * y;
    let best = if norm2(a) >= norm2(b) { a } else { b };
    if norm2(best) > 0.0 { best } else { (1.0, 0.0) }
}

/// The re-detection pass behind [`FrontierMap::update`] and [`FrontierMap::detect_all`].
impl FrontierMap {
    /// Re-detects every component with a cell in `search` (see the module docs for why that is
    /// all that can have changed).
    pub(super) fn redetect(&mut self, grid: &impl KnownCells, search: CellRect) -> FrontierDelta {
        let (width, _) = self.dims.unwrap_or_default();
        self.pass = self.pass.wrapping_add(1);
        if self.pass == 0 {
            self.flooded_in.fill(0);
            self.pass = 1;
        }
        let split_radius = split_radius_cells(&self.params, self.cell_m);
        let mut flood = Flood {
            width,
            pass: self.pass,
            owner: &mut self.owner,
            flooded_in: &mut self.flooded_in,
            clusters: &self.clusters,
            retired: Vec::new(),
        };
        let mut pieces = Vec::new();
        for iy in search.min_y..=search.max_y {
            for ix in search.min_x..=search.max_x {
                // A cluster with a cell in the box goes even if that cell left the frontier.
                flood.retire_owner_of((ix, iy));
                let Some(component) = flood.component_from(grid, (ix, iy)) else {
                    continue;
                };
                if component.len() >= self.params.min_cluster_cells {
                    pieces.extend(split_component(component, split_radius));
                }
            }
        }
        let retired = flood.retired;
        self.replace_clusters(&retired, pieces)
    }

    /// A cluster record for sorted `cells`: centroid of the cell centres, bounding box.
    pub(super) fn make_cluster(&self, id: u64, cells: Vec<(u32, u32)>) -> FrontierCluster {
        let mut bbox = CellRect::EMPTY;
        let (mut sx, mut sy) = (0.0f64, 0.0f64);
        for &(ix, iy) in &cells {
            bbox.include(ix, iy);
            sx += f64::from(ix);
            sy += f64::from(iy);
        }
        let n = cells.len().max(1) as f64;
        let cell = f64::from(self.cell_m);
        let centroid_m = [
            (f64::from(self.origin_m[0]) + (sx / n + 0.5) * cell) as f32,
            (f64::from(self.origin_m[1]) + (sy / n + 0.5) * cell) as f32,
        ];
        FrontierCluster {
            id,
            cells,
            centroid_m,
            bbox,
        }
    }

    /// Swaps the `retired` clusters for `pieces`, keeping the id of any piece identical to a
    /// retired cluster, and writes the new owners.
    fn replace_clusters(&mut self, retired: &[u64], pieces: Vec<Vec<(u32, u32)>>) -> FrontierDelta {
        let width = self.dims.map_or(0, |(w, _)| w as usize);
        // Clusters partition cells, so a cluster is found by its first cell.
        let retired_by_first_cell: BTreeMap<(u32, u32), u64> = retired
            .iter()
            .filter_map(|&id| Some((*self.cluster(id)?.cells.first()?, id)))
            .collect();
        let mut kept = BTreeSet::new();
        let mut fresh = Vec::new();
        for piece in pieces {
            let same = piece
                .first()
                .and_then(|first| retired_by_first_cell.get(first).copied());
            match same.filter(|&id| self.cluster(id).is_some_and(|c| c.cells == piece)) {
                Some(id) => {
                    kept.insert(id);
                    for &(ix, iy) in &piece {
                        self.owner[iy as usize * width + ix as usize] = id;
                    }
                }
                None => fresh.push(piece),
            }
        }
        let removed: BTreeSet<u64> = retired
            .iter()
            .copied()
            .filter(|id| !kept.contains(id))
            .collect();
        self.clusters.retain(|c| !removed.contains(&c.id));
        let mut added = Vec::with_capacity(fresh.len());
        for cells in fresh {
            let id = self.next_id;
            self.next_id += 1;
            for &(ix, iy) in &cells {
                self.owner[iy as usize * width + ix as usize] = id;
            }
            self.clusters.push(self.make_cluster(id, cells));
            added.push(id);
        }
        FrontierDelta {
            removed: removed.into_iter().collect(),
            added,
        }
    }
}

/// `update_box` clipped to the grid and inflated by `inflate` cells (clamped to the grid);
/// None when no grid cell is in it.
pub(super) fn search_box(
    update_box: CellRect,
    inflate: u32,
    width: u32,
    height: u32,
) -> Option<CellRect> {
    if update_box.is_empty() || update_box.min_x >= width || update_box.min_y >= height {
        return None;
    }
    Some(CellRect {
        min_x: update_box.min_x.saturating_sub(inflate),
        min_y: update_box.min_y.saturating_sub(inflate),
        max_x: update_box
            .max_x
            .min(width - 1)
            .saturating_add(inflate)
            .min(width - 1),
        max_y: update_box
            .max_y
            .min(height - 1)
            .saturating_add(inflate)
            .min(height - 1),
    })
}

/// Bookkeeping of one re-detection pass over the map's per-cell arrays.
struct Flood<'a> {
    width: u32,
    pass: u32,
    owner: &'a mut [u64],
    flooded_in: &'a mut [u32],
    /// The clusters as they were before the pass (retiring only clears owners).
    clusters: &'a [FrontierCluster],
    /// Ids retired in this pass, each once.
    retired: Vec<u64>,
}

impl Flood<'_> {
    fn index(&self, (ix, iy): (u32, u32)) -> usize {
        iy as usize * self.width as usize + ix as usize
    }

    /// Retires the cluster that owns `cell`, if any: clears its owners and records its id.
    fn retire_owner_of(&mut self, cell: (u32, u32)) {
        let at = self.index(cell);
        let id = std::mem::replace(&mut self.owner[at], NO_CLUSTER);
        if id == NO_CLUSTER {
            return;
        }
        if let Ok(i) = self.clusters.binary_search_by_key(&id, |c| c.id) {
            for &c in &self.clusters[i].cells {
                let at = self.index(c);
                self.owner[at] = NO_CLUSTER;
            }
        }
        self.retired.push(id);
    }

    /// Marks a frontier cell as flooded in this pass (retiring its old cluster); false when it
    /// already was.
    fn claim(&mut self, cell: (u32, u32)) -> bool {
        let at = self.index(cell);
        if self.flooded_in[at] == self.pass {
            return false;
        }
        self.flooded_in[at] = self.pass;
        self.retire_owner_of(cell);
        true
    }

    /// The whole component around `seed`, unless `seed` is not a frontier cell or was flooded.
    fn component_from(
        &mut self,
        grid: &impl KnownCells,
        seed: (u32, u32),
    ) -> Option<Vec<(u32, u32)>> {
        if self.flooded_in[self.index(seed)] == self.pass || !is_frontier_cell(grid, seed.0, seed.1)
        {
            return None;
        }
        self.claim(seed);
        Some(flood_frontier(grid, seed, |c| self.claim(c)))
    }
}
