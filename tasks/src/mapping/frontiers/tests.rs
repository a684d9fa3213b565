#![allow(clippy::unwrap_used)]

use proptest::prelude::*;

use super::*;

fn grid_with_rect(width: u32, height: u32, rect: CellRect) -> BitGrid {
    let mut grid = BitGrid::new(width, height);
    set_rect(&mut grid, rect);
    grid
}

fn set_rect(grid: &mut BitGrid, rect: CellRect) {
    for iy in rect.min_y..=rect.max_y {
        for ix in rect.min_x..=rect.max_x {
            grid.set_known(ix, iy);
        }
    }
}

fn rect(min_x: u32, min_y: u32, max_x: u32, max_y: u32) -> CellRect {
    CellRect {
        min_x,
        min_y,
        max_x,
        max_y,
    }
}

fn partition(map: &FrontierMap) -> Vec<Vec<(u32, u32)>> {
    let mut cells: Vec<_> = map.clusters().iter().map(|c| c.cells.clone()).collect();
    cells.sort_unstable();
    cells
}

fn frontier_union(clusters: &[Vec<(u32, u32)>]) -> Vec<(u32, u32)> {
    let mut cells: Vec<_> = clusters.iter().flatten().copied().collect();
    cells.sort_unstable();
    cells
}

fn detected(grid: &BitGrid) -> FrontierMap {
    let mut map = FrontierMap::new(FrontierParams::default(), [0.0, 0.0], 1.0);
    map.detect_all(grid);
    map
}

fn max_distance_to_centroid(cluster: &FrontierCluster, map: &FrontierMap) -> f32 {
    let c = cluster.centroid_m;
    let distance = |&(ix, iy): &(u32, u32)| {
        let p = map.cell_centre_m(ix, iy);
        ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt()
    };
    cluster.cells.iter().map(distance).fold(0.0, f32::max)
}

#[test]
fn known_square_gives_its_border_ring() {
    let grid = grid_with_rect(20, 20, rect(5, 5, 14, 14));
    let mut ring = Vec::new();
    for ix in 5..=14 {
        for iy in 5..=14 {
            if ix == 5 || ix == 14 || iy == 5 || iy == 14 {
                ring.push((ix, iy));
            }
        }
    }
    let map = detected(&grid);
    assert_eq!(frontier_union(&partition(&map)), ring);
    assert_eq!(
        partition(&map),
        detect_frontier_clusters(&grid, &FrontierParams::default(), 1.0)
    );
    // The ring's corners are 6.4 m from its centre, so it is split.
    assert!(map.clusters().len() > 1);
    assert!(
        map.clusters()
            .iter()
            .all(|c| max_distance_to_centroid(c, &map) <= 5.0)
    );
}

#[test]
fn components_below_min_size_are_dropped() {
    let two = grid_with_rect(10, 10, rect(4, 4, 5, 4));
    assert!(detected(&two).clusters().is_empty());
    let three = grid_with_rect(10, 10, rect(4, 4, 6, 4));
    let map = detected(&three);
    assert_eq!(partition(&map), vec![vec![(4, 4), (5, 4), (6, 4)]]);
    let cluster = &map.clusters()[0];
    assert_eq!(cluster.centroid_m, [5.5, 4.5]);
    assert_eq!(cluster.bbox, rect(4, 4, 6, 4));
}

#[test]
fn long_straight_frontier_is_split_within_radius() {
    // Rows 0..=4 known across the whole 30-wide grid: only row 4 borders unknown cells; the
    // side columns and row 0 touch only the map bounds.
    let grid = grid_with_rect(30, 10, rect(0, 0, 29, 4));
    let map = detected(&grid);
    let row: Vec<_> = (0..30).map(|ix| (ix, 4)).collect();
    assert_eq!(frontier_union(&partition(&map)), row);
    assert!(map.clusters().len() >= 3);
    for cluster in map.clusters() {
        assert!(
            max_distance_to_centroid(cluster, &map) <= 5.0,
            "{cluster:?}"
        );
    }
}

