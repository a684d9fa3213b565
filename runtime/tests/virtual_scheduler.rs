//! Scenarios of the virtual-clock scheduler: exact, deterministic, machine-independent.
#![allow(clippy::unwrap_used)]

use std::sync::{Arc, Mutex};

use halo_runtime::{
    JobContext, MissAction, OverflowPolicy, OverrunPolicy, Queue, QueueSpec, TaskGraph, TaskSpec,
    TaskTiming, Trigger, VirtualScheduler,
};

const MS: u64 = 1_000_000;

fn spec(name: &str, period_ms: f64, deadline_ms: Option<f64>, overrun: OverrunPolicy) -> TaskSpec {
    TaskTiming {
        deadline_ms,
        overrun,
        ..TaskTiming::periodic(period_ms)
    }
    .to_spec(name)
    .unwrap()
}

type Log = Arc<Mutex<Vec<(String, u64, u64)>>>;

/// sensor (10 ms) -> queue -> processor (event, 3 ms modelled) ; planner (25 ms) reads a counter.
fn pipeline(log: &Log) -> TaskGraph {
    let mut graph = TaskGraph::new(10, MissAction::Log);
    let trigger = Trigger::new();
    let queue: Queue<u64> = Queue::triggering(
        "samples",
        &QueueSpec::new(4, OverflowPolicy::DropOldest),
        &trigger,
    );
    graph.watch_queue(&queue);
    let producer = queue.clone();
    let mut n = 0u64;
    let l = Arc::clone(log);
    graph
        .periodic(
            spec("sensor", 10.0, None, OverrunPolicy::Skip),
            move |job: &mut JobContext<'_>| {
                n += 1;
                producer.push(job.publish_ns(), n * 7 % 11);
                l.lock().unwrap().push(("sensor".into(), job.start_ns(), n));
            },
        )
        .unwrap();
    let l = Arc::clone(log);
    let mut sum = 0u64;
    graph
        .event(
            TaskTiming::event(8.0)
                .with_modelled_exec_ms(3.0)
                .to_spec("processor")
                .unwrap(),
            &trigger,
            move |job: &mut JobContext<'_>| {
                while let Some(m) = queue.pop(job.start_ns()) {
                    sum += m.value;
                }
                l.lock()
                    .unwrap()
                    .push(("processor".into(), job.start_ns(), sum));
            },
        )
        .unwrap();
    let l = Arc::clone(log);
    graph
        .periodic(
            spec("planner", 25.0, None, OverrunPolicy::Skip),
            move |job: &mut JobContext<'_>| {
                l.lock()
                    .unwrap()
                    .push(("planner".into(), job.start_ns(), job.release_ns()));
            },
        )
        .unwrap();
    graph
}

#[test]
fn two_runs_give_the_identical_order_and_outputs() {
    let run = || {
        let log = Log::default();
        let mut scheduler = VirtualScheduler::new(pipeline(&log), 2);
        let report = scheduler.run_until(1000 * MS);
        let entries = log.lock().unwrap().clone();
        (
            entries,
            report
                .tasks
                .iter()
                .map(|t| t.completions)
                .collect::<Vec<_>>(),
        )
    };
    let (first, counts) = run();
    // Burn CPU on another thread: virtual time must not care.
    let noise = std::thread::spawn(|| (0..20_000_000u64).fold(0u64, |a, b| a.wrapping_add(b * b)));
    let (second, counts_again) = run();
    noise.join().unwrap();
    assert_eq!(first, second);
    assert_eq!(counts, counts_again);
    // 101 sensor releases in [0, 1000] ms, one processor job each, 41 planner releases.
    assert_eq!(counts, vec![101, 101, 41]);
}

#[test]
fn an_event_task_sees_input_when_its_producer_completes() {
    let log = Log::default();
    let mut scheduler = VirtualScheduler::new(pipeline(&log), 1);
    scheduler.run_until(30 * MS);
    let entries = log.lock().unwrap().clone();
    let processor_starts: Vec<u64> = entries
        .iter()
        .filter(|(name, ..)| name == "processor")
        .map(|(_, start, _)| *start)
        .collect();
    // The sensor has no modelled cost, so its samples are visible at its release time.
    assert_eq!(processor_starts, vec![0, 10 * MS, 20 * MS, 30 * MS]);
}

