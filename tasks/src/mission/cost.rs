//! What each task of the mission graph costs on the virtual clock: a fixed part plus parts
//! per unit of work the job did, from a named profile. On the real clock time is measured and
//! this model is not used; the deadline report keeps both, so a profile can be checked against
//! the machine it claims to describe.

use halo_runtime::JobContext;
use serde::{Deserialize, Serialize};

/// The tasks of the mission graph that do work the model charges.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CostedTask {
    Camera,
    Perceive,
    Reconstruct,
    Fuse,
    Frontiers,
    Relevance,
    GlobalPlan,
    LocalPlan,
    Vehicle,
    Link,
    Record,
    Ros2,
    Monitor,
}

/// What one job did, in the units the model charges.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Work {
    /// Jobs that did their task's work at all (a camera release that took a frame).
    pub items: f64,
    /// Image pixels: encoder input, or depth pixels back-projected.
    pub pixels: f64,
    /// Map cells: fused, rescored, searched for frontiers, or weighed by the planner.
    pub cells: f64,
    /// Frames through the reconstruction network.
    pub frames: f64,
    /// Nodes of the local planner's tour problem (charged per node squared).
    pub nodes: f64,
}

impl Work {
    pub fn add(&mut self, other: &Work) {
        self.items += other.items;
        self.pixels += other.pixels;
        self.cells += other.cells;
        self.frames += other.frames;
        self.nodes += other.nodes;
    }
}

/// One task's cost: `fixed_ms + per_item_ms * items + per_mpixel_ms * pixels / 1e6 + ...`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskCost {
    pub fixed_ms: f64,
    pub per_item_ms: f64,
    pub per_mpixel_ms: f64,
    pub per_mcell_ms: f64,
    pub per_frame_ms: f64,
    /// Per node squared (the tour's cost matrix).
    pub per_node2_us: f64,
}

impl TaskCost {
    pub fn ms(&self, w: &Work) -> f64 {
        self.fixed_ms
            + self.per_item_ms * w.items
            + self.per_mpixel_ms * w.pixels * 1e-6
            + self.per_mcell_ms * w.cells * 1e-6
            + self.per_frame_ms * w.frames
            + self.per_node2_us * w.nodes * w.nodes * 1e-3
    }
}

/// Named cost profiles (`runtime.cost_profile`, `halo sim --cost-profile`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostProfile {
    /// This project's 2-core development machine, CPU kernels, from its benches and the
    /// measured compute of the default mission.
    #[default]
    Dev,
    /// A Jetson AGX Orin: the networks from published figures, the rest scaled from `dev`.
    Orin,
}

impl CostProfile {
    pub fn name(self) -> &'static str {
        match self {
            CostProfile::Dev => "dev",
            CostProfile::Orin => "orin",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "dev" => Some(CostProfile::Dev),
            "orin" => Some(CostProfile::Orin),
            _ => None,
        }
    }
}

/// The per-task costs of one profile.
#[derive(Debug, Clone, PartialEq)]
pub struct CostModel {
    pub profile: CostProfile,
    pub camera: TaskCost,
    pub perceive: TaskCost,
    pub reconstruct: TaskCost,
    pub fuse: TaskCost,
    pub frontiers: TaskCost,
    pub relevance: TaskCost,
    pub global_plan: TaskCost,
    pub local_plan: TaskCost,
    /// The ROS 2 bridge: a fixed part per job, and the grids it serialises.
    pub ros2: TaskCost,
    /// Vehicle, link, record and monitor: bookkeeping, a fixed cost each.
    pub housekeeping: TaskCost,
}

/// The Orin AGX's CPU (Cortex-A78AE at 2.2 GHz) against this machine's cores, for the
/// single-threaded CPU tasks: about 1.6x slower per core (SPECint-class ratios of A78 and
/// recent x86 server cores; an estimate, not a measurement).
const ORIN_CPU_SLOWDOWN: f64 = 1.6;

/// The map kernels on the Orin's GPU through wgpu against their CPU twins here: assumed 4x
/// faster (lavapipe here cannot tell; the Orin has not been measured). Stated, not measured.
const ORIN_GPU_SPEEDUP: f64 = 4.0;

