//! HALO's planner on hand-built maps: a 100 m square at 1 m cells (4 x 4 regions of 25 m),
//! relevancy painted cell by cell, frontier clusters placed by hand.
#![allow(clippy::unwrap_used)]

use halo_kernels::GridGeometry;

use super::*;
use crate::config::{FeatureStorage, PlannerConfig};
use crate::mapping::frontiers::CellRect;
use crate::mapping::{RelevancyGrid, SemanticMap};
use crate::planning::{LocalPlan, Planner, PlannerInput, RegionLattice};

fn map() -> SemanticMap {
    let geometry = GridGeometry {
        origin_x: 0.0,
        origin_y: 0.0,
        cell_size: 1.0,
        width: 100,
        height: 100,
    };
    SemanticMap::new(geometry, 8, 4, FeatureStorage::F32, 0.5, 0)
}

fn relevancy(map: &SemanticMap, values: impl Fn(u32, u32) -> f32) -> RelevancyGrid {
    let mut grid = RelevancyGrid::new(map, Vec::new(), 10.0);
    grid.set_values(values);
    grid
}

/// A small cluster of frontier cells around `(x, y)` (metres = cells here).
fn cluster(id: u64, x: u32, y: u32) -> FrontierCluster {
    let cells: Vec<(u32, u32)> = (0..3).map(|k| (x + k, y)).collect();
    FrontierCluster {
        id,
        centroid_m: [x as f32 + 1.5, y as f32 + 0.5],
        bbox: CellRect {
            min_x: x,
            min_y: y,
            max_x: x + 2,
            max_y: y,
        },
        cells,
    }
}

fn input<'a>(
    map: &'a SemanticMap,
    relevancy: &'a RelevancyGrid,
    frontiers: &'a [FrontierCluster],
    vehicle_m: [f32; 2],
) -> PlannerInput<'a> {
    PlannerInput {
        map,
        relevancy,
        frontiers,
        vehicle_m,
        route_done: false,
    }
}

fn params() -> RegionParams {
    let config = PlannerConfig::default();
    RegionParams {
        region_size_m: config.region_size_m as f32,
        utility_floor: config.utility_floor as f32,
        exploit_threshold: config.exploit_threshold as f32,
    }
}

fn region_at(regions: &[Region], index: (u32, u32)) -> Option<&Region> {
    regions.iter().find(|r| r.index == index)
}

#[test]
fn the_defaults_are_halos_thresholds() {
    let p = params();
    assert_eq!(
        (p.region_size_m, p.utility_floor, p.exploit_threshold),
        (25.0, 0.3, 0.8)
    );
    assert_eq!(PlannerConfig::default().frontier_relevancy, 0.15);
}

#[test]
fn utility_is_the_mean_relevancy_with_cells_under_the_floor_counted_as_zero() {
    let map = map();
    // Region (0, 0): the western half at 0.5, the eastern half at 0.29 (under the 0.3 floor).
    let relevancy = relevancy(&map, |ix, iy| match (ix, iy) {
        (0..=11, 0..=24) => 0.5,
        (12..=24, 0..=24) => 0.29,
        _ => 0.0,
    });
    let frontiers = [cluster(1, 5, 5)];
    let lattice = RegionLattice::new(&map, 25.0);
    let regions = lattice.candidates(&map, &relevancy, &frontiers, &params());
    let r = region_at(&regions, (0, 0)).unwrap();
    assert_eq!(r.kind, RegionKind::Explore);
    assert!(
        (r.utility - 0.5 * 12.0 / 25.0).abs() < 1e-6,
        "{}",
        r.utility
    );
    assert!((r.max_relevancy - 0.5).abs() < 1e-6);
    assert_eq!(r.frontiers, vec![0]);
    // Exactly at the floor counts.
    let at_floor = relevancy_at_floor(&map);
    let regions = lattice.candidates(&map, &at_floor, &frontiers, &params());
    // (625 f32 additions of 0.3: rounding only.)
    assert!((region_at(&regions, (0, 0)).unwrap().utility - 0.3).abs() < 1e-4);
}

fn relevancy_at_floor(map: &SemanticMap) -> RelevancyGrid {
    relevancy(map, |ix, iy| if ix < 25 && iy < 25 { 0.3 } else { 0.0 })
}

#[test]
fn a_region_without_frontiers_is_exploited_only_from_the_threshold_up() {
    let map = map();
    let lattice = RegionLattice::new(&map, 25.0);
    // One cell of 0.79 in region (2, 2), one of 0.8 in region (3, 1); no frontier anywhere.
    let relevancy = relevancy(&map, |ix, iy| match (ix, iy) {
        (60, 60) => 0.79,
        (80, 30) => 0.8,
        _ => 0.0,
    });
    let regions = lattice.candidates(&map, &relevancy, &[], &params());
    assert!(region_at(&regions, (2, 2)).is_none(), "0.79 is under 0.8");
    let exploit = region_at(&regions, (3, 1)).unwrap();
    assert_eq!(exploit.kind, RegionKind::Exploit);
    assert_eq!(exploit.centre_m, [87.5, 37.5]);
    assert_eq!(regions.len(), 1, "regions with nothing are no candidates");
}

