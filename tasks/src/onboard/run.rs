//! One `halo fly` run: the plan's fence and waypoint graph, the models, the link; the task
//! graph on the real clock until the source ends, the mission completes or time runs out.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use halo_kernels::GridGeometry;
use halo_runtime::{DeadlineReport, RealScheduler, RtSetup, Stopwatch};
use serde::Serialize;

use super::graph::{self, Parts};
use super::reconstruct::Reconstruction;
use super::record::{FlightLog, LogSummary};
use super::replay::ImageSource;
use super::state::{FlightState, FlightTaskResult, FrameCounts};
use crate::config::{F3drBackend, HaloConfig};
use crate::geometry::{GeometryReport, Reconstructor};
use crate::link::{Fence, FlightLink, FlightLinkReport, GraphRules, Plan, WaypointGraph, export};
use crate::mission::MapCore;
use crate::perception::{
    ImageEncoder, TextEncoder, TractF3dr, TractImageEncoder, TractImageEncoderOptions,
};
use crate::{Error, LinkError};

/// Hops keep this far inside the fence's edges (GPS error, the vehicle's turn).
const FENCE_MARGIN_M: f64 = 5.0;
/// The map reaches this far past the fence: the camera sees beyond where it may fly.
const MAP_MARGIN_M: f64 = 50.0;

