//! Every planner in a closed loop on a small flat world: a 20 m-high nadir camera marks its
//! footprint known and paints a goal feature where the goal is, the real map, frontier and
//! relevancy code run, and the vehicle flies the planner's routes at 1 m per step.
#![allow(clippy::unwrap_used)]

use glam::{Mat4, Vec4};
use halo_kernels::{Backend, Capacity, DepthFrame, FeatureMap, GridGeometry, Intrinsics, Kernels};

use crate::config::{FeatureStorage, HaloConfig};
use crate::mapping::{FrontierMap, FrontierParams, RelevancyGrid, SemanticMap};
use crate::planning::{LocalPlan, planner_by_name};

const ALTITUDE_M: f32 = 20.0;
const WIDTH_PX: u32 = 64;
const HEIGHT_PX: u32 = 48;
const FX_PX: f32 = 41.569;
const PATCH_PX: u32 = 16;
const DIM: usize = 4;
const GOAL_FEATURE: [f32; DIM] = [1.0, 0.0, 0.0, 0.0];
const GROUND_FEATURE: [f32; DIM] = [0.0, 1.0, 0.0, 0.0];

#[derive(Debug, Clone, Copy)]
pub struct ToyWorld {
    pub size_m: [f32; 2],
    pub start_m: [f32; 2],
    /// Where the goal lies, and how close counts as found; `None`: nothing to find.
    pub goal: Option<([f32; 2], f32)>,
}

#[derive(Debug)]
pub struct ToyRun {
    pub found: bool,
    pub exhausted: Option<String>,
    pub steps: usize,
    pub trajectory: Vec<[f32; 2]>,
    pub routes: Vec<Vec<[f32; 2]>>,
    /// Frontier centroids when each route was planned.
    pub frontiers_at_route: Vec<Vec<[f32; 2]>>,
    /// Index into `trajectory` of where each route was planned.
    pub route_steps: Vec<usize>,
}

fn toy_config(planner: &str) -> HaloConfig {
    let mut config = HaloConfig::default();
    config.planner.name = planner.to_owned();
    config.vehicle.altitude_m = f64::from(ALTITUDE_M);
    config.camera.width_px = WIDTH_PX;
    config.camera.height_px = HEIGHT_PX;
    config.camera.fx_px = f64::from(FX_PX);
    config.camera.fy_px = f64::from(FX_PX);
    config.camera.cx_px = f64::from(WIDTH_PX) / 2.0;
    config.camera.cy_px = f64::from(HEIGHT_PX) / 2.0;
    config
}

/// Nadir: image x east, image y south, optical axis down.
fn world_from_camera(at: [f32; 2]) -> Mat4 {
    Mat4::from_cols(
        Vec4::new(1.0, 0.0, 0.0, 0.0),
        Vec4::new(0.0, -1.0, 0.0, 0.0),
        Vec4::new(0.0, 0.0, -1.0, 0.0),
        Vec4::new(at[0], at[1], ALTITUDE_M, 1.0),
    )
}

fn patch_features(at: [f32; 2], goal: Option<([f32; 2], f32)>) -> Vec<f32> {
    let (cols, rows) = (WIDTH_PX / PATCH_PX, HEIGHT_PX / PATCH_PX);
    let metres_per_px = ALTITUDE_M / FX_PX;
    let mut data = Vec::with_capacity((cols * rows) as usize * DIM);
    for row in 0..rows {
        for col in 0..cols {
            let u = (col as f32 + 0.5) * PATCH_PX as f32 - WIDTH_PX as f32 / 2.0;
            let v = (row as f32 + 0.5) * PATCH_PX as f32 - HEIGHT_PX as f32 / 2.0;
            let ground = [at[0] + u * metres_per_px, at[1] - v * metres_per_px];
            let on_goal = goal.is_some_and(|(g, _)| {
                (ground[0] - g[0]).hypot(ground[1] - g[1]) < 8.0 * metres_per_px * 2.0
            });
            data.extend_from_slice(if on_goal {
                &GOAL_FEATURE
            } else {
                &GROUND_FEATURE
            });
        }
    }
    data
}

