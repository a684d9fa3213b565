//! VLFM (Yokoyama et al., ICRA 2024), the faithful baseline (`vlfm`; the earlier simplified
//! one is `vlfm-simple`), on the 2-D map:
//!
//! - A value map of its own ([`ValueMap`]): every fused frame's image-level score is spread
//!   over the cells the frame saw, each weighted by VLFM's field-of-view confidence
//!   (cos^2 of the angle from the optical axis, remapped onto [0.25, 1]) and fused by
//!   confidence. VLFM scores a frame with BLIP-2's image-text matching against its prompt;
//!   here it is the cosine of the task's text embedding with the frame's mean patch feature
//!   (our encoder's image-level embedding).
//! - Each frontier's value is the value map's highest within `waypoint_radius_m` of its
//!   midpoint (the cluster cell nearest its centroid); the highest-valued frontier is flown to,
//!   with no distance term. The one being flown to is kept while its value has not fallen by
//!   more than `hysteresis` since it was chosen (VLFM's "sticking to the last point").
//! - VLFM flies to the target once its object detector fires; our stand-in for the detector
//!   is a mapped cell whose relevancy reaches `detect_threshold`.
//!
//! VLFM is one task per episode; here a new task starts the value map again from the frames
//! kept so far, scored against the new task (as VLFM would, had it kept its images).
//! Not reproduced: its acyclic enforcer (a guard against oscillating between two frontiers)
//! and its point-goal navigation policy (waypoints are flown straight).

use super::vlfm_value::{ValueMap, image_score};
use crate::Error;
use crate::mapping::{FrameView, FrontierCluster};
use crate::planning::peaks::{PeakSearch, best_peak};
use crate::planning::regions::distance;
use crate::planning::tour::{candidate_clusters, same_cluster};
use crate::planning::{LocalPlan, Planner, PlannerInput, Route};

/// The planner's knobs (`planner.vlfm_*` in the config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VlfmParams {
    /// A mapped cell at least this relevant is a detection of the target.
    pub detect_threshold: f32,
    /// A frontier's value is the highest within this of its midpoint.
    pub waypoint_radius_m: f32,
    /// The frontier being flown to is kept unless its value falls by more than this.
    pub hysteresis: f32,
    /// A detection within this of one already flown to is spent.
    pub visited_radius_m: f32,
    pub min_distance_m: f32,
    pub track_radius_m: f32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    Detection([f32; 2]),
    Frontier { at: [f32; 2], value: f32 },
}

#[derive(Debug)]
pub struct VlfmPlanner {
    params: VlfmParams,
    /// Every frame fused so far (the value map is rebuilt from them for a new task).
    views: Vec<FrameView>,
    /// How many of `views` the value map holds.
    fused: usize,
    values: Option<ValueMap>,
    target: Option<Target>,
    visited: Vec<[f32; 2]>,
}

impl VlfmPlanner {
    pub fn new(params: VlfmParams) -> Self {
        Self {
            params,
            views: Vec::new(),
            fused: 0,
            values: None,
            target: None,
            visited: Vec::new(),
        }
    }

    /// Folds the frames not yet in the value map into it, scored against the current task.
    fn update_values(&mut self, input: &PlannerInput<'_>) {
        let cells = input.map.geometry().cell_count();
        let values = match &mut self.values {
            Some(v) if v.cells() == cells => v,
            slot => {
                self.fused = 0;
                slot.insert(ValueMap::new(cells))
            }
        };
        let task = input.relevancy.task();
        for view in &self.views[self.fused..] {
            if let Some(score) = image_score(task, &view.embedding) {
                values.fuse(view, score);
            }
        }
        self.fused = self.views.len();
    }

