//! Wires [`MISSION_GRAPH`](super::MISSION_GRAPH) on a platform's endpoints: one runtime
//! task per declared task, with the timing from `runtime.tasks`, every job's work charged
//! by the cost model on the virtual clock.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use halo_runtime::{
    JobContext, Queue, QueueSpec, RuntimeError, TaskGraph, TaskSpec, TaskTiming, Trigger, ms_to_ns,
};
use halo_tasks::config::HaloConfig;
use halo_tasks::mission::{CostModel, CostedTask, Work};
use halo_tasks::perception::PatchFeatures;

use super::declare::{TaskDecl, decl};
use crate::frames::{Captured, Observation};
use crate::platform::{Bridge, Endpoints, GeometrySource, Platform};
use crate::record::MissionLog;
use crate::state::MissionState;

/// The first error any task hit; the run stops on it.
pub type ErrorSlot<E> = Arc<Mutex<Option<E>>>;

/// A task as wired: its declaration and its timing contract.
#[derive(Debug, Clone, PartialEq)]
pub struct WiredTask {
    pub decl: &'static TaskDecl,
    pub spec: TaskSpec,
}

/// The graph, what it was wired as, and the endpoints the run reads after it.
pub struct Built<P: Platform> {
    pub graph: TaskGraph,
    pub tasks: Vec<WiredTask>,
    /// Queue name, capacity and overflow policy.
    pub queues: Vec<(&'static str, QueueSpec)>,
    pub geometry: Arc<Mutex<Box<dyn GeometrySource<P>>>>,
    pub recorder: Arc<Mutex<Option<MissionLog>>>,
    /// The ROS 2 node, for the run's end.
    pub bridge: Arc<Mutex<Option<Box<dyn Bridge<P>>>>>,
}

impl<P: Platform> std::fmt::Debug for Built<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Built")
            .field("tasks", &self.tasks)
            .field("queues", &self.queues)
            .finish_non_exhaustive()
    }
}

fn lock<T: ?Sized>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panicking task already aborted the run; the state is still the best record of it.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn keep_error<E>(errors: &ErrorSlot<E>, ctx: &JobContext<'_>, e: E) {
    lock(errors).get_or_insert(e);
    ctx.request_stop("a task failed");
}

/// What every task body that locks the state shares.
struct Shared<P: Platform> {
    state: Arc<Mutex<MissionState<P>>>,
    errors: ErrorSlot<P::Error>,
    cost: Arc<CostModel>,
    /// Fired when a task change left the whole map to rescore.
    relevance: Trigger,
}

impl<P: Platform> Clone for Shared<P> {
    fn clone(&self) -> Self {
        Self {
            state: Arc::clone(&self.state),
            errors: Arc::clone(&self.errors),
            cost: Arc::clone(&self.cost),
            relevance: self.relevance.clone(),
        }
    }
}

/// Runs `body` on the state as a job of `task`; its work (what the map core counted) is
/// charged on the virtual clock (on the real clock the time is measured); an error is kept
/// and stops the run; a finished mission stops it too.
fn guarded<P: Platform>(
    shared: &Shared<P>,
    task: CostedTask,
    ctx: &mut JobContext<'_>,
    body: impl FnOnce(&mut MissionState<P>, &mut JobContext<'_>) -> Result<(), P::Error>,
) {
    let mut s = lock(&shared.state);
    let result = body(&mut s, ctx);
    let work = s.core.take_work();
    shared.cost.charge(task, ctx, &work);
    if let Err(e) = result {
        keep_error(&shared.errors, ctx, e);
    }
    if s.core.rescore_pending() {
        shared.relevance.fire(ctx.publish_ns());
    }
    if let Some(reason) = &s.finished {
        ctx.request_stop(reason.clone());
    }
}

/// Records each task as it is wired, against its declaration.
struct Wiring<'a> {
    timings: &'a halo_tasks::config::SystemTasks,
    tasks: Vec<WiredTask>,
}

impl Wiring<'_> {
    fn spec(&mut self, name: &str) -> Result<TaskSpec, RuntimeError> {
        let decl = decl(name).ok_or_else(|| {
            RuntimeError::Graph(format!("task {name} is not in the mission graph"))
        })?;
        let spec = timing_of(self.timings, name)?.to_spec(name)?;
        self.tasks.push(WiredTask {
            decl,
            spec: spec.clone(),
        });
        Ok(spec)
    }
}

