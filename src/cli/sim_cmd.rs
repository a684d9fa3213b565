//! `halo sim`: a whole mission (or a list of them) in simulation, and `halo sim world`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use halo_sim::config::SimSetup;
use halo_sim::run::{MissionResult, Progress, RunOptions, run_mission};
use halo_sim::world::World;

use super::missions::{MissionLayer, SIM_PROFILE, builtin, mission_toml, missions_file, quoted};
use halo_tasks::perception::{MiniLmEncoder, TextEncoder};

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SimArgs {
    #[command(subcommand)]
    pub command: Option<SimCommand>,
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Debug, clap::Subcommand)]
pub enum SimCommand {
    /// Write a world as a PNG (coloured by class, with a legend) and a JSON instance list.
    World {
        #[arg(long, default_value = "polycity")]
        world: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "out/world")]
        out: PathBuf,
    },
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Config files layered over the built-in sim profile.
    #[arg(long = "config")]
    pub configs: Vec<PathBuf>,
    /// A built-in mission (Table II): polycity-easy, polycity-medium, polycity-hard,
    /// forest-easy, forest-medium, forest-hard, real-flight.
    #[arg(long, conflicts_with_all = ["task", "missions"])]
    pub mission: Option<String>,
    /// A TOML file with a list of missions ([[missions]] name, world, seed, tasks).
    #[arg(long)]
    pub missions: Option<PathBuf>,
    #[arg(long)]
    pub world: Option<String>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// A task in words; repeat for a multi-task mission, each followed by its --goal.
    #[arg(long)]
    pub task: Vec<String>,
    /// Goal classes of the matching --task (comma-separated for several).
    #[arg(long)]
    pub goal: Vec<String>,
    /// Planner by name: halo, gain (halo-rs's own), gain-blind (gain ignoring the task, an
    /// ablation), coverage, frontier, fuel, fuel-simple, vlfm or vlfm-simple.
    #[arg(long)]
    pub planner: Option<String>,
    /// Map kernels: auto, gpu or cpu.
    #[arg(long)]
    pub backend: Option<String>,
    /// Where the map's depth and poses come from: truth (the renderer's depth at the
    /// GPS/IMU pose) or f3dr (the learned-geometry pipeline, `[geometry]`).
    #[arg(long)]
    pub geometry: Option<String>,
    /// What each job costs on the virtual clock: dev (this project's 2-core development
    /// machine) or orin (a Jetson AGX Orin), `runtime.cost_profile`.
    #[arg(long)]
    pub cost_profile: Option<String>,
    /// The world's side in metres (`sim.world_size_m`; default the paper's size): a larger
    /// world has its landmarks in proportion to its area.
    #[arg(long)]
    pub world_size_m: Option<f32>,
    /// How many of the paper's landmark sets the world holds (`sim.landmark_sets`; default one
    /// per paper-sized area): 1 in a large world spreads the paper's goals over all of it.
    #[arg(long)]
    pub landmark_sets: Option<u32>,
    /// Mission time limit, seconds of simulated time.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Write result.json and PNG snapshots here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress lines.
    #[arg(long)]
    pub no_progress: bool,
    /// The flight recorder's MCAP log (default: OUT/flight.mcap with --out, else
    /// out/flights/MISSION-WORLD-seedN.mcap).
    #[arg(long, conflicts_with = "no_record")]
    pub record: Option<PathBuf>,
    /// Do not write the MCAP log.
    #[arg(long)]
    pub no_record: bool,
    /// Also send the hops to an autopilot (PX4 / ArduPilot SITL) over MAVLink 2, e.g.
    /// udpout:127.0.0.1:14540 or udpin:0.0.0.0:14550; the run is then paced to real time.
    /// Mode, signing and failsafe come from the [link] config.
    #[arg(long)]
    pub mavlink: Option<String>,
    /// Save the camera's frames and GPS fixes here (with the world's fence as area.plan),
    /// for `halo fly --replay DIR --plan DIR/area.plan`.
    #[arg(long)]
    pub save_replay: Option<PathBuf>,
    /// Join a ROS 2 graph as a node (the [ros2] config: domain, names, topics): maps, pose,
    /// TF, route, events and /clock out, tasks in on the task topic; the run is then paced
    /// to real time.
    #[arg(long)]
    pub ros2: bool,
}

