//! Where to fly next. One [`Planner`] trait, chosen by name; HALO's hierarchical planner
//! ([`HaloPlanner`]: regions, then an ATSP tour over the chosen region's frontiers) is the
//! default, the baselines of the experiments implement the same trait.

pub mod atsp;
mod halo;
mod regions;

use serde::Serialize;

pub use halo::HaloPlanner;
pub use regions::{Region, RegionKind, RegionLattice, RegionParams, choose_region, distance};

use crate::Error;
use crate::config::PlannerConfig;
use crate::mapping::{FrontierCluster, RelevancyGrid, SemanticMap};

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
    /// The slow, global step (fixed rate).
    fn plan_global(&mut self, input: &PlannerInput<'_>) -> Result<(), Error>;
    /// The fast, local step.
    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error>;
    /// The region currently targeted, for display.
    fn target(&self) -> Option<&Region>;
}

/// The planner called `config.name`.
pub fn planner_by_name(config: &PlannerConfig) -> Result<Box<dyn Planner>, Error> {
    match config.name.as_str() {
        "halo" => Ok(Box::new(HaloPlanner::new(config))),
        other => Err(Error::Planner(format!(
            "planner {other:?} is not built yet; available: \"halo\""
        ))),
    }
}
