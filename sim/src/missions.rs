//! The missions of the paper's Table II and its real flights, with the goal classes that
//! satisfy each task in this simulator (for oracle termination and scoring).

use crate::world::WorldKind;

/// One task: the words given to the drone and the classes that count as found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSpec {
    pub text: &'static str,
    pub goals: &'static [&'static str],
}

/// A mission: tasks revealed one at a time, in one world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionSpec {
    pub name: &'static str,
    pub world: WorldKind,
    pub tasks: &'static [TaskSpec],
}

const fn task(text: &'static str, goals: &'static [&'static str]) -> TaskSpec {
    TaskSpec { text, goals }
}

/// Table II (simulation) plus the real-flight tasks, which the paper flew in a city and which
/// PolyCity hosts here.
pub const MISSIONS: &[MissionSpec] = &[
    MissionSpec {
        name: "polycity-easy",
        world: WorldKind::PolyCity,
        tasks: &[task("find a blue car", &["blue_car"])],
    },
    MissionSpec {
        name: "polycity-medium",
        world: WorldKind::PolyCity,
        tasks: &[task("find somewhere to have a picnic", &["picnic_table"])],
    },
    MissionSpec {
        name: "polycity-hard",
        world: WorldKind::PolyCity,
        tasks: &[
            task("find a car accident", &["car_accident"]),
            task("find a bench", &["bench"]),
            task("find the football stadium", &["football_stadium"]),
        ],
    },
    MissionSpec {
        name: "forest-easy",
        world: WorldKind::Forest,
        tasks: &[task("find a house along the trail", &["trail_house"])],
    },
    MissionSpec {
        name: "forest-medium",
        world: WorldKind::Forest,
        tasks: &[task("find somewhere to cross the river", &["bridge"])],
    },
    MissionSpec {
        name: "forest-hard",
        world: WorldKind::Forest,
        tasks: &[
            task("find a lake", &["lake"]),
            task("find a bridge", &["bridge"]),
            task("find a house near the lake", &["lake_house"]),
        ],
    },
    MissionSpec {
        name: "real-flight",
        world: WorldKind::PolyCity,
        tasks: &[
            task("find a pedestrian crossing", &["pedestrian_crossing"]),
            task("find the pool", &["pool"]),
        ],
    },
];

/// The mission called `name`.
pub fn mission(name: &str) -> Option<&'static MissionSpec> {
    MISSIONS.iter().find(|m| m.name == name)
}

/// The experiments' start points (paper Table II: two per world), fixed per world so every
/// planner and seed starts from the same places; far apart, so the two see different targets.
pub fn start_points(world: WorldKind) -> [[f64; 2]; 2] {
    match world {
        WorldKind::PolyCity => [[40.0, 40.0], [240.0, 150.0]],
        WorldKind::Forest => [[35.0, 35.0], [215.0, 135.0]],
    }
}

/// [`start_points`] in a world `size_m` square: the same places relative to its size.
pub fn start_points_sized(world: WorldKind, size_m: f32) -> [[f64; 2]; 2] {
    let scale = f64::from(size_m / world.native_size_m());
    start_points(world).map(|p| p.map(|v| v * scale))
}

/// The paper's Table II competitive ratios for a built-in mission, per planner
/// (REFERENCE.md), and HALO's mission time in seconds.
pub fn paper_table_ii(mission: &str) -> Option<PaperRow> {
    let row = |cr: [f64; 5], halo_time_s: f64| PaperRow { cr, halo_time_s };
    Some(match mission {
        "polycity-easy" => row([0.180, 0.251, 0.345, 0.214, 0.361], 239.5),
        "polycity-medium" => row([0.154, 0.212, 0.092, 0.275, 0.343], 161.7),
        "polycity-hard" => row([0.080, 0.119, 0.082, 0.173, 0.189], 401.6),
        "forest-easy" => row([0.218, 0.218, 0.088, 0.375, 0.378], 154.2),
        "forest-medium" => row([0.156, 0.224, 0.117, 0.373, 0.427], 172.6),
        "forest-hard" => row([0.069, 0.112, 0.112, 0.708, 0.795], 99.8),
        _ => return None,
    })
}

/// One row of the paper's Table II.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Coverage, Frontier, FUEL, VLFM, HALO.
    pub cr: [f64; 5],
    pub halo_time_s: f64,
}

impl PaperRow {
    pub const PLANNERS: [&'static str; 5] = ["coverage", "frontier", "fuel", "vlfm", "halo"];

    pub fn cr_of(&self, planner: &str) -> Option<f64> {
        Self::PLANNERS
            .iter()
            .position(|p| *p == planner)
            .map(|k| self.cr[k])
    }
}

/// The planners of Table II, in the paper's column order.
pub const TABLE_II_PLANNERS: [&str; 5] = PaperRow::PLANNERS;

/// The six simulated missions of Table II, in the paper's order.
pub const TABLE_II: [&str; 6] = [
    "polycity-easy",
    "polycity-medium",
    "polycity-hard",
    "forest-easy",
    "forest-medium",
    "forest-hard",
];

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::world::World;

    #[test]
    fn start_points_are_inside_and_at_least_80_m_apart() {
        for kind in [WorldKind::PolyCity, WorldKind::Forest] {
            let [a, b] = start_points(kind);
            assert!((a[0] - b[0]).hypot(a[1] - b[1]) >= 80.0);
            let bounds = World::generate(kind, 0).unwrap().bounds();
            for p in [a, b] {
                assert!(p[0] > 0.0 && p[1] > 0.0);
                assert!(p[0] < f64::from(bounds.max.x) && p[1] < f64::from(bounds.max.y));
            }
        }
    }

    #[test]
    fn table_ii_missions_are_built_in() {
        for name in TABLE_II {
            assert!(mission(name).is_some(), "{name}");
            assert!(paper_table_ii(name).is_some(), "{name}");
        }
    }
}
