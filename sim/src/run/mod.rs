//! `halo sim`: the mission graph of `halo-onboard` (the one `halo fly` runs) on the virtual
//! clock, with the simulated platform: the world rendered as the camera, GPS and IMU with
//! their noise, a kinematic vehicle, the simulated encoder and F3DR; the truth stays in the
//! platform's body, for the sensors and the scores.

mod body;
mod endpoints;
mod estimate;
mod geo;
mod progress;
mod replay;
mod result;
mod signal;
mod snapshot;
mod track;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use halo_kernels::GridGeometry;
use halo_onboard::{Bridge, Endpoints, GeometrySource, MissionLog, MissionState, Reconstruction};
use halo_runtime::{DeadlineReport, RealClock, Stopwatch, VirtualScheduler};
use halo_tasks::config::GeometrySource as GeometryKind;
use halo_tasks::geometry::Reconstructor;
use halo_tasks::link::{FlightLink, GraphRules, WaypointGraph};
use halo_tasks::mission::MapCore;
use halo_tasks::perception::TextEncoder;

pub use body::{EstimateErrorReport, SimBody};
pub use halo_tasks::record::topics;
pub use progress::{Progress, ProgressSink};
pub use result::{FlightLog, MapGrid, MissionResult, TaskResult, competitive_ratio};
pub use signal::{TaskSignal, goal_direction_auc};
pub use snapshot::render_snapshot;

use crate::camera::NadirCamera;
use crate::config::SimSetup;
use crate::f3dr::f3dr_model;
use crate::image_encoder::SimImageEncoder;
use crate::world::World;
use crate::{SimError, Vehicle};

/// The mission state on the simulated platform.
pub type SimState = MissionState<SimBody>;

/// How to run a mission beyond its config.
#[derive(Default)]
pub struct RunOptions {
    /// Where result.json and the PNG snapshots go; nothing is written without it.
    pub out_dir: Option<PathBuf>,
    /// The name the result is filed under.
    pub mission_name: String,
    pub progress: Option<ProgressSink>,
    /// Write the flight recorder's MCAP log here.
    pub record: Option<PathBuf>,
    /// Set (by a SIGINT / SIGTERM handler) to end the run early; everything recorded is kept.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Also send the mission's hops to an autopilot at this MAVLink URL (e.g. a PX4 or
    /// ArduPilot SITL); the run is then paced to the wall clock.
    pub mavlink: Option<String>,
    /// Save the camera's frames and GPS fixes here, with the world's fence as `area.plan`:
    /// a sequence `halo fly --replay` plays back.
    pub save_replay: Option<PathBuf>,
    /// A ROS 2 node (`--ros2`): the run is then paced to the wall clock, as RViz2 and
    /// other nodes expect, and it stays `ros2.linger_s` after the end for late subscribers.
    pub bridge: Option<Box<dyn Bridge<SimBody>>>,
}

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("out_dir", &self.out_dir)
            .field("mission_name", &self.mission_name)
            .field("record", &self.record)
            .field("mavlink", &self.mavlink)
            .field("save_replay", &self.save_replay)
            .field("bridge", &self.bridge.is_some())
            .finish_non_exhaustive()
    }
}

/// The map covers the world, in cells of the configured size.
fn grid_of(world: &World, cell_m: f32) -> GridGeometry {
    let b = world.bounds();
    let size = b.size();
    GridGeometry {
        origin_x: b.min.x,
        origin_y: b.min.y,
        cell_size: cell_m,
        width: (size.x / cell_m).ceil() as u32,
        height: (size.y / cell_m).ceil() as u32,
    }
}

/// The geometry source `mapping.geometry` names.
fn geometry_source(
    setup: &SimSetup,
    camera: &NadirCamera,
) -> Result<Box<dyn GeometrySource<SimBody>>, SimError> {
    let config = &setup.halo;
    Ok(match config.mapping.geometry {
        GeometryKind::Truth => Box::new(endpoints::RenderedDepth {
            intrinsics: camera.intrinsics,
        }),
        GeometryKind::F3dr => {
            let (model, store) = f3dr_model(setup, camera.intrinsics)?;
            let g = &config.geometry;
            Box::new(endpoints::Learned {
                reconstruction: Reconstruction::new(
                    Reconstructor::new(g, model)?,
                    f64::from(g.new_frames_per_batch + g.overlap_frames),
                ),
                store,
            })
        }
    })
}

/// A mission ready to run: the mission graph wired on the simulated platform.
pub struct PreparedMission {
    pub built: halo_onboard::Built<SimBody>,
    state: Arc<Mutex<SimState>>,
    errors: halo_onboard::ErrorSlot<SimError>,
    link: Option<Arc<Mutex<FlightLink>>>,
    replay: Arc<Mutex<Option<replay::SequenceWriter>>>,
    kernel_backend: String,
    planner_name: String,
    wall: Stopwatch,
}

impl std::fmt::Debug for PreparedMission {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PreparedMission")
            .field("built", &self.built)
            .finish_non_exhaustive()
    }
}

