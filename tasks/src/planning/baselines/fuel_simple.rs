//! A simplified FUEL (`fuel-simple`; the faithful one is `fuel`): an open-path ATSP tour over
//! every frontier cluster's centroid with Euclidean costs (no viewpoints, no yaw, no local
//! refinement), replanned like HALO's local planner (after moving `local_replan_m`, or when
//! the tour is flown). Ignores the task.

use crate::Error;
use crate::planning::atsp::SolverOptions;
use crate::planning::regions::distance;
use crate::planning::tour::{candidate_clusters, open_tour};
use crate::planning::{LocalPlan, Planner, PlannerInput, Route};

#[derive(Debug)]
pub struct FuelSimplePlanner {
    min_distance_m: f32,
    replan_m: f32,
    solver: SolverOptions,
    planned_at: Option<[f32; 2]>,
}

impl FuelSimplePlanner {
    pub fn new(min_distance_m: f32, replan_m: f32, solver: SolverOptions) -> Self {
        Self {
            min_distance_m,
            replan_m,
            solver,
            planned_at: None,
        }
    }
}

impl Planner for FuelSimplePlanner {
    fn name(&self) -> &'static str {
        "fuel-simple"
    }

    fn reset(&mut self) {
        self.planned_at = None;
    }

    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error> {
        let replan = input.route_done
            || self
                .planned_at
                .is_none_or(|p| distance(p, input.vehicle_m) >= self.replan_m);
        if !replan {
            return Ok(LocalPlan::Keep);
        }
        let stops: Vec<[f32; 2]> = candidate_clusters(input, self.min_distance_m)
            .map(|c| c.centroid_m)
            .collect();
        if stops.is_empty() {
            self.planned_at = None;
            return Ok(LocalPlan::Exhausted("no frontier left".to_owned()));
        }
        self.planned_at = Some(input.vehicle_m);
        Ok(LocalPlan::Route(Route {
            waypoints_m: open_tour(input.vehicle_m, &stops, &self.solver)?,
            region: None,
        }))
    }
}
