//! `halo fly`'s task graph: ARCHITECTURE.md's mission graph as runtime tasks on the real
//! clock, with the timing from config; the shared state is locked only for short task bodies.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use halo_runtime::{JobContext, Queue, RealClock, TaskGraph, Trigger};

use super::reconstruct::Reconstruction;
use super::record::FlightLog;
use super::replay::ImageSource;
use super::state::{FlightState, GatedFrame};
use crate::geometry::MetricFrame;
use crate::link::{FlightLink, Geodetic};
use crate::mission::{CostModel, CostedTask, Work};
use crate::perception::{ImageEncoder, PatchFeatures, RgbImage};
use crate::{Error, ReplayError};

/// The first error any task hit; the run stops on it.
pub type ErrorSlot = Arc<Mutex<Option<Error>>>;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panicking task already aborted the run; the state is still the best record of it.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn keep_error(errors: &ErrorSlot, ctx: &JobContext<'_>, e: Error) {
    lock(errors).get_or_insert(e);
    ctx.request_stop("a task failed");
}

/// What every task body that locks the state shares.
#[derive(Clone)]
struct Shared {
    state: Arc<Mutex<FlightState>>,
    errors: ErrorSlot,
    cost: Arc<CostModel>,
    /// Fired when a task change left the whole map to rescore.
    relevance: Trigger,
}