/// Flies `planner` in `world` until it finds the goal, gives up, or `max_steps` pass.
pub fn fly(planner: &str, world: ToyWorld, max_steps: usize) -> ToyRun {
    let config = toy_config(planner);
    let mut planner = planner_by_name(&config).unwrap();
    let geometry = GridGeometry {
        origin_x: 0.0,
        origin_y: 0.0,
        cell_size: 1.0,
        width: world.size_m[0] as u32,
        height: world.size_m[1] as u32,
    };
    let mut kernels = Kernels::new(Backend::Cpu, Capacity::default()).unwrap();
    let mut map = SemanticMap::new(geometry, 32, DIM, FeatureStorage::F32, 0.5, 0);
    let negatives = [GROUND_FEATURE, [0.0, 0.0, 1.0, 0.0]].concat();
    let mut relevancy = RelevancyGrid::new(&map, negatives, 10.0);
    relevancy
        .set_task(&mut kernels, &map, GOAL_FEATURE.to_vec())
        .unwrap();
    let mut frontiers = FrontierMap::new(FrontierParams::default(), [0.0, 0.0], 1.0);
    let depth = vec![ALTITUDE_M; (WIDTH_PX * HEIGHT_PX) as usize];
    let mut at = world.start_m;
    let mut route: Vec<[f32; 2]> = Vec::new();
    let mut run = ToyRun {
        found: false,
        exhausted: None,
        steps: 0,
        trajectory: vec![at],
        routes: Vec::new(),
        frontiers_at_route: Vec::new(),
        route_steps: Vec::new(),
    };
    for step in 0..max_steps {
        run.steps = step;
        let frame = DepthFrame {
            depth: &depth,
            width: WIDTH_PX,
            height: HEIGHT_PX,
            intrinsics: Intrinsics {
                fx: FX_PX,
                fy: FX_PX,
                cx: WIDTH_PX as f32 / 2.0,
                cy: HEIGHT_PX as f32 / 2.0,
            },
            world_from_camera: world_from_camera(at),
            max_range: 200.0,
        };
        let data = patch_features(at, world.goal);
        let features = FeatureMap {
            data: &data,
            patches_x: WIDTH_PX / PATCH_PX,
            patches_y: HEIGHT_PX / PATCH_PX,
            dim: DIM as u32,
            patch_w: PATCH_PX,
            patch_h: PATCH_PX,
        };
        let update = map.fuse(&mut kernels, &frame, &features).unwrap();
        if planner.wants_views() {
            planner.observe(map.last_frame_view(&frame.intrinsics, &features));
        }
        frontiers.update(&map, update.update_box);
        frontiers.clear_near(at);
        relevancy
            .update(&mut kernels, &map, &update.update_box)
            .unwrap();
        if let Some((goal, radius)) = world.goal
            && (at[0] - goal[0]).hypot(at[1] - goal[1]) <= radius
        {
            run.found = true;
            return run;
        }
        let input = crate::planning::PlannerInput {
            map: &map,
            relevancy: &relevancy,
            frontiers: frontiers.clusters(),
            vehicle_m: at,
            route_done: route.is_empty(),
        };
        if step % 2 == 0 {
            planner.plan_global(&input).unwrap();
        }
        match planner.plan_local(&input).unwrap() {
            LocalPlan::Keep => {}
            LocalPlan::Route(r) => {
                run.frontiers_at_route
                    .push(frontiers.clusters().iter().map(|c| c.centroid_m).collect());
                run.routes.push(r.waypoints_m.clone());
                run.route_steps.push(run.trajectory.len() - 1);
                route = r.waypoints_m;
            }
            LocalPlan::Exhausted(reason) => {
                run.exhausted = Some(reason);
                return run;
            }
        }
        // One metre along the route per step.
        let mut budget = 1.0f32;
        while budget > 0.0 && !route.is_empty() {
            let next = route[0];
            let (dx, dy) = (next[0] - at[0], next[1] - at[1]);
            let d = dx.hypot(dy);
            if d <= budget {
                at = next;
                budget -= d;
                route.remove(0);
            } else {
                at = [at[0] + dx / d * budget, at[1] + dy / d * budget];
                budget = 0.0;
            }
        }
        run.trajectory.push(at);
    }
    run
}