#[test]
fn the_choice_is_utility_over_distance_and_nearest_when_nothing_is_relevant() {
    let map = map();
    let frontiers = [cluster(1, 5, 5), cluster(2, 80, 80)];
    let lattice = RegionLattice::new(&map, 25.0);
    let vehicle = [10.0, 10.0];
    // Nothing relevant: the nearer region wins, whatever its place in the lattice.
    let nothing = relevancy(&map, |_, _| 0.0);
    let regions = lattice.candidates(&map, &nothing, &frontiers, &params());
    let k = choose_region(&regions, vehicle, 1e-3).unwrap();
    assert_eq!(regions[k].index, (0, 0));
    let k = choose_region(&regions, [90.0, 90.0], 1e-3).unwrap();
    assert_eq!(regions[k].index, (3, 3));
    // The far region is relevant enough to outweigh its distance (0.9 / 106 m against
    // ~0.001 / 3.5 m)...
    let far = relevancy(&map, |ix, iy| if ix >= 75 && iy >= 75 { 0.9 } else { 0.0 });
    let regions = lattice.candidates(&map, &far, &frontiers, &params());
    let k = choose_region(&regions, vehicle, 1e-3).unwrap();
    assert_eq!(regions[k].index, (3, 3));
    // ... but not once the near one holds something too.
    let both = relevancy(&map, |ix, iy| match (ix, iy) {
        (75.., 75..) => 0.9,
        (..25, ..25) => 0.4,
        _ => 0.0,
    });
    let regions = lattice.candidates(&map, &both, &frontiers, &params());
    let k = choose_region(&regions, vehicle, 1e-3).unwrap();
    assert_eq!(regions[k].index, (0, 0));
}

#[test]
fn equal_scores_go_to_the_first_region_in_lattice_order() {
    let map = map();
    // Two frontier regions at the same distance from the vehicle, nothing relevant.
    let frontiers = [cluster(1, 60, 10), cluster(2, 10, 60)];
    let lattice = RegionLattice::new(&map, 25.0);
    let nothing = relevancy(&map, |_, _| 0.0);
    let regions = lattice.candidates(&map, &nothing, &frontiers, &params());
    let vehicle = [37.5, 37.5];
    let k = choose_region(&regions, vehicle, 1e-3).unwrap();
    // (2, 0) comes before (0, 2) in row-major lattice order.
    assert_eq!(regions[k].index, (2, 0));
    let mut planner = HaloPlanner::new(&PlannerConfig::default());
    planner
        .plan_global(&input(&map, &nothing, &frontiers, vehicle))
        .unwrap();
    assert_eq!(planner.target().unwrap().index, (2, 0));
}

#[test]
fn the_tour_keeps_frontiers_above_the_relevancy_filter_or_all_when_none_is() {
    let map = map();
    // Region (0, 0) holds three clusters: relevancy 0.2 around one, 0.1 around the others.
    let frontiers = [cluster(1, 3, 3), cluster(2, 15, 3), cluster(3, 3, 18)];
    let relevancy_with = |high: f32| {
        relevancy(&map, move |ix, iy| {
            if (3..=5).contains(&ix) && iy == 3 {
                high
            } else if iy < 25 && ix < 25 {
                0.1
            } else {
                0.0
            }
        })
    };
    let vehicle = [12.0, 12.0];
    let plan = |relevancy: &RelevancyGrid| {
        let mut planner = HaloPlanner::new(&PlannerConfig::default());
        let input = input(&map, relevancy, &frontiers, vehicle);
        planner.plan_global(&input).unwrap();
        match planner.plan_local(&input).unwrap() {
            LocalPlan::Route(route) => route.waypoints_m,
            other => panic!("{other:?}"),
        }
    };
    // 0.2 > 0.15: only that cluster is toured.
    assert_eq!(plan(&relevancy_with(0.2)), vec![frontiers[0].centroid_m]);
    // 0.15 is not above the filter: every cluster is toured.
    let all = plan(&relevancy_with(0.15));
    assert_eq!(all.len(), 3, "{all:?}");
    for c in &frontiers {
        assert!(all.contains(&c.centroid_m));
    }
}

#[test]
fn a_reached_exploitation_region_is_not_chosen_again() {
    let map = map();
    // No frontiers; two exploitation regions, the nearer one first.
    let relevancy = relevancy(&map, |ix, iy| match (ix, iy) {
        (12, 12) => 0.95,
        (87, 12) => 0.9,
        _ => 0.0,
    });
    let mut planner = HaloPlanner::new(&PlannerConfig::default());
    let start = [20.0, 20.0];
    planner
        .plan_global(&input(&map, &relevancy, &[], start))
        .unwrap();
    let near = planner.target().unwrap().clone();
    assert_eq!((near.index, near.kind), ((0, 0), RegionKind::Exploit));
    match planner
        .plan_local(&input(&map, &relevancy, &[], start))
        .unwrap()
    {
        LocalPlan::Route(route) => assert_eq!(route.waypoints_m, vec![near.centre_m]),
        other => panic!("{other:?}"),
    }
    // At its centre with the task still open: the region did not hold it, so the planner
    // moves on to the other one and never returns. (The step that marks it visited chooses
    // the next region; the route to it may come from the next local step.)
    let arrived = input(&map, &relevancy, &[], near.centre_m);
    let plan = match planner.plan_local(&arrived).unwrap() {
        LocalPlan::Keep => planner.plan_local(&arrived).unwrap(),
        plan => plan,
    };
    match plan {
        LocalPlan::Route(route) => assert_eq!(route.waypoints_m, vec![[87.5, 12.5]]),
        other => panic!("{other:?}"),
    }
    planner.plan_global(&arrived).unwrap();
    assert_eq!(planner.target().unwrap().index, (3, 0));
    // At the second one too: nothing is left.
    let there = input(&map, &relevancy, &[], [87.5, 12.5]);
    assert!(
        matches!(planner.plan_local(&there).unwrap(), LocalPlan::Exhausted(_)),
        "both exploitation regions were visited"
    );
    // A new task forgets the visited regions.
    planner.reset();
    planner.plan_global(&there).unwrap();
    assert_eq!(planner.target().unwrap().index, (3, 0));
}
