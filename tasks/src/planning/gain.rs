//! Relevancy-weighted view gain: halo-rs's own planner (issue 21), not HALO's.
//!
//! Two facts from the simulator's signal metric shaped it. Before a goal is in view the
//! relevancy map barely points at it (goal-direction AUC about 0.5 on the easy missions), so
//! exploring must be efficient on its own: each frontier is worth the unknown ground a
//! camera footprint centred on it would reveal, per metre flown to it, the way a sweep pays
//! (no detours for small frontiers). And once something relevant is mapped, the planners
//! that tour frontiers (HALO's exploration regions included) keep touring: a mapped goal is
//! flown to only when its region has no frontier left. Here a mapped peak of relevancy is
//! flown to at once, and the relevancy near a frontier multiplies its worth, so a signal,
//! where there is one, steers the search.
//!
//! Each plan: among the known cells relevant enough to be a peak and not visited, the best
//! relevancy / distance is the target; else the frontier cluster with
//! the highest gain x (1 + `relevancy_weight` x nearby relevancy) / (distance + `slack_m`).
//! The current target is kept until it is reached, gone, or beaten by `switch_ratio`.
//!
//! A peak is a cell at `peak_threshold`, or one that stands out from the mapped ground: at
//! least `peak_floor`, and `peak_margin` above the known cells' 90th percentile in log-odds.
//! The second rule is for the user's words: a paraphrase moves every cosine with the task
//! together, so a goal asked as "the soccer arena" peaks at 0.5 instead of 0.93 while the
//! ground around it falls as far, and only its contrast with that ground stays. A place
//! flown to that was not the goal raises that bar to its own relevancy: where the goal has
//! look-alikes (every car stands out from the road when a blue one is asked for in other
//! words), only a place more relevant than the look-alike already seen is worth a detour.
//!
//! `gain-blind` is the same planner with the task taken out (no peaks, no relevancy weight):
//! the ablation that says how much of Gain's competitive ratio the language earns and how
//! much its way of exploring does.

use super::peaks::{PeakSearch, best_peak, known_relevancy_quantile, logit, sigmoid};
use super::regions::distance;
use super::tour::{candidate_clusters, same_cluster};
use super::view::unknown_within;
use super::{LocalPlan, Planner, PlannerInput, Route};
use crate::Error;
use crate::mapping::{FrontierCluster, RelevancyGrid, SemanticMap};

/// The planner's knobs (`planner.gain_*` in the config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainParams {
    /// Radius of the ground a frame reveals around where it is taken (half the footprint's
    /// shorter side: the camera's heading does not matter).
    pub view_radius_m: f32,
    /// A mapped cell at least this relevant is flown to before any frontier.
    pub peak_threshold: f32,
    /// Below `peak_threshold`, a cell this relevant is a peak when it stands out from the
    /// mapped ground by `peak_margin` and from the look-alikes flown to (at
    /// `peak_threshold` the rule is off).
    pub peak_floor: f32,
    /// Log-odds above the known cells' 90th percentile of relevancy that make a cell stand out.
    pub peak_margin: f32,
    /// How much nearby relevancy multiplies a frontier's gain.
    pub relevancy_weight: f32,
    /// Known cells this close to a frontier's cells make its nearby relevancy (their mean).
    pub near_radius_m: f32,
    /// Added to every distance: a frontier next to the vehicle is not worth infinitely more.
    pub slack_m: f32,
    /// Another target must score this many times the current one's to take over.
    pub switch_ratio: f32,
    /// Peaks within this of a place already flown to are spent.
    pub visited_radius_m: f32,
    /// A frontier behind the vehicle's heading has its score divided by 1 + this
    /// (beside it, by 1 + half of this): a sweep does not turn back for what it can take later.
    pub turn_weight: f32,
    pub min_distance_m: f32,
    pub track_radius_m: f32,
    /// `false`: the ablation `gain-blind`, which never reads the relevancy.
    pub uses_language: bool,
}