impl CostModel {
    /// `encoder_ms` per 640x480 frame and `batch_ms` per `batch_frames` F3DR frames are the
    /// networks' times on the dev profile (`perception.modelled_latency_ms`,
    /// `geometry.modelled_latency_ms`): this machine runs simulated networks, so their cost
    /// here says nothing about the real ones.
    pub fn new(profile: CostProfile, encoder_ms: f64, batch_ms: f64, batch_frames: f64) -> Self {
        let per_frame_ms = batch_ms / batch_frames.max(1.0);
        // Calibrated on this machine: the mean measured compute per job of the default
        // mission (PolyCity, seed 0, CPU twins, the dev build), divided by the mean work per
        // job: fuse 13.3 ms per frame (back-projecting 640x480 and ~3,000 box cells),
        // relevancy 6.1 ms per ~2,300 cells (384-d, four negatives), frontier search 0.3 ms,
        // HALO's global planner 0.14 ms per ~6,000 known cells, its local planner 0.05 ms.
        // The camera's cost is a frame grab, not the simulator's renderer.
        let dev = CostModel {
            profile,
            camera: TaskCost {
                fixed_ms: 0.05,
                per_mpixel_ms: 3.0,
                ..TaskCost::default()
            },
            perceive: TaskCost {
                fixed_ms: 0.2,
                per_mpixel_ms: encoder_ms / (640.0 * 480.0 * 1e-6),
                ..TaskCost::default()
            },
            reconstruct: TaskCost {
                fixed_ms: 0.1,
                per_frame_ms,
                ..TaskCost::default()
            },
            fuse: TaskCost {
                fixed_ms: 0.2,
                per_mpixel_ms: 40.0,
                per_mcell_ms: 200.0,
                ..TaskCost::default()
            },
            frontiers: TaskCost {
                fixed_ms: 0.02,
                per_mcell_ms: 80.0,
                ..TaskCost::default()
            },
            relevance: TaskCost {
                fixed_ms: 0.1,
                per_mcell_ms: 2500.0,
                ..TaskCost::default()
            },
            global_plan: TaskCost {
                fixed_ms: 0.02,
                per_mcell_ms: 20.0,
                ..TaskCost::default()
            },
            local_plan: TaskCost {
                fixed_ms: 0.01,
                per_node2_us: 0.1,
                ..TaskCost::default()
            },
            // Measured in tests/ros2_peer.rs (PolyCity, 280 x 280 cells, the dev build):
            // 0.09 ms per job at the median, 1.12 ms for the two grids (157,000 cells).
            ros2: TaskCost {
                fixed_ms: 0.09,
                per_mcell_ms: 7.0,
                ..TaskCost::default()
            },
            housekeeping: TaskCost {
                fixed_ms: 0.02,
                ..TaskCost::default()
            },
        };
        match profile {
            CostProfile::Dev => dev,
            CostProfile::Orin => dev.orin(),
        }
    }

    fn orin(self) -> Self {
        let cpu = |c: TaskCost| scale(c, ORIN_CPU_SLOWDOWN);
        let gpu = |c: TaskCost| scale(c, 1.0 / ORIN_GPU_SPEEDUP);
        CostModel {
            profile: CostProfile::Orin,
            camera: cpu(self.camera),
            // RADIO-class encoder with its adaptor at 640x480: RayFronts (NARADIO, the encoder
            // HALO reuses) runs at 8.84 Hz on an Orin AGX, 113 ms per frame with its mapping.
            perceive: TaskCost {
                fixed_ms: 1.0,
                per_mpixel_ms: 113.0 / (640.0 * 480.0 * 1e-6),
                ..TaskCost::default()
            },
            // VGGT: ~1.1 s of VGGT's ~2 s per 16-frame submap on an RTX 3090 (VGGT-SLAM's
            // maintainers), ~70 ms per frame; the Orin AGX's GPU has about a sixth of the
            // 3090's fp16 throughput and a quarter of its memory bandwidth: x6, 0.41 s per
            // frame.
            reconstruct: TaskCost {
                fixed_ms: 5.0,
                per_frame_ms: 410.0,
                ..TaskCost::default()
            },
            fuse: gpu(self.fuse),
            frontiers: cpu(self.frontiers),
            relevance: gpu(self.relevance),
            global_plan: cpu(self.global_plan),
            local_plan: cpu(self.local_plan),
            ros2: cpu(self.ros2),
            housekeeping: cpu(self.housekeeping),
        }
    }

