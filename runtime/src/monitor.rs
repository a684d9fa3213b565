//! Per-task deadline accounting: every release, completion, miss and skip is counted.

use std::fmt::Write as _;

use serde::Serialize;

use crate::histogram::{Histogram, Quantiles};
use crate::queue::QueueReport;
use crate::spec::{MissAction, TaskSpec};

/// Running statistics of one task; updating them never allocates.
#[derive(Debug, Clone, Default)]
pub struct TaskStats {
    pub releases: u64,
    pub completions: u64,
    pub deadline_misses: u64,
    pub skipped_releases: u64,
    pub budget_overruns: u64,
    pub consecutive_misses: u32,
    pub max_consecutive_misses: u32,
    /// Streaks that reached the configured limit.
    pub miss_streaks: u64,
    pub degraded: bool,
    /// Release to completion on the run's timeline.
    pub response: Histogram,
    /// Execution time on the run's timeline (modelled on the virtual clock when declared).
    pub exec: Histogram,
    /// Measured compute time of the job's code on this machine.
    pub compute: Histogram,
    /// Start minus nominal release time.
    pub release_jitter: Histogram,
}

/// What the monitor decided after an event, for the scheduler to act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Fine,
    /// The streak limit was reached now and the action is to abort the run.
    Abort,
}

/// Timing of one finished job, all in nanoseconds on the run's timeline.
#[derive(Debug, Clone, Copy)]
pub struct JobTiming {
    pub release_ns: u64,
    pub start_ns: u64,
    pub end_ns: u64,
    pub compute_ns: u64,
}

/// Turns job timings into statistics and streak decisions.
#[derive(Debug, Clone, Copy)]
pub struct MissPolicy {
    pub limit: u32,
    pub action: MissAction,
}

impl TaskStats {
    pub fn record_release(&mut self) {
        self.releases += 1;
    }

    /// A release dropped because the previous job was still pending (policy `skip`).
    pub fn record_skip(&mut self, spec: &TaskSpec, policy: MissPolicy) -> Verdict {
        self.skipped_releases += 1;
        self.miss(spec, policy)
    }

    pub fn record_job(&mut self, spec: &TaskSpec, job: JobTiming, policy: MissPolicy) -> Verdict {
        self.completions += 1;
        let exec_ns = job.end_ns.saturating_sub(job.start_ns);
        self.exec.record(exec_ns);
        self.compute.record(job.compute_ns);
        self.response
            .record(job.end_ns.saturating_sub(job.release_ns));
        self.release_jitter
            .record(job.start_ns.saturating_sub(job.release_ns));
        if exec_ns.max(job.compute_ns) > spec.budget_ns {
            self.budget_overruns += 1;
        }
        if job.end_ns > job.release_ns + spec.deadline_ns {
            self.deadline_misses += 1;
            self.miss(spec, policy)
        } else {
            if self.degraded {
                tracing::info!(task = %spec.name, "deadlines met again: leaving degraded mode");
            }
            self.consecutive_misses = 0;
            self.degraded = false;
            Verdict::Fine
        }
    }

    fn miss(&mut self, spec: &TaskSpec, policy: MissPolicy) -> Verdict {
        self.consecutive_misses = self.consecutive_misses.saturating_add(1);
        self.max_consecutive_misses = self.max_consecutive_misses.max(self.consecutive_misses);
        if self.consecutive_misses != policy.limit {
            return Verdict::Fine;
        }
        self.miss_streaks += 1;
        match policy.action {
            MissAction::Log => {
                tracing::warn!(task = %spec.name, misses = policy.limit, "deadlines missed in a row");
                Verdict::Fine
            }
            MissAction::Degrade => {
                tracing::warn!(task = %spec.name, misses = policy.limit, "deadlines missed in a row: degrading");
                self.degraded = true;
                Verdict::Fine
            }
            MissAction::Abort => {
                tracing::error!(task = %spec.name, misses = policy.limit, "deadlines missed in a row: aborting the run");
                Verdict::Abort
            }
        }
    }

