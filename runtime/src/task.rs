//! Tasks, the context a job runs in, and the graph of tasks a scheduler runs.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use crate::RuntimeError;
use crate::clock::Clock;
use crate::monitor::{ClockKind, DeadlineReport, MissPolicy, TaskStats};
use crate::queue::{Queue, QueueReport};
use crate::spec::{MissAction, TaskSpec};
use crate::trigger::Trigger;

/// A unit of periodic or event-triggered work. Algorithms stay pure; a task is the thin
/// wrapper that reads inputs, calls them, and publishes outputs stamped by the context.
pub trait Task: Send {
    fn run(&mut self, job: &mut JobContext<'_>);
}

impl<F: FnMut(&mut JobContext<'_>) + Send> Task for F {
    fn run(&mut self, job: &mut JobContext<'_>) {
        self(job)
    }
}

/// Asks a run to end; shared by tasks, signal handlers and the schedulers.
#[derive(Debug, Clone, Default)]
pub struct StopHandle {
    stopped: Arc<AtomicBool>,
    reason: Arc<Mutex<Option<String>>>,
}

impl StopHandle {
    pub fn new() -> Self {
        Self::default()
    }

    /// The first reason given wins.
    pub fn stop(&self, reason: impl Into<String>) {
        let mut slot = self.reason.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some(reason.into());
        }
        self.stopped.store(true, Ordering::Release);
    }

    pub fn is_stopped(&self) -> bool {
        self.stopped.load(Ordering::Acquire)
    }

    pub fn reason(&self) -> Option<String> {
        self.reason
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
}

/// What a job knows about itself while it runs.
#[derive(Debug)]
pub struct JobContext<'a> {
    pub(crate) release_ns: u64,
    pub(crate) start_ns: u64,
    pub(crate) modelled_exec_ns: Option<u64>,
    pub(crate) degraded: bool,
    pub(crate) clock_kind: ClockKind,
    pub(crate) clock: &'a dyn Clock,
    pub(crate) stop: &'a StopHandle,
}

impl JobContext<'_> {
    /// Nominal release time of this job (for event tasks: when its input became visible).
    pub fn release_ns(&self) -> u64 {
        self.release_ns
    }

    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// The time to stamp outputs with: on the virtual clock the job's modelled completion,
    /// on the real clock the moment of publishing.
    pub fn publish_ns(&self) -> u64 {
        match self.clock_kind {
            ClockKind::Virtual => self.start_ns + self.modelled_exec_ns.unwrap_or(0),
            ClockKind::Real => self.clock.now_ns(),
        }
    }

    /// Declares how long this job takes on the virtual clock (e.g. a network whose cost
    /// depends on its batch); ignored on the real clock, where time is measured.
    pub fn set_modelled_exec_ns(&mut self, ns: u64) {
        self.modelled_exec_ns = Some(ns);
    }

    /// True while the task is in a miss streak with the `degrade` decision.
    pub fn degraded(&self) -> bool {
        self.degraded
    }

    pub fn is_virtual(&self) -> bool {
        self.clock_kind == ClockKind::Virtual
    }

    /// Ends the whole run cleanly once this job is done.
    pub fn request_stop(&self, reason: impl Into<String>) {
        self.stop.stop(reason);
    }
}

/// Index of a task in its graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TaskId(pub usize);

pub(crate) struct Entry {
    pub spec: TaskSpec,
    pub trigger: Option<Trigger>,
    pub task: Box<dyn Task>,
    pub stats: Arc<Mutex<TaskStats>>,
    /// Dispatch order: lower runs first.
    pub rank: usize,
}

/// Read access to statistics while a run goes on, from any thread.
#[derive(Debug, Clone)]
pub struct Monitor {
    tasks: Vec<(TaskSpec, Arc<Mutex<TaskStats>>)>,
    queues: Vec<QueueProbe>,
}

/// Reads one queue's counters without knowing its message type.
#[derive(Clone)]
struct QueueProbe(Arc<dyn Fn() -> QueueReport + Send + Sync>);

impl std::fmt::Debug for QueueProbe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("QueueProbe")
    }
}

