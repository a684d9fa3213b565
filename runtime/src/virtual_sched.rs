//! The deterministic scheduler: a discrete-event simulation of the task graph on virtual time.
//!
//! Jobs are dispatched non-preemptively on `cores` virtual processors in rank order. A job's
//! code runs at its start time; it occupies its processor for its modelled execution time
//! (zero when none is declared) and its outputs become visible at its completion. Nothing
//! here reads the wall clock except the stopwatch that measures compute cost for the
//! monitor, which never feeds back into the timeline: the same graph and inputs give the
//! same order of executions and the same outputs whatever the machine's load.

use crate::clock::{Stopwatch, VirtualClock};
use crate::monitor::{ClockKind, DeadlineReport, JobTiming, Verdict};
use crate::spec::OverrunPolicy;
use crate::task::{JobContext, MAX_TASKS, Monitor, StopHandle, TaskGraph};

/// Catch-up backlog beyond which further missed releases are dropped (and counted).
const MAX_BACKLOG: u32 = 64;
/// Zero-time jobs that keep releasing each other at one instant are a graph bug.
const MAX_JOBS_PER_INSTANT: u32 = 100_000;

#[derive(Debug, Clone, Copy, Default)]
struct TaskState {
    next_release_ns: u64,
    pending: u32,
    oldest_pending_ns: u64,
    busy_until_ns: u64,
}

/// Runs a task graph on virtual time.
#[derive(Debug)]
pub struct VirtualScheduler {
    graph: TaskGraph,
    clock: VirtualClock,
    cores: heapless::Vec<u64, 64>,
    state: heapless::Vec<TaskState, MAX_TASKS>,
    stop: StopHandle,
    now_ns: u64,
    horizon_ns: u64,
}

impl VirtualScheduler {
    /// `cores` (1..=64) virtual processors; all periodic tasks are first released at t = 0.
    pub fn new(graph: TaskGraph, cores: usize) -> Self {
        let mut free_at = heapless::Vec::new();
        for _ in 0..cores.clamp(1, 64) {
            // Capacity 64 and at most 64 pushes: cannot fail.
            let _ = free_at.push(0);
        }
        let mut state = heapless::Vec::new();
        for _ in 0..graph.entries.len() {
            // The graph refuses more than MAX_TASKS tasks.
            let _ = state.push(TaskState::default());
        }
        Self {
            graph,
            clock: VirtualClock::new(),
            cores: free_at,
            state,
            stop: StopHandle::new(),
            now_ns: 0,
            horizon_ns: 0,
        }
    }

    /// The clock this scheduler moves; give it to whatever must read simulated time.
    pub fn clock(&self) -> VirtualClock {
        self.clock.clone()
    }

    pub fn stop_handle(&self) -> StopHandle {
        self.stop.clone()
    }

    pub fn monitor(&self) -> Monitor {
        self.graph.monitor()
    }

    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Runs until `end_ns` of virtual time, a stop request, or nothing left to run.
    pub fn run_until(&mut self, end_ns: u64) -> DeadlineReport {
        self.advance_until(end_ns);
        self.report()
    }

    /// Like [`Self::run_until`] without building a report: the steady-state path, which
    /// allocates nothing. Can be called again with a later end to go on.
    pub fn advance_until(&mut self, end_ns: u64) {
        self.horizon_ns = self.horizon_ns.max(end_ns);
        let mut jobs_this_instant = 0u32;
        while !self.stop.is_stopped() && self.now_ns <= end_ns {
            self.clock.advance_to(self.now_ns);
            self.release_due();
            jobs_this_instant += self.dispatch_ready();
            if jobs_this_instant > MAX_JOBS_PER_INSTANT {
                self.stop.stop(format!(
                    "more than {MAX_JOBS_PER_INSTANT} zero-time jobs at t = {} ns: tasks release each other forever",
                    self.now_ns
                ));
                break;
            }
            if self.stop.is_stopped() {
                break;
            }
            if self.has_due_input() {
                continue; // jobs just published input visible now: stay at this instant
            }
            match self.next_event_after(self.now_ns) {
                Some(next) => {
                    // The guard counts jobs at one instant only: time moved on.
                    self.now_ns = next;
                    jobs_this_instant = 0;
                }
                None => {
                    self.stop.stop("nothing left to run");
                    break;
                }
            }
        }
    }

    pub fn report(&self) -> DeadlineReport {
        self.graph.monitor().snapshot(
            ClockKind::Virtual,
            self.now_ns.min(self.horizon_ns) as f64 / 1e9,
            self.stop.reason(),
        )
    }

