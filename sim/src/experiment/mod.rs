//! The paper's Table II protocol: every mission x start point x seed x planner, run in
//! parallel, resumable, splittable into shards, and summarised as tables and plots.
//!
//! A run is a pure function of its [`RunSpec`] (the simulator and every planner are seeded),
//! so results do not depend on `jobs`, on the shard, or on which runs were resumed; only the
//! wall time differs.

mod passes;
mod plots;
mod record;
mod schedule;
mod starts;
mod stats;
mod store;
mod table;

pub use passes::{PassTally, passes, passes_md, tally_passes};
pub use plots::{write_cr_bars, write_trajectories};
pub use record::{RunRecord, TaskRecord};
pub use schedule::{Event, Seeds, Shard, execute};
pub use stats::{MeanCi, Paired, mean_ci95, paired};
pub use store::{RunStore, write_runs_jsonl};
pub use table::{Cell, Summary, write_table_csv, write_table_md};

use crate::config::SimSetup;

use crate::SimError;
use crate::missions::start_points_sized;
use crate::world::{World, WorldKind};
use starts::clear_starts;

/// A mission of the experiment: its name and its config (world and tasks set, seed, start
/// and planner overwritten per run).
#[derive(Debug, Clone)]
pub struct ExperimentMission {
    pub name: String,
    pub config: SimSetup,
}

/// One run of the protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Unique and stable: names the run's file, so resuming and merging find it.
    pub key: String,
    pub mission_index: usize,
    pub mission: String,
    pub world: String,
    pub seed: u64,
    /// Which of the world's start points.
    pub start: usize,
    pub start_xy_m: [f64; 2],
    pub planner: String,
    /// The world's side when not the paper's.
    pub world_size_m: Option<f32>,
    /// The world's landmark sets when not one per paper-sized area.
    pub landmark_sets: Option<u32>,
}

impl RunSpec {
    /// The mission's config with this run's seed, start and planner.
    pub fn config(&self, missions: &[ExperimentMission]) -> SimSetup {
        let mut setup = missions[self.mission_index].config.clone();
        setup.sim.seed = self.seed;
        setup.sim.start_xy_m = Some(self.start_xy_m);
        setup.halo.planner.name = self.planner.clone();
        setup
    }
}

/// Every run: missions x starts x seeds x planners, in that nesting (a stable order). Each
/// world's fixed start points are moved clear of the mission's first goals per seed
/// (`starts.rs`), so planning generates each mission's world once per seed.
pub fn plan_runs(
    missions: &[ExperimentMission],
    seeds: Seeds,
    starts: usize,
    planners: &[String],
) -> Result<Vec<RunSpec>, SimError> {
    if !(1..=2).contains(&starts) {
        return Err(SimError::Config(format!(
            "--starts {starts}: each world has 2 start points, expected 1 or 2"
        )));
    }
    if seeds.range().is_empty() || planners.is_empty() || missions.is_empty() {
        return Err(SimError::Config(
            "an experiment needs at least one mission, seed and planner".to_owned(),
        ));
    }
    let mut runs = Vec::new();
    for (mission_index, m) in missions.iter().enumerate() {
        let kind: WorldKind = m.config.sim.world.parse()?;
        let fixed = start_points_sized(kind, m.config.sim.size_m(kind));
        let mission = &m.config.halo.mission;
        let goals = mission.tasks.first().map_or(&[][..], |t| &t.goals[..]);
        let mut points = Vec::new();
        for seed in seeds.range() {
            let world = World::from_config(&crate::config::SimConfig {
                seed,
                ..m.config.sim.clone()
            })?;
            let clear = clear_starts(&world, fixed, goals, mission.goal_radius_m)
                .map_err(|e| SimError::Config(format!("mission {}: {e}", m.name)))?;
            points.push(clear);
        }
        for start in 0..starts {
            for (seed, clear) in seeds.range().zip(&points) {
                let start_xy_m = clear[start];
                for planner in planners {
                    runs.push(RunSpec {
                        key: format!("{}-p{start}-s{seed}-{planner}", m.name),
                        mission_index,
                        mission: m.name.clone(),
                        world: m.config.sim.world.clone(),
                        seed,
                        start,
                        start_xy_m,
                        planner: planner.clone(),
                        world_size_m: m.config.sim.world_size_m,
                        landmark_sets: m.config.sim.landmark_sets,
                    });
                }
            }
        }
    }
    Ok(runs)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn missions() -> Vec<ExperimentMission> {
        ["polycity", "forest"]
            .iter()
            .map(|w| {
                let mut config = SimSetup::default();
                config.sim.world = (*w).to_owned();
                ExperimentMission {
                    name: format!("{w}-easy"),
                    config,
                }
            })
            .collect()
    }

    #[test]
    fn the_protocol_has_every_combination_once() {
        let planners: Vec<String> = ["halo", "vlfm"].map(String::from).to_vec();
        let runs = plan_runs(&missions(), seeds("5"), 2, &planners).unwrap();
        assert_eq!(runs.len(), 2 * 2 * 5 * 2);
        let keys: std::collections::BTreeSet<&str> = runs.iter().map(|r| r.key.as_str()).collect();
        assert_eq!(keys.len(), runs.len());
        let c = runs[3].config(&missions());
        assert_eq!(c.halo.planner.name, runs[3].planner);
        assert_eq!(c.sim.seed, runs[3].seed);
        assert_eq!(c.sim.start_xy_m, Some(runs[3].start_xy_m));
    }

    #[test]
    fn bad_protocols_are_refused() {
        let planners = vec!["halo".to_owned()];
        assert!(plan_runs(&missions(), seeds("1"), 3, &planners).is_err());
        let no_seeds = Seeds { first: 3, end: 3 };
        assert!(plan_runs(&missions(), no_seeds, 1, &planners).is_err());
        assert!(plan_runs(&missions(), seeds("1"), 1, &[]).is_err());
    }

    fn seeds(s: &str) -> Seeds {
        s.parse().unwrap()
    }

    #[test]
    fn seeds_are_a_count_or_a_range() {
        assert_eq!(seeds("3").range(), 0..3);
        assert_eq!(seeds("10..20").range(), 10..20);
        for bad in ["0", "5..5", "7..2", "x", "1..", "-1"] {
            let err = bad.parse::<Seeds>().unwrap_err().to_string();
            assert!(err.contains("--seeds"), "{bad}: {err}");
        }
    }

    #[test]
    fn held_out_seeds_plan_the_same_runs_as_the_full_range() {
        let planners = vec!["halo".to_owned()];
        let all = plan_runs(&missions(), seeds("4"), 2, &planners).unwrap();
        let late = plan_runs(&missions(), seeds("2..4"), 2, &planners).unwrap();
        assert_eq!(late.len(), all.len() / 2);
        assert!(late.iter().all(|r| all.contains(r) && r.seed >= 2));
    }
}
