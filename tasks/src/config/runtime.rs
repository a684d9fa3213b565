use halo_runtime::{MissAction, OverflowPolicy, OverrunPolicy, QueueSpec, TaskTiming};
use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};
use crate::mission::CostProfile;

/// The runtime: every task's timing contract, queue capacities, real-time thread setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RuntimeSection {
    /// Virtual-clock processors jobs are dispatched on (priority order, non-preemptive).
    pub virtual_cores: u32,
    /// What each job costs on the virtual clock (`mission::CostModel`): `dev` (this
    /// project's 2-core development machine) or `orin` (a Jetson AGX Orin).
    pub cost_profile: CostProfile,
    /// After this many deadline misses in a row a task triggers `on_consecutive_misses`.
    pub consecutive_miss_limit: u32,
    pub on_consecutive_misses: MissAction,
    /// SCHED_FIFO priorities for real-clock workers (feature `rt`; needs CAP_SYS_NICE).
    pub sched_fifo: bool,
    /// CPUs real-clock workers are pinned to, round-robin; empty = no pinning.
    pub cpu_affinity: Vec<usize>,
    pub tasks: SystemTasks,
    pub queues: SystemQueues,
    pub demo: DemoConfig,
}

impl Default for RuntimeSection {
    fn default() -> Self {
        Self {
            virtual_cores: 4,
            cost_profile: CostProfile::Dev,
            consecutive_miss_limit: 10,
            on_consecutive_misses: MissAction::Log,
            sched_fifo: false,
            cpu_affinity: Vec::new(),
            tasks: SystemTasks::default(),
            queues: SystemQueues::default(),
            demo: DemoConfig::default(),
        }
    }
}

impl Validate for RuntimeSection {
    fn validate(&self, check: &mut Checker) {
        check.at_least_one("virtual_cores", u64::from(self.virtual_cores), "cores");
        check.at_least_one(
            "consecutive_miss_limit",
            u64::from(self.consecutive_miss_limit),
            "misses",
        );
        check.section("tasks", &self.tasks);
        check.section("queues", &self.queues);
        check.section("demo", &self.demo);
    }
}

impl Validate for TaskTiming {
    fn validate(&self, check: &mut Checker) {
        for (field, message) in self.problems() {
            check.fail(field, message);
        }
    }
}

impl Validate for QueueSpec {
    fn validate(&self, check: &mut Checker) {
        check.at_least_one("capacity", self.capacity as u64, "messages");
        check.positive("block_timeout_ms", self.block_timeout_ms, "milliseconds");
    }
}

/// The periodic and event tasks of halo's task graph (ARCHITECTURE.md), each with its contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SystemTasks {
    pub camera: TaskTiming,
    pub perceive: TaskTiming,
    pub reconstruct: TaskTiming,
    pub fuse: TaskTiming,
    pub frontiers: TaskTiming,
    pub relevance: TaskTiming,
    pub global_plan: TaskTiming,
    pub local_plan: TaskTiming,
    pub vehicle: TaskTiming,
    pub link: TaskTiming,
    pub monitor: TaskTiming,
    pub record: TaskTiming,
    pub ros2: TaskTiming,
}

