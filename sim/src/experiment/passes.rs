//! Which landmarks each run flew past: the look-alikes a planner is drawn to.
//!
//! Why: a planner that reads the relevancy map pays for every place the text encoder finds
//! like the goal (for "a house along the trail", MiniLM scores a lakeside house 0.43, the
//! forest 0.09). The CR says that a run was long; counting the instances of each class its
//! path came near says where the metres went, run for run, from the stored trajectories and
//! the seeded worlds (the same seed and size give the same world).

use glam::Vec2;

use super::RunRecord;
use crate::SimError;
use crate::world::{ClassId, Instance, World, WorldKind};

/// One mission and planner's runs, and how often they passed each class.
#[derive(Debug, Clone, PartialEq)]
pub struct PassTally {
    pub mission: String,
    pub planner: String,
    pub runs: usize,
    pub travelled_m: f64,
    /// Per class asked for, in order: instances passed over all runs, and runs that passed
    /// at least one.
    pub passed: Vec<(usize, usize)>,
}

/// Whether `path` comes within `radius_m` of `instance`'s bounds.
pub fn passes(path: &[[f32; 2]], instance: &Instance, radius_m: f32) -> bool {
    path.iter().any(|p| {
        let p = Vec2::from(*p);
        let nearest = p.clamp(instance.bbox_min, instance.bbox_max);
        p.distance(nearest) <= radius_m
    })
}

/// Tallies `records` (with their trajectories) by mission and planner, in the order met.
pub fn tally_passes(
    records: &[&RunRecord],
    classes: &[String],
    radius_m: f32,
) -> Result<Vec<PassTally>, SimError> {
    for class in classes {
        ClassId::from_name(class).ok_or_else(|| SimError::UnknownClass(class.clone()))?;
    }
    let mut tallies: Vec<PassTally> = Vec::new();
    // Per record: its tally and its world (name, seed, size, landmark sets).
    type WorldKey = (String, u64, u32, Option<u32>);
    let mut jobs: Vec<(usize, WorldKey, WorldKind)> = Vec::new();
    for record in records {
        if record.trajectory_m.is_empty() && record.travelled_m > 0.0 {
            return Err(SimError::Config(format!(
                "run {}: no trajectory stored (runs.jsonl leaves them out; read the runs/ folder)",
                record.key
            )));
        }
        let kind: WorldKind = record.world.parse()?;
        let size_m = record.world_size_m.unwrap_or(kind.native_size_m());
        let at = match tallies
            .iter()
            .position(|t| t.mission == record.mission && t.planner == record.planner)
        {
            Some(at) => at,
            None => {
                tallies.push(PassTally {
                    mission: record.mission.clone(),
                    planner: record.planner.clone(),
                    runs: 0,
                    travelled_m: 0.0,
                    passed: vec![(0, 0); classes.len()],
                });
                tallies.len() - 1
            }
        };
        jobs.push((
            at,
            (
                record.world.clone(),
                record.seed,
                size_m.to_bits(),
                record.landmark_sets,
            ),
            kind,
        ));
    }
    // World by world, one held at a time: a 1 km world takes about 140 MB.
    let mut order: Vec<usize> = (0..records.len()).collect();
    order.sort_by(|a, b| jobs[*a].1.cmp(&jobs[*b].1));
    for same_world in order.chunk_by(|a, b| jobs[*a].1 == jobs[*b].1) {
        let (_, (_, seed, size_bits, sets), kind) = &jobs[same_world[0]];
        let world = World::generate_with(*kind, *seed, f32::from_bits(*size_bits), *sets)?;
        for &k in same_world {
            let record = records[k];
            let tally = &mut tallies[jobs[k].0];
            tally.runs += 1;
            tally.travelled_m += record.travelled_m;
            for (class, passed) in classes.iter().zip(&mut tally.passed) {
                let n = world
                    .instances_of(class)
                    .filter(|i| passes(&record.trajectory_m, i, radius_m))
                    .count();
                passed.0 += n;
                passed.1 += usize::from(n > 0);
            }
        }
    }
    Ok(tallies)
}

