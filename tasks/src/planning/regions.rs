//! HALO's global view of the map: square regions (25 m by default), each either worth
//! exploring (it holds frontiers) or worth exploiting (no frontiers, but something relevant).

use crate::mapping::{FrontierCluster, RelevancyGrid, SemanticMap};

/// What the vehicle would do in a region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RegionKind {
    Explore,
    Exploit,
}

/// One candidate region.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Region {
    /// Region column and row in the region lattice.
    pub index: (u32, u32),
    pub kind: RegionKind,
    pub centre_m: [f32; 2],
    /// Mean over the region's cells of relevancy, zeroed below the utility floor.
    pub utility: f32,
    pub max_relevancy: f32,
    /// Indices into the frontier list of the clusters whose centroid lies in the region.
    pub frontiers: Vec<usize>,
}

/// Thresholds of the region split (REFERENCE.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionParams {
    pub region_size_m: f32,
    pub utility_floor: f32,
    pub exploit_threshold: f32,
}

/// The region lattice over the map; cells of the last, partial row or column belong to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionLattice {
    cells_per_region: u32,
    cols: u32,
    rows: u32,
}

impl RegionLattice {
    pub fn new(map: &SemanticMap, region_size_m: f32) -> Self {
        let g = map.geometry();
        let cells_per_region = ((region_size_m / g.cell_size).round() as u32).max(1);
        Self {
            cells_per_region,
            cols: g.width.div_ceil(cells_per_region),
            rows: g.height.div_ceil(cells_per_region),
        }
    }

    pub fn region_of_cell(&self, ix: u32, iy: u32) -> (u32, u32) {
        (ix / self.cells_per_region, iy / self.cells_per_region)
    }

    /// Every region that is an exploration or an exploitation candidate, in lattice order.
    pub fn candidates(
        &self,
        map: &SemanticMap,
        relevancy: &RelevancyGrid,
        frontiers: &[FrontierCluster],
        params: &RegionParams,
    ) -> Vec<Region> {
        let n = (self.cols * self.rows) as usize;
        let mut frontiers_of = vec![Vec::new(); n];
        for (k, cluster) in frontiers.iter().enumerate() {
            if let Some((ix, iy)) = map.cell_of(cluster.centroid_m[0], cluster.centroid_m[1]) {
                let (rx, ry) = self.region_of_cell(ix, iy);
                frontiers_of[(ry * self.cols + rx) as usize].push(k);
            }
        }
        let g = map.geometry();
        let mut out = Vec::new();
        for ry in 0..self.rows {
            for rx in 0..self.cols {
                let x0 = rx * self.cells_per_region;
                let y0 = ry * self.cells_per_region;
                let x1 = (x0 + self.cells_per_region).min(g.width);
                let y1 = (y0 + self.cells_per_region).min(g.height);
                let (mut sum, mut max) = (0.0f32, 0.0f32);
                for iy in y0..y1 {
                    for ix in x0..x1 {
                        let r = relevancy.at(ix, iy);
                        max = max.max(r);
                        if r >= params.utility_floor {
                            sum += r;
                        }
                    }
                }
                let utility = sum / ((x1 - x0) * (y1 - y0)) as f32;
                let frontiers = std::mem::take(&mut frontiers_of[(ry * self.cols + rx) as usize]);
                let kind = if !frontiers.is_empty() {
                    RegionKind::Explore
                } else if max >= params.exploit_threshold {
                    RegionKind::Exploit
                } else {
                    continue;
                };
                let centre_m = [
                    g.origin_x + (x0 + x1) as f32 * 0.5 * g.cell_size,
                    g.origin_y + (y0 + y1) as f32 * 0.5 * g.cell_size,
                ];
                out.push(Region {
                    index: (rx, ry),
                    kind,
                    centre_m,
                    utility,
                    max_relevancy: max,
                    frontiers,
                });
            }
        }
        out
    }
}

/// HALO's choice: argmax utility / distance to the region centre. A region with zero utility
/// still counts a little (`tie_utility`), so when nothing relevant is known yet the choice
/// is the nearest region rather than whichever comes first in the lattice.
pub fn choose_region(regions: &[Region], vehicle_m: [f32; 2], tie_utility: f32) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (k, region) in regions.iter().enumerate() {
        let d = distance(region.centre_m, vehicle_m).max(1.0);
        let score = (region.utility + tie_utility) / d;
        if best.is_none_or(|(_, s)| score > s) {
            best = Some((k, score));
        }
    }
    best.map(|(k, _)| k)
}

pub fn distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}
