//! The mission's task graph: each box of ARCHITECTURE.md's mission graph as a runtime task
//! with the timing from config, sharing one [`MissionState`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use halo_runtime::{JobContext, Queue, RealClock, TaskGraph, Trigger, ms_to_ns};
use halo_tasks::config::{GeometrySource, HaloConfig};
use halo_tasks::link::FlightLink;
use halo_tasks::mission::{CostModel, CostedTask, Work};
use halo_tasks::perception::PatchFeatures;

use super::record::MissionRecorder;
use super::replay::SequenceWriter;
use super::state::{CapturedFrame, MissionState, Observation};
use crate::SimError;
use crate::image_encoder::SimImageEncoder;

/// Progress shown while a mission runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    pub sim_time_s: f64,
    pub distance_m: f64,
    pub explored_m2: f64,
    pub task: Option<String>,
    pub region: Option<(u32, u32, &'static str)>,
    pub route_len: usize,
    pub frontier_clusters: usize,
}

pub type ProgressSink = Box<dyn FnMut(&Progress) + Send>;

/// What the run attaches to the graph besides the mission: progress lines, the flight
/// recorder, the interrupt flag.
pub struct Hooks {
    pub progress: ProgressSink,
    pub recorder: Arc<Mutex<Option<MissionRecorder>>>,
    pub interrupt: Option<Arc<AtomicBool>>,
    pub link: Arc<Mutex<Option<FlightLink>>>,
    /// `--save-replay`: the camera task writes each frame and its fix.
    pub replay: Arc<Mutex<Option<SequenceWriter>>>,
}

/// The first error any task hit; the run stops on it.
pub type ErrorSlot = Arc<Mutex<Option<SimError>>>;

fn lock_recorder(
    recorder: &Arc<Mutex<Option<MissionRecorder>>>,
) -> MutexGuard<'_, Option<MissionRecorder>> {
    recorder
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn lock_link(link: &Arc<Mutex<Option<FlightLink>>>) -> MutexGuard<'_, Option<FlightLink>> {
    link.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn lock(state: &Arc<Mutex<MissionState>>) -> MutexGuard<'_, MissionState> {
    // A panicking task already aborted the run; the state is still the best record of it.
    state
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// What every task body that locks the state shares.
#[derive(Clone)]
struct Shared {
    state: Arc<Mutex<MissionState>>,
    errors: ErrorSlot,
    cost: Arc<CostModel>,
    /// Fired when a task change left the whole map to rescore.
    relevance: Trigger,
}