#[test]
fn modelled_latency_delays_what_consumers_see() {
    let mut graph = TaskGraph::new(10, MissAction::Log);
    let trigger = Trigger::new();
    let queue: Queue<u32> = Queue::triggering(
        "out",
        &QueueSpec::new(4, OverflowPolicy::DropOldest),
        &trigger,
    );
    let producer = queue.clone();
    graph
        .periodic(
            TaskTiming::periodic(100.0)
                .with_modelled_exec_ms(40.0)
                .to_spec("slow_model")
                .unwrap(),
            move |job: &mut JobContext<'_>| {
                producer.push(job.publish_ns(), 1);
            },
        )
        .unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let s = Arc::clone(&seen);
    graph
        .event(
            TaskTiming::event(10.0).to_spec("consumer").unwrap(),
            &trigger,
            move |job: &mut JobContext<'_>| {
                while queue.pop(job.start_ns()).is_some() {
                    s.lock().unwrap().push(job.release_ns());
                }
            },
        )
        .unwrap();
    VirtualScheduler::new(graph, 2).run_until(250 * MS);
    assert_eq!(*seen.lock().unwrap(), vec![40 * MS, 140 * MS, 240 * MS]);
}

#[test]
fn deadline_misses_are_counted_exactly() {
    let mut graph = TaskGraph::new(1000, MissAction::Log);
    let mut jobs = 0u64;
    graph
        .periodic(
            spec("lumpy", 10.0, Some(5.0), OverrunPolicy::Skip),
            move |job: &mut JobContext<'_>| {
                // Every 4th job takes 7 ms (past its 5 ms deadline, before the next release).
                let ms = if jobs.is_multiple_of(4) { 7 } else { 1 };
                jobs += 1;
                job.set_modelled_exec_ns(ms * MS);
            },
        )
        .unwrap();
    let report = VirtualScheduler::new(graph, 1).run_until(995 * MS);
    let t = &report.tasks[0];
    assert_eq!(t.releases, 100);
    assert_eq!(t.completions, 100);
    assert_eq!(t.deadline_misses, 25);
    assert_eq!(t.skipped_releases, 0);
    assert_eq!(t.max_consecutive_misses, 1);
    assert_eq!(t.exec.max_ms, 7.0);
}

fn first_job_overruns(policy: OverrunPolicy) -> halo_runtime::TaskReport {
    let mut graph = TaskGraph::new(1000, MissAction::Log);
    let mut first = true;
    graph
        .periodic(
            spec("overrun", 10.0, None, policy),
            move |job: &mut JobContext<'_>| {
                job.set_modelled_exec_ns(if first { 25 * MS } else { MS });
                first = false;
            },
        )
        .unwrap();
    VirtualScheduler::new(graph, 1)
        .run_until(95 * MS)
        .tasks
        .remove(0)
}

#[test]
fn skip_drops_the_releases_that_came_during_an_overrun() {
    let t = first_job_overruns(OverrunPolicy::Skip);
    assert_eq!(t.releases, 10);
    assert_eq!(t.skipped_releases, 2); // at 10 and 20 ms, while the first job ran
    assert_eq!(t.completions, 8);
    assert_eq!(t.deadline_misses, 1); // the first job ended at 25 ms, due at 10
}

#[test]
fn catch_up_runs_missed_releases_back_to_back() {
    let t = first_job_overruns(OverrunPolicy::CatchUp);
    assert_eq!(t.releases, 10);
    assert_eq!(t.skipped_releases, 0);
    assert_eq!(t.completions, 10);
    // Released at 0 (ends 25), 10 (runs 25..26), 20 (runs 26..27, due 30: in time).
    assert_eq!(t.deadline_misses, 2);
    assert_eq!(t.release_jitter.max_ms, 15.0);
}

