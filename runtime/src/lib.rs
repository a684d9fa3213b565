//! halo's runtime: clocks, periodic and event-triggered tasks with deadlines, the deadline
//! monitor, and bounded queues. It is the only crate that reads the OS clock.
//!
//! A run is a [`TaskGraph`] handed to one scheduler: [`VirtualScheduler`] (simulation,
//! deterministic) or [`RealScheduler`] (onboard, one worker thread per task).

mod clock;
pub mod demo;
mod error;
mod histogram;
mod monitor;
mod queue;
mod real_sched;
mod rt;
mod spec;
mod task;
mod trigger;
mod virtual_sched;

pub use clock::{Clock, RealClock, Stopwatch, VirtualClock, unix_time_us};
pub use error::RuntimeError;
pub use histogram::{Histogram, Quantiles};
pub use monitor::{ClockKind, DeadlineReport, TaskReport, TaskStats};
pub use queue::{PushOutcome, Queue, QueueReport, Slot, Stamped};
pub use real_sched::RealScheduler;
pub use rt::RtSetup;
pub use spec::{
    MissAction, OverflowPolicy, OverrunPolicy, QueueSpec, TaskSpec, TaskTiming, ms_to_ns,
};
pub use task::{JobContext, MAX_TASKS, Monitor, StopHandle, Task, TaskGraph, TaskId};
pub use trigger::Trigger;
pub use virtual_sched::VirtualScheduler;