/// Runs `body` as a job of `task`; its work (what it returns plus what the map core counted)
/// is charged on the virtual clock; an error is kept and stops the run; a finished mission
/// stops it too.
fn guarded(
    shared: &Shared,
    task: CostedTask,
    ctx: &mut JobContext<'_>,
    body: impl FnOnce(&mut MissionState, &mut JobContext<'_>) -> Result<(), SimError>,
) {
    let mut s = lock(&shared.state);
    let result = body(&mut s, ctx);
    let work = s.core.take_work();
    shared.cost.charge(task, ctx, &work);
    if let Err(e) = result {
        let mut slot = shared
            .errors
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        slot.get_or_insert(e);
        ctx.request_stop("a task failed");
    }
    if s.core.rescore_pending() {
        shared.relevance.fire(ctx.publish_ns());
    }
    if let Some(reason) = &s.finished {
        ctx.request_stop(reason.clone());
    }
}

pub fn build(
    config: &HaloConfig,
    state: &Arc<Mutex<MissionState>>,
    mut encoder: SimImageEncoder,
    errors: &ErrorSlot,
    hooks: Hooks,
) -> Result<TaskGraph, SimError> {
    let Hooks {
        mut progress,
        recorder,
        interrupt,
        link,
        replay,
    } = hooks;
    let rt = &config.runtime;
    let t = &rt.tasks;
    let spec = |name: &str, timing: &halo_runtime::TaskTiming| timing.to_spec(name);
    let mut graph = TaskGraph::new(rt.consecutive_miss_limit, rt.on_consecutive_misses);

    let perceive_trigger = Trigger::new();
    let fuse_trigger = Trigger::new();
    let frontier_trigger = Trigger::new();
    let relevance_trigger = Trigger::new();
    let local_trigger = Trigger::new();
    let g = &config.geometry;
    let shared = Shared {
        state: Arc::clone(state),
        errors: Arc::clone(errors),
        cost: Arc::new(CostModel::new(
            rt.cost_profile,
            config.perception.modelled_latency_ms,
            g.modelled_latency_ms,
            f64::from(g.new_frames_per_batch + g.overlap_frames),
        )),
        relevance: relevance_trigger.clone(),
    };
    let frames: Queue<Arc<CapturedFrame>> =
        Queue::triggering("frames", &rt.queues.frames, &perceive_trigger);
    let observations: Queue<Arc<Observation>> =
        Queue::triggering("observations", &rt.queues.observations, &fuse_trigger);
    graph.watch_queue(&frames);
    graph.watch_queue(&observations);
    // With learned geometry, perceived frames go through the reconstruct task first.
    let learned = config.mapping.geometry == GeometrySource::F3dr;
    let reconstruct_trigger = Trigger::new();
    let perceived: Queue<Arc<Observation>> = if learned {
        let q = Queue::triggering("perceived", &rt.queues.observations, &reconstruct_trigger);
        graph.watch_queue(&q);
        q
    } else {
        observations.clone()
    };

    // camera: 2 Hz, a frame only after enough motion.
    {
        let (shared, frames) = (shared.clone(), frames.clone());
        let cost = Arc::clone(&shared.cost);
        let camera = lock(&shared.state).camera.clone();
        let mut frame = camera.new_frame();
        graph.periodic(
            spec("camera", &t.camera)?,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Camera, ctx, |s, ctx| {
                    if s.task.is_none() || !s.capture(ctx.release_ns(), &mut frame)? {
                        return Ok(());
                    }
                    let (world_from_camera_estimate, gps_fix) =
                        s.estimated_world_from_camera(ctx.release_ns());
                    if let Some(writer) = replay
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .as_mut()
                    {
                        writer.write(&frame, gps_fix.as_ref())?;
                    }
                    let captured = CapturedFrame {
                        frame: Arc::new(frame.clone()),
                        world_from_camera_estimate,
                        gps_fix,
                    };
                    let work = Work {
                        items: 1.0,
                        pixels: f64::from(frame.width) * f64::from(frame.height),
                        ..Work::default()
                    };
                    s.core.add_work(&work);
                    cost.charge(CostedTask::Camera, ctx, &s.core.work());
                    frames.push(ctx.publish_ns(), Arc::new(captured));
                    Ok(())
                });
            },
        )?;
    }
    // perceive: the image encoder; its cost per input pixel is the profile's.
    {
        let (errors, observations, frames) =
            (Arc::clone(errors), perceived.clone(), frames.clone());
        let cost = Arc::clone(&shared.cost);
        graph.event(
            spec("perceive", &t.perceive)?,
            &perceive_trigger,
            move |ctx: &mut JobContext<'_>| {
                let mut work = Work::default();
                while let Some(captured) = frames.pop(ctx.start_ns()) {
                    let mut features = PatchFeatures::default();
                    let frame = &captured.value.frame;
                    work.add(&Work {
                        items: 1.0,
                        pixels: f64::from(frame.width) * f64::from(frame.height),
                        ..Work::default()
                    });
                    cost.charge(CostedTask::Perceive, ctx, &work);
                    match encoder.encode(frame, &mut features) {
                        Ok(()) => {
                            let observation = Observation {
                                captured: captured.value,
                                features,
                                geometry: None,
                            };
                            observations.push(ctx.publish_ns(), Arc::new(observation));
                        }
                        Err(e) => {
                            errors
                                .lock()
                                .unwrap_or_else(std::sync::PoisonError::into_inner)
                                .get_or_insert(e);
                            ctx.request_stop("perception failed");
                        }
                    }
                }
            },
        )?;
    }
    // reconstruct: the F3DR network, scale, ICP and the pose graph make frames metric.
    if learned {
        let (shared, observations) = (shared.clone(), observations.clone());
        let cost = Arc::clone(&shared.cost);
        graph.event(
            spec("reconstruct", &t.reconstruct)?,
            &reconstruct_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Reconstruct, ctx, |s, ctx| {
                    let mut done = Vec::new();
                    let mut work = Work::default();
                    while let Some(observation) = perceived.pop(ctx.start_ns()) {
                        let r = s.reconstruct(observation.value)?;
                        work.frames += r.network_frames;
                        work.items += 1.0;
                        done.extend(r.ready);
                    }
                    s.core.add_work(&work);
                    cost.charge(CostedTask::Reconstruct, ctx, &s.core.work());
                    for ready in done {
                        observations.push(ctx.publish_ns(), ready);
                    }
                    Ok(())
                });
            },
        )?;
    }
    // fuse: depth + pose + features into the map.
    {
        let (shared, observations) = (shared.clone(), observations.clone());
        let cost = Arc::clone(&shared.cost);
        let (frontier_trigger, relevance_trigger) =
            (frontier_trigger.clone(), relevance_trigger.clone());
        graph.event(
            spec("fuse", &t.fuse)?,
            &fuse_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Fuse, ctx, |s, ctx| {
                    while let Some(observation) = observations.pop(ctx.start_ns()) {
                        s.fuse(&observation.value)?;
                    }
                    cost.charge(CostedTask::Fuse, ctx, &s.core.work());
                    frontier_trigger.fire(ctx.publish_ns());
                    relevance_trigger.fire(ctx.publish_ns());
                    Ok(())
                });
            },
        )?;
    }
    // frontiers: incremental re-detection in the update boxes.
    {
        let (shared, local_trigger) = (shared.clone(), local_trigger.clone());
        let cost = Arc::clone(&shared.cost);
        graph.event(
            spec("frontiers", &t.frontiers)?,
            &frontier_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Frontiers, ctx, |s, ctx| {
                    s.update_frontiers();
                    cost.charge(CostedTask::Frontiers, ctx, &s.core.work());
                    local_trigger.fire(ctx.publish_ns());
                    Ok(())
                });
            },
        )?;
    }
    // relevance: rescoring for the current task; relevancy termination.
    {
        let shared_here = shared.clone();
        graph.event(
            spec("relevance", &t.relevance)?,
            &relevance_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared_here, CostedTask::Relevance, ctx, |s, ctx| {
                    s.update_relevance(ctx.start_ns())
                });
            },
        )?;
    }
    // global_plan: the region, at a fixed rate.
    {
        let (shared, local_trigger) = (shared.clone(), local_trigger.clone());
        let cost = Arc::clone(&shared.cost);
        graph.periodic(
            spec("global_plan", &t.global_plan)?,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::GlobalPlan, ctx, |s, ctx| {
                    s.plan_global()?;
                    cost.charge(CostedTask::GlobalPlan, ctx, &s.core.work());
                    local_trigger.fire(ctx.publish_ns());
                    Ok(())
                });
            },
        )?;
    }
    // local_plan: the route, when the map or the target changed.
    {
        let shared = shared.clone();
        graph.event(
            spec("local_plan", &t.local_plan)?,
            &local_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::LocalPlan, ctx, |s, ctx| {
                    s.plan_local(ctx.start_ns())
                });
            },
        )?;
    }
    // vehicle: tracks the route; ends tasks at the goal or the time limit.
    {
        let (shared, local_trigger) = (shared.clone(), local_trigger.clone());
        let cost = Arc::clone(&shared.cost);
        let period_ns = ms_to_ns(t.vehicle.period_ms);
        let mut was_done = true;
        graph.periodic(
            spec("vehicle", &t.vehicle)?,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Vehicle, ctx, |s, ctx| {
                    s.step_vehicle(period_ns, ctx.release_ns() + period_ns)?;
                    cost.charge(CostedTask::Vehicle, ctx, &s.core.work());
                    let done = s.vehicle.route_done();
                    if done && !was_done {
                        local_trigger.fire(ctx.publish_ns());
                    }
                    was_done = done;
                    Ok(())
                });
            },
        )?;
    }
    // link: the autopilot over MAVLink (with --mavlink), on the wall clock its timeouts need.
    if lock_link(&link).is_some() {
        let shared = shared.clone();
        let wall = RealClock::new();
        graph.periodic(spec("link", &t.link)?, move |ctx: &mut JobContext<'_>| {
            let mut slot = lock_link(&link);
            let Some(link) = slot.as_mut() else {
                return;
            };
            guarded(&shared, CostedTask::Link, ctx, |s, _| {
                // The link reports where the estimator puts the vehicle, as an autopilot's
                // EKF would.
                let Some(here) = s.estimated_vehicle_m().map(|p| p.map(f64::from)) else {
                    return Ok(());
                };
                let target = s.route.first().map(|p| p.map(f64::from));
                link.step(&wall, here, target)?;
                Ok(())
            });
        })?;
    }
    // record: the flight recorder's samples.
    if lock_recorder(&recorder).is_some() {
        let shared = shared.clone();
        graph.periodic(
            spec("record", &t.record)?,
            move |ctx: &mut JobContext<'_>| {
                let mut slot = lock_recorder(&recorder);
                let Some(recorder) = slot.as_mut() else {
                    return;
                };
                guarded(&shared, CostedTask::Record, ctx, |s, ctx| {
                    recorder.sample(s, ctx.release_ns())
                });
            },
        )?;
    }
    // monitor: progress for people; an interrupt ends the run.
    {
        let state = Arc::clone(state);
        let cost = Arc::clone(&shared.cost);
        graph.periodic(
            spec("monitor", &t.monitor)?,
            move |ctx: &mut JobContext<'_>| {
                cost.charge(CostedTask::Monitor, ctx, &Work::default());
                if interrupt
                    .as_ref()
                    .is_some_and(|flag| flag.load(Ordering::Relaxed))
                {
                    ctx.request_stop("interrupted");
                }
                let s = lock(&state);
                let odometry = s.vehicle.odometry();
                let region = s.core.planner.target().map(|r| {
                    let kind = match r.kind {
                        halo_tasks::planning::RegionKind::Explore => "explore",
                        halo_tasks::planning::RegionKind::Exploit => "exploit",
                    };
                    (r.index.0, r.index.1, kind)
                });
                progress(&Progress {
                    sim_time_s: ctx.release_ns() as f64 * 1e-9,
                    distance_m: odometry.distance_travelled_m,
                    explored_m2: s.core.map.known_area_m2(),
                    task: s.task.as_ref().map(|t| t.text.clone()),
                    region,
                    route_len: s.route.len(),
                    frontier_clusters: s.core.frontiers.clusters().len(),
                });
            },
        )?;
    }
    Ok(graph)
}
