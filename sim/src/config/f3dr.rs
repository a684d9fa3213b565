use serde::{Deserialize, Serialize};

use halo_tasks::config::{Checker, Validate};

/// Where the simulated network's per-pixel confidence comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SimConfidenceSource {
    /// What a network could see: texture, depth edges and range, plus noise. The honest one.
    Visible,
    /// The old model, `1 / (1 + (error / (depth_sigma_per_range * depth))^2)` of the error
    /// just drawn: a confidence no network has, kept only to measure how much it flattered
    /// the pipeline (Table I's sensitivity rows).
    OracleError,
}

/// The simulated F3DR: the true depth and poses seen through a model of how VGGT-class
/// networks err (the model itself is documented in `halo_sim::f3dr`).
///
/// Sources of the defaults: VGGT (Wang et al., CVPR 2025) reports camera pose AUC@30 of 85.3
/// on RealEstate10K and 88.2 on CO3Dv2 feed-forward (93.5 and 91.8 after bundle
/// adjustment), i.e. mean angular errors of a few degrees on wide-baseline indoor and
/// object-centric views; our frames are 2 m apart at 40 m, far narrower, hence the smaller
/// per-frame sigmas below. VGGT-SLAM (Maggio et al., 2025) shows that submaps from an
/// uncalibrated VGGT differ by more than a similarity (shear, stretch, perspective, worst at
/// small disparity) and that each submap's scale is its own: the per-batch scale, the
/// per-frame scale and tilt and the focal error model that. Values marked "assumed" have no
/// published figure behind them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimF3drConfig {
    /// Each batch's geometry is multiplied by `exp(N(0, sigma))` times the batch's
    /// normalisation (mean depth of its first frame = 1): the scale no model can know, a new
    /// one every batch (VGGT normalises by the scene; VGGT-SLAM: every submap its own scale).
    pub scale_log_sigma: f64,
    /// Per-frame rotation error, degrees (an axis-angle with this sigma per axis). Assumed,
    /// well inside VGGT's wide-baseline errors (AUC@30 85-88).
    pub rotation_sigma_deg: f64,
    /// Per-frame translation error as a fraction of the frame's distance from the batch's
    /// first camera (errors grow with the baseline). Assumed.
    pub translation_sigma_per_baseline: f64,
    /// Correlation of consecutive frames' pose errors within a batch (an AR(1) process with
    /// the sigmas above as its stationary spread): 0 is independent per frame, 1 one error
    /// shared by the whole batch. A network predicts a batch's poses jointly, so its errors
    /// drift together rather than jitter. Assumed 0.8.
    pub pose_error_correlation: f64,
    /// Depth noise sigma as a fraction of the depth (errors grow with range), on textured
    /// ground; `flat_noise_gain` raises it where the image is flat.
    pub depth_sigma_per_range: f64,
    /// Where the image has no texture the per-pixel depth sigma is up to `1 + gain` times
    /// `depth_sigma_per_range` (nothing to match there). Assumed 1.
    pub flat_noise_gain: f64,
    /// Per-frame depth scale: each frame's depth is multiplied by `exp(N(0, sigma))`, apart
    /// from the batch scale and not shared with its pose (depth and camera come from
    /// separate heads). VGGT-class video depth needs a per-sequence scale fit and still
    /// leaves AbsRel of several percent; assumed 0.02.
    pub depth_frame_scale_log_sigma: f64,
    /// Per-frame planar tilt of the depth: depth times `1 + gx * x + gy * y` over normalised
    /// image coordinates (`(u - cx) / fx`), `gx, gy ~ N(0, sigma)`: the low-frequency
    /// distortion VGGT-SLAM's SL(4) alignment exists for. Assumed 0.02.
    pub depth_tilt_sigma: f64,
    /// Per-batch focal length error: fx and fy times `exp(N(0, sigma))`, one factor for the
    /// batch (VGGT predicts the field of view; the true intrinsics are never given to it).
    /// Assumed 0.02.
    pub focal_log_sigma: f64,
    /// A frame that shares less than this fraction of its view (sampled pixels that land in
    /// the other image) with every frame linked to the batch's first one has nothing to
    /// match: the network's pose for it is garbage (see below) and its depth gets its own
    /// scale. 0 turns failures off.
    pub min_shared_view: f64,
    /// A failed frame's rotation is off by a random axis-angle of up to this, degrees.
    pub failure_rotation_deg: f64,
    /// A failed frame's translation is a random vector up to this many of the first
    /// frame's mean depths long, unrelated to the truth.
    pub failure_translation_per_depth: f64,
    /// At a depth edge (neighbouring depths differ by more than this fraction) the network
    /// blends foreground and background: the predicted depth is pulled towards the
    /// neighbours' mean there.
    pub edge_threshold: f64,
    /// Fraction of pixels whose depth is grossly wrong (a factor of up to 1.5 either way),
    /// wherever they are: nothing the network sees marks them.
    pub outlier_fraction: f64,
    /// Where the confidence comes from (`visible` unless measuring the old oracle).
    pub confidence_source: SimConfidenceSource,
    /// Local luminance gradient (mean absolute 4-neighbour difference, grey levels of 255)
    /// at which the texture part of the confidence is one half.
    pub confidence_texture_grey: f64,
    /// Confidence factor at a depth edge, which the network sees in the image.
    pub edge_confidence: f64,
    /// Uniform noise of up to this much added to every confidence.
    pub confidence_noise: f64,
}

