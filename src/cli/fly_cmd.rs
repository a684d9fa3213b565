//! `halo fly`: the mission graph on the real clock, over MAVLink to an autopilot; or a
//! recorded sequence replayed on the virtual clock, the same way every time.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use anyhow::Context;
use halo_onboard::flight::{FlightClock, FlightOptions, ImageSource, ReplaySource, run_flight};
use halo_tasks::config::HaloConfig;
use halo_tasks::perception::{MiniLmEncoder, TextEncoder};

use super::sim_cmd::interrupt_flag;

#[derive(Debug, clap::Args)]
pub struct FlyArgs {
    /// Config files layered over the built-in defaults (e.g. config/orin.toml).
    #[arg(long = "config")]
    pub configs: Vec<PathBuf>,
    /// QGroundControl .plan: home (the origin), one inclusion fence, exclusion fences and
    /// waypoints (without waypoints, a grid graph inside the fence).
    #[arg(long)]
    pub plan: PathBuf,
    /// The autopilot: udpout:HOST:PORT, udpin:ADDR:PORT or serial:DEVICE:BAUD (default: the
    /// config's link.url).
    #[arg(long)]
    pub mavlink: Option<String>,
    /// A task in words; repeat for several, in order (default: the config's mission).
    #[arg(long)]
    pub task: Vec<String>,
    /// Replay a recorded sequence: images.csv, gps.csv and the images they list.
    #[arg(
        long,
        required_unless_present_any = ["camera", "ros2_camera"],
        conflicts_with_all = ["camera", "ros2_camera"]
    )]
    pub replay: Option<PathBuf>,
    /// A live camera: a GStreamer pipeline description, its source chain only (halo adds
    /// `videoconvert ! appsink`), e.g. `udpsrc port=5600 caps="application/x-rtp,
    /// encoding-name=H264" ! rtph264depay ! avdec_h264` (needs the `gstreamer` feature).
    #[arg(long)]
    pub camera: Option<String>,
    /// `real`: fly (the default). `virtual`: replay on the virtual clock, each job charged by
    /// the cost model (`runtime.cost_profile`), deterministic and as fast as the machine
    /// allows; without --mavlink the frames' fixes are the vehicle's position.
    #[arg(long, value_enum, default_value = "real")]
    pub clock: ClockArg,
    /// Stop after this many seconds at the latest.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Write result.json, route.plan and route.geojson here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The flight recorder's MCAP log (default: OUT/flight.mcap with --out, else
    /// out/flights/fly.mcap).
    #[arg(long, conflicts_with = "no_record")]
    pub record: Option<PathBuf>,
    /// Do not write the MCAP log.
    #[arg(long)]
    pub no_record: bool,
    /// Join a ROS 2 graph as a node (the [ros2] config: domain, names, topics): maps, pose,
    /// TF, route and events out; tasks in on the task topic.
    #[arg(long)]
    pub ros2: bool,
    /// Take the camera's frames (sensor_msgs/Image or CompressedImage) and the GPS fixes
    /// (sensor_msgs/NavSatFix) from the ROS 2 graph: the topics in [ros2.camera].
    #[arg(long, conflicts_with = "camera")]
    pub ros2_camera: bool,
}

/// The replay, or the live camera (started here: a pipeline that does not start is refused
/// before anything flies).
fn image_source(args: &FlyArgs, config: &HaloConfig) -> anyhow::Result<Box<dyn ImageSource>> {
    if args.ros2_camera {
        anyhow::ensure!(
            args.clock == ClockArg::Real,
            "--ros2-camera is live: it flies on the real clock, not --clock virtual"
        );
        return super::ros2::camera(&config.ros2);
    }
    if let Some(pipeline) = &args.camera {
        anyhow::ensure!(
            args.clock == ClockArg::Real,
            "--camera is live: it flies on the real clock, not --clock virtual"
        );
        return live_camera(pipeline);
    }
    let Some(dir) = &args.replay else {
        anyhow::bail!("give --replay DIR or --camera PIPELINE");
    };
    let source = ReplaySource::open(dir)?;
    eprintln!(
        "replay {}: {} frames over {:.1} s",
        dir.display(),
        source.frame_count(),
        source.duration_ns() as f64 * 1e-9
    );
    Ok(Box::new(source))
}

