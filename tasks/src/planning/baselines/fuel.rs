//! FUEL (Zhou et al., RA-L 2021) on the 2-D map, as its paper plans: viewpoints sampled
//! around each frontier cluster, a time cost with yaw, a global open tour over the clusters,
//! then a local refinement that picks one viewpoint for each of the next clusters of the
//! tour. Ignores the task.
//!
//! Adapted to a nadir camera at altitude, and said so: a viewpoint's coverage is the unknown
//! ground within the footprint's inscribed circle (FUEL counts the frontier cells its camera
//! frustum sees), and its yaw faces the cluster (FUEL's viewpoints look at their frontier);
//! with a nadir camera the yaw changes nothing the camera sees, but it is what FUEL's cost
//! charges, so it is charged here. The time cost of a move is
//! `max(distance / v_max, |yaw change| / yaw_rate_max)` (FUEL's eq. 4, without its
//! velocity-direction term, which needs the vehicle's velocity the planner does not see).

use std::f32::consts::PI;

use crate::Error;
use crate::mapping::{FrontierCluster, SemanticMap};
use crate::planning::atsp::{CostMatrix, SolverOptions, solve_open_path};
use crate::planning::regions::distance;
use crate::planning::tour::candidate_clusters;
use crate::planning::view::unknown_within;
use crate::planning::{LocalPlan, Planner, PlannerInput, Route};

/// FUEL's planning parameters (`planner.fuel_*` in the config, the vehicle's speed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuelParams {
    pub view_radius_m: f32,
    pub max_speed_mps: f32,
    pub max_yaw_rate_dps: f32,
    /// Viewpoints kept per cluster (the best-covering ones).
    pub viewpoints_per_cluster: usize,
    /// How many clusters of the global tour the local refinement optimises.
    pub refine_clusters: usize,
    pub min_distance_m: f32,
    pub replan_m: f32,
}

/// A place to look at a cluster from, and the yaw it faces it with.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Viewpoint {
    at: [f32; 2],
    yaw: f32,
    coverage: u32,
}

#[derive(Debug)]
pub struct FuelPlanner {
    params: FuelParams,
    solver: SolverOptions,
    planned_at: Option<[f32; 2]>,
    /// The heading the vehicle is assumed to hold: that of its last planned move.
    yaw: f32,
}

impl FuelPlanner {
    pub fn new(params: FuelParams, solver: SolverOptions) -> Self {
        Self {
            params,
            solver,
            planned_at: None,
            yaw: 0.0,
        }
    }

    /// Seconds from `a` at `yaw_a` to `b` at `yaw_b`.
    fn time(&self, a: [f32; 2], yaw_a: f32, b: [f32; 2], yaw_b: f32) -> f32 {
        let travel = distance(a, b) / self.params.max_speed_mps;
        let turn = yaw_difference(yaw_a, yaw_b).to_degrees() / self.params.max_yaw_rate_dps;
        travel.max(turn)
    }

    /// Viewpoints on two rings around the cluster's centroid (and the centroid itself), the
    /// best `viewpoints_per_cluster` by coverage, those covering nothing dropped.
    fn viewpoints(&self, map: &SemanticMap, cluster: &FrontierCluster) -> Vec<Viewpoint> {
        let c = cluster.centroid_m;
        let r = self.params.view_radius_m;
        let mut out: Vec<Viewpoint> = std::iter::once(c)
            .chain([0.5 * r, r].into_iter().flat_map(|ring| {
                (0..8).map(move |k| {
                    let a = k as f32 * PI / 4.0;
                    [c[0] + ring * a.cos(), c[1] + ring * a.sin()]
                })
            }))
            .filter(|p| map.cell_of(p[0], p[1]).is_some())
            .map(|at| Viewpoint {
                at,
                yaw: (c[1] - at[1]).atan2(c[0] - at[0]),
                coverage: unknown_within(map, at, r),
            })
            .filter(|v| v.coverage > 0)
            .collect();
        out.sort_by_key(|v| std::cmp::Reverse(v.coverage));
        out.truncate(self.params.viewpoints_per_cluster.max(1));
        out
    }

