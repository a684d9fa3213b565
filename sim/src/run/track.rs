//! The position the map and the planner use: GPS fixes, gated against a prediction from the
//! autopilot's velocity estimate so that an outlier fix never lands a whole frame metres
//! away, and dead-reckoned through dropouts. It never sees the simulator's truth.

use glam::DVec3;

#[derive(Debug, Clone)]
pub struct PoseEstimator {
    /// `None` until the first fix.
    position: Option<DVec3>,
    last_ns: Option<u64>,
    gate_m: f64,
    rejected: u64,
    rejected_in_a_row: u32,
}

/// After this many rejected fixes in a row the prediction is the suspect: take the fix.
const MAX_REJECTED_IN_A_ROW: u32 = 5;

/// How far an accepted fix pulls the estimate from its prediction: a first-order filter on
/// GPS noise (the autopilot's EKF smooths its fixes too, and an autopilot chasing each raw
/// fix would zig-zag). At 5 Hz it halves the noise of 1.5 m fixes, with the velocity
/// prediction carrying the motion, so the lag stays small.
const FIX_GAIN: f64 = 0.25;

impl PoseEstimator {
    pub fn new(gate_m: f64) -> Self {
        Self {
            position: None,
            last_ns: None,
            gate_m,
            rejected: 0,
            rejected_in_a_row: 0,
        }
    }

    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Predicts with `velocity` (the autopilot's estimate, not the truth) since the last
    /// update, then takes `fix` unless it is further than the gate from the prediction. The
    /// first finite fix starts the estimate; before it there is none.
    pub fn update(&mut self, t_ns: u64, fix: Option<DVec3>, velocity: DVec3) -> Option<DVec3> {
        let dt = self
            .last_ns
            .map_or(0.0, |last| t_ns.saturating_sub(last) as f64 * 1e-9);
        self.last_ns = Some(t_ns);
        let Some(position) = self.position else {
            self.position = fix.filter(|f| f.is_finite());
            return self.position;
        };
        let predicted = position + velocity * dt;
        self.position = Some(match fix {
            Some(f) if f.is_finite() => {
                let jump = (f - predicted).truncate().length();
                if jump <= self.gate_m {
                    self.rejected_in_a_row = 0;
                    predicted + (f - predicted) * FIX_GAIN
                } else if self.rejected_in_a_row >= MAX_REJECTED_IN_A_ROW {
                    self.rejected_in_a_row = 0;
                    f
                } else {
                    self.rejected += 1;
                    self.rejected_in_a_row += 1;
                    predicted
                }
            }
            _ => predicted,
        });
        self.position
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outliers_are_gated_and_dropouts_dead_reckoned() {
        let mut p = PoseEstimator::new(7.5);
        let v = DVec3::new(2.0, 0.0, 0.0);
        // Nothing before the first fix; NaN is not one.
        assert_eq!(p.update(0, None, v), None);
        assert_eq!(p.update(0, Some(DVec3::NAN), v), None);
        assert_eq!(
            p.update(0, Some(DVec3::new(0.5, 0.0, 40.0)), v),
            Some(DVec3::new(0.5, 0.0, 40.0))
        );
        // One second later a fix 40 m off: rejected, the prediction is used.
        let q = p.update(1_000_000_000, Some(DVec3::new(42.0, 0.0, 40.0)), v);
        assert_eq!(q, Some(DVec3::new(2.5, 0.0, 40.0)));
        assert_eq!(p.rejected(), 1);
        // A dropout: dead-reckoned.
        let r = p.update(2_000_000_000, None, v);
        assert_eq!(r, Some(DVec3::new(4.5, 0.0, 40.0)));
        // NaN is not a fix.
        let s = p.update(3_000_000_000, Some(DVec3::NAN), v);
        assert_eq!(s, Some(DVec3::new(6.5, 0.0, 40.0)));
        // A fix 2 m from the prediction pulls the estimate a quarter of the way.
        let t = p.update(4_000_000_000, Some(DVec3::new(10.5, 0.0, 40.0)), v);
        assert_eq!(t, Some(DVec3::new(9.0, 0.0, 40.0)));
    }
}
