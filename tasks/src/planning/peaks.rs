//! Mapped places relevant enough to fly to before exploring further: the gain planner's
//! peaks and the detections VLFM navigates to.

use super::PlannerInput;
use super::regions::distance;

/// What counts as a peak worth flying to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakSearch<'a> {
    /// A known cell at least this relevant.
    pub threshold: f32,
    /// Places already flown to during this task.
    pub visited: &'a [[f32; 2]],
    /// Cells within this of a visited place are spent.
    pub visited_radius_m: f32,
    /// Added to the distance in the relevancy / distance score.
    pub slack_m: f32,
}

/// The best unvisited relevant known cell by relevancy / (distance + slack), on a 2-cell
/// stride (peaks are objects of several cells); its centre and score.
pub fn best_peak(input: &PlannerInput<'_>, search: &PeakSearch<'_>) -> Option<([f32; 2], f32)> {
    let map = input.map;
    let g = map.geometry();
    let mut best: Option<([f32; 2], f32)> = None;
    for iy in (0..g.height).step_by(2) {
        for ix in (0..g.width).step_by(2) {
            let r = input.relevancy.at(ix, iy);
            if r < search.threshold || !map.is_known(ix, iy) {
                continue;
            }
            let p = map.cell_centre(ix, iy);
            if search
                .visited
                .iter()
                .any(|v| distance(*v, p) < search.visited_radius_m)
            {
                continue;
            }
            let score = r / (distance(p, input.vehicle_m) + search.slack_m);
            if best.is_none_or(|(_, s)| score > s) {
                best = Some((p, score));
            }
        }
    }
    best
}

/// The relevancy at `quantile` of the known cells, on the same 2-cell stride as
/// [`best_peak`] (`None`: nothing known yet). `scratch` keeps its capacity between plans.
pub fn known_relevancy_quantile(
    input: &PlannerInput<'_>,
    quantile: f32,
    scratch: &mut Vec<f32>,
) -> Option<f32> {
    let map = input.map;
    let g = map.geometry();
    scratch.clear();
    for iy in (0..g.height).step_by(2) {
        for ix in (0..g.width).step_by(2) {
            if map.is_known(ix, iy) {
                scratch.push(input.relevancy.at(ix, iy));
            }
        }
    }
    if scratch.is_empty() {
        return None;
    }
    let k = ((scratch.len() - 1) as f32 * quantile.clamp(0.0, 1.0)).round() as usize;
    let (_, at, _) = scratch.select_nth_unstable_by(k, f32::total_cmp);
    Some(*at)
}

/// log(p / (1 - p)), finite at 0 and 1.
pub fn logit(p: f32) -> f32 {
    let p = p.clamp(1e-6, 1.0 - 1e-6);
    (p / (1.0 - p)).ln()
}

/// The inverse of [`logit`].
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}