impl Monitor {
    /// The report as of now.
    pub fn snapshot(
        &self,
        clock: ClockKind,
        duration_s: f64,
        stop_reason: Option<String>,
    ) -> DeadlineReport {
        DeadlineReport {
            clock,
            duration_s,
            stop_reason,
            tasks: self
                .tasks
                .iter()
                .map(|(spec, stats)| stats.lock().unwrap_or_else(|p| p.into_inner()).report(spec))
                .collect(),
            queues: self.queues.iter().map(|probe| (probe.0)()).collect(),
        }
    }
}

/// The tasks of a run, with their contracts; handed to one scheduler.
pub struct TaskGraph {
    pub(crate) entries: Vec<Entry>,
    pub(crate) miss_policy: MissPolicy,
    queues: Vec<QueueProbe>,
}

impl std::fmt::Debug for TaskGraph {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaskGraph")
            .field(
                "tasks",
                &self
                    .entries
                    .iter()
                    .map(|e| &e.spec.name)
                    .collect::<Vec<_>>(),
            )
            .finish()
    }
}

/// At most this many tasks in one graph: the schedulers keep per-task state in fixed arrays.
pub const MAX_TASKS: usize = 32;

impl TaskGraph {
    /// `limit` misses in a row (late completions or skipped releases) trigger `action`.
    pub fn new(limit: u32, action: MissAction) -> Self {
        Self {
            entries: Vec::new(),
            miss_policy: MissPolicy {
                limit: limit.max(1),
                action,
            },
            queues: Vec::new(),
        }
    }

    /// Adds a task released every `spec.period_ns`.
    pub fn periodic(
        &mut self,
        spec: TaskSpec,
        task: impl Task + 'static,
    ) -> Result<TaskId, RuntimeError> {
        if spec.is_event() {
            return Err(RuntimeError::Graph(format!(
                "task {}: a periodic task needs a period > 0",
                spec.name
            )));
        }
        self.add(spec, None, Box::new(task))
    }

    /// Adds a task released whenever `trigger` fires (its input queue got a message).
    pub fn event(
        &mut self,
        spec: TaskSpec,
        trigger: &Trigger,
        task: impl Task + 'static,
    ) -> Result<TaskId, RuntimeError> {
        if !spec.is_event() {
            return Err(RuntimeError::Graph(format!(
                "task {}: an event task has period 0",
                spec.name
            )));
        }
        self.add(spec, Some(trigger.clone()), Box::new(task))
    }

    fn add(
        &mut self,
        spec: TaskSpec,
        trigger: Option<Trigger>,
        task: Box<dyn Task>,
    ) -> Result<TaskId, RuntimeError> {
        if self.entries.len() >= MAX_TASKS {
            return Err(RuntimeError::Graph(format!("more than {MAX_TASKS} tasks")));
        }
        if self.entries.iter().any(|e| e.spec.name == spec.name) {
            return Err(RuntimeError::Graph(format!(
                "two tasks named {}",
                spec.name
            )));
        }
        if spec.deadline_ns == 0 {
            return Err(RuntimeError::Graph(format!(
                "task {}: deadline 0",
                spec.name
            )));
        }
        self.entries.push(Entry {
            spec,
            trigger,
            task,
            stats: Arc::new(Mutex::new(TaskStats::default())),
            rank: 0,
        });
        self.rerank();
        Ok(TaskId(self.entries.len() - 1))
    }

    /// Explicit priorities first (higher first), then rate-monotonic: shorter period (or,
    /// for event tasks, deadline) first; ties by insertion order, so dispatch is total.
    fn rerank(&mut self) {
        let mut order: Vec<usize> = (0..self.entries.len()).collect();
        order.sort_by_key(|&i| {
            let spec = &self.entries[i].spec;
            let rate_key = if spec.is_event() {
                spec.deadline_ns
            } else {
                spec.period_ns
            };
            (
                std::cmp::Reverse(spec.priority.map_or(0u16, |p| u16::from(p) + 1)),
                rate_key,
                i,
            )
        });
        for (rank, i) in order.into_iter().enumerate() {
            self.entries[i].rank = rank;
        }
    }

    /// Includes a queue's counters in every report of this run.
    pub fn watch_queue<T: Send + 'static>(&mut self, queue: &Queue<T>) {
        let queue = queue.clone();
        self.queues
            .push(QueueProbe(Arc::new(move || queue.report())));
    }

    pub fn monitor(&self) -> Monitor {
        Monitor {
            tasks: self
                .entries
                .iter()
                .map(|e| (e.spec.clone(), Arc::clone(&e.stats)))
                .collect(),
            queues: self.queues.clone(),
        }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}
