//! HALO's hierarchical planner: a global step picks a region by utility / distance, a local
//! step tours the region's frontiers (open-path ATSP from the vehicle) or flies straight to
//! an exploitation region's centre.

use std::collections::BTreeSet;

use super::atsp::SolverOptions;
use super::regions::{RegionKind, RegionLattice, RegionParams, choose_region, distance};
use super::tour::open_tour;
use super::{LocalPlan, Planner, PlannerInput, Region, Route};
use crate::Error;
use crate::config::PlannerConfig;
use crate::mapping::FrontierCluster;

/// Counts as "still nothing relevant" so zero-utility regions are ranked by distance alone.
const TIE_UTILITY: f32 = 1e-3;

#[derive(Debug)]
pub struct HaloPlanner {
    regions: RegionParams,
    frontier_relevancy: f32,
    frontier_min_distance_m: f32,
    global_replan_m: f32,
    local_replan_m: f32,
    solver: SolverOptions,
    target: Option<Region>,
    global_planned_at: Option<[f32; 2]>,
    local_planned_at: Option<[f32; 2]>,
    planned_for: Option<(u32, u32)>,
    visited_exploits: BTreeSet<(u32, u32)>,
    exhausted: Option<String>,
}

impl HaloPlanner {
    pub fn new(config: &PlannerConfig) -> Self {
        Self {
            regions: RegionParams {
                region_size_m: config.region_size_m as f32,
                utility_floor: config.utility_floor as f32,
                exploit_threshold: config.exploit_threshold as f32,
            },
            frontier_relevancy: config.frontier_relevancy as f32,
            frontier_min_distance_m: config.frontier_min_distance_m as f32,
            global_replan_m: config.global_replan_m as f32,
            local_replan_m: config.local_replan_m as f32,
            solver: SolverOptions {
                exact_max_nodes: config.atsp_exact_max_nodes as usize,
                iteration_budget: config.atsp_heuristic_iterations as usize,
            },
            target: None,
            global_planned_at: None,
            local_planned_at: None,
            planned_for: None,
            visited_exploits: BTreeSet::new(),
            exhausted: None,
        }
    }

    fn choose(&mut self, input: &PlannerInput<'_>) {
        let lattice = RegionLattice::new(input.map, self.regions.region_size_m);
        let mut candidates =
            lattice.candidates(input.map, input.relevancy, input.frontiers, &self.regions);
        candidates.retain(|r| {
            !(r.kind == RegionKind::Exploit && self.visited_exploits.contains(&r.index))
        });
        self.global_planned_at = Some(input.vehicle_m);
        match choose_region(&candidates, input.vehicle_m, TIE_UTILITY) {
            Some(k) => {
                self.target = Some(candidates.swap_remove(k));
                self.exhausted = None;
            }
            None => {
                self.target = None;
                self.exhausted = Some(if input.map.known_cells() == 0 {
                    "the map is empty".to_owned()
                } else {
                    "no frontier left and no unvisited region above the exploitation threshold"
                        .to_owned()
                });
            }
        }
    }

    /// The target's frontier clusters worth touring: mean relevancy above the threshold (all
    /// of them if none is), minus those the vehicle is already on.
    fn tour_stops(&self, input: &PlannerInput<'_>, region: &Region) -> Vec<[f32; 2]> {
        let lattice = RegionLattice::new(input.map, self.regions.region_size_m);
        let in_region: Vec<&FrontierCluster> = input
            .frontiers
            .iter()
            .filter(|c| {
                input
                    .map
                    .cell_of(c.centroid_m[0], c.centroid_m[1])
                    .is_some_and(|(ix, iy)| lattice.region_of_cell(ix, iy) == region.index)
            })
            .collect();
        let mean_relevancy = |c: &FrontierCluster| {
            let sum: f32 = c
                .cells
                .iter()
                .map(|&(ix, iy)| input.relevancy.at(ix, iy))
                .sum();
            sum / c.cells.len().max(1) as f32
        };
        let relevant: Vec<&FrontierCluster> = in_region
            .iter()
            .copied()
            .filter(|c| mean_relevancy(c) > self.frontier_relevancy)
            .collect();
        let kept = if relevant.is_empty() {
            in_region
        } else {
            relevant
        };
        kept.iter()
            .map(|c| c.centroid_m)
            .filter(|p| distance(*p, input.vehicle_m) >= self.frontier_min_distance_m)
            .collect()
    }
}

impl Planner for HaloPlanner {
    fn name(&self) -> &'static str {
        "halo"
    }

    fn reset(&mut self) {
        self.target = None;
        self.global_planned_at = None;
        self.local_planned_at = None;
        self.planned_for = None;
        self.visited_exploits.clear();
        self.exhausted = None;
    }

    fn plan_global(&mut self, input: &PlannerInput<'_>) -> Result<(), Error> {
        let moved = self
            .global_planned_at
            .is_none_or(|p| distance(p, input.vehicle_m) >= self.global_replan_m);
        if self.target.is_none() || moved {
            self.choose(input);
        }
        Ok(())
    }

    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error> {
        for _attempt in 0..2 {
            let Some(region) = self.target.clone() else {
                self.choose(input);
                if let Some(reason) = &self.exhausted {
                    return Ok(LocalPlan::Exhausted(reason.clone()));
                }
                continue;
            };
            let replan = self.planned_for != Some(region.index)
                || input.route_done
                || self
                    .local_planned_at
                    .is_none_or(|p| distance(p, input.vehicle_m) >= self.local_replan_m);
            if !replan {
                return Ok(LocalPlan::Keep);
            }
            let waypoints_m = match region.kind {
                RegionKind::Exploit => {
                    if distance(region.centre_m, input.vehicle_m) < self.local_replan_m {
                        // Arrived and the task is still open: this region did not hold it.
                        self.visited_exploits.insert(region.index);
                        self.target = None;
                        continue;
                    }
                    vec![region.centre_m]
                }
                RegionKind::Explore => {
                    let stops = self.tour_stops(input, &region);
                    if stops.is_empty() {
                        self.target = None;
                        continue;
                    }
                    open_tour(input.vehicle_m, &stops, &self.solver)?
                }
            };
            self.planned_for = Some(region.index);
            self.local_planned_at = Some(input.vehicle_m);
            return Ok(LocalPlan::Route(Route {
                waypoints_m,
                region: Some(region),
            }));
        }
        Ok(LocalPlan::Keep)
    }

    fn target(&self) -> Option<&Region> {
        self.target.as_ref()
    }
}

#[cfg(test)]
#[path = "halo_tests.rs"]
mod tests;
