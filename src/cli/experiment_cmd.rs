//! `halo experiment table2` (the paper's Table II protocol over every planner),
//! `halo experiment merge` (join the output folders of shards) and `halo experiment passes`
//! (which landmarks each planner's runs flew past).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::{Arc, Mutex};

use anyhow::Context;
use halo_runtime::Stopwatch;
use halo_sim::config::{MAX_LANDMARK_SETS, SimSetup};
use halo_sim::experiment::{
    Event, ExperimentMission, RunRecord, RunSpec, RunStore, Seeds, Shard, Summary, execute,
    passes_md, plan_runs, tally_passes, write_cr_bars, write_runs_jsonl, write_table_csv,
    write_table_md, write_trajectories,
};
use halo_sim::missions::{TABLE_II, TABLE_II_PLANNERS};
use halo_sim::run::{RunOptions, run_mission};
use halo_sim::world::{MAX_SIZE_M, MIN_SIZE_M, WorldKind};
use halo_tasks::config::PLANNERS;
use halo_tasks::perception::{MiniLmEncoder, TextEncoder};

use super::missions::{MissionLayer, SIM_PROFILE, builtin, missions_file};

#[derive(Debug, clap::Subcommand)]
pub enum ExperimentCommand {
    /// Table II: missions x start points x seeds x planners, then table2.md, table2.csv,
    /// runs.jsonl and PNG plots in --out.
    Table2(Table2Args),
    /// Join the runs of shard output folders into --out and write the tables and plots.
    Merge(MergeArgs),
    /// Count, per mission and planner, the instances of some classes that the runs' paths
    /// came near (the look-alikes of a goal a planner is drawn to), as a Markdown table.
    Passes(PassesArgs),
}

#[derive(Debug, clap::Args)]
pub struct PassesArgs {
    /// Output folders of `table2` (their runs/ hold the trajectories).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Surface classes to count, comma-separated (e.g. lake_house,house).
    #[arg(long, value_delimiter = ',', required = true)]
    pub classes: Vec<String>,
    /// A path within this of an instance's bounds passes it, metres.
    #[arg(long, default_value_t = 15.0)]
    pub radius_m: f32,
    /// Only these missions, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub missions: Vec<String>,
    /// Only these planners, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub planners: Vec<String>,
}

#[derive(Debug, clap::Args)]
pub struct Table2Args {
    /// Seeds per mission and start point: N for 0..N, or A..B (held-out seeds).
    #[arg(long, default_value = "5")]
    pub seeds: Seeds,
    /// Start points per world (1 or 2).
    #[arg(long, default_value_t = 2)]
    pub starts: usize,
    /// Planners, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "coverage,frontier,fuel,vlfm,halo,gain"
    )]
    pub planners: Vec<String>,
    /// Missions to evaluate ([[missions]] name, builtin, world, tasks; seeds come from
    /// --seeds); default: the six Table II missions.
    #[arg(long)]
    pub missions: Option<PathBuf>,
    /// Config files layered over the built-in sim profile.
    #[arg(long = "config")]
    pub configs: Vec<PathBuf>,
    /// Parallel runs (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only shard i of n (i/n, from 0): every n-th run.
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Recompute runs already finished in --out.
    #[arg(long)]
    pub force: bool,
    #[arg(long, default_value = "out/table2")]
    pub out: PathBuf,
    /// The planner compared with each other run for run (paired on seed and start point).
    #[arg(long, default_value = "halo")]
    pub reference: String,
    /// Every world this many metres square instead of the paper's size, its landmarks scaled
    /// with the area, its start points with the side, and each mission's time limit with the
    /// side too; the missions are named with the size (`polycity-easy-1000m`).
    #[arg(long)]
    pub world_size_m: Option<f32>,
    /// Every world with this many of the paper's landmark sets (its goals among them) instead
    /// of one per paper-sized area; the missions are named with it (`-1000m-1set`). With
    /// `--world-size-m 1000`, 1 puts the paper's goals in 13 to 16 times its area.
    #[arg(long)]
    pub landmark_sets: Option<u32>,
}

#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Output folders of the shards.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    #[arg(long, default_value = "out/table2")]
    pub out: PathBuf,
    /// The planner compared with each other run for run (paired on seed and start point).
    #[arg(long, default_value = "halo")]
    pub reference: String,
}