/// The mapped ground a peak must stand out from. Whatever the task, most known cells are
/// ground, trees, roofs and roads; the 90th percentile sits among them even when a large
/// goal (a stadium from above) already fills several percent of the map.
const BACKGROUND_QUANTILE: f32 = 0.9;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    Peak([f32; 2]),
    Frontier([f32; 2]),
}

impl Target {
    fn at(self) -> [f32; 2] {
        match self {
            Target::Peak(p) | Target::Frontier(p) => p,
        }
    }
}

#[derive(Debug)]
pub struct GainPlanner {
    params: GainParams,
    target: Option<Target>,
    /// Peaks flown to during this task.
    visited: Vec<[f32; 2]>,
    /// The highest relevancy of a peak flown to during this task that was not the goal.
    spent_relevancy: f32,
    /// The known cells' relevancies, reused by every plan.
    scratch: Vec<f32>,
    /// Unit direction of the last route set, from where the vehicle was then.
    heading: Option<[f32; 2]>,
}

impl GainPlanner {
    pub fn new(params: GainParams) -> Self {
        Self {
            params,
            target: None,
            visited: Vec::new(),
            spent_relevancy: 0.0,
            scratch: Vec::new(),
            heading: None,
        }
    }

    /// Below the absolute threshold, the relevancy that makes a known cell stand out from
    /// this plan's map and from the places already flown to (`None`: the rule is off,
    /// nothing is known, or a place flown to was at the threshold).
    fn standing_out(&mut self, input: &PlannerInput<'_>) -> Option<f32> {
        let p = self.params;
        // The floor and the look-alikes bound the answer from below: at the threshold
        // already, the map need not be scanned.
        let bar = p.peak_floor.max(self.spent_relevancy.next_up());
        if bar >= p.peak_threshold {
            return None;
        }
        let ground = known_relevancy_quantile(input, BACKGROUND_QUANTILE, &mut self.scratch)?;
        let threshold = sigmoid(logit(ground) + p.peak_margin).max(bar);
        (threshold < p.peak_threshold).then_some(threshold)
    }

    /// The peak to fly to: among the cells at the absolute threshold if there are any (a
    /// nearer place that only stands out must not pull the vehicle off a clear one), else
    /// among those that stand out.
    fn next_peak(&mut self, input: &PlannerInput<'_>) -> Option<([f32; 2], f32)> {
        if !self.params.uses_language {
            return None;
        }
        if let Some(peak) = best_peak(input, &self.peak_search(self.params.peak_threshold)) {
            return Some(peak);
        }
        let threshold = self.standing_out(input)?;
        best_peak(input, &self.peak_search(threshold))
    }

    fn peak_search(&self, threshold: f32) -> PeakSearch<'_> {
        PeakSearch {
            threshold,
            visited: &self.visited,
            visited_radius_m: self.params.visited_radius_m,
            slack_m: self.params.slack_m,
        }
    }

    fn frontier_score(&self, input: &PlannerInput<'_>, cluster: &FrontierCluster) -> f32 {
        let gain = unknown_within(input.map, cluster.centroid_m, self.params.view_radius_m);
        let near = if self.params.uses_language {
            mean_relevancy_near(
                cluster,
                input.map,
                input.relevancy,
                self.params.near_radius_m,
            )
        } else {
            0.0
        };
        gain as f32 * (1.0 + self.params.relevancy_weight * near)
            / (distance(cluster.centroid_m, input.vehicle_m) + self.params.slack_m)
            / (1.0 + self.params.turn_weight * self.turn(input.vehicle_m, cluster.centroid_m))
    }

    fn best_frontier<'a>(
        &self,
        input: &PlannerInput<'_>,
        clusters: &[&'a FrontierCluster],
    ) -> Option<(&'a FrontierCluster, f32)> {
        clusters
            .iter()
            .map(|c| (*c, self.frontier_score(input, c)))
            .filter(|(_, s)| *s > 0.0)
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.id.cmp(&a.0.id)))
    }

    /// How far going to `to` turns from the heading: 0 ahead, 1 behind (0 with no heading).
    fn turn(&self, from: [f32; 2], to: [f32; 2]) -> f32 {
        match (self.heading, unit(from, to)) {
            (Some(h), Some(d)) => (1.0 - (h[0] * d[0] + h[1] * d[1])) / 2.0,
            _ => 0.0,
        }
    }

    fn route_to(&mut self, vehicle_m: [f32; 2], target: Target) -> LocalPlan {
        self.target = Some(target);
        if let Some(d) = unit(vehicle_m, target.at()) {
            self.heading = Some(d);
        }
        LocalPlan::Route(Route {
            waypoints_m: vec![target.at()],
            region: None,
        })
    }
}

