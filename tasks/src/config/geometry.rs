use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};
use super::f3dr_model::F3drModelConfig;
use super::loop_closure::LoopClosureConfig;

/// The learned-geometry pipeline (HALO's mapper settings, REFERENCE.md), used when
/// `mapping.geometry = "f3dr"` and by `halo recon`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeometryConfig {
    /// Frames the first batch waits for.
    pub first_batch_frames: u32,
    /// Fresh frames in every later batch.
    pub new_frames_per_batch: u32,
    /// Frames carried from the previous batch into the next.
    pub overlap_frames: u32,
    /// The lowest-confidence percentile of each frame's pixels is dropped.
    pub confidence_drop_percentile: f64,
    /// GPS priors and GPS scale; `false` scales by the overlap frames alone.
    pub use_gps: bool,
    /// `false`: a naive chain of per-batch alignments, no pose graph (the ablation baseline).
    pub use_pose_graph: bool,
    /// EMA weight of a batch's GPS scale measurement.
    pub scale_ema_alpha: f64,
    /// GPS spreads (RMS from their mean) shorter than this are too noisy to scale by, metres.
    pub min_scale_baseline_m: f64,
    /// GPS measures the scale against the chained trajectory over this many recent frames
    /// (a batch alone spans 10 m, as short as the GPS noise is large).
    pub scale_window_frames: u32,
    /// Without GPS nothing measures the scale: the first batch's unit is set so its first
    /// frame's median depth is this (about the flight altitude), so metre thresholds such as
    /// ICP's fit the scene. The map stays up to scale.
    pub nominal_depth_m: f64,
    /// Every n-th pixel (in both directions) of a frame is kept as a map/evaluation point.
    pub cloud_stride_px: u32,
    /// Modelled time of one batch through the network on the virtual clock (`halo sim`):
    /// ~2 s on an Orin (config/orin.toml), within the reconstruct task's 3 s deadline.
    pub modelled_latency_ms: f64,
    pub model: F3drModelConfig,
    pub icp: IcpConfig,
    pub pose_graph: PoseGraphConfig,
    pub loop_closure: LoopClosureConfig,
}

impl Default for GeometryConfig {
    fn default() -> Self {
        Self {
            first_batch_frames: 10,
            new_frames_per_batch: 3,
            overlap_frames: 3,
            confidence_drop_percentile: 25.0,
            use_gps: true,
            use_pose_graph: true,
            scale_ema_alpha: 0.1,
            min_scale_baseline_m: 4.0,
            scale_window_frames: 30,
            nominal_depth_m: 40.0,
            cloud_stride_px: 8,
            modelled_latency_ms: 2000.0,
            model: F3drModelConfig::default(),
            icp: IcpConfig::default(),
            pose_graph: PoseGraphConfig::default(),
            loop_closure: LoopClosureConfig::default(),
        }
    }
}

/// Colored ICP between consecutive submaps (current submap's first frame against the
/// previous submap's last), started from the F3DR relative pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IcpConfig {
    pub enabled: bool,
    /// Weight of point-to-plane against the colour term (Open3D's 0.968).
    pub lambda_geometric: f64,
    /// Coarse to fine: voxel size and correspondence distance per stage, metres. HALO runs
    /// one 0.2 m stage; from a metre of initial error only a coarse start converges, and
    /// 0.4 m is as fine as the clouds (every `pixel_stride_px`-th pixel) support.
    pub stages_m: Vec<f64>,
    pub max_iterations: u32,
    /// Pixel stride of the ICP clouds (denser than the map's).
    pub pixel_stride_px: u32,
    /// A result is kept only if RMSE grows less than this factor over the initial guess.
    pub max_rmse_growth: f64,
    /// Smallest/largest eigenvalue ratio of the information below which the alignment is
    /// degenerate (flat fields) and dropped.
    pub min_information_ratio: f64,
}

impl Default for IcpConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            lambda_geometric: 0.968,
            stages_m: vec![1.6, 0.8, 0.4],
            max_iterations: 30,
            pixel_stride_px: 4,
            max_rmse_growth: 1.25,
            min_information_ratio: 1e-4,
        }
    }
}

/// The SE(3) submap pose graph, solved by Levenberg-Marquardt after every submap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PoseGraphConfig {
    /// The prior pinning the first submap at its initial pose, without GPS: it alone fixes
    /// the gauge then.
    pub anchor_sigma: f64,
    /// Once GPS priors are in the graph they fix the position gauge, and a tight anchor would
    /// pin the first submap at its first (noisy) fix: its translation becomes a regulariser
    /// only. Its rotation keeps an attitude-grade prior (0.3 degrees), since translation-only
    /// GPS barely sees the roll about straight legs: with the rotation free as well, the
    /// 50-submap lawnmower test's rotation error was 1.9 degrees RMS instead of 1.0.
    pub anchor_translation_sigma_with_gps_m: f64,
    pub anchor_rotation_sigma_with_gps_rad: f64,
    /// Sigmas of an F3DR relative pose's rotation (rad, per axis) and translation (m).
    /// HALO uses 0.1 for all six; 0.1 rad (5.7 deg) is far looser than VGGT's ~0.5 deg, and
    /// so loose that GPS noise bends the trajectory (metres of vertical error): 0.01 rad.
    pub f3dr_rotation_sigma_rad: f64,
    pub f3dr_translation_sigma_m: f64,
    /// The same for colored-ICP relative poses: 0.03 rad and 0.3 m. As tight as F3DR's
    /// (HALO's 0.1 for all six is as tight in translation) the ICP factors out-voted the
    /// better F3DR poses over the forest's canopy; measured on `halo recon --world forest`,
    /// Chamfer 2.14 -> 1.74 m with GPS, 1.17 -> 0.66 m without (0.6 of the survey).
    pub icp_rotation_sigma_rad: f64,
    pub icp_translation_sigma_m: f64,
    /// GPS position prior per submap, metres (rotation free). HALO uses 3 m on all three
    /// axes; a receiver's vertical error is about twice its horizontal (the simulated one's
    /// defaults are 1.5 m / 3 m), so east and north share one sigma and up has its own.
    pub gps_horizontal_sigma_m: f64,
    pub gps_vertical_sigma_m: f64,
    /// Huber threshold on GPS priors, in sigmas.
    pub gps_huber_sigmas: f64,
    /// Chi-square gate: a fix is an outlier when less likely than this against the estimate.
    pub gps_gate_probability: f64,
    pub max_iterations: u32,
}

