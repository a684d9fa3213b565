//! The gain planner on hand-built maps: a 100 m square at 1 m cells, known cells and
//! relevancy painted by hand, frontier clusters placed by hand.
#![allow(clippy::unwrap_used)]

use halo_kernels::GridGeometry;

use super::*;
use crate::config::FeatureStorage;
use crate::mapping::frontiers::CellRect;

fn map_known(known: impl Fn(u32, u32) -> bool) -> SemanticMap {
    let geometry = GridGeometry {
        origin_x: 0.0,
        origin_y: 0.0,
        cell_size: 1.0,
        width: 100,
        height: 100,
    };
    let mut map = SemanticMap::new(geometry, 8, 4, FeatureStorage::F32, 0.5, 0);
    for iy in 0..100 {
        for ix in 0..100 {
            if known(ix, iy) {
                map.mark_known(ix, iy);
            }
        }
    }
    map
}

fn relevancy(map: &SemanticMap, values: impl Fn(u32, u32) -> f32) -> RelevancyGrid {
    let mut grid = RelevancyGrid::new(map, Vec::new(), 10.0);
    grid.set_values(values);
    grid
}

/// A vertical run of frontier cells at column `x`, rows `y..y + 5`.
fn cluster(id: u64, x: u32, y: u32) -> FrontierCluster {
    FrontierCluster {
        id,
        cells: (y..y + 5).map(|k| (x, k)).collect(),
        centroid_m: [x as f32 + 0.5, y as f32 + 2.5],
        bbox: CellRect {
            min_x: x,
            min_y: y,
            max_x: x,
            max_y: y + 4,
        },
    }
}

/// Gain with only the absolute peak threshold (the contrast rule off).
fn planner() -> GainPlanner {
    GainPlanner::new(GainParams {
        view_radius_m: 15.0,
        peak_threshold: 0.6,
        peak_floor: 0.6,
        peak_margin: 3.0,
        relevancy_weight: 4.0,
        near_radius_m: 10.0,
        slack_m: 10.0,
        switch_ratio: 1.3,
        visited_radius_m: 10.0,
        turn_weight: 0.0,
        min_distance_m: 2.0,
        track_radius_m: 5.0,
        uses_language: true,
    })
}

fn blind_planner() -> GainPlanner {
    let mut p = planner();
    p.params.uses_language = false;
    p
}

/// Gain with the contrast rule on, as the config's defaults set it.
fn contrast_planner() -> GainPlanner {
    let mut p = planner();
    p.params.peak_floor = 0.3;
    p.params.peak_margin = 2.0;
    p
}

/// Known west of x = 60, a frontier at its edge, and a 2 x 2-cell spot at (20, 80) this
/// relevant on ground that relevant.
fn spot_on_ground(spot: f32, ground: f32) -> (SemanticMap, RelevancyGrid, [FrontierCluster; 1]) {
    let map = map_known(|x, _| x < 60);
    let rel = relevancy(&map, |x, y| {
        if (20..22).contains(&x) && (80..82).contains(&y) {
            spot
        } else {
            ground
        }
    });
    (map, rel, [cluster(1, 60, 40)])
}

fn input<'a>(
    map: &'a SemanticMap,
    relevancy: &'a RelevancyGrid,
    frontiers: &'a [FrontierCluster],
    vehicle_m: [f32; 2],
    route_done: bool,
) -> PlannerInput<'a> {
    PlannerInput {
        map,
        relevancy,
        frontiers,
        vehicle_m,
        route_done,
    }
}

/// Peaks are found on a 2-cell stride: a waypoint within a cell of the spot's corner is on it.
fn assert_within_a_cell(at: [f32; 2], spot: [f32; 2]) {
    assert!(
        (at[0] - spot[0]).abs() <= 1.0 && (at[1] - spot[1]).abs() <= 1.0,
        "{at:?} is not at {spot:?}"
    );
}

fn first_waypoint(plan: LocalPlan) -> [f32; 2] {
    match plan {
        LocalPlan::Route(r) => r.waypoints_m[0],
        other => panic!("expected a route, got {other:?}"),
    }
}

#[test]
fn the_frontier_that_reveals_more_per_metre_wins() {
    // Known: everything west of x = 70 and the strip y < 20 east of it. A frontier at the
    // edge of the big unknown block beats an equally far one whose view is mostly known.
    let map = map_known(|x, y| x < 70 || y < 20);
    let rel = relevancy(&map, |_, _| 0.1);
    let open = cluster(1, 70, 60);
    let mostly_known = cluster(2, 30, 60);
    let frontiers = [mostly_known, open];
    let mut p = planner();
    let at = first_waypoint(
        p.plan_local(&input(&map, &rel, &frontiers, [50.0, 62.5], false))
            .unwrap(),
    );
    assert_eq!(at, [70.5, 62.5]);
}