/// `runtime.tasks.<name>`.
pub(crate) fn timing_of<'a>(
    t: &'a halo_tasks::config::SystemTasks,
    name: &str,
) -> Result<&'a TaskTiming, RuntimeError> {
    t.all()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, timing)| timing)
        .ok_or_else(|| RuntimeError::Graph(format!("task {name} has no entry in runtime.tasks")))
}

/// After the camera's last frame and a drained pipeline, this long for the last batch and
/// the hops it leads to.
const DRAIN_NS: u64 = 5_000_000_000;

/// Wires the mission graph on `endpoints`, sharing `state`. Lock order, everywhere: the
/// shared state before any endpoint's own lock (the link, the recorder); `reconstruct`
/// takes its geometry source first and the state only to count, never the reverse.
pub fn build<P: Platform>(
    config: &HaloConfig,
    state: &Arc<Mutex<MissionState<P>>>,
    errors: &ErrorSlot<P::Error>,
    endpoints: Endpoints<P>,
) -> Result<Built<P>, P::Error> {
    let Endpoints {
        mut camera,
        mut perception,
        geometry,
        mut vehicle,
        link,
        recorder,
        bridge,
        mut progress,
        interrupt,
    } = endpoints;
    let rt = &config.runtime;
    let mut wiring = Wiring {
        timings: &rt.tasks,
        tasks: Vec::new(),
    };
    let mut graph = TaskGraph::new(rt.consecutive_miss_limit, rt.on_consecutive_misses);

    let perceive_trigger = Trigger::new();
    let reconstruct_trigger = Trigger::new();
    let fuse_trigger = Trigger::new();
    let frontier_trigger = Trigger::new();
    let relevance_trigger = Trigger::new();
    let local_trigger = Trigger::new();
    let g = &config.geometry;
    let cost = Arc::new(CostModel::new(
        rt.cost_profile,
        config.perception.modelled_latency_ms,
        g.modelled_latency_ms,
        f64::from(g.new_frames_per_batch + g.overlap_frames),
    ));
    let shared = Shared {
        state: Arc::clone(state),
        errors: Arc::clone(errors),
        cost: Arc::clone(&cost),
        relevance: relevance_trigger.clone(),
    };
    let q = &rt.queues;
    let frames: Queue<Captured<P::Frame>> =
        Queue::triggering("frames", &q.frames, &perceive_trigger);
    let perceived: Queue<(Captured<P::Frame>, PatchFeatures)> =
        Queue::triggering("perceived", &q.observations, &reconstruct_trigger);
    let observations: Queue<Observation> =
        Queue::triggering("observations", &q.observations, &fuse_trigger);
    graph.watch_queue(&frames);
    graph.watch_queue(&perceived);
    graph.watch_queue(&observations);
    let queues = vec![
        ("frames", q.frames.clone()),
        ("perceived", q.observations.clone()),
        ("observations", q.observations.clone()),
    ];
    let camera_done = Arc::new(AtomicBool::new(false));
    let geometry = Arc::new(Mutex::new(geometry));
    let recorder = Arc::new(Mutex::new(recorder));
    let bridge = Arc::new(Mutex::new(bridge));

    // camera: a frame for each release the motion gate passes.
    {
        let (frames, done) = (frames.clone(), Arc::clone(&camera_done));
        let (state, cost) = (Arc::clone(state), Arc::clone(&cost));
        graph.periodic(wiring.spec("camera")?, move |ctx: &mut JobContext<'_>| {
            cost.charge(CostedTask::Camera, ctx, &Work::default());
            // A frame that cannot be read (a corrupt file in a replay) is that frame lost.
            let captured = camera
                .capture(&state, ctx.release_ns())
                .unwrap_or_else(|e| {
                    lock(&state).counts.fail("camera", &e);
                    None
                });
            if camera.exhausted() {
                done.store(true, Ordering::Relaxed);
            }
            let Some(captured) = captured else {
                return;
            };
            let taken = Work {
                items: 1.0,
                pixels: f64::from(captured.width) * f64::from(captured.height),
                ..Work::default()
            };
            cost.charge(CostedTask::Camera, ctx, &taken);
            frames.push(ctx.publish_ns(), captured);
        })?;
    }
    // perceive: the image encoder, owned by this task.
    {
        let (frames, perceived) = (frames.clone(), perceived.clone());
        let (state, cost) = (Arc::clone(state), Arc::clone(&cost));
        graph.event(
            wiring.spec("perceive")?,
            &perceive_trigger,
            move |ctx: &mut JobContext<'_>| {
                let mut work = Work::default();
                while let Some(captured) = frames.pop(ctx.start_ns()) {
                    work.add(&Work {
                        items: 1.0,
                        pixels: perception.input_pixels(&captured.value),
                        ..Work::default()
                    });
                    cost.charge(CostedTask::Perceive, ctx, &work);
                    let mut features = PatchFeatures::default();
                    if let Err(e) = perception.encode(&captured.value, &mut features) {
                        lock(&state).counts.fail("perceive", &e);
                        continue;
                    }
                    lock(&state).counts.perceived += 1;
                    perceived.push(ctx.publish_ns(), (captured.value, features));
                }
            },
        )?;
    }
    // reconstruct: the geometry source, outside the state lock.
    {
        let (perceived, observations) = (perceived.clone(), observations.clone());
        let (state, cost, geometry) = (Arc::clone(state), Arc::clone(&cost), Arc::clone(&geometry));
        graph.event(
            wiring.spec("reconstruct")?,
            &reconstruct_trigger,
            move |ctx: &mut JobContext<'_>| {
                let mut source = lock(&geometry);
                let mut work = Work::default();
                while let Some(item) = perceived.pop(ctx.start_ns()) {
                    let (captured, features) = item.value;
                    let made = source.push(captured, features);
                    work.items += 1.0;
                    if let Ok(made) = &made {
                        work.frames += made.network_frames;
                    }
                    cost.charge(CostedTask::Reconstruct, ctx, &work);
                    match made {
                        Ok(made) => {
                            lock(&state).counts.reconstructed += made.ready.len() as u64;
                            for observation in made.ready {
                                observations.push(ctx.publish_ns(), observation);
                            }
                        }
                        Err(e) => lock(&state).counts.fail("reconstruct", &e),
                    }
                }
            },
        )?;
    }
    // fuse: metric depth, pose and features into the map.
    {
        let (shared, cost, observations) =
            (shared.clone(), Arc::clone(&cost), observations.clone());
        let (frontier_trigger, relevance_trigger) =
            (frontier_trigger.clone(), relevance_trigger.clone());
        graph.event(
            wiring.spec("fuse")?,
            &fuse_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Fuse, ctx, |s, ctx| {
                    while let Some(observation) = observations.pop(ctx.start_ns()) {
                        if let Err(e) = s.fuse(&observation.value) {
                            s.counts.fail("fuse", &e);
                        }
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
        let (shared, cost, local_trigger) =
            (shared.clone(), Arc::clone(&cost), local_trigger.clone());
        graph.event(
            wiring.spec("frontiers")?,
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
        let shared = shared.clone();
        graph.event(
            wiring.spec("relevance")?,
            &relevance_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Relevance, ctx, |s, ctx| {
                    s.update_relevance(ctx.start_ns())
                });
            },
        )?;
    }
    // global_plan: the region, at a fixed rate.
    {
        let (shared, cost, local_trigger) =
            (shared.clone(), Arc::clone(&cost), local_trigger.clone());
        graph.periodic(
            wiring.spec("global_plan")?,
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
            wiring.spec("local_plan")?,
            &local_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::LocalPlan, ctx, |s, ctx| {
                    s.plan_local(ctx.start_ns())
                });
            },
        )?;
    }
    // vehicle: where the estimator puts it; tasks end at the goal or the time limit.
    {
        let (shared, cost, local_trigger) =
            (shared.clone(), Arc::clone(&cost), local_trigger.clone());
        let period_ns = ms_to_ns(rt.tasks.vehicle.period_ms);
        let mut was_done = true;
        graph.periodic(wiring.spec("vehicle")?, move |ctx: &mut JobContext<'_>| {
            guarded(&shared, CostedTask::Vehicle, ctx, |s, ctx| {
                let now_ns = ctx.release_ns() + period_ns;
                vehicle.step(s, period_ns, now_ns)?;
                s.check_termination(None, now_ns)?;
                s.check_time_limit(now_ns)?;
                cost.charge(CostedTask::Vehicle, ctx, &s.core.work());
                if s.route_done && !was_done {
                    local_trigger.fire(ctx.publish_ns());
                }
                was_done = s.route_done;
                Ok(())
            });
        })?;
    }
    // link: the next hop of the route to the autopilot (its own I/O thread talks to it, on
    // the wall clock its timeouts need).
    if let Some(link) = link {
        let shared = shared.clone();
        graph.periodic(wiring.spec("link")?, move |ctx: &mut JobContext<'_>| {
            // The state first, then the link, as the vehicle task takes them.
            guarded(&shared, CostedTask::Link, ctx, |s, ctx| {
                let mut link = lock(&link);
                let Some(here) = s.here_m else {
                    return Ok(());
                };
                // While held (a lost camera) no hop goes out; held too long, the failsafe.
                let target = match &s.hold {
                    Some(_) => None,
                    None => s.route.first().map(|p| p.map(f64::from)),
                };
                link.step(here.map(f64::from), target)?;
                let failsafe_after_ns = (s.config.link.camera_failsafe_s * 1e9) as u64;
                let lost_ns = (s.config.link.camera_lost_s * 1e9) as u64;
                if let Some(hold) = &mut s.hold
                    && !hold.failsafe_sent
                    && ctx.release_ns() + lost_ns >= hold.since_ns + failsafe_after_ns
                {
                    tracing::error!("{}: sending the failsafe", hold.reason);
                    link.command_failsafe();
                    hold.failsafe_sent = true;
                }
                Ok(())
            });
        })?;
    }
    // record: the flight recorder's samples.
    if lock(&recorder).is_some() {
        let (shared, recorder) = (shared.clone(), Arc::clone(&recorder));
        graph.periodic(wiring.spec("record")?, move |ctx: &mut JobContext<'_>| {
            guarded(&shared, CostedTask::Record, ctx, |s, ctx| {
                let mut recorder = lock(&recorder);
                if let Some(log) = recorder.as_mut()
                    && let Err(e) = log.sample(s, ctx.release_ns())
                {
                    // A full or failing disk ends the log, not the flight.
                    tracing::error!("flight recorder stopped: {e}");
                    *recorder = None;
                }
                Ok(())
            });
        })?;
    }
    // ros2: the mission out to a ROS 2 graph, tasks in from it.
    if lock(&bridge).is_some() {
        let (shared, bridge) = (shared.clone(), Arc::clone(&bridge));
        graph.periodic(wiring.spec("ros2")?, move |ctx: &mut JobContext<'_>| {
            guarded(&shared, CostedTask::Ros2, ctx, |s, ctx| {
                match lock(&bridge).as_mut() {
                    Some(bridge) => bridge.step(s, ctx.release_ns()),
                    None => Ok(()),
                }
            });
        })?;
    }
    // monitor: progress for people; an interrupt, or a drained pipeline after the camera's
    // last frame, ends the run.
    {
        let state = Arc::clone(state);
        let (frames, perceived, observations) =
            (frames.clone(), perceived.clone(), observations.clone());
        let mut drained_since: Option<u64> = None;
        graph.periodic(wiring.spec("monitor")?, move |ctx: &mut JobContext<'_>| {
            cost.charge(CostedTask::Monitor, ctx, &Work::default());
            if interrupt
                .as_ref()
                .is_some_and(|flag| flag.load(Ordering::Relaxed))
            {
                ctx.request_stop("interrupted");
            }
            if let Some(progress) = progress.as_mut() {
                progress(&lock(&state), ctx.release_ns());
            }
            let idle = frames.is_empty() && perceived.is_empty() && observations.is_empty();
            if camera_done.load(Ordering::Relaxed) && idle {
                let since = *drained_since.get_or_insert(ctx.release_ns());
                if ctx.release_ns() - since >= DRAIN_NS {
                    ctx.request_stop("replay ended");
                }
            }
        })?;
    }
    Ok(Built {
        graph,
        tasks: wiring.tasks,
        queues,
        geometry,
        recorder,
        bridge,
    })
}