/// Runs `body` on the state as a job of `task`, charging what the map core counted on the
/// virtual clock (on the real clock the time is measured); an error is kept and stops the
/// run; a finished mission too.
fn guarded(
    shared: &Shared,
    task: CostedTask,
    ctx: &mut JobContext<'_>,
    body: impl FnOnce(&mut FlightState, &mut JobContext<'_>) -> Result<(), Error>,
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

/// The parts the graph's tasks own besides the shared state.
pub struct Parts {
    pub source: Box<dyn ImageSource>,
    pub encoder: Box<dyn ImageEncoder>,
    pub reconstruction: Arc<Mutex<Reconstruction>>,
    pub link: Arc<Mutex<FlightLink>>,
    pub log: Arc<Mutex<Option<FlightLog>>>,
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// Resizes `frame` to the encoder's input when they differ, encodes it, and sets the patch
/// edge to what one feature covers in the frame's own pixels.
fn encode(
    encoder: &mut dyn ImageEncoder,
    size: (u32, u32),
    gated: &GatedFrame,
    out: &mut PatchFeatures,
) -> Result<(), Error> {
    let f = &gated.frame;
    let resized;
    let data: &[u8] = if (f.width, f.height) == size {
        &f.rgb
    } else {
        let image = image::ImageBuffer::<image::Rgb<u8>, &[u8]>::from_raw(
            f.width,
            f.height,
            f.rgb.as_slice(),
        )
        .ok_or_else(|| ReplayError::Frame {
            label: f.label.clone(),
            reason: "RGB data does not fill the frame".to_owned(),
        })?;
        resized = image::imageops::resize(
            &image,
            size.0,
            size.1,
            image::imageops::FilterType::Triangle,
        )
        .into_raw();
        &resized
    };
    let image = RgbImage {
        width: size.0,
        height: size.1,
        data,
    };
    encoder.encode(&image, out)?;
    out.patch_px = f
        .width
        .div_ceil(out.cols.max(1) as u32)
        .max(f.height.div_ceil(out.rows.max(1) as u32));
    Ok(())
}

pub fn build(
    state: &Arc<Mutex<FlightState>>,
    errors: &ErrorSlot,
    parts: Parts,
) -> Result<TaskGraph, Error> {
    let Parts {
        mut source,
        mut encoder,
        reconstruction,
        link,
        log,
        interrupt,
    } = parts;
    // Set once the source has nothing more; the run ends when the pipeline has drained.
    let source_done = Arc::new(AtomicBool::new(false));
    let config = lock(state).config.clone();
    let rt = &config.runtime;
    let t = &rt.tasks;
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
    let frames: Queue<GatedFrame> =
        Queue::triggering("frames", &rt.queues.frames, &perceive_trigger);
    let perceived: Queue<(GatedFrame, PatchFeatures)> =
        Queue::triggering("perceived", &rt.queues.observations, &reconstruct_trigger);
    let metric: Queue<(MetricFrame, PatchFeatures)> =
        Queue::triggering("observations", &rt.queues.observations, &fuse_trigger);
    graph.watch_queue(&frames);
    graph.watch_queue(&perceived);
    graph.watch_queue(&metric);
    let (perceived_watch, metric_watch) = (perceived.clone(), metric.clone());

    // camera: the source's newest frame, through the motion gate.
    {
        let (state, errors, frames, done) = (
            Arc::clone(state),
            Arc::clone(errors),
            frames.clone(),
            Arc::clone(&source_done),
        );
        let cost_camera = Arc::clone(&cost);
        graph.periodic(
            t.camera.to_spec("camera")?,
            move |ctx: &mut JobContext<'_>| {
                cost_camera.charge(CostedTask::Camera, ctx, &Work::default());
                let frame = match source.next_frame(ctx.release_ns()) {
                    Ok(frame) => frame,
                    Err(e) => return keep_error(&errors, ctx, e),
                };
                if source.exhausted() {
                    done.store(true, Ordering::Relaxed);
                }
                let Some(frame) = frame else {
                    return;
                };
                let taken = Work {
                    items: 1.0,
                    pixels: f64::from(frame.width) * f64::from(frame.height),
                    ..Work::default()
                };
                cost_camera.charge(CostedTask::Camera, ctx, &taken);
                let gated = {
                    let mut s = lock(&state);
                    if let Some(fix) = &frame.fix
                        && s.here_m.is_none()
                    {
                        let p = s.enu(fix);
                        s.set_position([p.x as f32, p.y as f32]);
                    }
                    s.gate(frame)
                };
                if let Some(gated) = gated {
                    frames.push(ctx.publish_ns(), gated);
                }
            },
        )?;
    }
    // perceive: the image encoder, owned by this task.
    {
        let (state, errors, frames, perceived) = (
            Arc::clone(state),
            Arc::clone(errors),
            frames.clone(),
            perceived.clone(),
        );
        let e = &config.perception.image_encoder;
        let size = (e.width, e.height);
        let cost = Arc::clone(&cost);
        graph.event(
            t.perceive.to_spec("perceive")?,
            &perceive_trigger,
            move |ctx: &mut JobContext<'_>| {
                let mut work = Work::default();
                while let Some(gated) = frames.pop(ctx.start_ns()) {
                    work.add(&Work {
                        items: 1.0,
                        pixels: f64::from(size.0) * f64::from(size.1),
                        ..Work::default()
                    });
                    cost.charge(CostedTask::Perceive, ctx, &work);
                    let mut features = PatchFeatures::default();
                    if let Err(e) = encode(encoder.as_mut(), size, &gated.value, &mut features) {
                        return keep_error(&errors, ctx, e);
                    }
                    lock(&state).counts.perceived += 1;
                    perceived.push(ctx.publish_ns(), (gated.value, features));
                }
            },
        )?;
    }
    // reconstruct: the F3DR network, scale, ICP and the pose graph, outside the state lock.
    {
        let (state, errors, metric) = (Arc::clone(state), Arc::clone(errors), metric.clone());
        let cost = Arc::clone(&cost);
        let steady = f64::from(g.new_frames_per_batch + g.overlap_frames);
        graph.event(
            t.reconstruct.to_spec("reconstruct")?,
            &reconstruct_trigger,
            move |ctx: &mut JobContext<'_>| {
                let mut r = lock(&reconstruction);
                let mut work = Work::default();
                while let Some(item) = perceived.pop(ctx.start_ns()) {
                    let (gated, features) = item.value;
                    let before = r.report();
                    let pushed = r.push(&gated, features);
                    work.items += 1.0;
                    work.frames += r.report().network_frames_since(&before, steady);
                    cost.charge(CostedTask::Reconstruct, ctx, &work);
                    match pushed {
                        Ok(ready) => {
                            lock(&state).counts.reconstructed += ready.len() as u64;
                            for m in ready {
                                metric.push(ctx.publish_ns(), m);
                            }
                        }
                        Err(e) => return keep_error(&errors, ctx, e),
                    }
                }
            },
        )?;
    }
    // fuse: metric depth, pose and features into the map.
    {
        let shared = shared.clone();
        let cost = Arc::clone(&cost);
        let (frontier_trigger, relevance_trigger) =
            (frontier_trigger.clone(), relevance_trigger.clone());
        graph.event(
            t.fuse.to_spec("fuse")?,
            &fuse_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Fuse, ctx, |s, ctx| {
                    while let Some(m) = metric.pop(ctx.start_ns()) {
                        s.fuse(&m.value.0, &m.value.1)?;
                    }
                    cost.charge(CostedTask::Fuse, ctx, &s.core.work());
                    frontier_trigger.fire(ctx.publish_ns());
                    relevance_trigger.fire(ctx.publish_ns());
                    Ok(())
                });
            },
        )?;
    }
    {
        let (shared, local_trigger) = (shared.clone(), local_trigger.clone());
        let cost = Arc::clone(&cost);
        graph.event(
            t.frontiers.to_spec("frontiers")?,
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
    {
        let shared = shared.clone();
        graph.event(
            t.relevance.to_spec("relevance")?,
            &relevance_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::Relevance, ctx, |s, ctx| {
                    s.update_relevance(ctx.start_ns())
                });
            },
        )?;
    }
    {
        let (shared, local_trigger) = (shared.clone(), local_trigger.clone());
        let cost = Arc::clone(&cost);
        graph.periodic(
            t.global_plan.to_spec("global_plan")?,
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
    {
        let shared = shared.clone();
        graph.event(
            t.local_plan.to_spec("local_plan")?,
            &local_trigger,
            move |ctx: &mut JobContext<'_>| {
                guarded(&shared, CostedTask::LocalPlan, ctx, |s, ctx| {
                    s.plan_local(ctx.start_ns())
                });
            },
        )?;
    }
    // link: the autopilot's position in, the next hop of the route out.
    {
        let shared = shared.clone();
        let wall = RealClock::new();
        graph.periodic(t.link.to_spec("link")?, move |ctx: &mut JobContext<'_>| {
            let mut link = lock(&link);
            guarded(&shared, CostedTask::Link, ctx, |s, _| {
                if let Some(p) = link.link().last_position() {
                    let at = Geodetic {
                        lat_deg: p.lat_deg,
                        lon_deg: p.lon_deg,
                        alt_m: s.frame.origin().alt_m + p.relative_alt_m,
                    };
                    let e = s.enu(&at);
                    s.set_position([e.x as f32, e.y as f32]);
                }
                let Some(here) = s.here_m else {
                    return Ok(());
                };
                let target = s.route.first().map(|p| p.map(f64::from));
                link.step(&wall, here.map(f64::from), target)?;
                Ok(())
            });
        })?;
    }
    // record: the flight recorder's samples.
    if lock(&log).is_some() {
        let shared = shared.clone();
        graph.periodic(
            t.record.to_spec("record")?,
            move |ctx: &mut JobContext<'_>| {
                let mut slot = lock(&log);
                let Some(log) = slot.as_mut() else {
                    return;
                };
                guarded(&shared, CostedTask::Record, ctx, |s, ctx| {
                    log.sample(s, ctx.release_ns())
                });
            },
        )?;
    }
    // monitor: an interrupt, or a drained pipeline after the source's last frame, ends it.
    {
        let (frames, perceived, metric) = (frames.clone(), perceived_watch, metric_watch);
        let mut drained_since: Option<u64> = None;
        let cost = Arc::clone(&cost);
        graph.periodic(
            t.monitor.to_spec("monitor")?,
            move |ctx: &mut JobContext<'_>| {
                cost.charge(CostedTask::Monitor, ctx, &Work::default());
                if interrupt
                    .as_ref()
                    .is_some_and(|flag| flag.load(Ordering::Relaxed))
                {
                    ctx.request_stop("interrupted");
                }
                let idle = frames.is_empty() && perceived.is_empty() && metric.is_empty();
                if source_done.load(Ordering::Relaxed) && idle {
                    let since = *drained_since.get_or_insert(ctx.release_ns());
                    // A few seconds more, for the last batch and the hops it leads to.
                    if ctx.release_ns() - since >= DRAIN_NS {
                        ctx.request_stop("replay ended");
                    }
                }
            },
        )?;
    }
    Ok(graph)
}

