use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// HALO's hierarchical planner (REFERENCE.md) and the ATSP solver under it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// Planner by name: `halo`, `gain` (halo-rs's own), `gain-blind` (gain with the task
    /// ignored, an ablation), or a baseline (`coverage`, `frontier`, `fuel`, `fuel-simple`,
    /// `vlfm`, `vlfm-simple`).
    pub name: String,
    pub region_size_m: f64,
    /// Relevancy below this is zeroed before a region's utility (its mean) is taken.
    pub utility_floor: f64,
    /// A region without frontiers is an exploitation target when its max relevancy reaches this.
    pub exploit_threshold: f64,
    /// Frontiers whose mean relevancy exceeds this are kept for the local tour (all if none).
    pub frontier_relevancy: f64,
    /// Frontiers closer than this to the vehicle are skipped.
    pub frontier_min_distance_m: f64,
    pub global_replan_m: f64,
    pub local_replan_m: f64,
    pub global_rate_hz: f64,
    /// Held-Karp up to this many nodes; a heuristic above.
    pub atsp_exact_max_nodes: u32,
    /// Deterministic improvement budget of the heuristic ATSP.
    pub atsp_heuristic_iterations: u32,
    /// Coverage baseline: side overlap of neighbouring lanes, as a fraction of the footprint.
    pub coverage_overlap: f64,
    /// Simplified VLFM: a frontier's score is the median relevancy of known cells this close.
    pub vlfm_radius_m: f64,
    /// VLFM: the frontier being flown to is kept unless its value falls by more than this
    /// (simplified VLFM: unless another beats its score by more than this).
    pub vlfm_hysteresis: f64,
    /// VLFM: a mapped cell this relevant stands in for its object detector firing.
    pub vlfm_detect_threshold: f64,
    /// VLFM: a frontier's value is the value map's highest within this of its midpoint.
    pub vlfm_waypoint_radius_m: f64,
    /// VLFM: a detection within this of one already flown to is spent.
    pub vlfm_visited_radius_m: f64,
    /// FUEL baseline: the fastest turn its time cost allows, degrees per second.
    pub fuel_max_yaw_rate_dps: f64,
    /// FUEL baseline: viewpoints kept per frontier cluster (the best-covering ones).
    pub fuel_viewpoints_per_cluster: u32,
    /// FUEL baseline: clusters of the global tour whose viewpoints are refined together.
    pub fuel_refine_clusters: u32,
    /// FUEL baseline: the tour is replanned after flying this far (or when it is flown).
    pub fuel_replan_m: f64,
    /// Gain planner: a mapped cell at least this relevant is flown to before any frontier.
    pub gain_peak_threshold: f64,
    /// Gain planner: below `gain_peak_threshold`, a cell at least this relevant is a peak
    /// when it stands out from the mapped ground by `gain_peak_margin` and is more relevant
    /// than every peak flown to that was not the goal (equal to the threshold: only the
    /// threshold counts, the planner before the rule).
    pub gain_peak_floor: f64,
    /// Gain planner: how far above the known cells' 90th percentile of relevancy, in
    /// log-odds, a cell stands out (the contrast a paraphrased task keeps).
    pub gain_peak_margin: f64,
    /// Gain planner: how much the relevancy near a frontier multiplies its view gain.
    pub gain_relevancy_weight: f64,
    /// Gain planner: known cells this close to a frontier make its nearby relevancy.
    pub gain_near_radius_m: f64,
    /// Gain planner: added to every distance (a frontier beside the vehicle is not worth
    /// infinitely more).
    pub gain_slack_m: f64,
    /// Gain planner: another frontier must score this many times the current one's.
    pub gain_switch_ratio: f64,
    /// Gain planner: a relevant place within this of one already flown to is spent.
    pub gain_visited_radius_m: f64,
    /// Gain planner: a frontier behind the heading has its score divided by 1 + this.
    pub gain_turn_weight: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            name: "halo".to_owned(),
            region_size_m: 25.0,
            utility_floor: 0.3,
            exploit_threshold: 0.8,
            frontier_relevancy: 0.15,
            frontier_min_distance_m: 2.0,
            global_replan_m: 5.0,
            local_replan_m: 2.0,
            global_rate_hz: 1.0,
            atsp_exact_max_nodes: 12,
            atsp_heuristic_iterations: 100_000,
            coverage_overlap: 0.2,
            vlfm_radius_m: 3.0,
            vlfm_hysteresis: 0.01,
            vlfm_detect_threshold: 0.6,
            vlfm_waypoint_radius_m: 1.0,
            vlfm_visited_radius_m: 10.0,
            fuel_max_yaw_rate_dps: 90.0,
            fuel_viewpoints_per_cluster: 3,
            fuel_refine_clusters: 3,
            fuel_replan_m: 10.0,
            gain_peak_threshold: 0.6,
            gain_peak_floor: 0.3,
            gain_peak_margin: 2.0,
            gain_relevancy_weight: 4.0,
            gain_near_radius_m: 10.0,
            gain_slack_m: 10.0,
            gain_switch_ratio: 1.3,
            gain_visited_radius_m: 10.0,
            gain_turn_weight: 0.0,
        }
    }
}