#[cfg(feature = "gstreamer")]
fn live_camera(pipeline: &str) -> anyhow::Result<Box<dyn ImageSource>> {
    let camera = halo_onboard::flight::LiveCamera::open(pipeline, 10.0)?;
    eprintln!("camera: `{pipeline}` playing");
    Ok(Box::new(camera))
}

#[cfg(not(feature = "gstreamer"))]
fn live_camera(_: &str) -> anyhow::Result<Box<dyn ImageSource>> {
    anyhow::bail!(
        "--camera needs a halo built with the `gstreamer` feature (cargo build --release \
         --features gstreamer, with libgstreamer1.0-dev and libgstreamer-plugins-base1.0-dev)"
    )
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClockArg {
    Real,
    Virtual,
}

use super::ros2::Stamps;

pub fn run(args: &FlyArgs) -> anyhow::Result<ExitCode> {
    let config = HaloConfig::load(&args.configs)?;
    let source = image_source(args, &config)?;
    let text: Arc<dyn TextEncoder> =
        Arc::new(MiniLmEncoder::load(&config.perception.text_encoder)?);
    let interrupt = interrupt_flag();
    let options = FlightOptions {
        plan: args.plan.clone(),
        mavlink: match args.clock {
            ClockArg::Real => Some(
                args.mavlink
                    .clone()
                    .unwrap_or_else(|| config.link.url.clone()),
            ),
            ClockArg::Virtual => args.mavlink.clone(),
        },
        clock: match args.clock {
            ClockArg::Real => FlightClock::Real,
            ClockArg::Virtual => FlightClock::Virtual,
        },
        tasks: args.task.clone(),
        duration_s: args.duration,
        interrupt: Some(Arc::clone(&interrupt)),
        out_dir: args.out.clone(),
        record: match (&args.record, &args.out) {
            _ if args.no_record => None,
            (Some(path), _) => Some(path.clone()),
            (None, Some(dir)) => Some(dir.join("flight.mcap")),
            (None, None) => Some(PathBuf::from("out/flights/fly.mcap")),
        },
        bridge: match (args.ros2, args.clock) {
            (false, _) => None,
            (true, ClockArg::Real) => Some(super::ros2::open(&config.ros2, Stamps::Wall)?),
            (true, ClockArg::Virtual) => Some(super::ros2::open(&config.ros2, Stamps::Simulated)?),
        },
    };
    let report = run_flight(&config, text, source, options)
        .with_context(|| format!("halo fly --plan {}", args.plan.display()))?;
    println!("{}", report.deadlines.table());
    let f = &report.frames;
    let hops = report.link.as_ref().map_or_else(
        || "no autopilot".to_owned(),
        |l| {
            format!(
                "{} hops sent, {} acknowledged",
                l.link.hops_sent, l.link.hops_acked
            )
        },
    );
    eprintln!(
        "{} frames taken, {} gated, {} perceived, {} fused; {:.0} m2 known; {hops}; stop: {}",
        f.taken, f.gated, f.perceived, f.fused, report.explored_m2, report.stop_reason
    );
    for (k, t) in report.tasks.iter().enumerate() {
        eprintln!(
            "task {}: {:?} {} ({})",
            k + 1,
            t.text,
            if t.found { "found" } else { "not found" },
            t.reason
        );
    }
    if let Some(dir) = &args.out {
        eprintln!("wrote {}", dir.join("result.json").display());
    }
    if let Some(log) = &report.flight_log {
        let messages: u64 = log.messages.values().sum();
        eprintln!(
            "flight log {} ({messages} messages on {} topics)",
            log.path,
            log.messages.len()
        );
    }
    Ok(if interrupt.load(Ordering::Relaxed) {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}