const DRAIN_NS: u64 = 5_000_000_000;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::onboard::SourceFrame;

    /// Says what size it was given: one 2-d feature per 16 px patch.
    struct SizeEncoder;

    impl ImageEncoder for SizeEncoder {
        fn patch_px(&self) -> u32 {
            16
        }
        fn dim(&self) -> usize {
            2
        }
        fn encode(&mut self, image: &RgbImage<'_>, out: &mut PatchFeatures) -> Result<(), Error> {
            assert_eq!(image.data.len(), 3 * (image.width * image.height) as usize);
            let (rows, cols) = ((image.height / 16) as usize, (image.width / 16) as usize);
            out.resize(rows, cols, 2, 16);
            Ok(())
        }
    }

    fn gated(width: u32, height: u32, bytes: usize) -> GatedFrame {
        GatedFrame {
            frame: SourceFrame {
                t_ns: 0,
                width,
                height,
                rgb: Arc::new(vec![128; bytes]),
                fix: None,
                label: "frame_00007.png".to_owned(),
            },
            gps_in_world: None,
            world_from_camera_hint: nalgebra::Isometry3::identity(),
        }
    }

    #[test]
    fn frames_are_resized_to_the_encoder_and_patches_cover_the_frame() {
        let mut out = PatchFeatures::default();
        // A 128 x 64 frame for a 64 x 32 encoder: 4 x 2 patches, each 32 frame pixels.
        encode(
            &mut SizeEncoder,
            (64, 32),
            &gated(128, 64, 3 * 128 * 64),
            &mut out,
        )
        .unwrap();
        assert_eq!((out.cols, out.rows, out.patch_px), (4, 2, 32));
        // At the encoder's own size nothing is resized.
        encode(
            &mut SizeEncoder,
            (64, 32),
            &gated(64, 32, 3 * 64 * 32),
            &mut out,
        )
        .unwrap();
        assert_eq!((out.cols, out.rows, out.patch_px), (4, 2, 16));
    }

    #[test]
    fn a_frame_short_of_pixels_is_an_error_naming_it() {
        let mut out = PatchFeatures::default();
        let e = encode(&mut SizeEncoder, (64, 32), &gated(128, 64, 100), &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame_00007.png"), "{e}");
    }
}
