//! `halo runtime demo`: a synthetic task set on either clock.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use halo_runtime::demo::BusyTask;
use halo_runtime::{DeadlineReport, RealScheduler, RtSetup, TaskGraph, VirtualScheduler, ms_to_ns};
use halo_tasks::config::HaloConfig;

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Run on the virtual clock (deterministic, as fast as the CPU allows).
    #[arg(long = "virtual")]
    pub virtual_clock: bool,
    /// Length of the run (default: runtime.demo.seconds).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Config files layered over the defaults; the task set is `runtime.demo.tasks`.
    #[arg(long = "config")]
    pub configs: Vec<PathBuf>,
    /// Also write the deadline report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn demo(args: &DemoArgs) -> anyhow::Result<std::process::ExitCode> {
    let config = HaloConfig::load(&args.configs)?;
    let runtime = &config.runtime;
    let seconds = args.seconds.unwrap_or(runtime.demo.seconds);
    anyhow::ensure!(
        seconds.is_finite() && seconds > 0.0,
        "--seconds: expected a duration > 0, got {seconds}"
    );
    let mut graph = TaskGraph::new(
        runtime.consecutive_miss_limit,
        runtime.on_consecutive_misses,
    );
    for task in &runtime.demo.tasks {
        let spec = task.timing.to_spec(&task.name)?;
        let busy = BusyTask::new(ms_to_ns(task.work_ms), task.spike_every, task.spike_factor);
        graph.periodic(spec, busy)?;
    }
    tracing::info!(
        tasks = graph.len(),
        seconds,
        clock = if args.virtual_clock {
            "virtual"
        } else {
            "real"
        },
        "running the demo task set"
    );
    let report: DeadlineReport = if args.virtual_clock {
        VirtualScheduler::new(graph, runtime.virtual_cores as usize)
            .run_until(ms_to_ns(seconds * 1e3))
    } else {
        let rt = RtSetup {
            sched_fifo: runtime.sched_fifo,
            cpu_affinity: runtime.cpu_affinity.clone(),
        };
        RealScheduler::new(graph, rt).run_for(Duration::from_secs_f64(seconds))?
    };
    println!("{}", report.table());
    if let Some(path) = &args.json {
        std::fs::write(path, report.to_json())
            .with_context(|| format!("writing the deadline report to {}", path.display()))?;
    }
    Ok(std::process::ExitCode::SUCCESS)
}
