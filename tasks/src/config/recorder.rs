use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// The flight recorder (an MCAP log of every `sim` and `fly` run).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecorderConfig {
    /// The known and relevancy grids are logged this often (and once at the end): they are
    /// the bulk of the log.
    pub grid_period_s: f64,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self { grid_period_s: 5.0 }
    }
}

impl Validate for RecorderConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("grid_period_s", self.grid_period_s, "seconds");
    }
}
