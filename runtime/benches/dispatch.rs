//! Dispatch overhead per release on the virtual and the real clock.
//!
//! Virtual: one trivial 1 ms task driven for `iters` releases. Real: a task whose period is
//! far shorter than its overhead, with catch-up, so the worker dispatches back to back and
//! time per release is the whole cost of the release path (wait, stats, stopwatch).

use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use halo_runtime::{
    JobContext, MissAction, OverrunPolicy, RealScheduler, RtSetup, Stopwatch, TaskGraph,
    TaskTiming, VirtualScheduler,
};

fn trivial_graph(period_ms: f64, tasks: usize) -> TaskGraph {
    let mut graph = TaskGraph::new(u32::MAX, MissAction::Log);
    for i in 0..tasks {
        let spec = TaskTiming {
            overrun: OverrunPolicy::CatchUp,
            ..TaskTiming::periodic(period_ms)
        }
        .to_spec(&format!("t{i}"))
        .expect("valid spec");
        graph
            .periodic(spec, |job: &mut JobContext<'_>| {
                std::hint::black_box(job.release_ns());
            })
            .expect("valid graph");
    }
    graph
}

fn virtual_dispatch(c: &mut Criterion) {
    for tasks in [1usize, 8] {
        c.bench_function(
            &format!("virtual_dispatch_per_release/{tasks}_tasks"),
            |b| {
                b.iter_custom(|iters| {
                    let mut scheduler = VirtualScheduler::new(trivial_graph(1.0, tasks), 4);
                    let releases_per_ms = tasks as u64;
                    let end_ms = iters.div_ceil(releases_per_ms);
                    let watch = Stopwatch::start();
                    scheduler.advance_until(end_ms * 1_000_000);
                    let per_release = watch.elapsed_ns() as f64 / (end_ms * releases_per_ms) as f64;
                    Duration::from_nanos((per_release * iters as f64) as u64)
                })
            },
        );
    }
}

fn real_dispatch(c: &mut Criterion) {
    let mut group = c.benchmark_group("real_dispatch_per_release");
    group.sample_size(10);
    group.bench_function("1_task_saturated", |b| {
        b.iter_custom(|iters| {
            let run = Duration::from_millis(200);
            let report = RealScheduler::new(trivial_graph(0.0001, 1), RtSetup::default())
                .run_for(run)
                .expect("runs");
            let jobs = report.tasks[0].completions.max(1);
            let per_release = report.duration_s * 1e9 / jobs as f64;
            Duration::from_nanos((per_release * iters as f64) as u64)
        })
    });
    group.finish();
}

criterion_group!(benches, virtual_dispatch, real_dispatch);
criterion_main!(benches);