impl Default for PoseGraphConfig {
    fn default() -> Self {
        Self {
            anchor_sigma: 1e-6,
            anchor_translation_sigma_with_gps_m: 1e3,
            anchor_rotation_sigma_with_gps_rad: 0.005,
            f3dr_rotation_sigma_rad: 0.01,
            f3dr_translation_sigma_m: 0.1,
            icp_rotation_sigma_rad: 0.03,
            icp_translation_sigma_m: 0.3,
            gps_horizontal_sigma_m: 1.5,
            gps_vertical_sigma_m: 3.0,
            gps_huber_sigmas: 1.345,
            gps_gate_probability: 0.999,
            max_iterations: 30,
        }
    }
}

impl Validate for GeometryConfig {
    fn validate(&self, check: &mut Checker) {
        check.at_least_one(
            "first_batch_frames",
            self.first_batch_frames.into(),
            "frames",
        );
        check.at_least_one(
            "new_frames_per_batch",
            self.new_frames_per_batch.into(),
            "frames",
        );
        check.at_least_one("overlap_frames", self.overlap_frames.into(), "frames");
        if self.overlap_frames >= self.first_batch_frames {
            check.fail(
                "overlap_frames",
                format!(
                    "expected fewer than first_batch_frames ({}), got {}",
                    self.first_batch_frames, self.overlap_frames
                ),
            );
        }
        check.within(
            "confidence_drop_percentile",
            self.confidence_drop_percentile,
            0.0,
            99.0,
            "a percentile",
        );
        check.within(
            "scale_ema_alpha",
            self.scale_ema_alpha,
            0.0,
            1.0,
            "a weight",
        );
        check.positive("min_scale_baseline_m", self.min_scale_baseline_m, "metres");
        if self.scale_window_frames < 3 {
            check.fail(
                "scale_window_frames",
                format!(
                    "expected at least 3 frames, got {}",
                    self.scale_window_frames
                ),
            );
        }
        check.positive("nominal_depth_m", self.nominal_depth_m, "metres");
        check.at_least_one("cloud_stride_px", self.cloud_stride_px.into(), "pixels");
        check.non_negative(
            "modelled_latency_ms",
            self.modelled_latency_ms,
            "milliseconds",
        );
        check.section("model", &self.model);
        check.section("icp", &self.icp);
        check.section("pose_graph", &self.pose_graph);
        check.section("loop_closure", &self.loop_closure);
    }
}

impl Validate for IcpConfig {
    fn validate(&self, check: &mut Checker) {
        check.within(
            "lambda_geometric",
            self.lambda_geometric,
            0.0,
            1.0,
            "a weight",
        );
        if self.stages_m.is_empty() || self.stages_m.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            check.fail(
                "stages_m",
                format!(
                    "expected one or more positive metres, got {:?}",
                    self.stages_m
                ),
            );
        }
        check.at_least_one("max_iterations", self.max_iterations.into(), "iterations");
        check.at_least_one("pixel_stride_px", self.pixel_stride_px.into(), "pixels");
        check.within(
            "max_rmse_growth",
            self.max_rmse_growth,
            1.0,
            100.0,
            "a factor",
        );
        check.within(
            "min_information_ratio",
            self.min_information_ratio,
            0.0,
            1.0,
            "an eigenvalue ratio",
        );
    }
}

impl Validate for PoseGraphConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("anchor_sigma", self.anchor_sigma, "a sigma");
        check.positive(
            "anchor_translation_sigma_with_gps_m",
            self.anchor_translation_sigma_with_gps_m,
            "metres",
        );
        check.positive(
            "anchor_rotation_sigma_with_gps_rad",
            self.anchor_rotation_sigma_with_gps_rad,
            "radians",
        );
        check.positive(
            "f3dr_rotation_sigma_rad",
            self.f3dr_rotation_sigma_rad,
            "radians",
        );
        check.positive(
            "f3dr_translation_sigma_m",
            self.f3dr_translation_sigma_m,
            "metres",
        );
        check.positive(
            "icp_rotation_sigma_rad",
            self.icp_rotation_sigma_rad,
            "radians",
        );
        check.positive(
            "icp_translation_sigma_m",
            self.icp_translation_sigma_m,
            "metres",
        );
        check.positive(
            "gps_horizontal_sigma_m",
            self.gps_horizontal_sigma_m,
            "metres",
        );
        check.positive("gps_vertical_sigma_m", self.gps_vertical_sigma_m, "metres");
        check.positive("gps_huber_sigmas", self.gps_huber_sigmas, "sigmas");
        check.within(
            "gps_gate_probability",
            self.gps_gate_probability,
            0.5,
            0.999_999,
            "a probability",
        );
        check.at_least_one("max_iterations", self.max_iterations.into(), "iterations");
    }
}
