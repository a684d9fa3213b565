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