#[test]
fn grid_edge_is_not_frontier() {
    let all_known = grid_with_rect(12, 9, rect(0, 0, 11, 8));
    assert!(detected(&all_known).clusters().is_empty());
    for (ix, iy) in [(0, 0), (11, 0), (0, 8), (5, 8)] {
        assert!(!is_frontier_cell(&all_known, ix, iy));
    }
    // A known corner block borders unknown cells only on its inner sides.
    let corner = grid_with_rect(12, 9, rect(0, 0, 3, 3));
    let expected = vec![(0, 3), (1, 3), (2, 3), (3, 0), (3, 1), (3, 2), (3, 3)];
    assert_eq!(frontier_union(&partition(&detected(&corner))), expected);
}

#[test]
fn clear_near_removes_clusters_near_the_vehicle() {
    let mut grid = grid_with_rect(60, 20, rect(2, 5, 4, 5));
    set_rect(&mut grid, rect(50, 5, 52, 5));
    let mut map = FrontierMap::new(FrontierParams::default(), [-10.0, 0.0], 1.0);
    map.detect_all(&grid);
    assert_eq!(map.clusters().len(), 2);
    // The first cluster is centred at (-6.5, 5.5); the vehicle is 4 m from it.
    assert_eq!(map.clear_near([-6.5, 9.5]), 1);
    assert_eq!(partition(&map), vec![vec![(50, 5), (51, 5), (52, 5)]]);
    assert_eq!(map.cluster_at(3, 5), None);
    assert_eq!(map.clear_near([-6.5, 9.5]), 0);
}

#[test]
fn unchanged_clusters_keep_their_ids() {
    let mut grid = grid_with_rect(80, 20, rect(2, 5, 6, 9));
    let mut map = FrontierMap::new(FrontierParams::default(), [0.0, 0.0], 1.0);
    map.detect_all(&grid);
    let before: Vec<u64> = map.clusters().iter().map(|c| c.id).collect();
    // Far away: the first square's clusters are not touched.
    set_rect(&mut grid, rect(60, 5, 64, 9));
    let delta = map.update(&grid, rect(60, 5, 64, 9));
    assert!(delta.removed.is_empty());
    assert!(!delta.added.is_empty());
    assert!(
        delta
            .added
            .iter()
            .all(|id| before.iter().all(|old| id > old))
    );
    for id in &before {
        assert!(map.cluster(*id).is_some());
    }
    // Touched but unchanged: re-detected identically, so no churn.
    assert!(map.update(&grid, rect(60, 5, 64, 9)).is_empty());
    assert!(map.update(&grid, CellRect::EMPTY).is_empty());
}

/// A grid drawn top row (highest iy) first; `#` is known.
fn grid_from_art(rows: &[&str]) -> BitGrid {
    let mut grid = BitGrid::new(rows[0].len() as u32, rows.len() as u32);
    for (row, line) in rows.iter().rev().enumerate() {
        for (ix, _) in line.char_indices().filter(|&(_, c)| c == '#') {
            grid.set_known(ix as u32, row as u32);
        }
    }
    grid
}

/// One cell of inflation is not enough once components are split: here (11, 4) leaves the
/// frontier (its only unknown neighbour, (11, 5), is observed), which cuts (11, 2) and (11, 3)
/// off their component. They were a split piece of their own, 2 cells from the update box, so a
/// search box inflated by 1 neither retires nor re-floods them and the 2-cell stub survives the
/// size filter. The map inflates by at least 2 whatever the parameters say.
#[test]
fn search_box_is_inflated_by_at_least_two_cells() {
    let before = [
        "........#....",
        "......###....",
        "......####...",
        "......##.#...",
        ".........####",
        "...........##",
        "...........##",
        "............#",
        ".............",
    ];
    let after = [
        ".....######..",
        "......###.###",
        "......####.##",
        "......##.#.#.",
        ".........####",
        "...........##",
        "...........##",
        "............#",
        ".............",
    ];
    let params = FrontierParams {
        min_cluster_cells: 3,
        split_radius_m: 1.0,
        search_inflate_cells: 1,
        clear_radius_m: 5.0,
    };
    let mut map = FrontierMap::new(params, [0.0, 0.0], 1.0);
    map.detect_all(&grid_from_art(&before));
    assert!(map.cluster_at(11, 3).is_some());
    let grid = grid_from_art(&after);
    map.update(&grid, rect(5, 5, 12, 8));
    assert_eq!(map.cluster_at(11, 3), None);
    assert_eq!(
        partition(&map),
        detect_frontier_clusters(&grid, &params, 1.0)
    );
}