pub fn run(command: &ExperimentCommand) -> anyhow::Result<ExitCode> {
    match command {
        ExperimentCommand::Table2(args) => table2(args),
        ExperimentCommand::Merge(args) => merge(args),
        ExperimentCommand::Passes(args) => passes(args),
    }
}

fn passes(args: &PassesArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.radius_m.is_finite() && args.radius_m >= 0.0,
        "--radius-m: expected a distance in metres, got {}",
        args.radius_m
    );
    // By key, a later folder's run replacing an earlier one's, as `merge` joins them: a run
    // stored in two folders is counted once.
    let mut by_key: std::collections::BTreeMap<String, RunRecord> = Default::default();
    for dir in &args.dirs {
        // Reading must not leave an empty store behind a mistyped folder.
        anyhow::ensure!(
            dir.join("runs").is_dir(),
            "{}: no runs/ folder (expected an output folder of `halo experiment table2`)",
            dir.display()
        );
        let store = RunStore::open(dir).with_context(|| format!("runs of {}", dir.display()))?;
        let wanted = |list: &[String], name: &String| list.is_empty() || list.contains(name);
        by_key.extend(
            store
                .all()?
                .into_iter()
                .filter(|(_, r)| wanted(&args.missions, &r.mission))
                .filter(|(_, r)| wanted(&args.planners, &r.planner)),
        );
    }
    let mut records: Vec<RunRecord> = by_key.into_values().collect();
    anyhow::ensure!(!records.is_empty(), "no runs found in {:?}", args.dirs);
    // Plan order: mission, planner, then seed and start.
    records.sort_by(|a, b| {
        (&a.mission, &a.planner, a.seed, a.start).cmp(&(&b.mission, &b.planner, b.seed, b.start))
    });
    let refs: Vec<&RunRecord> = records.iter().collect();
    let tallies = tally_passes(&refs, &args.classes, args.radius_m)?;
    print!("{}", passes_md(&tallies, &args.classes, args.radius_m));
    Ok(ExitCode::SUCCESS)
}

fn missions(args: &Table2Args) -> anyhow::Result<Vec<ExperimentMission>> {
    let layers: Vec<MissionLayer> = match &args.missions {
        Some(path) => missions_file(path)?,
        None => TABLE_II
            .iter()
            .map(|name| builtin(name))
            .collect::<anyhow::Result<_>>()?,
    };
    layers
        .into_iter()
        .map(|m| {
            let config = SimSetup::load_with_overrides(
                SIM_PROFILE,
                &args.configs,
                &[
                    (&format!("mission {}", m.name), &m.toml),
                    (&format!("mission {} (entry)", m.name), &m.overrides),
                ],
            )?;
            let mission = match args.world_size_m {
                Some(size_m) => sized(m.name, config, size_m)?,
                None => ExperimentMission {
                    name: m.name,
                    config,
                },
            };
            match args.landmark_sets {
                Some(sets) => with_sets(mission, sets),
                None => Ok(mission),
            }
        })
        .collect()
}

/// A mission in a world with `sets` of the landmarks.
fn with_sets(mut mission: ExperimentMission, sets: u32) -> anyhow::Result<ExperimentMission> {
    anyhow::ensure!(
        (1..=MAX_LANDMARK_SETS).contains(&sets),
        "--landmark-sets {sets}: expected 1..={MAX_LANDMARK_SETS}"
    );
    mission.config.sim.landmark_sets = Some(sets);
    let plural = if sets == 1 { "" } else { "s" };
    mission.name = format!("{}-{sets}set{plural}", mission.name);
    Ok(mission)
}

/// A mission in a world `size_m` square.
fn sized(name: String, mut config: SimSetup, size_m: f32) -> anyhow::Result<ExperimentMission> {
    let kind: WorldKind = config.sim.world.parse()?;
    let native = kind.native_size_m();
    anyhow::ensure!(
        (MIN_SIZE_M..=MAX_SIZE_M).contains(&size_m),
        "--world-size-m {size_m}: expected {MIN_SIZE_M}..={MAX_SIZE_M} m"
    );
    config.sim.world_size_m = Some(size_m);
    // The side, not the area: a search that uses the task should not need the whole area,
    // and a blind sweep that does fails at the limit instead of running for hours.
    config.halo.mission.time_limit_s *= f64::from(size_m / native);
    Ok(ExperimentMission {
        name: format!("{name}-{size_m:.0}m"),
        config,
    })
}

