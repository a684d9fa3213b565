//! Counts of what the reconstructor did, for the run report.

use serde::Serialize;

use super::scale::ScaleSource;

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct GeometryReport {
    pub frames: u64,
    pub batches: u64,
    pub submaps: u64,
    pub scale_from_gps: u64,
    pub scale_from_overlap_and_gps: u64,
    pub scale_from_overlap: u64,
    pub scale_nominal: u64,
    pub last_scale: f64,
    pub icp_attempted: u64,
    pub icp_kept: u64,
    pub icp_rejected_fitness: u64,
    pub icp_rejected_rmse: u64,
    pub icp_rejected_degenerate: u64,
    pub icp_failed: u64,
    pub gps_accepted: u64,
    pub gps_rejected_outliers: u64,
    pub gps_dropouts: u64,
    /// Keyframe pairs proposed for loop closure (by position and descriptor).
    pub loop_candidates: u64,
    /// Keyframes near enough but whose descriptors were too far to propose.
    pub loop_looked_unlike: u64,
    /// Network batches run for loop closure (one per submap with candidates).
    pub loop_batches: u64,
    pub loop_kept: u64,
    /// The pair's relative pose disagreed with the estimate beyond the drift tolerance.
    pub loop_rejected_inconsistent: u64,
    /// The network or the scale failed on the pair.
    pub loop_failed: u64,
    pub solves: u64,
    pub solver_iterations: u64,
    /// Batches dropped because the network, its output or the scale failed on them; the map
    /// goes on without their frames.
    pub batches_failed: u64,
    /// Submaps tied to the previous one by the estimated poses (GPS and IMU), with loose
    /// sigmas, because the batch between them failed and left no shared frame.
    pub bridged: u64,
    /// Pose-graph solves that failed; the estimates stayed as they were.
    pub solves_failed: u64,
    /// Why the latest dropped batch or failed solve failed, as the error said it.
    pub last_failure: Option<String>,
}

impl GeometryReport {
    /// Frames the network ran on since `before`, for the cost model: a batch counts as
    /// `steady_frames` (new and overlap), a loop batch as its keyframe and candidates.
    pub fn network_frames_since(&self, before: &GeometryReport, steady_frames: f64) -> f64 {
        let batches =
            (self.batches + self.batches_failed - before.batches - before.batches_failed) as f64;
        let loop_frames = if self.loop_batches > before.loop_batches {
            (self.loop_batches - before.loop_batches + self.loop_candidates
                - before.loop_candidates) as f64
        } else {
            0.0
        };
        batches * steady_frames + loop_frames
    }

    pub(super) fn count_scale(&mut self, source: ScaleSource, scale: f64) {
        self.last_scale = scale;
        match source {
            ScaleSource::Gps => self.scale_from_gps += 1,
            ScaleSource::OverlapAndGps => self.scale_from_overlap_and_gps += 1,
            ScaleSource::Overlap => self.scale_from_overlap += 1,
            ScaleSource::Nominal => self.scale_nominal += 1,
        }
    }

    pub(super) fn count_solve(&mut self, iterations: u64) {
        self.solves += 1;
        self.solver_iterations += iterations;
    }
}
