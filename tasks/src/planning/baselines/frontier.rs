//! Frontier baseline (Yamauchi 1997): fly to the nearest frontier cluster; on arrival, or once
//! that frontier is gone, pick the nearest again. Ignores the task.

use crate::Error;
use crate::mapping::FrontierCluster;
use crate::planning::regions::distance;
use crate::planning::tour::{candidate_clusters, same_cluster};
use crate::planning::{LocalPlan, Planner, PlannerInput, Route};

#[derive(Debug)]
pub struct FrontierPlanner {
    min_distance_m: f32,
    /// A cluster whose centroid moved less than this is still the target.
    track_radius_m: f32,
    target_m: Option<[f32; 2]>,
}

impl FrontierPlanner {
    pub fn new(min_distance_m: f32, track_radius_m: f32) -> Self {
        Self {
            min_distance_m,
            track_radius_m,
            target_m: None,
        }
    }
}

/// The cluster nearest `from` by straight-line distance to its centroid (ties: oldest id).
pub fn nearest<'a>(
    clusters: &[&'a FrontierCluster],
    from: [f32; 2],
) -> Option<&'a FrontierCluster> {
    clusters.iter().copied().min_by(|a, b| {
        distance(a.centroid_m, from)
            .total_cmp(&distance(b.centroid_m, from))
            .then(a.id.cmp(&b.id))
    })
}

impl Planner for FrontierPlanner {
    fn name(&self) -> &'static str {
        "frontier"
    }

    fn reset(&mut self) {
        self.target_m = None;
    }

    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error> {
        let clusters: Vec<&FrontierCluster> =
            candidate_clusters(input, self.min_distance_m).collect();
        if let Some(target) = self.target_m
            && !input.route_done
            && same_cluster(&clusters, target, self.track_radius_m).is_some()
        {
            return Ok(LocalPlan::Keep);
        }
        let Some(next) = nearest(&clusters, input.vehicle_m) else {
            self.target_m = None;
            return Ok(LocalPlan::Exhausted("no frontier left".to_owned()));
        };
        self.target_m = Some(next.centroid_m);
        Ok(LocalPlan::Route(Route {
            waypoints_m: vec![next.centroid_m],
            region: None,
        }))
    }
}