impl Default for SimF3drConfig {
    fn default() -> Self {
        Self {
            scale_log_sigma: 0.3,
            rotation_sigma_deg: 0.5,
            translation_sigma_per_baseline: 0.02,
            pose_error_correlation: 0.8,
            depth_sigma_per_range: 0.01,
            flat_noise_gain: 1.0,
            depth_frame_scale_log_sigma: 0.02,
            depth_tilt_sigma: 0.02,
            focal_log_sigma: 0.02,
            min_shared_view: 0.05,
            failure_rotation_deg: 30.0,
            failure_translation_per_depth: 1.0,
            edge_threshold: 0.05,
            outlier_fraction: 0.01,
            confidence_source: SimConfidenceSource::Visible,
            confidence_texture_grey: 4.0,
            edge_confidence: 0.3,
            confidence_noise: 0.05,
        }
    }
}

impl Validate for SimF3drConfig {
    fn validate(&self, check: &mut Checker) {
        let ranges: [(&str, f64, f64, f64, &str); 17] = [
            (
                "scale_log_sigma",
                self.scale_log_sigma,
                0.0,
                2.0,
                "a log-normal sigma",
            ),
            (
                "rotation_sigma_deg",
                self.rotation_sigma_deg,
                0.0,
                30.0,
                "degrees",
            ),
            (
                "translation_sigma_per_baseline",
                self.translation_sigma_per_baseline,
                0.0,
                1.0,
                "a fraction of the baseline",
            ),
            (
                "pose_error_correlation",
                self.pose_error_correlation,
                0.0,
                1.0,
                "a correlation",
            ),
            (
                "depth_sigma_per_range",
                self.depth_sigma_per_range,
                0.0,
                1.0,
                "a fraction of the depth",
            ),
            ("flat_noise_gain", self.flat_noise_gain, 0.0, 10.0, "a gain"),
            (
                "depth_frame_scale_log_sigma",
                self.depth_frame_scale_log_sigma,
                0.0,
                1.0,
                "a log-normal sigma",
            ),
            (
                "depth_tilt_sigma",
                self.depth_tilt_sigma,
                0.0,
                0.5,
                "a fraction of the depth per unit of normalised image coordinate",
            ),
            (
                "focal_log_sigma",
                self.focal_log_sigma,
                0.0,
                0.5,
                "a log-normal sigma",
            ),
            (
                "min_shared_view",
                self.min_shared_view,
                0.0,
                1.0,
                "a fraction",
            ),
            (
                "failure_rotation_deg",
                self.failure_rotation_deg,
                0.0,
                180.0,
                "degrees",
            ),
            (
                "failure_translation_per_depth",
                self.failure_translation_per_depth,
                0.0,
                100.0,
                "mean depths",
            ),
            (
                "edge_threshold",
                self.edge_threshold,
                0.0,
                10.0,
                "a fraction",
            ),
            (
                "outlier_fraction",
                self.outlier_fraction,
                0.0,
                1.0,
                "a fraction",
            ),
            (
                "confidence_texture_grey",
                self.confidence_texture_grey,
                1e-3,
                255.0,
                "grey levels",
            ),
            (
                "edge_confidence",
                self.edge_confidence,
                0.0,
                1.0,
                "a confidence factor",
            ),
            (
                "confidence_noise",
                self.confidence_noise,
                0.0,
                10.0,
                "a confidence",
            ),
        ];
        for (key, value, low, high, unit) in ranges {
            check.within(key, value, low, high, unit);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::config::SimSetup;

    #[test]
    fn the_new_error_source_keys_are_checked_by_name() {
        let layer = "[sim.f3dr]\npose_error_correlation = 1.5\ndepth_tilt_sigma = -0.1\n\
                     depth_frame_scale_log_sigma = nan\nfocal_log_sigma = inf\n\
                     min_shared_view = 2\nfailure_rotation_deg = 200\n\
                     failure_translation_per_depth = -1\nflat_noise_gain = 11\n\
                     confidence_texture_grey = 0\nedge_confidence = 1.5\n";
        let found = match SimSetup::from_layers(&[("f.toml", layer)]) {
            Ok(_) => Vec::new(),
            Err(e) => e.problems,
        };
        let keys: Vec<&str> = found.iter().map(|p| p.key.as_str()).collect();
        for key in [
            "sim.f3dr.pose_error_correlation",
            "sim.f3dr.depth_tilt_sigma",
            "sim.f3dr.depth_frame_scale_log_sigma",
            "sim.f3dr.focal_log_sigma",
            "sim.f3dr.min_shared_view",
            "sim.f3dr.failure_rotation_deg",
            "sim.f3dr.failure_translation_per_depth",
            "sim.f3dr.flat_noise_gain",
            "sim.f3dr.confidence_texture_grey",
            "sim.f3dr.edge_confidence",
        ] {
            assert!(keys.contains(&key), "{key} not named in {found:?}");
        }
        assert_eq!(found.len(), 10, "{found:?}");
        assert!(found.iter().all(|p| p.file == "f.toml"), "{found:?}");
        let unknown = "[sim.f3dr]\nconfidence_source = \"truth\"\n";
        assert!(SimSetup::from_layers(&[("g.toml", unknown)]).is_err());
        let oracle = "[sim.f3dr]\nconfidence_source = \"oracle_error\"\n";
        assert!(SimSetup::from_layers(&[("h.toml", oracle)]).is_ok());
    }
}
