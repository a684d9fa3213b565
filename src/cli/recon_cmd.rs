//! `halo recon`: the reconstruction experiment (the paper's Table I).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use std::sync::Arc;

use halo_sim::config::SimSetup;
use halo_sim::recon::{ReconOptions, ReconResult, ReconVariant, SurveyPattern, run_recon, table};
use halo_tasks::perception::{MiniLmEncoder, TextEncoder};

use super::missions::{SIM_PROFILE, quoted};

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct ReconArgs {
    #[command(subcommand)]
    pub table: Option<ReconCommand>,
    #[command(flatten)]
    pub run: ReconRunArgs,
}

#[derive(Debug, clap::Subcommand)]
pub enum ReconCommand {
    /// The ablation table (full; no GPS; no ICP; naive chain) on both worlds: table1.md.
    Table1 {
        #[arg(long = "config")]
        configs: Vec<PathBuf>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Fly this fraction of each survey (1 = all).
        #[arg(long, default_value_t = 1.0)]
        fraction: f32,
        #[arg(long, default_value = "out/table1")]
        out: PathBuf,
    },
}

/// Fly a survey, reconstruct it with the learned-geometry pipeline and score it.
#[derive(Debug, clap::Args)]
pub struct ReconRunArgs {
    /// Config files layered over the built-in sim profile (later wins).
    #[arg(long = "config")]
    configs: Vec<PathBuf>,
    /// `polycity` or `forest`.
    #[arg(long, default_value = "polycity")]
    world: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// No GPS priors and no GPS scale: submaps scaled by their overlap frames only.
    #[arg(long)]
    no_gps: bool,
    /// No colored-ICP factors.
    #[arg(long)]
    no_icp: bool,
    /// Chain per-batch alignments without the pose graph (the naive baseline; with
    /// --no-gps --no-icp it is Table I's naive chain).
    #[arg(long)]
    naive_chain: bool,
    /// No loop closure (`geometry.loop_closure.enabled = false`).
    #[arg(long)]
    no_loops: bool,
    /// `lawnmower` (the paper's survey) or `out-and-back` (a leg of `--leg-m` and back 10 m
    /// beside it, which revisits every place for loop closure).
    #[arg(long, default_value = "lawnmower", value_parser = ["lawnmower", "out-and-back"])]
    pattern: String,
    /// Length of the out-and-back leg, metres.
    #[arg(long, default_value_t = 200.0)]
    leg_m: f32,
    /// Fly this fraction of the survey (1 = all).
    #[arg(long, default_value_t = 1.0)]
    fraction: f32,
    /// PLY clouds, topdown.png and recon.json go here.
    #[arg(long, default_value = "out/recon")]
    out: PathBuf,
}

fn load(configs: &[PathBuf], world: &str, seed: u64) -> anyhow::Result<SimSetup> {
    let flags = format!("[sim]\nworld = {}\nseed = {seed}\n", quoted(world));
    Ok(SimSetup::load_with_overrides(
        SIM_PROFILE,
        configs,
        &[("<command-line flags>", &flags)],
    )?)
}

/// The text encoder the simulated image encoder (the loop-closure descriptors) is built on.
fn text_encoder(setup: &SimSetup) -> anyhow::Result<Arc<dyn TextEncoder>> {
    Ok(Arc::new(MiniLmEncoder::load(
        &setup.halo.perception.text_encoder,
    )?))
}

fn print(result: &ReconResult) {
    let s = &result.scores;
    println!(
        "{} {} seed {}: accuracy {:.2} m, completion {:.2} m, Chamfer {:.2} m, ATE {:.2} m \
         ({} frames over {:.0} m; ICP kept {}/{}; GPS outliers rejected {}; loops kept {}/{})",
        result.world,
        result.label,
        result.seed,
        s.accuracy_m,
        s.completion_m,
        s.chamfer_m,
        s.ate_m,
        result.frames,
        result.survey_length_m,
        result.geometry.icp_kept,
        result.geometry.icp_attempted,
        result.geometry.gps_rejected_outliers,
        result.geometry.loop_kept,
        result.geometry.loop_candidates,
    );
}

pub fn run(args: &ReconArgs) -> anyhow::Result<ExitCode> {
    if let Some(ReconCommand::Table1 {
        configs,
        seed,
        fraction,
        out,
    }) = &args.table
    {
        let base = load(configs, "polycity", *seed)?;
        let text = text_encoder(&base)?;
        table::run_table1(
            &base,
            &["polycity", "forest"],
            *fraction,
            out,
            Some(text),
            print,
        )
        .context("table1")?;
        println!("wrote {}", out.join("table1.md").display());
        return Ok(ExitCode::SUCCESS);
    }
    let a = &args.run;
    anyhow::ensure!(
        a.fraction > 0.0 && a.fraction <= 1.0,
        "--fraction must be in (0, 1], got {}",
        a.fraction
    );
    let config = load(&a.configs, &a.world, a.seed)?;
    let variant = ReconVariant {
        gps: !a.no_gps,
        icp: !a.no_icp,
        pose_graph: !a.naive_chain,
    };
    let result = run_recon(
        &config,
        &ReconOptions {
            variant,
            pattern: match a.pattern.as_str() {
                "out-and-back" => SurveyPattern::OutAndBack { leg_m: a.leg_m },
                _ => SurveyPattern::Lawnmower,
            },
            loops: !a.no_loops,
            text: Some(text_encoder(&config)?),
            fraction: a.fraction,
            out_dir: Some(a.out.clone()),
        },
    )
    .with_context(|| format!("recon of {} seed {}", a.world, a.seed))?;
    print(&result);
    println!("wrote {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}
