//! The mission graph as data: each task, what releases it, the queue it reads and the one it
//! writes, the tasks it releases, and whether it may lock the shared mission state. The
//! builder wires exactly this on every platform; the tests hold it to that.

/// What releases a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Release {
    /// At its configured period.
    Periodic,
    /// When its input queue gets a message, or a task that releases it fires.
    Event,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskDecl {
    /// The task's name, and its entry in `runtime.tasks`.
    pub name: &'static str,
    pub release: Release,
    pub input: Option<&'static str>,
    pub output: Option<&'static str>,
    /// Event tasks this one releases besides through its output queue.
    pub releases: &'static [&'static str],
    /// Its body runs under the shared mission state's lock. The others own what they work
    /// on (the encoder; the reconstructor, whose batches take seconds onboard) and lock the
    /// state only to count.
    pub locks_state: bool,
    /// Wired only when the platform supplies this endpoint (the link, the recorder, the
    /// ROS 2 bridge).
    pub optional: bool,
}

const fn task(name: &'static str, release: Release) -> TaskDecl {
    TaskDecl {
        name,
        release,
        input: None,
        output: None,
        releases: &[],
        locks_state: true,
        optional: false,
    }
}

/// ARCHITECTURE.md's mission graph. Any task whose job starts a new task (a termination in
/// relevance, the vehicle or a planner) also releases `relevance`, to rescore the whole map.
pub const MISSION_GRAPH: [TaskDecl; 13] = [
    TaskDecl {
        output: Some("frames"),
        ..task("camera", Release::Periodic)
    },
    TaskDecl {
        input: Some("frames"),
        output: Some("perceived"),
        locks_state: false,
        ..task("perceive", Release::Event)
    },
    TaskDecl {
        input: Some("perceived"),
        output: Some("observations"),
        locks_state: false,
        ..task("reconstruct", Release::Event)
    },
    TaskDecl {
        input: Some("observations"),
        releases: &["frontiers", "relevance"],
        ..task("fuse", Release::Event)
    },
    TaskDecl {
        releases: &["local_plan"],
        ..task("frontiers", Release::Event)
    },
    task("relevance", Release::Event),
    TaskDecl {
        releases: &["local_plan"],
        ..task("global_plan", Release::Periodic)
    },
    task("local_plan", Release::Event),
    TaskDecl {
        releases: &["local_plan"],
        ..task("vehicle", Release::Periodic)
    },
    TaskDecl {
        optional: true,
        ..task("link", Release::Periodic)
    },
    TaskDecl {
        optional: true,
        ..task("record", Release::Periodic)
    },
    TaskDecl {
        optional: true,
        ..task("ros2", Release::Periodic)
    },
    TaskDecl {
        locks_state: false,
        ..task("monitor", Release::Periodic)
    },
];

/// The declaration of task `name`.
pub fn decl(name: &str) -> Option<&'static TaskDecl> {
    MISSION_GRAPH.iter().find(|t| t.name == name)
}