/// Where a mission's MCAP log goes (None with --no-record).
fn record_path(
    args: &RunArgs,
    several: bool,
    name: &str,
    setup: &SimSetup,
    out_dir: Option<&Path>,
) -> Option<PathBuf> {
    if args.no_record {
        return None;
    }
    Some(match (&args.record, out_dir) {
        (Some(path), _) if several => {
            let stem = path
                .file_stem()
                .map_or("flight".into(), |s| s.to_string_lossy());
            path.with_file_name(format!("{stem}-{name}.mcap"))
        }
        (Some(path), _) => path.clone(),
        (None, Some(dir)) => dir.join("flight.mcap"),
        (None, None) => PathBuf::from("out/flights").join(format!(
            "{name}-{}-seed{}.mcap",
            setup.sim.world, setup.sim.seed
        )),
    })
}

/// SIGINT / SIGTERM end the mission in order (maps, deadline report and log finished); a
/// second one exits at once.
pub(super) fn interrupt_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let handler_flag = Arc::clone(&flag);
    let installed = ctrlc::set_handler(move || {
        if handler_flag.swap(true, Ordering::Relaxed) {
            std::process::exit(130);
        }
        eprintln!("interrupted: finishing the run and its flight log (again to quit now)");
    });
    if let Err(e) = installed {
        tracing::warn!("no SIGINT/SIGTERM handler ({e}): an interrupt loses the log summary");
    }
    flag
}

fn flags_toml(args: &RunArgs) -> anyhow::Result<String> {
    let mut sim = String::new();
    if let Some(world) = &args.world {
        sim += &format!("world = {}\n", quoted(world));
    }
    if let Some(seed) = args.seed {
        sim += &format!("seed = {seed}\n");
    }
    if let Some(size) = args.world_size_m {
        sim += &format!("world_size_m = {size:?}\n");
    }
    if let Some(sets) = args.landmark_sets {
        sim += &format!("landmark_sets = {sets}\n");
    }
    let mut out = String::new();
    if !sim.is_empty() {
        out += &format!("[sim]\n{sim}");
    }
    if let Some(planner) = &args.planner {
        out += &format!("[planner]\nname = {}\n", quoted(planner));
    }
    if let Some(profile) = &args.cost_profile {
        out += &format!("[runtime]\ncost_profile = {}\n", quoted(profile));
    }
    let mut mapping = String::new();
    if let Some(backend) = &args.backend {
        mapping += &format!("backend = {}\n", quoted(backend));
    }
    if let Some(geometry) = &args.geometry {
        mapping += &format!("geometry = {}\n", quoted(geometry));
    }
    if !mapping.is_empty() {
        out += &format!("[mapping]\n{mapping}");
    }
    let extra = args
        .time_limit
        .map_or(String::new(), |s| format!("time_limit_s = {s:?}\n"));
    let mut tasks = None;
    if !args.task.is_empty() {
        anyhow::ensure!(
            args.goal.len() == args.task.len(),
            "--task given {} times but --goal {} times: give each task its goal classes",
            args.task.len(),
            args.goal.len()
        );
        let list: Vec<(String, Vec<String>)> = args
            .task
            .iter()
            .zip(&args.goal)
            .map(|(t, g)| {
                (
                    t.clone(),
                    g.split(',')
                        .map(|s| s.trim().to_owned())
                        .filter(|s| !s.is_empty())
                        .collect(),
                )
            })
            .collect();
        tasks = Some(list);
    }
    if tasks.is_some() || !extra.is_empty() {
        out += &mission_toml(tasks.as_deref(), &extra);
    }
    Ok(out)
}

