//! Where to fly next. One [`Planner`] trait, chosen by name; HALO's hierarchical planner
//! ([`HaloPlanner`]: regions, then an ATSP tour over the chosen region's frontiers) is the
//! default; halo-rs's own ([`GainPlanner`]: relevancy-weighted view gain, relevant places
//! first) and the baselines of the experiments implement the same trait.

pub mod atsp;
pub mod baselines;
mod gain;
mod halo;
mod peaks;
mod regions;
mod tour;
mod view;

use serde::Serialize;

pub use gain::{GainParams, GainPlanner};
pub use halo::HaloPlanner;
pub use regions::{Region, RegionKind, RegionLattice, RegionParams, choose_region, distance};
pub use tour::open_tour;

use crate::Error;
use crate::config::HaloConfig;
use crate::mapping::{FrameView, FrontierCluster, RelevancyGrid, SemanticMap};

/// What a planner sees each time it runs.
#[derive(Debug, Clone, Copy)]
pub struct PlannerInput<'a> {
    pub map: &'a SemanticMap,
    pub relevancy: &'a RelevancyGrid,
    pub frontiers: &'a [FrontierCluster],
    pub vehicle_m: [f32; 2],
    /// The vehicle has flown every waypoint it was given.
    pub route_done: bool,
}

/// Waypoints to fly, in order, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Route {
    pub waypoints_m: Vec<[f32; 2]>,
    pub region: Option<Region>,
}

/// The local planner's answer.
#[derive(Debug, Clone, PartialEq)]
pub enum LocalPlan {
    /// Keep flying the current route.
    Keep,
    /// Fly this instead.
    Route(Route),
    /// Nothing is left to explore or exploit.
    Exhausted(String),
}

/// An exploration strategy over the shared map.
pub trait Planner: Send + std::fmt::Debug {
    fn name(&self) -> &'static str;
    /// A new task began: forget targets chosen for the previous one.
    fn reset(&mut self);
    /// The slow, global step (fixed rate); single-level planners have none.
    fn plan_global(&mut self, _input: &PlannerInput<'_>) -> Result<(), Error> {
        Ok(())
    }
    /// The fast, local step.
    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error>;
    /// Planners with a per-frame map of their own (VLFM's value map) are shown every fused
    /// frame through [`Planner::observe`].
    fn wants_views(&self) -> bool {
        false
    }
    /// One fused frame, right after the map took it.
    fn observe(&mut self, _view: FrameView) {}
    /// The region currently targeted, for display (planners without regions have none).
    fn target(&self) -> Option<&Region> {
        None
    }
}

/// The planner `config.planner.name` names. The coverage baseline also needs the camera's
/// ground footprint, hence the whole config.
pub fn planner_by_name(config: &HaloConfig) -> Result<Box<dyn Planner>, Error> {
    let p = &config.planner;
    let min_distance_m = p.frontier_min_distance_m as f32;
    // Frontier centroids shift by metres as their edges get explored; this is the distance
    // within which a re-detected cluster still counts as the one being flown to.
    let track_radius_m = p.global_replan_m as f32;
    let solver = atsp::SolverOptions {
        exact_max_nodes: p.atsp_exact_max_nodes as usize,
        iteration_budget: p.atsp_heuristic_iterations as usize,
    };
    // What a frame reveals around where it is taken: the footprint's inscribed circle
    // (the gain and FUEL planners' coverage, whatever the heading).
    let (width_m, height_m) = config.camera.footprint_m(config.vehicle.altitude_m);
    let view_radius_m = (width_m.min(height_m) / 2.0) as f32;
    match p.name.as_str() {
        "halo" => Ok(Box::new(HaloPlanner::new(p))),
        name @ ("gain" | "gain-blind") => Ok(Box::new(GainPlanner::new(GainParams {
            view_radius_m,
            peak_threshold: p.gain_peak_threshold as f32,
            peak_floor: p.gain_peak_floor as f32,
            peak_margin: p.gain_peak_margin as f32,
            relevancy_weight: p.gain_relevancy_weight as f32,
            near_radius_m: p.gain_near_radius_m as f32,
            slack_m: p.gain_slack_m as f32,
            switch_ratio: p.gain_switch_ratio as f32,
            visited_radius_m: p.gain_visited_radius_m as f32,
            turn_weight: p.gain_turn_weight as f32,
            min_distance_m,
            track_radius_m,
            uses_language: name == "gain",
        }))),
        "coverage" => {
            let (width_m, _) = config.camera.footprint_m(config.vehicle.altitude_m);
            Ok(Box::new(baselines::CoveragePlanner::new(
                width_m as f32,
                p.coverage_overlap as f32,
            )))
        }
        "frontier" => Ok(Box::new(baselines::FrontierPlanner::new(
            min_distance_m,
            track_radius_m,
        ))),
        "fuel" => Ok(Box::new(baselines::FuelPlanner::new(
            baselines::FuelParams {
                view_radius_m,
                max_speed_mps: config.vehicle.max_speed_mps as f32,
                max_yaw_rate_dps: p.fuel_max_yaw_rate_dps as f32,
                viewpoints_per_cluster: p.fuel_viewpoints_per_cluster as usize,
                refine_clusters: p.fuel_refine_clusters as usize,
                min_distance_m,
                replan_m: p.fuel_replan_m as f32,
            },
            solver,
        ))),
        "fuel-simple" => Ok(Box::new(baselines::FuelSimplePlanner::new(
            min_distance_m,
            p.local_replan_m as f32,
            solver,
        ))),
        "vlfm" => Ok(Box::new(baselines::VlfmPlanner::new(
            baselines::VlfmParams {
                detect_threshold: p.vlfm_detect_threshold as f32,
                waypoint_radius_m: p.vlfm_waypoint_radius_m as f32,
                hysteresis: p.vlfm_hysteresis as f32,
                visited_radius_m: p.vlfm_visited_radius_m as f32,
                min_distance_m,
                track_radius_m,
            },
        ))),
        "vlfm-simple" => Ok(Box::new(baselines::VlfmSimplePlanner::new(
            p.vlfm_radius_m as f32,
            p.vlfm_hysteresis as f32,
            min_distance_m,
            track_radius_m,
        ))),
        other => Err(Error::Planner(format!(
            "no planner {other:?}; available: {:?}",
            crate::config::PLANNERS
        ))),
    }
}