pub const PLANNERS: [&str; 9] = [
    "halo",
    "gain",
    "gain-blind",
    "coverage",
    "frontier",
    "fuel",
    "fuel-simple",
    "vlfm",
    "vlfm-simple",
];

impl Validate for PlannerConfig {
    fn validate(&self, check: &mut Checker) {
        if !PLANNERS.contains(&self.name.as_str()) {
            check.fail(
                "name",
                format!("expected one of {PLANNERS:?}, got {:?}", self.name),
            );
        }
        check.positive("region_size_m", self.region_size_m, "metres");
        check.within("utility_floor", self.utility_floor, 0.0, 1.0, "a relevancy");
        check.within(
            "exploit_threshold",
            self.exploit_threshold,
            0.0,
            1.0,
            "a relevancy",
        );
        check.within(
            "frontier_relevancy",
            self.frontier_relevancy,
            0.0,
            1.0,
            "a relevancy",
        );
        check.non_negative(
            "frontier_min_distance_m",
            self.frontier_min_distance_m,
            "metres",
        );
        check.positive("global_replan_m", self.global_replan_m, "metres");
        check.positive("local_replan_m", self.local_replan_m, "metres");
        check.positive("global_rate_hz", self.global_rate_hz, "Hz");
        if !(2..=16).contains(&self.atsp_exact_max_nodes) {
            check.fail(
                "atsp_exact_max_nodes",
                format!(
                    "expected 2..=16 nodes (Held-Karp memory grows as 2^n), got {}",
                    self.atsp_exact_max_nodes
                ),
            );
        }
        check.at_least_one(
            "atsp_heuristic_iterations",
            u64::from(self.atsp_heuristic_iterations),
            "iterations",
        );
        if !(0.0..0.95).contains(&self.coverage_overlap) {
            check.fail(
                "coverage_overlap",
                format!(
                    "expected a fraction in [0, 0.95) (1 would never advance a lane), got {}",
                    self.coverage_overlap
                ),
            );
        }
        check.positive("vlfm_radius_m", self.vlfm_radius_m, "metres");
        check.non_negative("vlfm_hysteresis", self.vlfm_hysteresis, "a relevancy");
        check.within(
            "vlfm_detect_threshold",
            self.vlfm_detect_threshold,
            0.0,
            1.0,
            "a relevancy",
        );
        check.positive(
            "vlfm_waypoint_radius_m",
            self.vlfm_waypoint_radius_m,
            "metres",
        );
        check.positive(
            "vlfm_visited_radius_m",
            self.vlfm_visited_radius_m,
            "metres",
        );
        check.positive("fuel_replan_m", self.fuel_replan_m, "metres");
        check.positive(
            "fuel_max_yaw_rate_dps",
            self.fuel_max_yaw_rate_dps,
            "degrees/s",
        );
        if !(1..=8).contains(&self.fuel_viewpoints_per_cluster) {
            check.fail(
                "fuel_viewpoints_per_cluster",
                format!("expected 1..=8, got {}", self.fuel_viewpoints_per_cluster),
            );
        }
        // The refinement is exhaustive: viewpoints^clusters combinations.
        if !(1..=4).contains(&self.fuel_refine_clusters) {
            check.fail(
                "fuel_refine_clusters",
                format!("expected 1..=4, got {}", self.fuel_refine_clusters),
            );
        }
        check.within(
            "gain_peak_threshold",
            self.gain_peak_threshold,
            0.0,
            1.0,
            "a relevancy",
        );
        check.within(
            "gain_peak_floor",
            self.gain_peak_floor,
            0.0,
            1.0,
            "a relevancy",
        );
        check.non_negative("gain_peak_margin", self.gain_peak_margin, "log-odds");
        check.non_negative(
            "gain_relevancy_weight",
            self.gain_relevancy_weight,
            "a weight",
        );
        check.positive("gain_near_radius_m", self.gain_near_radius_m, "metres");
        check.positive("gain_slack_m", self.gain_slack_m, "metres");
        if self.gain_switch_ratio.is_nan() || self.gain_switch_ratio < 1.0 {
            check.fail(
                "gain_switch_ratio",
                format!(
                    "expected at least 1 (below, the planner would leave a target for a worse one), got {}",
                    self.gain_switch_ratio
                ),
            );
        }
        check.positive(
            "gain_visited_radius_m",
            self.gain_visited_radius_m,
            "metres",
        );
        check.non_negative("gain_turn_weight", self.gain_turn_weight, "a weight");
    }
}