    /// The value map's highest within `waypoint_radius_m` of the cluster's midpoint.
    fn frontier_value(&self, input: &PlannerInput<'_>, cluster: &FrontierCluster) -> f32 {
        let Some(values) = &self.values else {
            return 0.0;
        };
        let g = input.map.geometry();
        let Some(&(mx, my)) = cluster.cells.iter().min_by(|a, b| {
            let da = distance(input.map.cell_centre(a.0, a.1), cluster.centroid_m);
            let db = distance(input.map.cell_centre(b.0, b.1), cluster.centroid_m);
            da.total_cmp(&db).then(a.cmp(b))
        }) else {
            return 0.0;
        };
        let r = (self.params.waypoint_radius_m / g.cell_size).floor() as i64;
        let r2 = (self.params.waypoint_radius_m / g.cell_size).powi(2);
        let mut best = f32::NEG_INFINITY;
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (i64::from(mx) + dx, i64::from(my) + dy);
                if x < 0
                    || y < 0
                    || x >= i64::from(g.width)
                    || y >= i64::from(g.height)
                    || (dx * dx + dy * dy) as f32 > r2
                {
                    continue;
                }
                let k = y as usize * g.width as usize + x as usize;
                if values.confidence(k) > 0.0 {
                    best = best.max(values.value(k));
                }
            }
        }
        if best.is_finite() { best } else { 0.0 }
    }

    fn route_to(&mut self, target: Target, at: [f32; 2]) -> LocalPlan {
        self.target = Some(target);
        LocalPlan::Route(Route {
            waypoints_m: vec![at],
            region: None,
        })
    }

    fn detection(&self, input: &PlannerInput<'_>) -> Option<[f32; 2]> {
        let search = PeakSearch {
            threshold: self.params.detect_threshold,
            visited: &self.visited,
            visited_radius_m: self.params.visited_radius_m,
            slack_m: self.params.min_distance_m,
        };
        best_peak(input, &search).map(|(at, _)| at)
    }
}

impl Planner for VlfmPlanner {
    fn name(&self) -> &'static str {
        "vlfm"
    }

    fn reset(&mut self) {
        self.values = None;
        self.fused = 0;
        self.target = None;
        self.visited.clear();
    }

    fn wants_views(&self) -> bool {
        true
    }

    fn observe(&mut self, view: FrameView) {
        if !view.cells.is_empty() {
            self.views.push(view);
        }
    }

    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error> {
        let p = self.params;
        self.update_values(input);
        // A detection reached and the task still open: it was not the target.
        if let Some(Target::Detection(at)) = self.target
            && (input.route_done || distance(at, input.vehicle_m) < p.min_distance_m)
        {
            self.visited.push(at);
            self.target = None;
        }
        if let Some(at) = self.detection(input) {
            return Ok(match self.target {
                Some(Target::Detection(current)) if distance(current, at) < p.visited_radius_m => {
                    LocalPlan::Keep
                }
                _ => self.route_to(Target::Detection(at), at),
            });
        }
        let clusters: Vec<&FrontierCluster> = candidate_clusters(input, p.min_distance_m).collect();
        if let Some(Target::Frontier { at, value }) = self.target
            && !input.route_done
            && let Some(current) = same_cluster(&clusters, at, p.track_radius_m)
        {
            let now = self.frontier_value(input, current);
            if now + p.hysteresis > value {
                self.target = Some(Target::Frontier { at, value: now });
                return Ok(LocalPlan::Keep);
            }
        }
        // Exact ties (nothing relevant seen yet) go to the nearer frontier, then the older id,
        // so the choice is deterministic; the value itself has no distance term.
        let best = clusters
            .iter()
            .map(|c| (self.frontier_value(input, c), *c))
            .max_by(|a, b| {
                a.0.total_cmp(&b.0)
                    .then_with(|| {
                        distance(b.1.centroid_m, input.vehicle_m)
                            .total_cmp(&distance(a.1.centroid_m, input.vehicle_m))
                    })
                    .then(b.1.id.cmp(&a.1.id))
            });
        let Some((value, best)) = best else {
            self.target = None;
            return Ok(LocalPlan::Exhausted(
                "no frontier left and no detection".to_owned(),
            ));
        };
        let at = best.centroid_m;
        Ok(self.route_to(Target::Frontier { at, value }, at))
    }
}

#[cfg(test)]
#[path = "vlfm_tests.rs"]
mod tests;