#[derive(Debug, Default)]
pub struct FlightOptions {
    /// QGroundControl `.plan`: origin, fences, waypoints (none: a grid graph in the fence).
    pub plan: PathBuf,
    /// The autopilot, e.g. `udpout:127.0.0.1:14540` or `serial:/dev/ttyTHS1:921600`.
    pub mavlink: String,
    /// Tasks in words, in order; empty: the config's mission.
    pub tasks: Vec<String>,
    /// Stop after this long at the latest.
    pub duration_s: Option<f64>,
    /// Set (by a SIGINT / SIGTERM handler) to end the run early.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Write result.json, route.plan and route.geojson here.
    pub out_dir: Option<PathBuf>,
    /// The flight recorder's MCAP log.
    pub record: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FlightReport {
    pub plan: String,
    pub frames: FrameCounts,
    pub explored_m2: f64,
    pub tasks: Vec<FlightTaskResult>,
    pub route_m: Vec<[f32; 2]>,
    pub geometry: GeometryReport,
    pub link: FlightLinkReport,
    pub kernel_backend: String,
    pub wall_time_s: f64,
    pub stop_reason: String,
    pub flight_log: Option<LogSummary>,
    pub deadlines: DeadlineReport,
}

fn fence_of(plan: &Plan, config: &HaloConfig) -> Fence {
    Fence {
        frame: plan.frame,
        inclusion: plan.inclusion.clone(),
        exclusions: plan.exclusions.clone(),
        min_altitude_m: config.link.min_altitude_m,
        max_altitude_m: config.link.max_altitude_m,
        margin_m: FENCE_MARGIN_M,
    }
}

/// The map covers the inclusion fence's bounding box and a margin around it.
fn grid_over(fence: &Fence, cell_m: f64) -> GridGeometry {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for v in &fence.inclusion.vertices {
        for k in 0..2 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    let cells = |k: usize| ((hi[k] - lo[k] + 2.0 * MAP_MARGIN_M) / cell_m).ceil() as u32;
    GridGeometry {
        origin_x: (lo[0] - MAP_MARGIN_M) as f32,
        origin_y: (lo[1] - MAP_MARGIN_M) as f32,
        cell_size: cell_m as f32,
        width: cells(0),
        height: cells(1),
    }
}

fn image_encoder(config: &HaloConfig) -> Result<TractImageEncoder, Error> {
    let e = &config.perception.image_encoder;
    TractImageEncoder::load(&TractImageEncoderOptions {
        model: e.model.clone(),
        model_sha256: e.model_sha256.clone(),
        width: e.width,
        height: e.height,
        patch_px: config.perception.patch_px,
        mean: e.mean,
        std: e.std,
        skip_tokens: e.skip_tokens as usize,
        accelerator: e.accelerator,
    })
}

/// Flies `config`'s mission (or `options.tasks`) from `source` over the link.
pub fn run_flight(
    config: &HaloConfig,
    text: Arc<dyn TextEncoder>,
    source: Box<dyn ImageSource>,
    options: FlightOptions,
) -> Result<FlightReport, Error> {
    let wall = Stopwatch::start();
    if config.geometry.model.backend != F3drBackend::Tract {
        return Err(LinkError::Config(
            "halo fly maps with a real network: set geometry.model.backend = \"tract\" \
             (config/orin.toml does)"
                .to_owned(),
        )
        .into());
    }
    let plan = Plan::load(&options.plan)?;
    let fence = fence_of(&plan, config);
    let rules = GraphRules::default();
    let waypoints = if plan.waypoints.is_empty() {
        WaypointGraph::grid(&fence, config.link.grid_spacing_m, &rules)?
    } else {
        WaypointGraph::from_plan(&plan, &fence, &rules)?
    };
    let encoder = image_encoder(config)?;
    if encoder.dim() != text.dim() {
        return Err(Error::Model {
            path: config.perception.image_encoder.model.clone(),
            reason: format!(
                "features are {}-d, the text encoder's {}-d: they must share one space",
                encoder.dim(),
                text.dim()
            ),
        });
    }
    let network = TractF3dr::load(&config.geometry.model.tract)?;
    let reconstruction = Arc::new(Mutex::new(Reconstruction::new(Reconstructor::new(
        &config.geometry,
        Box::new(network),
    )?)));
    let pixels = (config.camera.width_px * config.camera.height_px) as usize;
    let grid = grid_over(&fence, config.mapping.cell_size_m);
    let core = MapCore::for_grid(config, grid, pixels, text.as_ref())?;
    let kernel_backend = core.kernel_backend();
    let tasks = if options.tasks.is_empty() {
        config
            .mission
            .tasks
            .iter()
            .map(|t| t.text.clone())
            .collect()
    } else {
        options.tasks.clone()
    };
    let mut state = FlightState::new(config.clone(), fence.frame, core, text, tasks);
    state.start_task(0, 0)?;
    let link = FlightLink::open(
        &config.link,
        &options.mavlink,
        fence.clone(),
        waypoints,
        config.vehicle.altitude_m,
    )?;
    tracing::info!(url = %options.mavlink, mode = ?config.link.mode, "MAVLink: flying the mission's hops");
    let link = Arc::new(Mutex::new(link));
    let log = match &options.record {
        Some(path) => Some(FlightLog::create(
            path,
            &fence,
            config.recorder.grid_period_s,
        )?),
        None => None,
    };
    let log = Arc::new(Mutex::new(log));
    let state = Arc::new(Mutex::new(state));
    let errors = Arc::new(Mutex::new(None));
    let parts = Parts {
        source,
        encoder: Box::new(encoder),
        reconstruction: Arc::clone(&reconstruction),
        link: Arc::clone(&link),
        log: Arc::clone(&log),
        interrupt: options.interrupt.clone(),
    };
    let graph = graph::build(&state, &errors, parts)?;
    let rt = RtSetup {
        sched_fifo: config.runtime.sched_fifo,
        cpu_affinity: config.runtime.cpu_affinity.clone(),
    };
    // Without a limit the source's end or the mission's completion stops the run.
    let limit = Duration::from_secs_f64(options.duration_s.unwrap_or(86_400.0).max(0.0));
    let deadlines = RealScheduler::new(graph, rt).run_for(limit)?;
    let error = errors
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .take();
    let stop_reason = deadlines
        .stop_reason
        .clone()
        .unwrap_or_else(|| "time limit".to_owned());
    let mut s = state
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    // The task under way when the run stopped is reported, not found.
    let now_ns = (wall.elapsed_s() * 1e9) as u64;
    if error.is_none() && s.task().is_some() && s.finished.is_none() {
        s.end_task(false, &format!("stopped: {stop_reason}"), now_ns)?;
    }
    // The log is finished on every way out, an error's included: what it holds is kept.
    let log_stop = match &error {
        Some(e) => format!("error: {e}"),
        None => stop_reason.clone(),
    };
    let flight_log = match log
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .as_mut()
    {
        Some(log) => Some(log.finish(&s, now_ns, &deadlines, &log_stop)?),
        None => None,
    };
    if let Some(e) = error {
        return Err(e);
    }
    let link = link
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .report();
    let geometry = reconstruction
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .report();
    let report = FlightReport {
        plan: options.plan.display().to_string(),
        frames: s.counts.clone(),
        explored_m2: s.core.map.known_area_m2(),
        tasks: s.results.clone(),
        route_m: s.route.clone(),
        geometry,
        link,
        kernel_backend,
        wall_time_s: wall.elapsed_s(),
        stop_reason,
        flight_log,
        deadlines,
    };
    if let Some(dir) = &options.out_dir {
        write_outputs(dir, &report, &fence, config.vehicle.altitude_m)?;
    }
    Ok(report)
}

fn write_json(path: &std::path::Path, value: &impl Serialize) -> Result<(), Error> {
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::Record {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    std::fs::write(path, text).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })
}

/// result.json, and the route left to fly with the fences as `route.plan` (QGroundControl)
/// and `route.geojson`.
fn write_outputs(
    dir: &std::path::Path,
    report: &FlightReport,
    fence: &Fence,
    altitude_m: f64,
) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_owned(),
        source,
    })?;
    let route: Vec<[f64; 2]> = report.route_m.iter().map(|p| p.map(f64::from)).collect();
    write_json(&dir.join("result.json"), report)?;
    write_json(
        &dir.join("route.plan"),
        &export::plan_json(fence, &route, altitude_m),
    )?;
    write_json(&dir.join("route.geojson"), &export::geojson(fence, &route))
}

#[cfg(test)]
#[path = "run_tests.rs"]
mod tests;
