use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// The simulated F3DR: the true depth and poses seen through a model of how VGGT-class
/// networks err (the model itself is documented in `halo_sim::f3dr`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimF3drConfig {
    /// Each batch's geometry is multiplied by `exp(N(0, sigma))` times the batch's
    /// normalisation (mean depth of its first frame = 1): the scale no model can know.
    pub scale_log_sigma: f64,
    /// Per-frame rotation error, degrees (an axis-angle with this sigma per axis).
    pub rotation_sigma_deg: f64,
    /// Per-frame translation error as a fraction of the frame's distance from the batch's
    /// first camera (errors grow with the baseline).
    pub translation_sigma_per_baseline: f64,
    /// Depth noise sigma as a fraction of the depth (errors grow with range).
    pub depth_sigma_per_range: f64,
    /// At a depth edge (neighbouring depths differ by more than this fraction) the network
    /// blends foreground and background: the predicted depth is pulled towards the
    /// neighbours' mean there.
    pub edge_threshold: f64,
    /// Fraction of pixels whose depth is grossly wrong (a factor of up to 1.5 either way).
    pub outlier_fraction: f64,
    /// Pixel-wise confidence is `1 / (1 + (error / (depth_sigma_per_range * depth))^2)`
    /// plus this much noise, so the lowest-confidence percentile holds the worst pixels.
    pub confidence_noise: f64,
}

impl Default for SimF3drConfig {
    fn default() -> Self {
        Self {
            scale_log_sigma: 0.3,
            rotation_sigma_deg: 0.5,
            translation_sigma_per_baseline: 0.02,
            depth_sigma_per_range: 0.01,
            edge_threshold: 0.05,
            outlier_fraction: 0.01,
            confidence_noise: 0.05,
        }
    }
}

impl Validate for SimF3drConfig {
    fn validate(&self, check: &mut Checker) {
        check.within(
            "scale_log_sigma",
            self.scale_log_sigma,
            0.0,
            2.0,
            "a log-normal sigma",
        );
        check.within(
            "rotation_sigma_deg",
            self.rotation_sigma_deg,
            0.0,
            30.0,
            "degrees",
        );
        check.within(
            "translation_sigma_per_baseline",
            self.translation_sigma_per_baseline,
            0.0,
            1.0,
            "a fraction of the baseline",
        );
        check.within(
            "depth_sigma_per_range",
            self.depth_sigma_per_range,
            0.0,
            1.0,
            "a fraction of the depth",
        );
        check.within(
            "edge_threshold",
            self.edge_threshold,
            0.0,
            10.0,
            "a fraction",
        );
        check.within(
            "outlier_fraction",
            self.outlier_fraction,
            0.0,
            1.0,
            "a fraction",
        );
        check.within(
            "confidence_noise",
            self.confidence_noise,
            0.0,
            10.0,
            "a confidence",
        );
    }
}
