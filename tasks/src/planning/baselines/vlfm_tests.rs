//! VLFM on hand-built maps: a 100 m square at 1 m cells, known band 20 <= x < 80, frontiers at
//! its west and east edges, frames' views and scores given by hand.
#![allow(clippy::unwrap_used)]

use halo_kernels::GridGeometry;

use super::*;
use crate::config::FeatureStorage;
use crate::mapping::frontiers::CellRect;
use crate::mapping::{RelevancyGrid, SemanticMap};

const GOAL: [f32; 4] = [1.0, 0.0, 0.0, 0.0];
const GROUND: [f32; 4] = [0.0, 1.0, 0.0, 0.0];

fn band_map() -> SemanticMap {
    let geometry = GridGeometry {
        origin_x: 0.0,
        origin_y: 0.0,
        cell_size: 1.0,
        width: 100,
        height: 100,
    };
    let mut map = SemanticMap::new(geometry, 8, 4, FeatureStorage::F32, 0.5, 0);
    for iy in 0..100 {
        for ix in 20..80 {
            map.mark_known(ix, iy);
        }
    }
    map
}

fn relevancy(map: &SemanticMap, task: [f32; 4], values: impl Fn(u32, u32) -> f32) -> RelevancyGrid {
    let mut grid = RelevancyGrid::new(map, Vec::new(), 10.0);
    grid.set_values(values);
    grid.set_task_embedding(task.to_vec());
    grid
}

/// A vertical run of frontier cells at column `x`, rows 60..65.
fn cluster(id: u64, x: u32) -> FrontierCluster {
    FrontierCluster {
        id,
        cells: (60..65).map(|k| (x, k)).collect(),
        centroid_m: [x as f32 + 0.5, 62.5],
        bbox: CellRect {
            min_x: x,
            min_y: 60,
            max_x: x,
            max_y: 64,
        },
    }
}

/// A frame that saw columns `x0..x1` (every row) with `confidence`, its image embedding
/// `embedding`.
fn view(x0: u32, x1: u32, embedding: [f32; 4], confidence: f32) -> FrameView {
    let cells: Vec<u32> = (0..100u32)
        .flat_map(|y| (x0..x1).map(move |x| y * 100 + x))
        .collect();
    let n = cells.len();
    FrameView {
        embedding: embedding.to_vec(),
        cells,
        confidence: vec![confidence; n],
    }
}

fn planner() -> VlfmPlanner {
    VlfmPlanner::new(VlfmParams {
        detect_threshold: 0.6,
        waypoint_radius_m: 1.0,
        hysteresis: 0.01,
        visited_radius_m: 10.0,
        min_distance_m: 2.0,
        track_radius_m: 5.0,
    })
}

fn plan(
    p: &mut VlfmPlanner,
    map: &SemanticMap,
    rel: &RelevancyGrid,
    frontiers: &[FrontierCluster],
    vehicle_m: [f32; 2],
    route_done: bool,
) -> LocalPlan {
    p.plan_local(&PlannerInput {
        map,
        relevancy: rel,
        frontiers,
        vehicle_m,
        route_done,
    })
    .unwrap()
}

fn first_waypoint(plan: LocalPlan) -> [f32; 2] {
    match plan {
        LocalPlan::Route(r) => r.waypoints_m[0],
        other => panic!("expected a route, got {other:?}"),
    }
}

const WEST: [f32; 2] = [20.5, 62.5];
const EAST: [f32; 2] = [79.5, 62.5];

#[test]
fn with_no_value_anywhere_the_nearer_frontier_wins() {
    let map = band_map();
    let rel = relevancy(&map, GOAL, |_, _| 0.1);
    let frontiers = [cluster(1, 20), cluster(2, 79)];
    let mut p = planner();
    let at = first_waypoint(plan(&mut p, &map, &rel, &frontiers, [35.0, 62.5], false));
    assert_eq!(at, WEST);
}

#[test]
fn the_frontier_seen_in_frames_like_the_task_wins_over_the_nearer_one() {
    let map = band_map();
    let rel = relevancy(&map, GOAL, |_, _| 0.1);
    let frontiers = [cluster(1, 20), cluster(2, 79)];
    let mut p = planner();
    p.observe(view(20, 50, GROUND, 1.0));
    p.observe(view(50, 80, [0.6, 0.8, 0.0, 0.0], 1.0));
    let at = first_waypoint(plan(&mut p, &map, &rel, &frontiers, [35.0, 62.5], false));
    assert_eq!(at, EAST);
    // Later frames make the west better still (0.75): VLFM sticks to its frontier while
    // that one's value has not fallen.
    p.observe(view(20, 30, GOAL, 1.0));
    p.observe(view(20, 30, GOAL, 1.0));
    assert_eq!(
        plan(&mut p, &map, &rel, &frontiers, [40.0, 62.5], false),
        LocalPlan::Keep
    );
    // Then the east is seen again, unlike the task: its value falls to 0.3, and the west
    // wins.
    p.observe(view(60, 80, GROUND, 1.0));
    let at = first_waypoint(plan(&mut p, &map, &rel, &frontiers, [45.0, 62.5], false));
    assert_eq!(at, WEST);
}

#[test]
fn a_new_task_rebuilds_the_value_map_from_the_frames_kept() {
    let map = band_map();
    let frontiers = [cluster(1, 20), cluster(2, 79)];
    let mut p = planner();
    p.observe(view(20, 50, GROUND, 1.0));
    p.observe(view(50, 80, GOAL, 1.0));
    let rel = relevancy(&map, GOAL, |_, _| 0.1);
    assert_eq!(
        first_waypoint(plan(&mut p, &map, &rel, &frontiers, [50.0, 62.5], false)),
        EAST
    );
    // The next task asks for what the western frames showed.
    p.reset();
    let rel = relevancy(&map, GROUND, |_, _| 0.1);
    assert_eq!(
        first_waypoint(plan(&mut p, &map, &rel, &frontiers, [50.0, 62.5], false)),
        WEST
    );
}

#[test]
fn a_detection_is_flown_to_first_and_spent_once_reached() {
    let map = band_map();
    let rel = relevancy(&map, GOAL, |x, y| {
        if (40..42).contains(&x) && (10..12).contains(&y) {
            0.9
        } else {
            0.1
        }
    });
    let frontiers = [cluster(1, 20), cluster(2, 79)];
    let mut p = planner();
    let at = first_waypoint(plan(&mut p, &map, &rel, &frontiers, [35.0, 62.5], false));
    assert!(
        (at[0] - 40.5).abs() <= 1.0 && (at[1] - 10.5).abs() <= 1.0,
        "{at:?}"
    );
    assert_eq!(
        plan(&mut p, &map, &rel, &frontiers, [38.0, 40.0], false),
        LocalPlan::Keep
    );
    // Reached with the task still open: not the target; back to the frontiers.
    let at = first_waypoint(plan(&mut p, &map, &rel, &frontiers, at, true));
    assert_eq!(at, WEST);
}

#[test]
fn with_no_frontier_and_no_detection_it_is_exhausted() {
    let map = band_map();
    let rel = relevancy(&map, GOAL, |_, _| 0.1);
    let mut p = planner();
    assert!(matches!(
        plan(&mut p, &map, &rel, &[], [35.0, 62.5], false),
        LocalPlan::Exhausted(_)
    ));
}
