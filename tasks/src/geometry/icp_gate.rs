//! HALO's acceptance gate for a registration result.

use super::{Evaluation, IcpResult};

/// Thresholds for keeping a registration.
#[derive(Debug, Clone, PartialEq)]
pub struct IcpGate {
    /// Reject when RMSE reaches this multiple of the initial RMSE.
    pub max_rmse_growth: f64,
    /// Allowed fitness drop (absolute); 0 means it must not drop at all.
    pub fitness_tolerance: f64,
    /// Reject when the information's smallest / largest eigenvalue is below.
    pub min_information_ratio: f64,
}

impl Default for IcpGate {
    fn default() -> Self {
        Self {
            max_rmse_growth: 1.25,
            fitness_tolerance: 0.0,
            min_information_ratio: 1e-4,
        }
    }
}

/// Whether to keep a registration, and if not, why.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Better than the initial guess and well constrained.
    Keep,
    /// Fewer source points found a partner than at the initial guess.
    FitnessDropped {
        /// Fitness at the initial guess.
        before: f64,
        /// Fitness after registration.
        after: f64,
    },
    /// Residuals grew by at least the allowed factor.
    RmseGrew {
        /// Inlier RMSE at the initial guess, metres.
        before: f64,
        /// Inlier RMSE after registration, metres.
        after: f64,
    },
    /// Some motion (typically yaw or horizontal shift on a flat field) was
    /// not observed, so the pose along it is arbitrary.
    Degenerate {
        /// The result's information ratio.
        ratio: f64,
        /// The gate's threshold.
        min_ratio: f64,
    },
}

/// HALO's gate: keep only if fitness does not drop, RMSE grows less than
/// `max_rmse_growth`, and the alignment is not degenerate.
pub fn accept(before: &Evaluation, after: &IcpResult, gate: &IcpGate) -> Verdict {
    if after.fitness < before.fitness - gate.fitness_tolerance || after.fitness.is_nan() {
        return Verdict::FitnessDropped {
            before: before.fitness,
            after: after.fitness,
        };
    }
    // NaN RMSE counts as grown; before = 0 still allows an equally perfect fit.
    let rmse_ok = after.inlier_rmse < gate.max_rmse_growth * before.inlier_rmse
        || after.inlier_rmse <= before.inlier_rmse;
    if !rmse_ok {
        return Verdict::RmseGrew {
            before: before.inlier_rmse,
            after: after.inlier_rmse,
        };
    }
    let ratio = after.information_ratio();
    if ratio.is_nan() || ratio < gate.min_information_ratio {
        return Verdict::Degenerate {
            ratio,
            min_ratio: gate.min_information_ratio,
        };
    }
    Verdict::Keep
}