/// The tallies as a Markdown table: per class, instances passed per km flown and the runs
/// that passed one.
pub fn passes_md(tallies: &[PassTally], classes: &[String], radius_m: f32) -> String {
    let mut md = format!("Instances whose bounds a run's path came within {radius_m} m of.\n\n");
    md += "| mission | planner | runs | km flown |";
    for class in classes {
        md += &format!(" {class} passed | per km | runs passing |");
    }
    md += "\n|---|---|---|---|";
    md += &"---|---|---|".repeat(classes.len());
    md += "\n";
    for t in tallies {
        let km = t.travelled_m / 1000.0;
        md += &format!("| {} | {} | {} | {km:.1} |", t.mission, t.planner, t.runs);
        for (passed, runs) in &t.passed {
            let per_km = if km > 0.0 { *passed as f64 / km } else { 0.0 };
            md += &format!(" {passed} | {per_km:.2} | {runs} |");
        }
        md += "\n";
    }
    md
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn house_at(min: [f32; 2], max: [f32; 2]) -> Instance {
        Instance {
            id: 1,
            class: ClassId::from_name("house").unwrap(),
            centroid: (Vec2::from(min) + Vec2::from(max)) * 0.5,
            bbox_min: Vec2::from(min),
            bbox_max: Vec2::from(max),
            area_m2: 100.0,
            max_height_m: 6.0,
        }
    }

    fn record(seed: u64, path: Vec<[f32; 2]>) -> RunRecord {
        let mut r: RunRecord = serde_json::from_value(serde_json::json!({
            "key": format!("forest-easy-p0-s{seed}-gain"), "mission": "forest-easy",
            "world": "forest", "seed": seed, "start": 0, "start_xy_m": [0.0, 0.0],
            "planner": "gain", "success": true, "mean_cr": 0.5, "time_s": 60.0,
            "travelled_m": 120.0, "explored_m2": 5000.0, "tasks": [],
            "deadline_misses": 0, "wall_time_s": 1.0,
        }))
        .unwrap();
        r.trajectory_m = path;
        r
    }

    #[test]
    fn a_path_passes_an_instance_within_the_radius_of_its_bounds_not_its_centre() {
        let house = house_at([100.0, 100.0], [110.0, 110.0]);
        // 14 m from the near edge, 19 m from the centre.
        let beside = [[96.0, 124.0], [104.0, 124.0]];
        assert!(passes(&beside, &house, 15.0));
        assert!(!passes(&beside, &house, 13.0));
        assert!(!passes(&[], &house, 15.0));
    }

    #[test]
    fn runs_are_tallied_against_their_own_seeded_world() {
        let world = World::generate(WorldKind::Forest, 3).unwrap();
        let house = world.instances_of("trail_house").next().unwrap();
        let over = vec![house.centroid.into()];
        let far = vec![[-500.0, -500.0]];
        let runs = [record(3, over.clone()), record(3, far), record(3, over)];
        let refs: Vec<&RunRecord> = runs.iter().collect();
        let classes = ["trail_house".to_owned(), "lake".to_owned()];
        let tallies = tally_passes(&refs, &classes, 15.0).unwrap();
        assert_eq!(tallies.len(), 1);
        assert_eq!(tallies[0].runs, 3);
        assert_eq!(
            tallies[0].passed[0],
            (2, 2),
            "two runs over one trail house each"
        );
        assert_eq!(tallies[0].passed[1], (0, 0));
        let md = passes_md(&tallies, &classes, 15.0);
        assert!(
            md.contains("| forest-easy | gain | 3 | 0.4 | 2 | 5.56 | 2 |"),
            "{md}"
        );
    }

    #[test]
    fn an_unknown_class_is_named_and_a_record_without_its_path_is_refused() {
        let err = tally_passes(&[], &["lake_hut".to_owned()], 15.0).unwrap_err();
        assert!(err.to_string().contains("lake_hut"), "{err}");
        let bare = record(0, Vec::new());
        let err = tally_passes(&[&bare], &["house".to_owned()], 15.0).unwrap_err();
        assert!(err.to_string().contains("forest-easy-p0-s0-gain"), "{err}");
    }
}
