//! Where the protocol's runs start: the world's two fixed start points, each moved the least
//! distance that leaves the first task's nearest goal at least [`START_CLEARANCE_M`] of flight
//! away (or, where the world has no such point [`START_SEPARATION_M`] from the other start,
//! the point of that separation farthest from every goal).
//!
//! Why: the worlds are seeded, so their goals move with the seed while the fixed start points
//! do not, and a goal class with several instances (2 to 4 blue cars per paper-sized city) is
//! usually near one of them. With the fixed points the optimal path of the single-goal
//! missions had a median of 23 m (forest-easy) and 57 m (polycity-easy); a planner then wins
//! by luck of its first turn, language or not. The paper's mission times and CRs imply optimal
//! paths of about 110 to 170 m (REFERENCE.md: 239.5 s at CR 0.361 for polycity-easy, at the
//! simulator's 2 m/s), so its goals were not beside its starts.

use glam::Vec2;

use crate::SimError;
use crate::world::World;

/// Flight from a start to the first task's nearest goal, beyond the goal radius, metres.
pub(super) const START_CLEARANCE_M: f32 = 100.0;
/// The two starts see different ground (the camera's footprint is about 62 m x 46 m).
pub(super) const START_SEPARATION_M: f32 = 80.0;
/// Candidates lie on this grid, this far inside the world's edge.
const GRID_M: f32 = 5.0;
const MARGIN_M: f32 = 20.0;

/// The two start points for `world`, from its fixed points `fixed`, clear of `goals` (class
/// names; none leaves the fixed points as they are). `goal_radius_m` is the radius inside
/// which a task completes, so the optimal path is the distance minus it.
pub(super) fn clear_starts(
    world: &World,
    fixed: [[f64; 2]; 2],
    goals: &[String],
    goal_radius_m: f64,
) -> Result<[[f64; 2]; 2], SimError> {
    let goals_m = goal_centroids(world, goals);
    if goals_m.is_empty() {
        return Ok(fixed);
    }
    let needed_m = START_CLEARANCE_M + goal_radius_m as f32;
    // Each candidate's distance to its nearest goal, once for both starts.
    let candidates: Vec<(Vec2, f32)> = grid(world)
        .into_iter()
        .map(|p| (p, nearest_goal_m(&goals_m, p)))
        .collect();
    let mut chosen: Vec<Vec2> = Vec::with_capacity(2);
    for base in fixed {
        let base = Vec2::new(base[0] as f32, base[1] as f32);
        let apart =
            |(p, _): &(Vec2, f32)| chosen.iter().all(|c| c.distance(*p) >= START_SEPARATION_M);
        let options = || {
            std::iter::once((base, nearest_goal_m(&goals_m, base)))
                .chain(candidates.iter().copied())
                .filter(apart)
        };
        // `min_by` and `max_by` keep the first and the last of equals: the grid's order
        // breaks ties, so the choice is the same on every machine.
        let (pick, _) = options()
            .filter(|(_, clear_m)| *clear_m >= needed_m)
            .min_by(|a, b| a.0.distance(base).total_cmp(&b.0.distance(base)))
            .or_else(|| options().max_by(|a, b| a.1.total_cmp(&b.1)))
            .ok_or_else(|| {
                SimError::Config(format!(
                    "{} seed {}: no start point {START_SEPARATION_M} m from the other",
                    world.kind().name(),
                    world.seed()
                ))
            })?;
        chosen.push(pick);
    }
    Ok([0, 1].map(|k| [f64::from(chosen[k].x), f64::from(chosen[k].y)]))
}

fn goal_centroids(world: &World, goals: &[String]) -> Vec<Vec2> {
    goals
        .iter()
        .flat_map(|g| world.instances_of(g).map(|i| i.centroid))
        .collect()
}

fn nearest_goal_m(goals_m: &[Vec2], p: Vec2) -> f32 {
    goals_m
        .iter()
        .map(|g| g.distance(p))
        .fold(f32::INFINITY, f32::min)
}