    pub fn report(&self, spec: &TaskSpec) -> TaskReport {
        let ms = |ns: u64| ns as f64 / 1e6;
        TaskReport {
            name: spec.name.clone(),
            period_ms: ms(spec.period_ns),
            deadline_ms: ms(spec.deadline_ns),
            budget_ms: ms(spec.budget_ns),
            releases: self.releases,
            completions: self.completions,
            deadline_misses: self.deadline_misses,
            skipped_releases: self.skipped_releases,
            budget_overruns: self.budget_overruns,
            max_consecutive_misses: self.max_consecutive_misses,
            miss_streaks: self.miss_streaks,
            degraded: self.degraded,
            response: self.response.quantiles(),
            exec: self.exec.quantiles(),
            compute: self.compute.quantiles(),
            release_jitter: self.release_jitter.quantiles(),
            measured_over_modelled: {
                let (exec, compute) = (self.exec.quantiles(), self.compute.quantiles());
                (exec.mean_ms > 0.0).then(|| compute.mean_ms / exec.mean_ms)
            },
        }
    }
}

/// One task's line of the deadline report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskReport {
    pub name: String,
    pub period_ms: f64,
    pub deadline_ms: f64,
    pub budget_ms: f64,
    pub releases: u64,
    pub completions: u64,
    pub deadline_misses: u64,
    pub skipped_releases: u64,
    pub budget_overruns: u64,
    pub max_consecutive_misses: u32,
    pub miss_streaks: u64,
    pub degraded: bool,
    pub response: Quantiles,
    pub exec: Quantiles,
    pub compute: Quantiles,
    pub release_jitter: Quantiles,
    /// Mean measured compute over mean execution time: on the virtual clock, how far the
    /// cost model is from this machine (`None` when no time was charged).
    pub measured_over_modelled: Option<f64>,
}

/// Which timeline a run used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockKind {
    Real,
    Virtual,
}

/// The deadline report of a whole run: printed as a table, written as JSON.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeadlineReport {
    pub clock: ClockKind,
    /// Length of the run on its own timeline.
    pub duration_s: f64,
    /// Why the run ended early, if it did.
    pub stop_reason: Option<String>,
    pub tasks: Vec<TaskReport>,
    pub queues: Vec<QueueReport>,
}

impl DeadlineReport {
    pub fn total_misses(&self) -> u64 {
        self.tasks
            .iter()
            .map(|t| t.deadline_misses + t.skipped_releases)
            .sum()
    }

    pub fn to_json(&self) -> String {
        // Plain numbers and strings: serialising cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// A fixed-width table for terminals.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "deadline report ({:?} clock, {:.1} s{})",
            self.clock,
            self.duration_s,
            self.stop_reason
                .as_deref()
                .map(|r| format!(", stopped: {r}"))
                .unwrap_or_default()
        );
        let _ = writeln!(
            out,
            "{:<16} {:>8} {:>8} {:>8} {:>6} {:>6} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "task",
            "period",
            "deadln",
            "jobs",
            "miss",
            "skip",
            "over",
            "exec p50",
            "exec p99",
            "exec max",
            "jit p99",
            "cpu p99"
        );
        for t in &self.tasks {
            let period = if t.period_ms == 0.0 {
                "event".to_owned()
            } else {
                format!("{:.1}", t.period_ms)
            };
            let _ = writeln!(
                out,
                "{:<16} {:>8} {:>8.1} {:>8} {:>6} {:>6} {:>6} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3}",
                t.name,
                period,
                t.deadline_ms,
                t.completions,
                t.deadline_misses,
                t.skipped_releases,
                t.budget_overruns,
                t.exec.p50_ms,
                t.exec.p99_ms,
                t.exec.max_ms,
                t.release_jitter.p99_ms,
                t.compute.p99_ms,
            );
        }
        let _ = write!(
            out,
            "(times in ms; miss = late completions, skip = dropped releases, over = budget overruns)"
        );
        out
    }
}
