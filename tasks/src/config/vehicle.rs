use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// The airframe as the planner and the simulator see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    /// Flight altitude above the take-off point.
    pub altitude_m: f64,
    pub max_speed_mps: f64,
    pub max_accel_mps2: f64,
    /// A waypoint counts as reached inside this radius.
    pub arrival_radius_m: f64,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self {
            altitude_m: 40.0,
            max_speed_mps: 2.0,
            max_accel_mps2: 1.0,
            arrival_radius_m: 1.0,
        }
    }
}

impl Validate for VehicleConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("altitude_m", self.altitude_m, "metres");
        check.positive("max_speed_mps", self.max_speed_mps, "m/s");
        check.positive("max_accel_mps2", self.max_accel_mps2, "m/s^2");
        check.positive("arrival_radius_m", self.arrival_radius_m, "metres");
    }
}
