//! Real-time thread setup for real-clock workers: SCHED_FIFO priorities and CPU affinity.

/// What the operator asked for (config `runtime.sched_fifo`, `runtime.cpu_affinity`).
#[derive(Debug, Clone, Default)]
pub struct RtSetup {
    pub sched_fifo: bool,
    pub cpu_affinity: Vec<usize>,
}

/// Applies the setup to the calling worker thread; `rank` 0 is the most urgent task.
/// Missing privileges or a build without the `rt` feature give a clear warning, not a failure:
/// the run goes on with normal priorities and its deadline report tells the cost.
pub(crate) fn apply_rt(setup: &RtSetup, task: &str, rank: usize, task_count: usize) {
    if !setup.cpu_affinity.is_empty() {
        let cpu = setup.cpu_affinity[rank % setup.cpu_affinity.len()];
        pin_to_cpu(task, cpu);
    }
    if setup.sched_fifo {
        // Rate-monotonic: spread ranks over FIFO priorities 80 (most urgent) down to 10.
        let span = 70usize;
        let step = if task_count > 1 {
            span / (task_count - 1).max(1)
        } else {
            0
        };
        let priority = (80 - (rank * step).min(span)) as u8;
        set_fifo(task, priority);
    }
}

#[cfg(feature = "rt")]
fn pin_to_cpu(task: &str, cpu: usize) {
    let ok = core_affinity::get_core_ids()
        .and_then(|ids| ids.into_iter().find(|id| id.id == cpu))
        .is_some_and(core_affinity::set_for_current);
    if !ok {
        tracing::warn!(task, cpu, "could not pin worker to CPU: running unpinned");
    }
}

#[cfg(feature = "rt")]
fn set_fifo(task: &str, priority: u8) {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    let result = ThreadPriority::try_from(priority)
        .map_err(str::to_owned)
        .and_then(|p| {
            set_thread_priority_and_policy(
                thread_native_id(),
                p,
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
            )
            .map_err(|e| format!("{e:?}"))
        });
    if let Err(e) = result {
        tracing::warn!(
            task,
            priority,
            error = %e,
            "SCHED_FIFO refused (needs CAP_SYS_NICE or an rtprio limit): running with normal priority"
        );
    }
}

#[cfg(not(feature = "rt"))]
fn pin_to_cpu(task: &str, cpu: usize) {
    tracing::warn!(
        task,
        cpu,
        "CPU affinity asked for, but halo was built without feature `rt`"
    );
}

#[cfg(not(feature = "rt"))]
fn set_fifo(task: &str, priority: u8) {
    tracing::warn!(
        task,
        priority,
        "SCHED_FIFO asked for, but halo was built without feature `rt`"
    );
}