#[test]
fn grid_of_another_size_is_detected_whole() {
    let mut map = FrontierMap::new(FrontierParams::default(), [0.0, 0.0], 1.0);
    let small = grid_with_rect(10, 10, rect(2, 2, 6, 6));
    let first = map.update(&small, rect(2, 2, 6, 6));
    assert_eq!(first.added.len(), map.clusters().len());
    let big = grid_with_rect(30, 30, rect(20, 20, 26, 26));
    let delta = map.update(&big, CellRect::EMPTY);
    assert_eq!(delta.removed, first.added);
    assert_eq!(
        partition(&map),
        detect_frontier_clusters(&big, map.params(), 1.0)
    );
}

#[test]
fn bit_grid_uses_the_system_layout() {
    let mut grid = BitGrid::new(10, 7);
    assert_eq!(grid.words().len(), 3);
    assert!(grid.set_known(3, 3));
    assert!(!grid.set_known(3, 3));
    assert!(!grid.set_known(10, 0));
    assert_eq!(grid.words()[1], 1 << 1); // cell 33
    let copy = BitGrid::from_words(10, 7, grid.words().to_vec()).unwrap();
    assert!(copy.is_known(3, 3) && !copy.is_known(4, 3));
    assert!(BitGrid::from_words(10, 7, vec![0; 2]).is_none());
}

/// One frame's observation: the cells it sets known.
#[derive(Clone, Debug)]
enum Observation {
    /// Corner and size.
    Rect(u32, u32, u32, u32),
    /// A random walk from a start cell, like a ragged footprint.
    Blob(u32, u32, Vec<u8>),
    /// Isolated cells in an 8x8 window, which fragment the frontier.
    Speckle(u32, u32, Vec<(u32, u32)>),
}

impl Observation {
    fn cells(&self, width: u32, height: u32) -> Vec<(u32, u32)> {
        let cells: Vec<_> = match self {
            Self::Rect(x, y, w, h) => (0..*h)
                .flat_map(|dy| (0..*w).map(move |dx| (x + dx, y + dy)))
                .collect(),
            Self::Blob(x, y, steps) => {
                let (mut ix, mut iy) = (x % width, y % height);
                let mut cells = vec![(ix, iy)];
                for step in steps {
                    match step % 4 {
                        0 => ix = (ix + 1).min(width - 1),
                        1 => ix = ix.saturating_sub(1),
                        2 => iy = (iy + 1).min(height - 1),
                        _ => iy = iy.saturating_sub(1),
                    }
                    cells.push((ix, iy));
                }
                cells
            }
            Self::Speckle(x, y, offsets) => {
                offsets.iter().map(|(dx, dy)| (x + dx, y + dy)).collect()
            }
        };
        cells
            .into_iter()
            .filter(|&(ix, iy)| ix < width && iy < height)
            .collect()
    }
}

fn observation() -> impl Strategy<Value = Observation> {
    let corner = (0..40u32, 0..40u32);
    prop_oneof![
        (corner.clone(), 1..14u32, 1..14u32)
            .prop_map(|((x, y), w, h)| Observation::Rect(x, y, w, h)),
        (corner.clone(), prop::collection::vec(any::<u8>(), 0..40))
            .prop_map(|((x, y), steps)| Observation::Blob(x, y, steps)),
        (corner, prop::collection::vec((0..8u32, 0..8u32), 1..12))
            .prop_map(|((x, y), offsets)| Observation::Speckle(x, y, offsets)),
    ]
}

fn params() -> impl Strategy<Value = (FrontierParams, f32)> {
    (
        1..6usize,
        prop::sample::select(vec![1.0f32, 2.5, 5.0, 9.0]),
        0..5u32,
        prop::sample::select(vec![1.0f32, 0.5]),
    )
        .prop_map(
            |(min_cluster_cells, split_radius_m, search_inflate_cells, cell_m)| {
                let params = FrontierParams {
                    min_cluster_cells,
                    split_radius_m,
                    search_inflate_cells,
                    clear_radius_m: 5.0,
                };
                (params, cell_m)
            },
        )
}

