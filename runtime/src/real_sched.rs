//! The onboard scheduler: one worker thread per task on the OS's monotonic clock.
//!
//! Periodic workers sleep until absolute release times (`next += period`), never for a
//! period, so lateness does not accumulate. Event workers wake when their trigger fires.

use std::sync::Arc;
use std::time::Duration;

use crossbeam::channel::{Receiver, RecvTimeoutError, bounded};

use crate::RuntimeError;
use crate::clock::{Clock, RealClock, Stopwatch};
use crate::monitor::{ClockKind, DeadlineReport, JobTiming, MissPolicy, Verdict};
use crate::rt::{RtSetup, apply_rt};
use crate::spec::OverrunPolicy;
use crate::task::{Entry, JobContext, Monitor, StopHandle, TaskGraph};

/// Catch-up backlog beyond which further missed releases are dropped (and counted).
const MAX_BACKLOG: u64 = 64;
/// How often an idle event worker looks at the stop flag.
const EVENT_POLL: Duration = Duration::from_millis(20);

/// Runs a task graph on the real clock.
#[derive(Debug)]
pub struct RealScheduler {
    graph: TaskGraph,
    clock: RealClock,
    stop: StopHandle,
    rt: RtSetup,
}

impl RealScheduler {
    pub fn new(graph: TaskGraph, rt: RtSetup) -> Self {
        Self {
            graph,
            clock: RealClock::new(),
            stop: StopHandle::new(),
            rt,
        }
    }

    pub fn stop_handle(&self) -> StopHandle {
        self.stop.clone()
    }

    pub fn monitor(&self) -> Monitor {
        self.graph.monitor()
    }

    pub fn clock(&self) -> RealClock {
        self.clock
    }

    /// Runs for `duration` (or until a stop request) and returns the deadline report.
    pub fn run_for(self, duration: Duration) -> Result<DeadlineReport, RuntimeError> {
        let Self {
            graph,
            clock,
            stop,
            rt,
        } = self;
        let monitor = graph.monitor();
        let policy = graph.miss_policy;
        let task_count = graph.entries.len();
        // Dropping the sender wakes every periodic worker at once.
        let (shutdown_tx, shutdown_rx) = bounded::<()>(0);
        let started = clock.now_ns();
        std::thread::scope(|scope| -> Result<(), RuntimeError> {
            for entry in graph.entries {
                let rx = shutdown_rx.clone();
                let stop = stop.clone();
                let rt = rt.clone();
                let name = entry.spec.name.clone();
                let rank = entry.rank;
                std::thread::Builder::new()
                    .name(format!("halo-{name}"))
                    .spawn_scoped(scope, move || {
                        apply_rt(&rt, &name, rank, task_count);
                        let mut worker = Worker {
                            entry,
                            clock,
                            stop,
                            policy,
                        };
                        if worker.entry.trigger.is_some() {
                            worker.run_event();
                        } else {
                            worker.run_periodic(&rx);
                        }
                    })
                    .map_err(|source| RuntimeError::Spawn {
                        task: name_of_last(&monitor),
                        source,
                    })?;
            }
            let end = Arc::new(clock.instant_at(started + duration.as_nanos() as u64));
            loop {
                if stop.is_stopped() {
                    break;
                }
                let wake = (clock.instant_at(clock.now_ns()) + EVENT_POLL).min(*end);
                match shutdown_rx.recv_deadline(wake) {
                    Err(RecvTimeoutError::Timeout) if wake < *end => continue,
                    _ => break,
                }
            }
            stop.stop("run time over");
            drop(shutdown_tx);
            Ok(())
        })?;
        let duration_s = (clock.now_ns() - started) as f64 / 1e9;
        let reason = stop.reason().filter(|r| r != "run time over");
        Ok(monitor.snapshot(ClockKind::Real, duration_s, reason))
    }
}

fn name_of_last(monitor: &Monitor) -> String {
    monitor
        .snapshot(ClockKind::Real, 0.0, None)
        .tasks
        .last()
        .map(|t| t.name.clone())
        .unwrap_or_default()
}

struct Worker {
    entry: Entry,
    clock: RealClock,
    stop: StopHandle,
    policy: MissPolicy,
}

impl Worker {
    fn run_periodic(&mut self, shutdown: &Receiver<()>) {
        let period = self.entry.spec.period_ns;
        let mut next = self.clock.now_ns();
        loop {
            if self.stop.is_stopped() {
                return;
            }
            match shutdown.recv_deadline(self.clock.instant_at(next)) {
                Err(RecvTimeoutError::Timeout) => {}
                _ => return,
            }
            self.record_release();
            let end = self.run_job(next);
            next += period;
            // Releases that passed while the job ran.
            let passed = if end >= next {
                (end - next) / period + 1
            } else {
                0
            };
            let dropped = match self.entry.spec.overrun {
                OverrunPolicy::Skip => passed,
                OverrunPolicy::CatchUp => passed.saturating_sub(MAX_BACKLOG),
            };
            for _ in 0..dropped {
                self.record_release();
                self.skip();
            }
            next += dropped * period;
        }
    }

    fn run_event(&mut self) {
        let Some(trigger) = self.entry.trigger.clone() else {
            return;
        };
        while !self.stop.is_stopped() {
            let wake = self.clock.instant_at(self.clock.now_ns()) + EVENT_POLL;
            if !trigger.wait_until(wake) {
                continue;
            }
            if let Some(visible_ns) = trigger.take_due(u64::MAX) {
                self.record_release();
                // A message stamped in the future (clock skew between threads) counts from now.
                self.run_job(visible_ns.min(self.clock.now_ns()));
            }
        }
    }

    fn record_release(&self) {
        self.entry
            .stats
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .record_release();
    }

    fn skip(&self) {
        let verdict = self
            .entry
            .stats
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .record_skip(&self.entry.spec, self.policy);
        self.act(verdict);
    }

    /// Runs one job released at `release_ns`; returns its end time.
    fn run_job(&mut self, release_ns: u64) -> u64 {
        let degraded = self.entry.stats.lock().map(|s| s.degraded).unwrap_or(false);
        let start = self.clock.now_ns();
        let mut job = JobContext {
            release_ns,
            start_ns: start,
            modelled_exec_ns: None,
            degraded,
            clock_kind: ClockKind::Real,
            clock: &self.clock,
            stop: &self.stop,
        };
        let stopwatch = Stopwatch::start();
        self.entry.task.run(&mut job);
        let compute_ns = stopwatch.elapsed_ns();
        let end = self.clock.now_ns();
        let verdict = self
            .entry
            .stats
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .record_job(
                &self.entry.spec,
                JobTiming {
                    release_ns,
                    start_ns: start,
                    end_ns: end,
                    compute_ns,
                },
                self.policy,
            );
        self.act(verdict);
        end
    }

    fn act(&self, verdict: Verdict) {
        if verdict == Verdict::Abort {
            self.stop.stop(format!(
                "task {} missed {} deadlines in a row",
                self.entry.spec.name, self.policy.limit
            ));
        }
    }
}