#[test]
fn a_miss_streak_can_abort_the_run_cleanly() {
    let mut graph = TaskGraph::new(3, MissAction::Abort);
    graph
        .periodic(
            spec("hopeless", 10.0, None, OverrunPolicy::Skip),
            |job: &mut JobContext<'_>| {
                job.set_modelled_exec_ns(12 * MS);
            },
        )
        .unwrap();
    let report = VirtualScheduler::new(graph, 1).run_until(1000 * MS);
    // 0: runs to 12 (miss 1); 10: skipped (2); 20: runs to 32 (miss 3) -> abort at 20 ms.
    assert_eq!(
        report.stop_reason.as_deref(),
        Some("task hopeless missed 3 deadlines in a row")
    );
    assert_eq!(report.tasks[0].completions, 2);
    assert!(
        (report.duration_s - 0.020).abs() < 1e-12,
        "{}",
        report.duration_s
    );
}

#[test]
fn degrade_tells_the_task_until_it_recovers() {
    let mut graph = TaskGraph::new(2, MissAction::Degrade);
    let modes = Arc::new(Mutex::new(Vec::new()));
    let m = Arc::clone(&modes);
    graph
        .periodic(
            spec("adaptive", 10.0, Some(5.0), OverrunPolicy::Skip),
            move |job: &mut JobContext<'_>| {
                m.lock().unwrap().push(job.degraded());
                // Full quality takes 6 ms (late); degraded quality 2 ms (in time).
                job.set_modelled_exec_ns(if job.degraded() { 2 * MS } else { 6 * MS });
            },
        )
        .unwrap();
    VirtualScheduler::new(graph, 1).run_until(50 * MS);
    assert_eq!(
        *modes.lock().unwrap(),
        vec![false, false, true, false, false, true]
    );
}

#[test]
fn one_core_runs_the_more_urgent_task_first() {
    let mut graph = TaskGraph::new(10, MissAction::Log);
    let order = Arc::new(Mutex::new(Vec::new()));
    for (name, period) in [("slow", 20.0), ("fast", 10.0)] {
        let o = Arc::clone(&order);
        graph
            .periodic(
                TaskTiming::periodic(period)
                    .with_modelled_exec_ms(3.0)
                    .to_spec(name)
                    .unwrap(),
                move |job: &mut JobContext<'_>| o.lock().unwrap().push((name, job.start_ns() / MS)),
            )
            .unwrap();
    }
    let report = VirtualScheduler::new(graph, 1).run_until(25 * MS);
    assert_eq!(
        *order.lock().unwrap(),
        vec![
            ("fast", 0),
            ("slow", 3),
            ("fast", 10),
            ("fast", 20),
            ("slow", 23)
        ]
    );
    assert_eq!(report.tasks[0].release_jitter.max_ms, 3.0);
}

#[test]
fn the_report_counts_queue_overflow() {
    let log = Log::default();
    let mut graph = pipeline(&log);
    // A second, unconsumed queue fills up and evicts.
    let q: Queue<u8> = Queue::new("unread", &QueueSpec::new(2, OverflowPolicy::DropOldest));
    graph.watch_queue(&q);
    let p = q.clone();
    graph
        .periodic(
            spec("flooder", 5.0, None, OverrunPolicy::Skip),
            move |job: &mut JobContext<'_>| {
                p.push(job.publish_ns(), 0);
            },
        )
        .unwrap();
    let report = VirtualScheduler::new(graph, 2).run_until(100 * MS);
    let unread = report.queues.iter().find(|q| q.name == "unread").unwrap();
    assert_eq!(
        (unread.pushed, unread.dropped, unread.high_water),
        (21, 19, 2)
    );
    assert!(report.to_json().contains("\"unread\""));
}

/// The runaway guard (100,000 zero-time jobs at one instant) counts one instant, not a run:
/// a long run of ordinary jobs must go on.
#[test]
fn a_long_run_is_not_mistaken_for_a_runaway() {
    let mut graph = TaskGraph::new(10, MissAction::Log);
    graph
        .periodic(
            spec("fast", 1.0, None, OverrunPolicy::Skip),
            |_: &mut JobContext<'_>| {},
        )
        .unwrap();
    let report = VirtualScheduler::new(graph, 1).run_until(200_000 * MS);
    assert_eq!(
        report.tasks[0].releases, 200_001,
        "{:?}",
        report.stop_reason
    );
}
