//! A simplified VLFM (`vlfm-simple`; the faithful one, with VLFM's value map, is `vlfm`):
//! each frontier is scored by the median relevancy of the known cells within `radius_m` of its
//! cells; the highest score wins, with no distance term, and the previous frontier is kept
//! unless another beats it by more than `hysteresis`.

use crate::Error;
use crate::mapping::{FrontierCluster, RelevancyGrid, SemanticMap};
use crate::planning::regions::distance;
use crate::planning::tour::{candidate_clusters, same_cluster};
use crate::planning::{LocalPlan, Planner, PlannerInput, Route};

#[derive(Debug)]
pub struct VlfmSimplePlanner {
    radius_m: f32,
    hysteresis: f32,
    min_distance_m: f32,
    track_radius_m: f32,
    target_m: Option<[f32; 2]>,
}

impl VlfmSimplePlanner {
    pub fn new(radius_m: f32, hysteresis: f32, min_distance_m: f32, track_radius_m: f32) -> Self {
        Self {
            radius_m,
            hysteresis,
            min_distance_m,
            track_radius_m,
            target_m: None,
        }
    }
}

/// Median relevancy of the known cells within `radius_m` of any of the cluster's cells
/// (0 when none is known).
pub fn frontier_score(
    cluster: &FrontierCluster,
    map: &SemanticMap,
    relevancy: &RelevancyGrid,
    radius_m: f32,
) -> f32 {
    let g = map.geometry();
    let r = (radius_m / g.cell_size).floor() as i64;
    let r2 = (radius_m / g.cell_size).powi(2);
    let b = &cluster.bbox;
    let x0 = (i64::from(b.min_x) - r).max(0);
    let y0 = (i64::from(b.min_y) - r).max(0);
    let x1 = (i64::from(b.max_x) + r).min(i64::from(g.width) - 1);
    let y1 = (i64::from(b.max_y) + r).min(i64::from(g.height) - 1);
    let w = (x1 - x0 + 1) as usize;
    let mut seen = vec![false; w * (y1 - y0 + 1) as usize];
    let mut values = Vec::new();
    for &(cx, cy) in &cluster.cells {
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (i64::from(cx) + dx, i64::from(cy) + dy);
                if x < x0 || x > x1 || y < y0 || y > y1 || (dx * dx + dy * dy) as f32 > r2 {
                    continue;
                }
                let k = (y - y0) as usize * w + (x - x0) as usize;
                if seen[k] {
                    continue;
                }
                seen[k] = true;
                if map.is_known(x as u32, y as u32) {
                    values.push(relevancy.at(x as u32, y as u32));
                }
            }
        }
    }
    median(&mut values)
}

fn median(values: &mut [f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    let (_, upper, _) = values.select_nth_unstable_by(mid, f32::total_cmp);
    let upper = *upper;
    if values.len() % 2 == 1 {
        upper
    } else {
        let lower = values[..mid].iter().copied().fold(f32::MIN, f32::max);
        0.5 * (lower + upper)
    }
}

impl Planner for VlfmSimplePlanner {
    fn name(&self) -> &'static str {
        "vlfm-simple"
    }

    fn reset(&mut self) {
        self.target_m = None;
    }

    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error> {
        let clusters: Vec<&FrontierCluster> =
            candidate_clusters(input, self.min_distance_m).collect();
        let scored: Vec<(f32, &FrontierCluster)> = clusters
            .iter()
            .map(|c| {
                let score = frontier_score(c, input.map, input.relevancy, self.radius_m);
                (score, *c)
            })
            .collect();
        // Exact ties (typically: nothing relevant seen yet) go to the nearer frontier, then the
        // older id, so the choice is deterministic; the score itself has no distance term.
        let best = scored.iter().max_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then_with(|| {
                    distance(b.1.centroid_m, input.vehicle_m)
                        .total_cmp(&distance(a.1.centroid_m, input.vehicle_m))
                })
                .then(b.1.id.cmp(&a.1.id))
        });
        let Some(&(best_score, best)) = best else {
            self.target_m = None;
            return Ok(LocalPlan::Exhausted("no frontier left".to_owned()));
        };
        let previous = self
            .target_m
            .filter(|_| !input.route_done)
            .and_then(|t| same_cluster(&clusters, t, self.track_radius_m))
            .and_then(|c| scored.iter().find(|(_, s)| s.id == c.id).copied());
        if let Some((previous_score, _)) = previous
            && best_score <= previous_score + self.hysteresis
        {
            return Ok(LocalPlan::Keep);
        }
        self.target_m = Some(best.centroid_m);
        Ok(LocalPlan::Route(Route {
            waypoints_m: vec![best.centroid_m],
            region: None,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&mut []), 0.0);
    }
}