pub fn path_length(points: &[[f32; 2]]) -> f32 {
    points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

const SMALL: ToyWorld = ToyWorld {
    size_m: [120.0, 90.0],
    start_m: [10.0, 10.0],
    goal: None,
};

#[test]
fn every_planner_terminates_on_a_small_world_with_nothing_to_find() {
    for name in crate::config::PLANNERS {
        let run = fly(name, SMALL, 4000);
        let reason = run.exhausted.as_deref();
        assert!(
            reason.is_some(),
            "{name} still flying after {} steps ({} m)",
            run.steps,
            path_length(&run.trajectory)
        );
        // Nothing left unexplored when a frontier planner gives up.
        let explored = map_fraction_seen(&run, SMALL);
        assert!(
            explored > 0.9,
            "{name} gave up ({reason:?}) with {explored} seen"
        );
    }
}

/// The share of the world's cells within the camera footprint of some trajectory point.
fn map_fraction_seen(run: &ToyRun, world: ToyWorld) -> f32 {
    let half = [
        ALTITUDE_M * WIDTH_PX as f32 / FX_PX / 2.0,
        ALTITUDE_M * HEIGHT_PX as f32 / FX_PX / 2.0,
    ];
    let (w, h) = (world.size_m[0] as usize, world.size_m[1] as usize);
    let mut seen = vec![false; w * h];
    for p in &run.trajectory {
        for (iy, row) in seen.chunks_mut(w).enumerate() {
            for (ix, cell) in row.iter_mut().enumerate() {
                let c = [ix as f32 + 0.5, iy as f32 + 0.5];
                if (c[0] - p[0]).abs() <= half[0] && (c[1] - p[1]).abs() <= half[1] {
                    *cell = true;
                }
            }
        }
    }
    seen.iter().filter(|s| **s).count() as f32 / seen.len() as f32
}

#[test]
fn every_planner_finds_a_goal_on_a_small_world() {
    // Found = within the footprint's half-diagonal (19.2 m), so exploring the whole world
    // must find it, whatever the order.
    let world = ToyWorld {
        goal: Some(([100.0, 70.0], 20.0)),
        ..SMALL
    };
    for name in crate::config::PLANNERS {
        let run = fly(name, world, 4000);
        assert!(
            run.found,
            "{name}: {:?} after {} steps",
            run.exhausted, run.steps
        );
    }
}

#[test]
fn the_coverage_route_is_the_configured_lawnmower() {
    let run = fly("coverage", SMALL, 3);
    let route = &run.routes[0];
    let config = toy_config("coverage");
    let (width, _) = config.camera.footprint_m(config.vehicle.altitude_m);
    let spacing = width as f32 * (1.0 - config.planner.coverage_overlap as f32);
    // The world is wider than tall: lanes run along x, one y per lane.
    let lanes: Vec<f32> = route.chunks(2).map(|p| p[0][1]).collect();
    for pair in route.chunks(2) {
        assert_eq!(pair[0][1], pair[1][1], "{route:?}");
    }
    for w in lanes.windows(2).take(lanes.len() - 2) {
        assert!(
            (w[1] - w[0] - spacing).abs() < 1e-3,
            "{lanes:?} vs {spacing}"
        );
    }
    assert!((lanes[0] - width as f32 / 2.0).abs() < 1e-3, "{lanes:?}");
}

#[test]
fn the_frontier_planner_flies_to_the_nearest_cluster() {
    let run = fly("frontier", SMALL, 400);
    assert!(run.routes.len() > 3);
    for (k, route) in run.routes.iter().enumerate() {
        let from = run.trajectory[trajectory_index_of_route(&run, k)];
        let target = route[0];
        let d = (target[0] - from[0]).hypot(target[1] - from[1]);
        let nearest = run.frontiers_at_route[k]
            .iter()
            .map(|c| (c[0] - from[0]).hypot(c[1] - from[1]))
            .filter(|d| *d >= 2.0)
            .fold(f32::INFINITY, f32::min);
        assert!(
            (d - nearest).abs() < 1e-3,
            "route {k}: {d} vs nearest {nearest}"
        );
    }
}

/// The trajectory point at which route `k` was planned (routes are planned before the step's
/// move, so it is the point recorded before that move).
fn trajectory_index_of_route(run: &ToyRun, k: usize) -> usize {
    run.route_steps[k]
}

#[test]
fn simplified_vlfm_flies_to_the_frontier_beside_relevant_cells_not_the_nearest() {
    // The goal's edge shows at the east border of the first image; the north and south
    // borders are nearer.
    let world = ToyWorld {
        size_m: [120.0, 90.0],
        start_m: [10.0, 45.0],
        goal: Some(([27.0, 41.0], 1.0)),
    };
    let vlfm = fly("vlfm-simple", world, 1);
    let target = vlfm.routes[0][0];
    assert!(
        target[0] > 20.0 && (target[1] - 41.0).abs() < 4.0,
        "{target:?}"
    );
    let frontier = fly("frontier", world, 1);
    let nearest = frontier.routes[0][0];
    assert!((nearest[1] - 45.0).abs() > 8.0, "{nearest:?}");
}