    fn release_due(&mut self) {
        let now = self.now_ns;
        let policy = self.graph.miss_policy;
        for (entry, state) in self.graph.entries.iter().zip(self.state.iter_mut()) {
            let mut stats = entry.stats.lock().unwrap_or_else(|p| p.into_inner());
            match &entry.trigger {
                None => {
                    while state.next_release_ns <= now {
                        let release = state.next_release_ns;
                        state.next_release_ns += entry.spec.period_ns;
                        stats.record_release();
                        let occupied = state.pending > 0 || state.busy_until_ns > release;
                        let verdict = match (entry.spec.overrun, occupied) {
                            (_, false) => {
                                state.pending = 1;
                                state.oldest_pending_ns = release;
                                Verdict::Fine
                            }
                            (OverrunPolicy::CatchUp, true) if state.pending < MAX_BACKLOG => {
                                if state.pending == 0 {
                                    state.oldest_pending_ns = release;
                                }
                                state.pending += 1;
                                Verdict::Fine
                            }
                            _ => stats.record_skip(&entry.spec, policy),
                        };
                        if verdict == Verdict::Abort {
                            self.stop.stop(abort_reason(&entry.spec.name, policy.limit));
                        }
                    }
                }
                Some(trigger) => {
                    if let Some(visible_ns) = trigger.take_due(now) {
                        // Input arriving while a job is pending is handled by that job.
                        if state.pending == 0 {
                            stats.record_release();
                            state.pending = 1;
                            state.oldest_pending_ns = visible_ns;
                        }
                    }
                }
            }
        }
    }

    /// Starts every job that can start now; returns how many ran.
    fn dispatch_ready(&mut self) -> u32 {
        let now = self.now_ns;
        let mut ran = 0;
        while let Some(core) = self.cores.iter().position(|&free| free <= now) {
            let Some(index) = self.ready_task(now) else {
                break;
            };
            let end = self.run_job(index, now);
            self.cores[core] = end;
            ran += 1;
            if self.stop.is_stopped() {
                break;
            }
        }
        ran
    }

    /// The highest-ranked task with a pending job and no job running.
    fn ready_task(&self, now: u64) -> Option<usize> {
        self.graph
            .entries
            .iter()
            .zip(self.state.iter())
            .enumerate()
            .filter(|(_, (_, s))| s.pending > 0 && s.busy_until_ns <= now)
            .min_by_key(|(_, (e, _))| e.rank)
            .map(|(i, _)| i)
    }

    fn run_job(&mut self, index: usize, now: u64) -> u64 {
        let policy = self.graph.miss_policy;
        let entry = &mut self.graph.entries[index];
        let state = &mut self.state[index];
        let release = state.oldest_pending_ns;
        state.pending -= 1;
        state.oldest_pending_ns += entry.spec.period_ns;
        let degraded = entry.stats.lock().map(|s| s.degraded).unwrap_or(false);
        let mut job = JobContext {
            release_ns: release,
            start_ns: now,
            modelled_exec_ns: entry.spec.modelled_exec_ns,
            degraded,
            clock_kind: ClockKind::Virtual,
            clock: &self.clock,
            stop: &self.stop,
        };
        let stopwatch = Stopwatch::start();
        entry.task.run(&mut job);
        let compute_ns = stopwatch.elapsed_ns();
        let end = now + job.modelled_exec_ns.unwrap_or(0);
        state.busy_until_ns = end;
        let timing = JobTiming {
            release_ns: release,
            start_ns: now,
            end_ns: end,
            compute_ns,
        };
        let verdict = entry
            .stats
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .record_job(&entry.spec, timing, policy);
        if verdict == Verdict::Abort {
            self.stop.stop(abort_reason(&entry.spec.name, policy.limit));
        }
        end
    }

    fn has_due_input(&self) -> bool {
        self.graph
            .entries
            .iter()
            .zip(self.state.iter())
            .any(|(e, s)| {
                s.pending == 0
                    && e.trigger
                        .as_ref()
                        .and_then(|t| t.earliest_ns())
                        .is_some_and(|t| t <= self.now_ns)
            })
    }

    /// The next instant after `now` at which anything can happen.
    fn next_event_after(&self, now: u64) -> Option<u64> {
        let mut next: Option<u64> = None;
        let mut consider = |t: u64| {
            if t > now {
                next = Some(next.map_or(t, |n| n.min(t)));
            }
        };
        let earliest_free_core = self.cores.iter().copied().min().unwrap_or(0);
        for (entry, state) in self.graph.entries.iter().zip(self.state.iter()) {
            if entry.trigger.is_none() {
                consider(state.next_release_ns);
            } else if let Some(t) = entry.trigger.as_ref().and_then(|t| t.earliest_ns()) {
                consider(t.max(now + 1).max(state.busy_until_ns));
            }
            if state.pending > 0 {
                consider(state.busy_until_ns.max(earliest_free_core));
                // Another core may free up first; any core change is an event.
                for &free in self.cores.iter() {
                    consider(free);
                }
            }
        }
        next
    }
}

fn abort_reason(task: &str, limit: u32) -> String {
    format!("task {task} missed {limit} deadlines in a row")
}