    /// The cheapest choice of one viewpoint per cluster along `order` (exhaustive: a few
    /// viewpoints over a few clusters).
    fn refine(&self, from: [f32; 2], layers: &[&Vec<Viewpoint>]) -> Vec<Viewpoint> {
        let mut best: Option<(f32, Vec<Viewpoint>)> = None;
        let sizes: Vec<usize> = layers.iter().map(|l| l.len()).collect();
        let combinations: usize = sizes.iter().product();
        for mut index in 0..combinations {
            let mut chosen = Vec::with_capacity(layers.len());
            for layer in layers {
                chosen.push(layer[index % layer.len()]);
                index /= layer.len();
            }
            let mut cost = 0.0;
            let (mut at, mut yaw) = (from, self.yaw);
            for v in &chosen {
                cost += self.time(at, yaw, v.at, v.yaw);
                (at, yaw) = (v.at, v.yaw);
            }
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, chosen));
            }
        }
        best.map(|(_, v)| v).unwrap_or_default()
    }
}

/// The smaller angle between two yaws, radians in [0, pi].
fn yaw_difference(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

impl Planner for FuelPlanner {
    fn name(&self) -> &'static str {
        "fuel"
    }

    fn reset(&mut self) {
        self.planned_at = None;
    }

    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error> {
        let replan = input.route_done
            || self
                .planned_at
                .is_none_or(|p| distance(p, input.vehicle_m) >= self.params.replan_m);
        if !replan {
            return Ok(LocalPlan::Keep);
        }
        let clusters: Vec<Vec<Viewpoint>> = candidate_clusters(input, self.params.min_distance_m)
            .map(|c| self.viewpoints(input.map, c))
            .filter(|v| !v.is_empty())
            .collect();
        if clusters.is_empty() {
            self.planned_at = None;
            return Ok(LocalPlan::Exhausted(
                "no frontier with unknown ground in view".to_owned(),
            ));
        }
        // The global tour: node 0 the vehicle, then each cluster's best viewpoint; time costs.
        let here = input.vehicle_m;
        let node = |k: usize| -> ([f32; 2], f32) {
            if k == 0 {
                (here, self.yaw)
            } else {
                let v = clusters[k - 1][0];
                (v.at, v.yaw)
            }
        };
        let costs = CostMatrix::from_fn(clusters.len() + 1, |i, j| {
            if j == 0 {
                return 0.0;
            }
            let ((a, ya), (b, yb)) = (node(i), node(j));
            f64::from(self.time(a, ya, b, yb))
        })
        .map_err(|e| Error::Planner(e.to_string()))?;
        let tour = solve_open_path(&costs, &self.solver);
        let next: Vec<&Vec<Viewpoint>> = tour
            .order
            .iter()
            .skip(1)
            .take(self.params.refine_clusters.max(1))
            .map(|&k| &clusters[k - 1])
            .collect();
        let refined = self.refine(here, &next);
        let Some(first) = refined.first() else {
            self.planned_at = None;
            return Ok(LocalPlan::Exhausted("no viewpoint left".to_owned()));
        };
        self.yaw = first.yaw;
        self.planned_at = Some(here);
        Ok(LocalPlan::Route(Route {
            waypoints_m: refined.iter().map(|v| v.at).collect(),
            region: None,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_differences_take_the_short_way_round() {
        assert!((yaw_difference(0.1, 2.0 * PI - 0.1) - 0.2).abs() < 1e-5);
        assert!((yaw_difference(PI, -PI)).abs() < 1e-5);
        assert!((yaw_difference(0.0, PI / 2.0) - PI / 2.0).abs() < 1e-6);
    }

    #[test]
    fn a_move_costs_the_longer_of_flying_and_turning() {
        let p = FuelPlanner::new(
            FuelParams {
                view_radius_m: 15.0,
                max_speed_mps: 5.0,
                max_yaw_rate_dps: 90.0,
                viewpoints_per_cluster: 3,
                refine_clusters: 3,
                min_distance_m: 2.0,
                replan_m: 2.0,
            },
            SolverOptions {
                exact_max_nodes: 8,
                iteration_budget: 100,
            },
        );
        // 10 m at 5 m/s: 2 s; a half turn at 90 deg/s: 2 s; a quarter turn: 1 s.
        assert!((p.time([0.0, 0.0], 0.0, [10.0, 0.0], 0.0) - 2.0).abs() < 1e-5);
        assert!((p.time([0.0, 0.0], 0.0, [1.0, 0.0], PI) - 2.0).abs() < 1e-5);
        assert!((p.time([0.0, 0.0], 0.0, [10.0, 0.0], PI / 2.0) - 2.0).abs() < 1e-5);
    }
}