#[test]
fn relevancy_near_a_frontier_outweighs_a_shorter_flight() {
    // Known: the band 15 <= x < 50, unknown on both sides; the vehicle is nearer the east.
    let map = map_known(|x, _| (15..50).contains(&x));
    let frontiers = [cluster(1, 15, 60), cluster(2, 50, 60)];
    let flat = relevancy(&map, |_, _| 0.05);
    let mut p = planner();
    let plan = p
        .plan_local(&input(&map, &flat, &frontiers, [35.0, 62.5], false))
        .unwrap();
    assert_eq!(first_waypoint(plan), [50.5, 62.5]);
    // Relevant ground beside the western frontier: it takes over.
    let rel = relevancy(&map, |x, y| if x < 20 && y > 50 { 0.5 } else { 0.05 });
    let mut p = planner();
    let plan = p
        .plan_local(&input(&map, &rel, &frontiers, [35.0, 62.5], false))
        .unwrap();
    assert_eq!(first_waypoint(plan), [15.5, 62.5]);
}

#[test]
fn a_mapped_relevant_place_comes_before_any_frontier_and_only_once() {
    let (map, rel, frontiers) = spot_on_ground(0.9, 0.1);
    let mut p = planner();
    let at = first_waypoint(
        p.plan_local(&input(&map, &rel, &frontiers, [55.0, 42.0], false))
            .unwrap(),
    );
    assert_within_a_cell(at, [20.5, 80.5]);
    // Still on the way: the target stands.
    assert_eq!(
        p.plan_local(&input(&map, &rel, &frontiers, [40.0, 60.0], false))
            .unwrap(),
        LocalPlan::Keep
    );
    // Reached and the task is still open: not the goal; the frontier is next.
    let at = first_waypoint(
        p.plan_local(&input(&map, &rel, &frontiers, [21.0, 81.0], true))
            .unwrap(),
    );
    assert_eq!(at, [60.5, 42.5]);
    // A new task forgets what was visited.
    p.reset();
    let at = first_waypoint(
        p.plan_local(&input(&map, &rel, &frontiers, [55.0, 42.0], false))
            .unwrap(),
    );
    assert!((at[0] - 20.5).abs() <= 1.0, "{at:?}");
}

#[test]
fn with_nothing_unknown_and_nothing_relevant_it_is_exhausted() {
    let map = map_known(|_, _| true);
    let rel = relevancy(&map, |_, _| 0.1);
    let frontiers = [cluster(1, 50, 50)];
    let mut p = planner();
    assert!(matches!(
        p.plan_local(&input(&map, &rel, &frontiers, [10.0, 10.0], false))
            .unwrap(),
        LocalPlan::Exhausted(_)
    ));
}

#[test]
fn the_blind_ablation_ignores_peaks_and_relevancy_and_explores_alike() {
    // The map of `relevancy_near_a_frontier_outweighs_a_shorter_flight`, with a peak too:
    // the planner with language flies to the peak, the blind one to the nearer frontier,
    // as both do on flat relevancy.
    let map = map_known(|x, _| (15..50).contains(&x));
    let frontiers = [cluster(1, 15, 60), cluster(2, 50, 60)];
    let rel = relevancy(&map, |x, y| match (x, y) {
        (30, 90) => 0.9,
        (x, y) if x < 20 && y > 50 => 0.5,
        _ => 0.05,
    });
    let vehicle = [35.0, 62.5];
    let seeing = first_waypoint(
        planner()
            .plan_local(&input(&map, &rel, &frontiers, vehicle, false))
            .unwrap(),
    );
    assert!((seeing[1] - 90.5).abs() <= 1.0, "{seeing:?}");
    let mut blind = blind_planner();
    assert_eq!(blind.name(), "gain-blind");
    let at = first_waypoint(
        blind
            .plan_local(&input(&map, &rel, &frontiers, vehicle, false))
            .unwrap(),
    );
    assert_eq!(at, [50.5, 62.5]);
    let flat = relevancy(&map, |_, _| 0.05);
    let at_flat = first_waypoint(
        blind_planner()
            .plan_local(&input(&map, &flat, &frontiers, vehicle, false))
            .unwrap(),
    );
    assert_eq!(at_flat, at);
}