pub fn run(args: &SimArgs) -> anyhow::Result<ExitCode> {
    if let Some(SimCommand::World { world, seed, out }) = &args.command {
        return write_world(world, *seed, out);
    }
    let args = &args.run;
    let missions = match (&args.mission, &args.missions) {
        (Some(name), _) => vec![builtin(name)?],
        (None, Some(path)) => missions_file(path)?,
        (None, None) => vec![MissionLayer {
            overrides: String::new(),
            name: if args.task.is_empty() {
                "default".to_owned()
            } else {
                "custom".to_owned()
            },
            toml: String::new(),
        }],
    };
    let flags = flags_toml(args)?;
    let interrupt = interrupt_flag();
    let mut text: Option<Arc<dyn TextEncoder>> = None;
    let mut all_ok = true;
    for m in &missions {
        let setup = SimSetup::load_with_overrides(
            SIM_PROFILE,
            &args.configs,
            &[
                (&format!("mission {}", m.name), &m.toml),
                (&format!("mission {} (entry)", m.name), &m.overrides),
                ("command-line flags", &flags),
            ],
        )?;
        let encoder = match &text {
            Some(t) => Arc::clone(t),
            None => {
                let loaded: Arc<dyn TextEncoder> =
                    Arc::new(MiniLmEncoder::load(&setup.halo.perception.text_encoder)?);
                text = Some(Arc::clone(&loaded));
                loaded
            }
        };
        let out_dir = args.out.as_ref().map(|d| {
            if missions.len() > 1 {
                d.join(&m.name)
            } else {
                d.clone()
            }
        });
        let show = !args.no_progress;
        let record = record_path(
            args,
            missions.len() > 1,
            &m.name,
            &setup,
            out_dir.as_deref(),
        );
        let options = RunOptions {
            out_dir: out_dir.clone(),
            mission_name: m.name.clone(),
            progress: Some(Box::new(move |p: &Progress| {
                if show && (p.sim_time_s as u64).is_multiple_of(10) {
                    print_progress(p);
                }
            })),
            record,
            interrupt: Some(Arc::clone(&interrupt)),
            mavlink: args.mavlink.clone(),
            save_replay: args.save_replay.as_ref().map(|d| {
                if missions.len() > 1 {
                    d.join(&m.name)
                } else {
                    d.clone()
                }
            }),
            bridge: if args.ros2 {
                Some(super::ros2::open(
                    &setup.halo.ros2,
                    super::ros2::Stamps::Simulated,
                )?)
            } else {
                None
            },
        };
        eprintln!(
            "mission {}: world {} seed {}, planner {}",
            m.name, setup.sim.world, setup.sim.seed, setup.halo.planner.name
        );
        let result = run_mission(&setup, encoder, options)?;
        print_summary(&result);
        if let Some(dir) = out_dir {
            eprintln!("wrote {}", dir.join("result.json").display());
        }
        if let Some(log) = &result.flight_log {
            let messages: u64 = log.messages.values().sum();
            eprintln!(
                "flight log {} ({messages} messages on {} topics)",
                log.path,
                log.messages.len()
            );
        }
        all_ok &= result.success;
        if interrupt.load(Ordering::Relaxed) {
            return Ok(ExitCode::from(130));
        }
    }
    Ok(if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

fn print_progress(p: &Progress) {
    let region = p
        .region
        .map_or("-".to_owned(), |(x, y, kind)| format!("{kind} ({x},{y})"));
    eprintln!(
        "t {:>6.0} s | {:>7.1} m flown | {:>7.0} m2 known | {:>3} frontier clusters | region {} | route {} wp | {}",
        p.sim_time_s,
        p.distance_m,
        p.explored_m2,
        p.frontier_clusters,
        region,
        p.route_len,
        p.task.as_deref().unwrap_or("(done)")
    );
}

fn print_summary(r: &MissionResult) {
    println!(
        "\n== {} ({} seed {}, planner {}) ==",
        r.mission, r.world, r.seed, r.planner
    );
    println!(
        "{:<40} {:>7} {:>6} {:>9} {:>9} {:>8}  reason",
        "task", "success", "CR", "optimal", "flown", "time"
    );
    for t in &r.tasks {
        println!(
            "{:<40} {:>7} {:>6.3} {:>7.1} m {:>7.1} m {:>6.1} s  {}",
            t.text, t.success, t.cr, t.optimal_m, t.travelled_m, t.sim_time_s, t.reason
        );
    }
    println!(
        "mean CR {:.3} | {:.1} m flown | {:.0} m2 explored | {:.0} s simulated in {:.1} s wall ({:.0}x real time, kernels {}) | {:.0} feature bytes per explored m2",
        r.mean_cr,
        r.travelled_m,
        r.explored_m2,
        r.sim_time_s,
        r.wall_time_s,
        r.realtime_factor,
        r.kernel_backend,
        r.feature_bytes_per_m2
    );
    println!("stopped: {}", r.stop_reason);
    if let Some(link) = &r.link {
        println!(
            "MAVLink {} ({} mode, {} graph nodes): link {}, {} hops sent, {} acknowledged, {} failed, {} held; {} messages in, {} refused; guard refused {}",
            link.url,
            link.mode,
            link.graph_nodes,
            link.state,
            link.link.hops_sent,
            link.link.hops_acked,
            link.hops_failed,
            link.link.hops_held,
            link.inbound.frames,
            link.inbound.rejected(),
            link.guard.refused()
        );
    }
    println!("\n{}", r.deadlines.table());
    println!(
        "(exec: modelled by the {} cost profile; cpu: measured on this machine)",
        r.cost_profile
    );
}

fn write_world(world: &str, seed: u64, out: &Path) -> anyhow::Result<ExitCode> {
    let w = World::generate_named(world, seed)?;
    let files = halo_sim::export::write_world(&w, out)?;
    println!(
        "wrote {} and {} ({} instances)",
        files.png.display(),
        files.json.display(),
        w.instances().len()
    );
    Ok(ExitCode::SUCCESS)
}