/// Runs the mission `config` describes to its end and returns the scores.
pub fn run_mission(
    setup: &SimSetup,
    text: Arc<dyn TextEncoder>,
    mut options: RunOptions,
) -> Result<MissionResult, SimError> {
    let prepared = prepare_mission(setup, text, &mut options)?;
    simulate(setup, prepared, &options)
}

/// Builds the world, the sensors and the vehicle, and wires the mission graph on them.
pub fn prepare_mission(
    setup: &SimSetup,
    text: Arc<dyn TextEncoder>,
    options: &mut RunOptions,
) -> Result<PreparedMission, SimError> {
    let config = &setup.halo;
    let wall = Stopwatch::start();
    let world = World::from_config(&setup.sim)?;
    let camera = NadirCamera::new(&config.camera)?;
    let start = setup
        .sim
        .start_xy_m
        .map_or(world.default_start_xy(), |[x, y]| {
            glam::Vec2::new(x as f32, y as f32)
        });
    let vehicle = Vehicle::new(&config.vehicle, world.bounds(), start, 0)?;
    let geometry = grid_of(&world, config.mapping.cell_size_m as f32);
    let core = MapCore::for_grid(
        config,
        geometry,
        camera.intrinsics.pixel_count(),
        text.as_ref(),
    )?;
    let kernel_backend = core.kernel_backend();
    let encoder = SimImageEncoder::new(
        &world,
        text.as_ref(),
        &config.perception,
        &setup.sim.image_encoder,
        setup.sim.seed,
    )?;
    let planner_name = core.planner.name().to_owned();
    let fence = geo::world_fence(setup, &world);
    let geometry_source = geometry_source(setup, &camera)?;
    let camera_frame = camera.new_frame();
    let replay = match &options.save_replay {
        Some(dir) => Some(replay::start(dir, setup, &world)?),
        None => None,
    };
    let replay = Arc::new(Mutex::new(replay));
    let body = SimBody::new(setup, world, camera, vehicle, fence.frame)?;
    let tasks = config
        .mission
        .tasks
        .iter()
        .map(|t| t.text.clone())
        .collect();
    let mut state = MissionState::new(config.clone(), core, text, tasks, body)
        .with_time_limit((config.mission.time_limit_s * 1e9) as u64)
        .with_motion_to_start(geometry_source.needs_motion_to_start())
        .with_await_tasks(options.bridge.is_some() && config.ros2.await_tasks);
    if let Some(dir) = &options.out_dir {
        std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
            path: dir.clone(),
            source,
        })?;
        let dir = dir.clone();
        state.on_task_end = Some(Box::new(move |s: &SimState, index: usize| {
            let path = dir.join(format!("task{}.png", index + 1));
            if let Err(e) = write_png(&render_snapshot(s), &path) {
                tracing::error!("snapshot {}: {e}", path.display());
            }
        }));
    }
    state.start_task(0, 0)?;
    let recorder = match &options.record {
        Some(path) => Some(MissionLog::create(
            path,
            "halo sim",
            &fence,
            config.recorder.grid_period_s,
        )?),
        None => None,
    };
    let flight_link = match &options.mavlink {
        Some(url) => {
            let graph =
                WaypointGraph::grid(&fence, config.link.grid_spacing_m, &GraphRules::default())?;
            let link = FlightLink::open(
                &config.link,
                url,
                fence.clone(),
                graph,
                config.vehicle.altitude_m,
            )?;
            tracing::info!(url, mode = ?config.link.mode, "MAVLink: sending the mission's hops; pacing to the wall clock");
            Some(Arc::new(Mutex::new(link)))
        }
        None => None,
    };
    let state = Arc::new(Mutex::new(state));
    let errors = Arc::new(Mutex::new(None));
    let mut progress = options
        .progress
        .take()
        .unwrap_or_else(|| Box::new(|_: &Progress| {}));
    let endpoints = Endpoints {
        camera: Box::new(endpoints::SimCamera {
            frame: camera_frame,
            replay: Arc::clone(&replay),
        }),
        perception: Box::new(endpoints::SimPerception(encoder)),
        geometry: geometry_source,
        vehicle: Box::new(endpoints::SimVehicle::default()),
        link: flight_link.clone(),
        recorder,
        bridge: options.bridge.take(),
        progress: Some(Box::new(move |s: &SimState, now_ns: u64| {
            progress(&Progress::of(s, now_ns));
        })),
        interrupt: options.interrupt.clone(),
    };
    let built = halo_onboard::build(config, &state, &errors, endpoints)?;
    Ok(PreparedMission {
        built,
        state,
        errors,
        link: flight_link,
        replay,
        kernel_backend,
        planner_name,
        wall,
    })
}

