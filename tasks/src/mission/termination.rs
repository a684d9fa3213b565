//! When is a task done? In simulation the oracle knows where the goals are; in flight without
//! a vision-language model, a sustained high relevancy in view stands in for it.

use crate::config::{MissionConfig, TerminationKind};

/// What a termination check sees after each fused frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminationInput {
    pub vehicle_m: [f32; 2],
    /// Highest relevancy among the cells a frame just updated; `None` on a position-only
    /// check between frames.
    pub max_relevancy_in_view: Option<f32>,
}

pub trait Termination: Send + std::fmt::Debug {
    fn name(&self) -> &'static str;
    /// True once the task is done.
    fn check(&mut self, input: &TerminationInput) -> bool;
}

/// Done within `radius_m` (horizontally) of a true goal instance, as HALO's simulator scores.
#[derive(Debug, Clone)]
pub struct OracleTermination {
    goals_m: Vec<[f32; 2]>,
    radius_m: f32,
}

impl OracleTermination {
    pub fn new(goals_m: Vec<[f32; 2]>, radius_m: f32) -> Self {
        Self { goals_m, radius_m }
    }
}

impl Termination for OracleTermination {
    fn name(&self) -> &'static str {
        "oracle"
    }

    fn check(&mut self, input: &TerminationInput) -> bool {
        let [x, y] = input.vehicle_m;
        self.goals_m
            .iter()
            .any(|g| ((g[0] - x).powi(2) + (g[1] - y).powi(2)).sqrt() <= self.radius_m)
    }
}

/// Done when some cell in view scores above `threshold` for `frames` frames in a row.
#[derive(Debug, Clone)]
pub struct RelevancyTermination {
    threshold: f32,
    frames: u32,
    streak: u32,
}

impl RelevancyTermination {
    pub fn new(threshold: f32, frames: u32) -> Self {
        Self {
            threshold,
            frames: frames.max(1),
            streak: 0,
        }
    }
}

impl Termination for RelevancyTermination {
    fn name(&self) -> &'static str {
        "relevancy"
    }

    fn check(&mut self, input: &TerminationInput) -> bool {
        let Some(in_view) = input.max_relevancy_in_view else {
            return false;
        };
        if in_view >= self.threshold {
            self.streak += 1;
        } else {
            self.streak = 0;
        }
        self.streak >= self.frames
    }
}

/// The configured termination; `goals_m` are the true goal positions (oracle only).
/// `None` for `operator`, which ends a task only on command.
pub fn termination_for(
    config: &MissionConfig,
    goals_m: Vec<[f32; 2]>,
) -> Option<Box<dyn Termination>> {
    match config.termination {
        TerminationKind::Oracle => Some(Box::new(OracleTermination::new(
            goals_m,
            config.goal_radius_m as f32,
        ))),
        TerminationKind::Relevancy => Some(Box::new(RelevancyTermination::new(
            config.relevancy_threshold as f32,
            config.relevancy_frames,
        ))),
        TerminationKind::Operator => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oracle_fires_inside_the_goal_radius_only() {
        let mut oracle = OracleTermination::new(vec![[100.0, 50.0]], 30.0);
        let at = |x, y| TerminationInput {
            vehicle_m: [x, y],
            max_relevancy_in_view: None,
        };
        assert!(!oracle.check(&at(60.0, 50.0)));
        assert!(oracle.check(&at(71.0, 50.0)));
        assert!(oracle.check(&at(100.0, 79.5)));
    }

    #[test]
    fn relevancy_needs_consecutive_frames() {
        let mut t = RelevancyTermination::new(0.8, 3);
        let seen = |r| TerminationInput {
            vehicle_m: [0.0, 0.0],
            max_relevancy_in_view: Some(r),
        };
        assert!(!t.check(&seen(0.9)));
        assert!(!t.check(&seen(0.9)));
        assert!(!t.check(&seen(0.5)));
        assert!(!t.check(&seen(0.85)));
        assert!(!t.check(&seen(0.85)));
        assert!(t.check(&seen(0.95)));
    }
}