/// Applies `observations` one update at each, checking the map against a from-scratch
/// detection after every one.
fn run_updates(
    width: u32,
    height: u32,
    (params, cell_m): (FrontierParams, f32),
    observations: &[Observation],
) -> Result<(BitGrid, FrontierMap), TestCaseError> {
    let mut grid = BitGrid::new(width, height);
    let mut map = FrontierMap::new(params, [-7.0, 3.0], cell_m);
    map.detect_all(&grid);
    for observation in observations {
        let mut update_box = CellRect::EMPTY;
        for (ix, iy) in observation.cells(width, height) {
            grid.set_known(ix, iy);
            update_box.include(ix, iy);
        }
        let before: Vec<u64> = map.clusters().iter().map(|c| c.id).collect();
        let delta = map.update(&grid, update_box);
        prop_assert!(delta.removed.iter().all(|id| before.contains(id)));
        check_map_invariants(&map)?;
        prop_assert_eq!(
            partition(&map),
            detect_frontier_clusters(&grid, &params, cell_m)
        );
    }
    Ok((grid, map))
}

fn check_map_invariants(map: &FrontierMap) -> Result<(), TestCaseError> {
    let clusters = map.clusters();
    prop_assert!(clusters.windows(2).all(|w| w[0].id < w[1].id));
    let (width, height) = map.dims.unwrap();
    let mut owned = 0;
    for iy in 0..height {
        for ix in 0..width {
            if let Some(id) = map.cluster_at(ix, iy) {
                owned += 1;
                prop_assert!(
                    map.cluster(id)
                        .unwrap()
                        .cells
                        .binary_search(&(ix, iy))
                        .is_ok()
                );
            }
        }
    }
    prop_assert_eq!(owned, clusters.iter().map(|c| c.cells.len()).sum::<usize>());
    for c in clusters {
        prop_assert!(c.cells.windows(2).all(|w| w[0] < w[1]));
        prop_assert_eq!(c, &map.make_cluster(c.id, c.cells.clone()));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn incremental_updates_match_from_scratch_detection(
        width in 4..40u32,
        height in 4..40u32,
        params in params(),
        observations in prop::collection::vec(observation(), 1..12),
    ) {
        run_updates(width, height, params, &observations)?;
    }

    #[test]
    fn every_frontier_cell_is_known_next_to_unknown(
        width in 4..40u32,
        height in 4..40u32,
        observations in prop::collection::vec(observation(), 1..8),
    ) {
        let all_kept = FrontierParams { min_cluster_cells: 1, ..FrontierParams::default() };
        let (grid, map) = run_updates(width, height, (all_kept, 1.0), &observations)?;
        // Straight from the definition, sharing no code with the module.
        let unknown = |x: Option<u32>, y: Option<u32>| match (x, y) {
            (Some(x), Some(y)) => x < width && y < height && !grid.is_known(x, y),
            _ => false,
        };
        let mut brute_force = Vec::new();
        for ix in 0..width {
            for iy in 0..height {
                let around = [
                    (ix.checked_sub(1), Some(iy)),
                    (Some(ix + 1), Some(iy)),
                    (Some(ix), iy.checked_sub(1)),
                    (Some(ix), Some(iy + 1)),
                ];
                if grid.is_known(ix, iy) && around.iter().any(|&(x, y)| unknown(x, y)) {
                    brute_force.push((ix, iy));
                }
            }
        }
        // With no minimum size, the clusters hold every frontier cell and nothing else.
        prop_assert_eq!(frontier_union(&partition(&map)), brute_force);
    }

    #[test]
    fn clearing_commutes_with_detection(
        width in 4..40u32,
        height in 4..40u32,
        params in params(),
        observations in prop::collection::vec(observation(), 1..8),
        vehicle in (-10.0f32..40.0, -5.0f32..45.0),
    ) {
        let (grid, mut map) = run_updates(width, height, params, &observations)?;
        map.clear_near([vehicle.0, vehicle.1]);
        let (params, cell_m) = params;
        let reference = FrontierMap::new(params, [-7.0, 3.0], cell_m);
        let radius = params.clear_radius_m;
        let far: Vec<_> = detect_frontier_clusters(&grid, &params, cell_m)
            .into_iter()
            .filter(|cells| {
                let c = reference.make_cluster(0, cells.clone()).centroid_m;
                let (dx, dy) = (c[0] - vehicle.0, c[1] - vehicle.1);
                dx * dx + dy * dy > radius * radius
            })
            .collect();
        prop_assert_eq!(partition(&map), far);
        check_map_invariants(&map)?;
    }
}
