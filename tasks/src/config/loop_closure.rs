use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// Loop closure between submaps that revisit a place (`[geometry.loop_closure]`): candidates
/// by position and image descriptor, the relative pose from the network run on the pair,
/// and a consistency gate against the current estimate before the factor enters the graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoopClosureConfig {
    pub enabled: bool,
    /// Candidates lie within this distance of the new submap (by GPS, or by the estimate
    /// where GPS is off or missing), metres.
    pub search_radius_m: f64,
    /// Candidates are at least this many submaps older (the chain already joins nearer ones).
    pub min_submap_gap: u32,
    /// At most this many candidates per submap go through the network, nearest descriptor
    /// first.
    pub max_candidates: u32,
    /// L2 distance between unit descriptors (0 equal, 2 opposite) above which a candidate
    /// does not look like the same place.
    pub max_descriptor_distance: f64,
    /// Keyframes kept for candidates (one per submap, its first frame); the oldest goes
    /// first. Each holds its image (and, in the simulator, the rendered depth).
    pub max_keyframes: u32,
    /// The measured relative pose must agree with the current estimate to within this
    /// distance plus `gate_translation_per_path` of the path flown between the two submaps
    /// (drift grows with it), metres.
    pub gate_translation_m: f64,
    pub gate_translation_per_path: f64,
    /// ... and this rotation, degrees.
    pub gate_rotation_deg: f64,
    /// Sigmas of a kept loop factor's rotation (rad, per axis) and translation (m).
    pub rotation_sigma_rad: f64,
    pub translation_sigma_m: f64,
}

impl Default for LoopClosureConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            search_radius_m: 20.0,
            min_submap_gap: 4,
            max_candidates: 5,
            max_descriptor_distance: 0.8,
            max_keyframes: 256,
            gate_translation_m: 3.0,
            gate_translation_per_path: 0.05,
            gate_rotation_deg: 5.0,
            rotation_sigma_rad: 0.01,
            translation_sigma_m: 0.3,
        }
    }
}

impl Validate for LoopClosureConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("search_radius_m", self.search_radius_m, "metres");
        check.at_least_one("min_submap_gap", self.min_submap_gap.into(), "submaps");
        check.at_least_one("max_candidates", self.max_candidates.into(), "candidates");
        check.within(
            "max_descriptor_distance",
            self.max_descriptor_distance,
            0.0,
            2.0,
            "an L2 distance between unit vectors",
        );
        check.at_least_one("max_keyframes", self.max_keyframes.into(), "keyframes");
        check.positive("gate_translation_m", self.gate_translation_m, "metres");
        check.non_negative(
            "gate_translation_per_path",
            self.gate_translation_per_path,
            "metres per metre",
        );
        check.within(
            "gate_rotation_deg",
            self.gate_rotation_deg,
            0.0,
            180.0,
            "degrees",
        );
        check.positive("rotation_sigma_rad", self.rotation_sigma_rad, "radians");
        check.positive("translation_sigma_m", self.translation_sigma_m, "metres");
    }
}