fn grid(world: &World) -> Vec<Vec2> {
    let size = world.bounds().size();
    let steps = |side: f32| ((side - 2.0 * MARGIN_M) / GRID_M).floor().max(0.0) as usize + 1;
    let (nx, ny) = (steps(size.x), steps(size.y));
    (0..ny)
        .flat_map(|j| {
            (0..nx).map(move |i| Vec2::new(i as f32, j as f32) * GRID_M + Vec2::splat(MARGIN_M))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::missions::{MISSIONS, TABLE_II, start_points};

    fn goals_of(name: &str) -> (crate::world::WorldKind, Vec<String>) {
        let m = MISSIONS.iter().find(|m| m.name == name).unwrap();
        let goals = m.tasks[0].goals.iter().map(|g| (*g).to_owned()).collect();
        (m.world, goals)
    }

    fn nearest_of(world: &World, goals: &[String], p: Vec2) -> f32 {
        nearest_goal_m(&goal_centroids(world, goals), p)
    }

    #[test]
    fn every_table_ii_start_leaves_its_first_goal_100_m_of_flight_away_where_it_can() {
        for name in TABLE_II {
            let (kind, goals) = goals_of(name);
            for seed in 0..3 {
                let world = World::generate(kind, seed).unwrap();
                let starts = clear_starts(&world, start_points(kind), &goals, 30.0).unwrap();
                let [a, b] = starts.map(|p| Vec2::new(p[0] as f32, p[1] as f32));
                assert!(a.distance(b) >= START_SEPARATION_M, "{name} seed {seed}");
                assert!(world.bounds().contains(a) && world.bounds().contains(b));
                let flight = |p| nearest_of(&world, &goals, p) - 30.0;
                assert!(flight(a) >= START_CLEARANCE_M, "{name} seed {seed}");
                if flight(b) < START_CLEARANCE_M {
                    let best = grid(&world)
                        .into_iter()
                        .filter(|p| p.distance(a) >= START_SEPARATION_M)
                        .map(flight)
                        .fold(f32::MIN, f32::max);
                    assert!(
                        best <= flight(b),
                        "{name} seed {seed}: {best} > {}",
                        flight(b)
                    );
                }
                let again = clear_starts(&world, start_points(kind), &goals, 30.0).unwrap();
                assert_eq!(starts, again);
            }
        }
    }

    #[test]
    fn a_start_already_clear_stays_and_one_beside_a_goal_moves() {
        let (kind, goals) = goals_of("polycity-easy");
        let world = World::generate(kind, 0).unwrap();
        let goal = world.instances_of(&goals[0]).next().unwrap().centroid;
        let starts = clear_starts(&world, start_points(kind), &goals, 30.0).unwrap();
        let beside = [f64::from(goal.x), f64::from(goal.y)];
        let moved = clear_starts(&world, [starts[0], beside], &goals, 30.0).unwrap();
        assert_eq!(moved[0], starts[0], "the clear start stays");
        let at = Vec2::new(moved[1][0] as f32, moved[1][1] as f32);
        assert!(nearest_of(&world, &goals, at) - 30.0 >= START_CLEARANCE_M);
    }

    #[test]
    fn no_goals_keeps_the_fixed_points_and_an_impossible_clearance_takes_the_farthest() {
        let (kind, goals) = goals_of("forest-easy");
        let world = World::generate(kind, 0).unwrap();
        let fixed = start_points(kind);
        assert_eq!(clear_starts(&world, fixed, &[], 30.0).unwrap(), fixed);
        let far = clear_starts(&world, fixed, &goals, 1.0e4).unwrap();
        let at = Vec2::new(far[0][0] as f32, far[0][1] as f32);
        let farthest = grid(&world)
            .into_iter()
            .map(|p| nearest_of(&world, &goals, p))
            .fold(f32::MIN, f32::max);
        assert_eq!(nearest_of(&world, &goals, at), farthest);
    }
}
