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
