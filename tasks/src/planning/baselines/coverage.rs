//! Coverage baseline: a lawnmower survey that ignores the task. Fly to the nearest corner of
//! the world, then boustrophedon lanes spaced by the camera footprint width x (1 - overlap).

use crate::Error;
use crate::planning::regions::distance;
use crate::planning::{LocalPlan, Planner, PlannerInput, Route};

#[derive(Debug)]
pub struct CoveragePlanner {
    footprint_width_m: f32,
    overlap: f32,
    /// The sweep was handed to the vehicle for the current task.
    sent: bool,
}

impl CoveragePlanner {
    pub fn new(footprint_width_m: f32, overlap: f32) -> Self {
        Self {
            footprint_width_m,
            overlap,
            sent: false,
        }
    }

    pub fn lane_spacing_m(&self) -> f32 {
        self.footprint_width_m * (1.0 - self.overlap)
    }
}

/// The sweep over `[min, max]` starting from the corner nearest `from`. Lanes are inset by
/// half a footprint, so the first and last lanes' images end at the bounds instead of
/// wasting half an image outside them, and run along the longer side (fewer turns).
pub fn sweep(
    min: [f32; 2],
    max: [f32; 2],
    footprint_width_m: f32,
    spacing_m: f32,
    from: [f32; 2],
) -> Vec<[f32; 2]> {
    let along_y = max[1] - min[1] >= max[0] - min[0];
    // Work in (across, along) coordinates; swap back at the end.
    let (a, b) = if along_y { (0, 1) } else { (1, 0) };
    let inset = |lo: f32, hi: f32| {
        let half = (footprint_width_m * 0.5).min((hi - lo) * 0.5);
        (lo + half, hi - half)
    };
    let (across_lo, across_hi) = inset(min[a], max[a]);
    let (along_lo, along_hi) = inset(min[b], max[b]);
    let mut lanes = Vec::new();
    let mut x = across_lo;
    while x < across_hi - 1e-3 {
        lanes.push(x);
        x += spacing_m;
    }
    // The last lane sits on the far inset edge (closer than the spacing to its neighbour).
    lanes.push(across_hi);
    if from[a] - across_lo > across_hi - from[a] {
        lanes.reverse();
    }
    let mut forward = (from[b] - along_lo) <= (along_hi - from[b]);
    let mut points = Vec::with_capacity(lanes.len() * 2);
    for x in lanes {
        let (s, e) = if forward {
            (along_lo, along_hi)
        } else {
            (along_hi, along_lo)
        };
        points.push((x, s));
        points.push((x, e));
        forward = !forward;
    }
    points
        .into_iter()
        .map(|(across, along)| {
            let mut p = [0.0; 2];
            p[a] = across;
            p[b] = along;
            p
        })
        .collect()
}

impl Planner for CoveragePlanner {
    fn name(&self) -> &'static str {
        "coverage"
    }

    /// Coverage does not read the task: each task starts a new sweep from the nearest corner.
    fn reset(&mut self) {
        self.sent = false;
    }

    fn plan_local(&mut self, input: &PlannerInput<'_>) -> Result<LocalPlan, Error> {
        if self.sent {
            return Ok(if input.route_done {
                LocalPlan::Exhausted("the coverage sweep is complete".to_owned())
            } else {
                LocalPlan::Keep
            });
        }
        let g = input.map.geometry();
        let min = [g.origin_x, g.origin_y];
        let max = [
            g.origin_x + g.width as f32 * g.cell_size,
            g.origin_y + g.height as f32 * g.cell_size,
        ];
        let mut waypoints_m = sweep(
            min,
            max,
            self.footprint_width_m,
            self.lane_spacing_m(),
            input.vehicle_m,
        );
        // Already at the corner: do not count a zero-length first leg as a hop.
        if waypoints_m
            .first()
            .is_some_and(|p| distance(*p, input.vehicle_m) < 1e-3)
        {
            waypoints_m.remove(0);
        }
        self.sent = true;
        Ok(LocalPlan::Route(Route {
            waypoints_m,
            region: None,
        }))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn lanes_are_parallel_and_spaced_by_the_footprint() {
        let pts = sweep([0.0, 0.0], [200.0, 280.0], 60.0, 48.0, [10.0, 5.0]);
        // Starts at the nearest (south-west) corner, inset by half a footprint.
        assert_eq!(pts[0], [30.0, 30.0]);
        let lanes: Vec<f32> = pts.chunks(2).map(|p| p[0][0]).collect();
        for pair in pts.chunks(2) {
            assert_eq!(pair[0][0], pair[1][0], "a lane runs along y: {pair:?}");
        }
        for w in lanes.windows(2).take(lanes.len() - 2) {
            assert!((w[1] - w[0] - 48.0).abs() < 1e-4, "{lanes:?}");
        }
        assert_eq!(*lanes.last().unwrap(), 170.0);
        assert!(lanes.windows(2).last().is_some_and(|w| w[1] - w[0] <= 48.0));
        // Boustrophedon: consecutive lanes alternate direction.
        assert_eq!(pts[1][1], 250.0);
        assert_eq!(pts[2][1], 250.0);
        assert_eq!(pts[3][1], 30.0);
    }

    #[test]
    fn the_sweep_starts_at_the_corner_nearest_the_vehicle() {
        let pts = sweep([0.0, 0.0], [100.0, 100.0], 20.0, 16.0, [95.0, 90.0]);
        assert_eq!(pts[0], [90.0, 90.0]);
        assert_eq!(pts[1], [90.0, 10.0]);
        assert_eq!(pts.last().unwrap()[0], 10.0);
    }

    #[test]
    fn wide_areas_are_swept_along_their_longer_side() {
        let pts = sweep([0.0, 0.0], [300.0, 100.0], 20.0, 16.0, [0.0, 0.0]);
        for pair in pts.chunks(2) {
            assert_eq!(pair[0][1], pair[1][1], "a lane runs along x: {pair:?}");
        }
    }
}