#[test]
fn a_place_that_stands_out_from_the_ground_is_a_peak_below_the_threshold() {
    // A 0.45 spot (a paraphrased task's goal) on 0.02 ground: under the 0.6 threshold, but
    // far above the ground in log-odds.
    let (map, rel, frontiers) = spot_on_ground(0.45, 0.02);
    let vehicle = [55.0, 42.0];
    let at = first_waypoint(
        contrast_planner()
            .plan_local(&input(&map, &rel, &frontiers, vehicle, false))
            .unwrap(),
    );
    assert_within_a_cell(at, [20.5, 80.5]);
    // With the rule off (the floor at the threshold), the frontier.
    let at = first_waypoint(
        planner()
            .plan_local(&input(&map, &rel, &frontiers, vehicle, false))
            .unwrap(),
    );
    assert_eq!(at, [60.5, 42.5]);
    // Under the floor the spot is noise, however flat the ground; and a spot that does not
    // stand out from ground as relevant as itself (words that raise every mapped cell, a
    // lake "surrounded by trees" in a forest) is no peak while nothing reaches 0.6.
    for (spot, ground) in [(0.25, 0.02), (0.45, 0.4)] {
        let (map, rel, frontiers) = spot_on_ground(spot, ground);
        let at = first_waypoint(
            contrast_planner()
                .plan_local(&input(&map, &rel, &frontiers, vehicle, false))
                .unwrap(),
        );
        assert_eq!(at, [60.5, 42.5], "spot {spot} on {ground}");
    }
}

/// Known west of x = 60, a frontier at its edge, and 2 x 2-cell spots (corner, relevancy)
/// on 0.02 ground.
fn spots_on_ground(
    spots: &[([u32; 2], f32)],
) -> (SemanticMap, RelevancyGrid, [FrontierCluster; 1]) {
    let map = map_known(|x, _| x < 60);
    let rel = relevancy(&map, |x, y| {
        spots
            .iter()
            .find(|([sx, sy], _)| (*sx..sx + 2).contains(&x) && (*sy..sy + 2).contains(&y))
            .map_or(0.02, |(_, r)| *r)
    });
    (map, rel, [cluster(1, 60, 40)])
}

/// The first waypoint `p` plans on a scene from `spots_on_ground`.
fn plan_on(
    p: &mut GainPlanner,
    scene: &(SemanticMap, RelevancyGrid, [FrontierCluster; 1]),
    vehicle_m: [f32; 2],
    route_done: bool,
) -> [f32; 2] {
    let (map, rel, frontiers) = scene;
    first_waypoint(
        p.plan_local(&input(map, rel, frontiers, vehicle_m, route_done))
            .unwrap(),
    )
}

#[test]
fn a_place_at_the_threshold_comes_before_a_nearer_one_that_only_stands_out() {
    let scene = spots_on_ground(&[([50, 40], 0.45), ([10, 90], 0.9)]);
    let at = plan_on(&mut contrast_planner(), &scene, [55.0, 42.0], false);
    assert_within_a_cell(at, [10.5, 90.5]);
}

#[test]
fn after_a_look_alike_only_a_more_relevant_place_stands_out() {
    // Three cars that stand out from the road: the nearest (0.45) is flown to first, and
    // was not the goal; the one as relevant is then no peak, the more relevant one is.
    let scene = spots_on_ground(&[([50, 40], 0.45), ([30, 10], 0.45), ([10, 90], 0.5)]);
    let mut p = contrast_planner();
    assert_within_a_cell(plan_on(&mut p, &scene, [55.0, 42.0], false), [50.5, 40.5]);
    assert_within_a_cell(plan_on(&mut p, &scene, [51.0, 41.0], true), [10.5, 90.5]);
    // That one was not the goal either: nothing left stands out above it, so the frontier.
    assert_eq!(plan_on(&mut p, &scene, [11.0, 91.0], true), [60.5, 42.5]);
    // Without the first look-alike spent, the as-relevant car is still a peak.
    p.reset();
    assert_within_a_cell(plan_on(&mut p, &scene, [29.0, 11.0], false), [30.5, 10.5]);
}

#[test]
fn with_a_turn_weight_a_frontier_ahead_beats_a_nearer_one_behind() {
    // Known: the band 30 <= x < 70; frontiers at both edges. The vehicle first sees only the
    // western one and heads west, then both, the eastern one a little nearer.
    let map = map_known(|x, _| (30..70).contains(&x));
    let rel = relevancy(&map, |_, _| 0.1);
    let (west, east) = (cluster(1, 30, 48), cluster(2, 69, 48));
    let next_after_heading_west = |turn_weight: f32| {
        let mut p = GainPlanner::new(GainParams {
            turn_weight,
            ..planner().params
        });
        let first = first_waypoint(
            p.plan_local(&input(
                &map,
                &rel,
                std::slice::from_ref(&west),
                [60.0, 50.5],
                false,
            ))
            .unwrap(),
        );
        assert_eq!(first, west.centroid_m);
        let both = [west.clone(), east.clone()];
        first_waypoint(
            p.plan_local(&input(&map, &rel, &both, [51.0, 50.5], true))
                .unwrap(),
        )
    };
    assert_eq!(next_after_heading_west(0.0), east.centroid_m);
    assert_eq!(next_after_heading_west(3.0), west.centroid_m);
}