impl SystemTasks {
    /// Every task with its config name, in graph order.
    pub fn all(&self) -> [(&'static str, &TaskTiming); 13] {
        [
            ("camera", &self.camera),
            ("perceive", &self.perceive),
            ("reconstruct", &self.reconstruct),
            ("fuse", &self.fuse),
            ("frontiers", &self.frontiers),
            ("relevance", &self.relevance),
            ("global_plan", &self.global_plan),
            ("local_plan", &self.local_plan),
            ("vehicle", &self.vehicle),
            ("link", &self.link),
            ("monitor", &self.monitor),
            ("record", &self.record),
            ("ros2", &self.ros2),
        ]
    }
}

impl Default for SystemTasks {
    fn default() -> Self {
        let event = |deadline_ms| TaskTiming::event(deadline_ms);
        Self {
            // Image gating at 2 Hz (REFERENCE.md).
            camera: TaskTiming::periodic(500.0),
            perceive: event(1000.0).with_modelled_exec_ms(100.0),
            reconstruct: event(3000.0),
            fuse: event(500.0),
            frontiers: event(500.0),
            relevance: event(1000.0),
            global_plan: TaskTiming::periodic(1000.0),
            local_plan: event(500.0),
            vehicle: TaskTiming::periodic(50.0),
            link: TaskTiming::periodic(100.0),
            monitor: TaskTiming::periodic(1000.0),
            // The flight recorder samples poses at 5 Hz (GPS fixes are logged as they come).
            record: TaskTiming::periodic(200.0),
            // The ROS 2 bridge: poses, TF and /clock at 10 Hz; the grids at ros2.map_period_s.
            ros2: TaskTiming::periodic(100.0),
        }
    }
}

impl Validate for SystemTasks {
    fn validate(&self, check: &mut Checker) {
        for (name, timing) in self.all() {
            check.section(name, timing);
        }
    }
}

/// Capacities of the queues between tasks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SystemQueues {
    pub frames: QueueSpec,
    pub observations: QueueSpec,
    pub map_updates: QueueSpec,
    pub gps: QueueSpec,
    pub outbound: QueueSpec,
}

impl Default for SystemQueues {
    fn default() -> Self {
        Self {
            frames: QueueSpec::new(4, OverflowPolicy::DropOldest),
            observations: QueueSpec::new(8, OverflowPolicy::DropOldest),
            map_updates: QueueSpec::new(16, OverflowPolicy::DropNewest),
            gps: QueueSpec::new(32, OverflowPolicy::DropOldest),
            outbound: QueueSpec::new(64, OverflowPolicy::DropNewest),
        }
    }
}

impl Validate for SystemQueues {
    fn validate(&self, check: &mut Checker) {
        for (name, queue) in [
            ("frames", &self.frames),
            ("observations", &self.observations),
            ("map_updates", &self.map_updates),
            ("gps", &self.gps),
            ("outbound", &self.outbound),
        ] {
            check.section(name, queue);
        }
    }
}

/// A synthetic task set for `halo runtime demo`: checks a rate configuration on a target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemoConfig {
    pub seconds: f64,
    pub tasks: Vec<DemoTask>,
}

/// One synthetic task: its contract and how much busy work each job does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoTask {
    pub name: String,
    #[serde(flatten)]
    pub timing: TaskTiming,
    /// Busy work per job (spinning on real time, modelled on virtual time unless
    /// `modelled_exec_ms` says otherwise).
    pub work_ms: f64,
    /// Every this many jobs, one does `spike_factor` times the work (0 = never).
    #[serde(default)]
    pub spike_every: u32,
    #[serde(default = "one")]
    pub spike_factor: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for DemoConfig {
    fn default() -> Self {
        let task = |name: &str, period_ms, work_ms, spike_every, overrun| DemoTask {
            name: name.to_owned(),
            timing: TaskTiming {
                overrun,
                ..TaskTiming::periodic(period_ms)
            },
            work_ms,
            spike_every,
            spike_factor: 3.0,
        };
        Self {
            seconds: 5.0,
            tasks: vec![
                task("control_100hz", 10.0, 0.5, 0, OverrunPolicy::Skip),
                task("fuse_10hz", 100.0, 8.0, 0, OverrunPolicy::Skip),
                task("perceive_2hz", 500.0, 150.0, 4, OverrunPolicy::CatchUp),
                task("plan_1hz", 1000.0, 40.0, 0, OverrunPolicy::Skip),
            ],
        }
    }
}

impl Validate for DemoConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("seconds", self.seconds, "seconds");
        for (i, task) in self.tasks.iter().enumerate() {
            let key = format!("tasks[{i}]");
            check.section(&key, &task.timing);
            if task.timing.period_ms == 0.0 {
                check.fail(
                    &format!("{key}.period_ms"),
                    "demo tasks are periodic: expected > 0",
                );
            }
            check.non_negative(&format!("{key}.work_ms"), task.work_ms, "milliseconds");
            check.positive(
                &format!("{key}.spike_factor"),
                task.spike_factor,
                "a factor",
            );
        }
    }
}
