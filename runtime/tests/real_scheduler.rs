//! The real-clock scheduler runs, counts and stops; timing figures belong in benchmarks.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use halo_runtime::{
    ClockKind, JobContext, MissAction, RealScheduler, RtSetup, TaskGraph, TaskTiming,
    demo::BusyTask,
};

#[test]
fn periodic_tasks_run_and_the_run_stops_on_time() {
    let mut graph = TaskGraph::new(5, MissAction::Log);
    graph
        .periodic(
            TaskTiming::periodic(10.0).to_spec("fast").unwrap(),
            BusyTask::new(200_000, 0, 1.0),
        )
        .unwrap();
    graph
        .periodic(
            TaskTiming::periodic(50.0).to_spec("slow").unwrap(),
            BusyTask::new(1_000_000, 0, 1.0),
        )
        .unwrap();
    let report = RealScheduler::new(graph, RtSetup::default())
        .run_for(Duration::from_millis(300))
        .unwrap();
    assert_eq!(report.clock, ClockKind::Real);
    assert_eq!(report.stop_reason, None);
    let fast = &report.tasks[0];
    // Loose bounds: this only shows releases follow the period, not how precisely.
    assert!((10..=40).contains(&fast.releases), "{fast:?}");
    assert!(fast.completions >= fast.releases - fast.skipped_releases - 1);
    assert!(report.tasks[1].completions >= 2);
}

#[test]
fn a_task_can_stop_a_real_run() {
    let mut graph = TaskGraph::new(5, MissAction::Log);
    let mut jobs = 0;
    graph
        .periodic(
            TaskTiming::periodic(5.0).to_spec("mission").unwrap(),
            move |job: &mut JobContext<'_>| {
                jobs += 1;
                if jobs == 3 {
                    job.request_stop("mission complete");
                }
            },
        )
        .unwrap();
    let report = RealScheduler::new(graph, RtSetup::default())
        .run_for(Duration::from_secs(30))
        .unwrap();
    assert_eq!(report.stop_reason.as_deref(), Some("mission complete"));
    assert!(report.duration_s < 5.0);
}
