//! What a task promises and what the runtime does when the promise breaks.

use serde::{Deserialize, Serialize};

use crate::RuntimeError;

/// What happens to releases that come while the previous job of the task is still pending.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverrunPolicy {
    /// Drop the missed releases (each one counted) and wait for the next release time.
    Skip,
    /// Queue the missed releases (up to a bound) and run them back to back.
    CatchUp,
}

/// The decision taken when a task misses too many deadlines in a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissAction {
    /// Warn once per streak.
    Log,
    /// Tell the task (it reads [`crate::JobContext::degraded`]) to shed work until it recovers.
    Degrade,
    /// Stop the whole run cleanly, with the reason in the report.
    Abort,
}

/// Timing contract of a task, as written in config (milliseconds for people).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskTiming {
    /// Release period; 0 = event-triggered (released when its input arrives).
    pub period_ms: f64,
    /// Relative deadline; defaults to the period (or 1 s for event tasks).
    #[serde(default)]
    pub deadline_ms: Option<f64>,
    /// Compute budget per job; exceeding it is counted as an overrun.
    #[serde(default)]
    pub budget_ms: Option<f64>,
    /// Higher runs first; defaults to rate-monotonic (shorter period = higher).
    #[serde(default)]
    pub priority: Option<u8>,
    #[serde(default = "default_overrun")]
    pub overrun: OverrunPolicy,
    /// On the virtual clock a job takes this long (e.g. a slow onboard network).
    #[serde(default)]
    pub modelled_exec_ms: Option<f64>,
}

fn default_overrun() -> OverrunPolicy {
    OverrunPolicy::Skip
}

impl TaskTiming {
    pub fn periodic(period_ms: f64) -> Self {
        Self {
            period_ms,
            deadline_ms: None,
            budget_ms: None,
            priority: None,
            overrun: OverrunPolicy::Skip,
            modelled_exec_ms: None,
        }
    }

    pub fn event(deadline_ms: f64) -> Self {
        Self {
            deadline_ms: Some(deadline_ms),
            ..Self::periodic(0.0)
        }
    }

    pub fn with_modelled_exec_ms(mut self, ms: f64) -> Self {
        self.modelled_exec_ms = Some(ms);
        self
    }

    /// Problems with the numbers, as (field, message) pairs.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let finite_non_negative = |v: f64| v.is_finite() && v >= 0.0;
        if !finite_non_negative(self.period_ms) {
            out.push((
                "period_ms",
                format!(
                    "expected milliseconds >= 0 (0 = event-triggered), got {}",
                    self.period_ms
                ),
            ));
        }
        for (field, value) in [
            ("deadline_ms", self.deadline_ms),
            ("budget_ms", self.budget_ms),
        ] {
            if let Some(v) = value
                && !(v.is_finite() && v > 0.0)
            {
                out.push((field, format!("expected milliseconds > 0, got {v}")));
            }
        }
        if let Some(v) = self.modelled_exec_ms
            && !finite_non_negative(v)
        {
            out.push((
                "modelled_exec_ms",
                format!("expected milliseconds >= 0, got {v}"),
            ));
        }
        out
    }

    /// The spec the scheduler runs, named `name`.
    pub fn to_spec(&self, name: &str) -> Result<TaskSpec, RuntimeError> {
        if let Some((field, message)) = self.problems().into_iter().next() {
            return Err(RuntimeError::BadSpec {
                task: name.to_owned(),
                field,
                message,
            });
        }
        let period_ns = ms_to_ns(self.period_ms);
        let deadline_ns = self.deadline_ms.map(ms_to_ns).unwrap_or(if period_ns == 0 {
            1_000_000_000
        } else {
            period_ns
        });
        Ok(TaskSpec {
            name: name.to_owned(),
            period_ns,
            deadline_ns,
            budget_ns: self.budget_ms.map(ms_to_ns).unwrap_or(deadline_ns),
            priority: self.priority,
            overrun: self.overrun,
            modelled_exec_ns: self.modelled_exec_ms.map(ms_to_ns),
        })
    }
}

/// Timing contract of a task, in the scheduler's units.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    pub name: String,
    /// 0 = event-triggered.
    pub period_ns: u64,
    pub deadline_ns: u64,
    pub budget_ns: u64,
    pub priority: Option<u8>,
    pub overrun: OverrunPolicy,
    pub modelled_exec_ns: Option<u64>,
}

impl TaskSpec {
    pub fn is_event(&self) -> bool {
        self.period_ns == 0
    }
}

pub fn ms_to_ns(ms: f64) -> u64 {
    (ms * 1e6).round() as u64
}

/// What a bounded queue does with a message that does not fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverflowPolicy {
    /// Evict the oldest message to make room (fresh data wins: sensors).
    DropOldest,
    /// Refuse the new message (history wins: logs of events).
    DropNewest,
    /// Wait for room up to the queue's timeout, then refuse (real clock only).
    Block,
}

/// Capacity and overflow policy of a queue, as written in config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QueueSpec {
    pub capacity: usize,
    pub policy: OverflowPolicy,
    /// How long a `block` producer waits before giving up.
    #[serde(default = "default_block_timeout_ms")]
    pub block_timeout_ms: f64,
}

fn default_block_timeout_ms() -> f64 {
    100.0
}

impl QueueSpec {
    pub fn new(capacity: usize, policy: OverflowPolicy) -> Self {
        Self {
            capacity,
            policy,
            block_timeout_ms: default_block_timeout_ms(),
        }
    }
}