fn table2(args: &Table2Args) -> anyhow::Result<ExitCode> {
    for p in &args.planners {
        anyhow::ensure!(
            PLANNERS.contains(&p.as_str()),
            "--planners: no planner {p:?}; expected some of {PLANNERS:?}"
        );
    }
    let missions = missions(args)?;
    let all = plan_runs(&missions, args.seeds, args.starts, &args.planners)?;
    let shard = args.shard.unwrap_or_default();
    let runs = shard.select(&all);
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let store = RunStore::open(&args.out)?;
    let text: Arc<dyn TextEncoder> = Arc::new(MiniLmEncoder::load(
        &missions[0].config.halo.perception.text_encoder,
    )?);
    eprintln!(
        "table2: {} runs ({} in shard {}/{}), {jobs} jobs, results in {}",
        all.len(),
        runs.len(),
        shard.index,
        shard.count,
        args.out.display()
    );
    let progress = Progress::new(runs.len());
    let run_one = |spec: &RunSpec| {
        let config = spec.config(&missions);
        let options = RunOptions {
            out_dir: None,
            mission_name: spec.mission.clone(),
            progress: None,
            ..RunOptions::default()
        };
        let result = run_mission(&config, Arc::clone(&text), options)?;
        Ok(RunRecord::new(spec, &result))
    };
    let started = Stopwatch::start();
    let (records, failed) = execute(&runs, &store, jobs, args.force, &run_one, &|e| {
        progress.event(&e);
    });
    progress.finish();
    let wall_s = started.elapsed_ns() as f64 * 1e-9;
    let names: Vec<String> = missions.iter().map(|m| m.name.clone()).collect();
    let goals = goals_by_mission(&missions);
    let refs: Vec<&RunRecord> = records.iter().collect();
    write_outputs(
        &args.out,
        &refs,
        &names,
        &args.planners,
        &goals,
        &args.reference,
    )?;
    let (computed, resumed) = progress.counts();
    eprintln!(
        "table2: {} runs ({computed} computed, {resumed} resumed, {} failed) in {wall_s:.0} s wall; wrote {}",
        records.len(),
        failed.len(),
        args.out.join("table2.md").display()
    );
    for (spec, why) in &failed {
        eprintln!("failed: {}: {why}", spec.key);
    }
    Ok(if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

fn goals_by_mission(missions: &[ExperimentMission]) -> Vec<(String, Vec<String>)> {
    missions
        .iter()
        .map(|m| {
            let goals = m
                .config
                .halo
                .mission
                .tasks
                .iter()
                .flat_map(|t| t.goals.iter().cloned())
                .collect();
            (m.name.clone(), goals)
        })
        .collect()
}

fn write_outputs(
    out: &Path,
    records: &[&RunRecord],
    missions: &[String],
    planners: &[String],
    goals: &[(String, Vec<String>)],
    reference: &str,
) -> anyhow::Result<()> {
    let summary = Summary::new(records, missions, planners, Some(reference));
    let title = "Table II: language-conditioned search, simulated (halo-rs)";
    write_table_md(&out.join("table2.md"), &summary, title)?;
    write_table_csv(&out.join("table2.csv"), &summary)?;
    write_runs_jsonl(&out.join("runs.jsonl"), records)?;
    write_cr_bars(out, &summary)?;
    let goals_of = |mission: &str| {
        goals
            .iter()
            .find(|(m, _)| m == mission)
            .map(|(_, g)| g.clone())
            .unwrap_or_default()
    };
    write_trajectories(out, records, missions, planners, &goals_of)?;
    Ok(())
}

fn merge(args: &MergeArgs) -> anyhow::Result<ExitCode> {
    let store = RunStore::open(&args.out)?;
    for dir in &args.shards {
        let shard = RunStore::open(dir).with_context(|| format!("shard {}", dir.display()))?;
        for record in shard.all()?.values() {
            store.put(record)?;
        }
    }
    // The output folder now holds every shard's runs plus any it had before.
    let records = store.all()?;
    anyhow::ensure!(!records.is_empty(), "no runs found in {:?}", args.shards);
    let refs: Vec<&RunRecord> = records.values().collect();
    let mut missions: Vec<String> = Vec::new();
    for r in &refs {
        if !missions.contains(&r.mission) {
            missions.push(r.mission.clone());
        }
    }
    // Table II's missions in the paper's order, others after them by name.
    missions.sort_by_key(|m| {
        (
            TABLE_II.iter().position(|t| t == m).unwrap_or(usize::MAX),
            m.clone(),
        )
    });
    // The paper's planners in its order, then the others (ours, simplified baselines).
    let planners: Vec<String> = TABLE_II_PLANNERS
        .iter()
        .chain(PLANNERS.iter().filter(|p| !TABLE_II_PLANNERS.contains(p)))
        .filter(|p| refs.iter().any(|r| r.planner == **p))
        .map(|p| (*p).to_owned())
        .collect();
    let goals: Vec<(String, Vec<String>)> = missions
        .iter()
        .map(|m| {
            let goals = halo_sim::missions::mission(m)
                .map(|spec| {
                    spec.tasks
                        .iter()
                        .flat_map(|t| t.goals.iter().map(|g| (*g).to_owned()))
                        .collect()
                })
                .unwrap_or_default();
            (m.clone(), goals)
        })
        .collect();
    // Plan order as `table2` writes it: mission, start, seed, planner.
    let mut ordered = refs;
    ordered.sort_by_key(|r| {
        (
            missions.iter().position(|m| *m == r.mission),
            r.start,
            r.seed,
            planners.iter().position(|p| *p == r.planner),
        )
    });
    write_outputs(
        &args.out,
        &ordered,
        &missions,
        &planners,
        &goals,
        &args.reference,
    )?;
    eprintln!(
        "merge: {} runs from {} folders into {}",
        ordered.len(),
        args.shards.len(),
        args.out.join("table2.md").display()
    );
    Ok(ExitCode::SUCCESS)
}

/// A progress bar with ETA on a terminal; a line per run otherwise (CI logs).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: Mutex<(usize, usize)>,
    started: Stopwatch,
}

impl Progress {
    fn new(total: usize) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs | {elapsed} elapsed | ETA {eta} | {msg}",
            ) {
                bar.set_style(style);
            }
            bar
        });
        Self {
            bar,
            total,
            done: Mutex::new((0, 0)),
            started: Stopwatch::start(),
        }
    }

    fn event(&self, event: &Event<'_>) {
        let mut done = self
            .done
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let line = match event {
            Event::Resumed(_) => {
                done.1 += 1;
                None
            }
            Event::Finished(r) => {
                done.0 += 1;
                Some(format!(
                    "{} CR {:.3} {:.0} s sim in {:.0} s",
                    r.key, r.mean_cr, r.time_s, r.wall_time_s
                ))
            }
            Event::Failed(spec, e) => {
                done.0 += 1;
                Some(format!("{} FAILED: {e}", spec.key))
            }
        };
        let (computed, resumed) = *done;
        let finished = computed + resumed;
        let elapsed = self.started.elapsed_ns() as f64 * 1e-9;
        let eta = if computed > 0 {
            elapsed / computed as f64 * (self.total - finished) as f64
        } else {
            f64::NAN
        };
        match (&self.bar, line) {
            (Some(bar), line) => {
                bar.set_position(finished as u64);
                if let Some(line) = line {
                    bar.set_message(line);
                }
            }
            (None, Some(line)) => eprintln!(
                "[{finished:>4}/{}] {line} | ETA {:.0} min",
                self.total,
                eta / 60.0
            ),
            (None, None) => {}
        }
    }

    /// (computed or failed, resumed) so far.
    fn counts(&self) -> (usize, usize) {
        *self
            .done
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn forest_easy() -> ExperimentMission {
        let mut config = SimSetup::default();
        config.sim.world = "forest".to_owned();
        ExperimentMission {
            name: "forest-easy".to_owned(),
            config,
        }
    }

    #[test]
    fn landmark_sets_name_the_mission_and_reach_its_world() {
        let sized = sized("forest-easy".to_owned(), forest_easy().config, 1000.0).unwrap();
        let sparse = with_sets(sized, 1).unwrap();
        assert_eq!(sparse.name, "forest-easy-1000m-1set");
        assert_eq!(sparse.config.sim.landmark_sets, Some(1));
        assert_eq!(
            with_sets(forest_easy(), 4).unwrap().name,
            "forest-easy-4sets"
        );
        for bad in [0, 65] {
            let err = with_sets(forest_easy(), bad).unwrap_err().to_string();
            assert!(err.contains("--landmark-sets"), "{err}");
        }
    }
}