/// The unit vector from `from` to `to` (`None` closer than a metre).
fn unit(from: [f32; 2], to: [f32; 2]) -> Option<[f32; 2]> {
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let d = (dx * dx + dy * dy).sqrt();
    (d >= 1.0).then(|| [dx / d, dy / d])
}

/// The relevancy of the cell under `at` (0 off the map).
fn relevancy_at(input: &PlannerInput<'_>, at: [f32; 2]) -> f32 {
    input
        .map
        .cell_of(at[0], at[1])
        .map_or(0.0, |(ix, iy)| input.relevancy.at(ix, iy))
}

/// Mean relevancy of the known cells within `radius_m` of the cluster's bounding box.
fn mean_relevancy_near(
    cluster: &FrontierCluster,
    map: &SemanticMap,
    relevancy: &RelevancyGrid,
    radius_m: f32,
) -> f32 {
    let g = map.geometry();
    let r = (radius_m / g.cell_size).ceil() as u32;
    let b = &cluster.bbox;
    let (x0, y0) = (b.min_x.saturating_sub(r), b.min_y.saturating_sub(r));
    let x1 = (b.max_x + r).min(g.width - 1);
    let y1 = (b.max_y + r).min(g.height - 1);
    let (mut sum, mut n) = (0.0f32, 0u32);
    for y in y0..=y1 {
        for x in x0..=x1 {
            if map.is_known(x, y) {
                sum += relevancy.at(x, y);
                n += 1;
            }
        }
    }
    if n == 0 { 0.0 } else { sum / n as f32 }
}

impl Planner for GainPlanner {
    fn name(&self) -> &'static str {
        if self.params.uses_language {
            "gain"
        } else {
            "gain-blind"
        }
    }

    fn reset(&mut self) {
        self.target = None;
        self.visited.clear();
        self.spent_relevancy = 0.0;
        self.heading = None;
    }

    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error> {
        let p = self.params;
        // A peak reached and the task still open: it was not the goal.
        if let Some(Target::Peak(at)) = self.target
            && (input.route_done || distance(at, input.vehicle_m) < p.visited_radius_m)
        {
            self.visited.push(at);
            self.spent_relevancy = self.spent_relevancy.max(relevancy_at(input, at));
            self.target = None;
        }
        if let Some(peak) = self.next_peak(input) {
            return Ok(match self.target {
                Some(Target::Peak(at)) if distance(at, peak.0) < p.visited_radius_m => {
                    LocalPlan::Keep
                }
                _ => self.route_to(input.vehicle_m, Target::Peak(peak.0)),
            });
        }
        let clusters: Vec<&FrontierCluster> = candidate_clusters(input, p.min_distance_m).collect();
        let Some((best, best_score)) = self.best_frontier(input, &clusters) else {
            self.target = None;
            return Ok(LocalPlan::Exhausted(
                "no frontier with unknown ground beyond it and no relevant place left".to_owned(),
            ));
        };
        if let Some(Target::Frontier(at)) = self.target
            && !input.route_done
            && let Some(current) = same_cluster(&clusters, at, p.track_radius_m)
            && best_score <= p.switch_ratio * self.frontier_score(input, current)
        {
            return Ok(LocalPlan::Keep);
        }
        Ok(self.route_to(input.vehicle_m, Target::Frontier(best.centroid_m)))
    }
}

#[cfg(test)]
#[path = "gain_tests.rs"]
mod tests;