fn simulate(
    setup: &SimSetup,
    prepared: PreparedMission,
    options: &RunOptions,
) -> Result<MissionResult, SimError> {
    let config = &setup.halo;
    let PreparedMission {
        built,
        state,
        errors,
        link: flight_link,
        replay,
        kernel_backend,
        planner_name,
        wall,
    } = prepared;
    let mut scheduler = VirtualScheduler::new(built.graph, config.runtime.virtual_cores as usize);
    // One period past the limit, so the vehicle task sees the limit and ends the mission.
    let end_ns = ((config.mission.time_limit_s + 1.0) * 1e9) as u64;
    let has_bridge = lock(&built.bridge).is_some();
    let deadlines = if options.mavlink.is_some() || has_bridge {
        run_paced(&mut scheduler, end_ns)
    } else {
        scheduler.run_until(end_ns)
    };
    let s = state
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let error = errors
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .take();
    let stop_reason = match (&error, &deadlines.stop_reason) {
        (Some(e), _) => format!("error: {e}"),
        (None, Some(reason)) => reason.clone(),
        (None, None) => "time limit".to_owned(),
    };
    let flight_log = built
        .recorder
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .as_mut()
        .map(|r| {
            r.finish(&*s, scheduler.now_ns(), &deadlines, &stop_reason)
                .map(|summary| FlightLog {
                    path: summary.path,
                    messages: summary.messages,
                })
        })
        .transpose()?;
    if let Some(bridge) = lock(&built.bridge).as_mut() {
        bridge.finish(&*s, scheduler.now_ns(), &stop_reason);
    }
    if let Some(mut writer) = replay
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .take()
    {
        writer.finish()?;
    }
    if let Some(e) = error {
        return Err(e);
    }
    let sim_time_s = scheduler.now_ns() as f64 * 1e-9;
    let wall_time_s = wall.elapsed_ns() as f64 * 1e-9;
    let body = &s.platform;
    let tasks = body.results.clone();
    let mean_cr = tasks.iter().map(|t| t.cr).sum::<f64>() / tasks.len().max(1) as f64;
    let result = MissionResult {
        mission: options.mission_name.clone(),
        world: body.world.kind().name().to_owned(),
        seed: setup.sim.seed,
        planner: planner_name,
        success: !tasks.is_empty()
            && tasks.len() >= config.mission.tasks.len()
            && tasks.iter().all(|t| t.success),
        mean_cr,
        travelled_m: body.vehicle.odometry().distance_travelled_m,
        explored_m2: s.core.map.known_area_m2(),
        feature_bytes_per_m2: s.core.map.feature_bytes_per_m2(),
        frames_fused: s.core.frames_fused,
        frames_failed: s.counts.failed,
        last_frame_failure: s.counts.last_failure.clone(),
        gps_fixes_rejected: body.gps_rejected(),
        estimate_error: body.estimate_error(),
        tasks,
        sim_time_s,
        wall_time_s,
        realtime_factor: sim_time_s / wall_time_s.max(1e-9),
        kernel_backend,
        cost_profile: config.runtime.cost_profile.name().to_owned(),
        trajectory_m: body.trajectory.clone(),
        estimated_path_m: polyline_m(&s.trajectory),
        route_left_m: polyline_m(
            &s.here_m
                .into_iter()
                .chain(s.route.iter().copied())
                .collect::<Vec<_>>(),
        ),
        deadlines,
        stop_reason,
        flight_log,
        link: flight_link.as_ref().map(|l| {
            l.lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .report()
        }),
        geometry: built
            .geometry
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .report(),
        map: {
            let g = s.core.map.geometry();
            MapGrid {
                origin_m: [g.origin_x, g.origin_y],
                cell_size_m: g.cell_size,
                width: g.width,
                height: g.height,
            }
        },
        ros2: lock(&built.bridge).as_ref().map(|b| b.report()),
    };
    if let Some(dir) = &options.out_dir {
        write_png(&render_snapshot(&s), &dir.join("final_map.png"))?;
        crate::export::write_json(&dir.join("result.json"), &result)?;
    }
    if has_bridge {
        // Late subscribers (a peer, RViz2 started after the run) still get the latched maps.
        RealClock::new().sleep_until((config.ros2.linger_s * 1e9) as u64);
    }
    Ok(result)
}

/// Virtual time advanced in steps this long, each once the wall clock has caught up.
const PACE_STEP_NS: u64 = 10_000_000;

/// The virtual timeline at wall-clock speed, so an autopilot on the other end of the link
/// sees hops at the rate the mission makes them.
fn run_paced(scheduler: &mut VirtualScheduler, end_ns: u64) -> DeadlineReport {
    let wall = RealClock::new();
    let stop = scheduler.stop_handle();
    let mut t = 0;
    while t < end_ns && !stop.is_stopped() {
        t = (t + PACE_STEP_NS).min(end_ns);
        scheduler.advance_until(t);
        wall.sleep_until(t);
    }
    scheduler.report()
}

fn polyline_m(points: &[[f32; 2]]) -> f64 {
    points
        .windows(2)
        .map(|w| f64::from((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])))
        .sum()
}

fn lock<T: ?Sized>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn write_png(image: &image::RgbImage, path: &Path) -> Result<(), SimError> {
    image.save(path).map_err(|source| SimError::Image {
        path: path.to_owned(),
        source,
    })
}
