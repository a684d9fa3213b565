//! Shared pieces of the frontier planners: which clusters are candidates, an open ATSP tour
//! over points, and following a target cluster across re-detections.

use super::PlannerInput;
use super::atsp::{CostMatrix, SolverOptions, solve_open_path};
use super::regions::distance;
use crate::Error;
use crate::mapping::FrontierCluster;

/// Clusters at least `min_distance_m` from the vehicle (those under it are being explored
/// already), in the map's order.
pub fn candidate_clusters<'a>(
    input: &PlannerInput<'a>,
    min_distance_m: f32,
) -> impl Iterator<Item = &'a FrontierCluster> {
    let vehicle = input.vehicle_m;
    input
        .frontiers
        .iter()
        .filter(move |c| distance(c.centroid_m, vehicle) >= min_distance_m)
}

/// Visiting order of `stops` on an open path from `from` (FUEL's formulation: node 0 is the
/// vehicle and every edge back into it is free, so the closed-tour solver ends anywhere).
pub fn open_tour(
    from: [f32; 2],
    stops: &[[f32; 2]],
    solver: &SolverOptions,
) -> Result<Vec<[f32; 2]>, Error> {
    let nodes: Vec<[f32; 2]> = std::iter::once(from).chain(stops.iter().copied()).collect();
    let costs = CostMatrix::from_fn(nodes.len(), |i, j| {
        if j == 0 {
            0.0
        } else {
            f64::from(distance(nodes[i], nodes[j]))
        }
    })
    .map_err(|e| Error::Planner(e.to_string()))?;
    let tour = solve_open_path(&costs, solver);
    Ok(tour.order.iter().skip(1).map(|&k| nodes[k]).collect())
}

/// The cluster that is "still" the one targeted at `target_m`: re-detection gives clusters
/// new ids and moves their centroids a little as their edges get explored, so the nearest
/// centroid within `within_m` counts as the same frontier.
pub fn same_cluster<'a>(
    clusters: &[&'a FrontierCluster],
    target_m: [f32; 2],
    within_m: f32,
) -> Option<&'a FrontierCluster> {
    clusters
        .iter()
        .copied()
        .map(|c| (distance(c.centroid_m, target_m), c))
        .filter(|(d, _)| *d <= within_m)
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)))
        .map(|(_, c)| c)
}
