//! The steady-state dispatch path of the virtual scheduler allocates nothing.
#![allow(unsafe_code)] // a counting global allocator needs `unsafe impl GlobalAlloc`
#![allow(clippy::unwrap_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use halo_runtime::{
    JobContext, MissAction, OverflowPolicy, Queue, QueueSpec, Slot, TaskGraph, TaskTiming, Trigger,
    VirtualScheduler,
};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards every call unchanged to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steady_state_dispatch_allocates_nothing() {
    let mut graph = TaskGraph::new(3, MissAction::Degrade);
    let trigger = Trigger::new();
    let queue: Queue<[f32; 8]> = Queue::triggering(
        "frames",
        &QueueSpec::new(4, OverflowPolicy::DropOldest),
        &trigger,
    );
    let pose: Slot<[f64; 3]> = Slot::new();
    let producer = queue.clone();
    let pose_out = pose.clone();
    let mut k = 0.0f32;
    graph
        .periodic(
            TaskTiming::periodic(10.0).to_spec("camera").unwrap(),
            move |job: &mut JobContext<'_>| {
                k += 1.0;
                producer.push(job.publish_ns(), [k; 8]);
                pose_out.publish(job.publish_ns(), [f64::from(k); 3]);
            },
        )
        .unwrap();
    let mut total = 0.0f32;
    graph
        .event(
            TaskTiming::event(5.0)
                .with_modelled_exec_ms(6.0)
                .to_spec("fuse")
                .unwrap(),
            &trigger,
            move |job: &mut JobContext<'_>| {
                while let Some(frame) = queue.pop(job.start_ns()) {
                    total += frame.value[0];
                }
                if let Some(p) = pose.latest(job.start_ns()) {
                    total += p.value[0] as f32;
                }
                // Keeps the consuming work from being optimised away.
                std::hint::black_box(total);
            },
        )
        .unwrap();
    let mut scheduler = VirtualScheduler::new(graph, 2);
    // Warm up: first misses, degrade decisions and their log lines happen here.
    scheduler.advance_until(1_000_000_000);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    scheduler.advance_until(5_000_000_000);
    let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
    let report = scheduler.report();
    assert!(report.tasks[0].completions >= 500, "{:?}", report.tasks[0]);
    assert_eq!(during, 0, "the dispatch path allocated {during} times");
}