    pub fn cost(&self, task: CostedTask) -> &TaskCost {
        match task {
            CostedTask::Camera => &self.camera,
            CostedTask::Perceive => &self.perceive,
            CostedTask::Reconstruct => &self.reconstruct,
            CostedTask::Fuse => &self.fuse,
            CostedTask::Frontiers => &self.frontiers,
            CostedTask::Relevance => &self.relevance,
            CostedTask::GlobalPlan => &self.global_plan,
            CostedTask::LocalPlan => &self.local_plan,
            CostedTask::Vehicle
            | CostedTask::Link
            | CostedTask::Record
            | CostedTask::Ros2
            | CostedTask::Monitor => &self.housekeeping,
        }
    }

    /// The job's modelled execution time, nanoseconds.
    pub fn exec_ns(&self, task: CostedTask, work: &Work) -> u64 {
        (self.cost(task).ms(work) * 1e6).round().max(0.0) as u64
    }

    /// Declares `work`'s cost as the running job's time on the virtual clock (ignored on
    /// the real clock). A job charges before it publishes, since its outputs are stamped
    /// with its modelled end, and again once it is done.
    pub fn charge(&self, task: CostedTask, ctx: &mut JobContext<'_>, work: &Work) {
        ctx.set_modelled_exec_ns(self.exec_ns(task, work));
    }
}

fn scale(c: TaskCost, k: f64) -> TaskCost {
    TaskCost {
        fixed_ms: c.fixed_ms * k,
        per_item_ms: c.per_item_ms * k,
        per_mpixel_ms: c.per_mpixel_ms * k,
        per_mcell_ms: c.per_mcell_ms * k,
        per_frame_ms: c.per_frame_ms * k,
        per_node2_us: c.per_node2_us * k,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_grows_with_work_and_the_profiles_differ_where_stated() {
        let dev = CostModel::new(CostProfile::Dev, 100.0, 2000.0, 6.0);
        let orin = CostModel::new(CostProfile::Orin, 100.0, 2000.0, 6.0);
        let frame = Work {
            items: 1.0,
            pixels: 640.0 * 480.0,
            ..Work::default()
        };
        // The dev encoder is the configured 100 ms per 640x480 frame; the Orin's 113 ms + 1.
        assert!((dev.perceive.ms(&frame) - 100.2).abs() < 1e-9);
        assert!((orin.perceive.ms(&frame) - 114.0).abs() < 1e-9);
        // A full rescore of 10^5 cells against one box of 10^3.
        let full = Work {
            cells: 1e5,
            ..Work::default()
        };
        let small = Work {
            cells: 1e3,
            ..Work::default()
        };
        assert!(
            dev.exec_ns(CostedTask::Relevance, &full)
                > 50 * dev.exec_ns(CostedTask::Relevance, &small)
        );
        // CPU tasks are slower on the Orin, GPU kernels faster.
        assert!(orin.frontiers.ms(&full) > dev.frontiers.ms(&full));
        assert!(orin.relevance.ms(&full) < dev.relevance.ms(&full));
        // The tour is quadratic in its nodes.
        let tour = |n: f64| {
            dev.local_plan.ms(&Work {
                nodes: n,
                ..Work::default()
            }) - dev.local_plan.fixed_ms
        };
        assert!((tour(20.0) / tour(10.0) - 4.0).abs() < 1e-9);
        assert_eq!(CostProfile::parse("orin"), Some(CostProfile::Orin));
        assert_eq!(CostProfile::parse("jetson"), None);
    }
}
