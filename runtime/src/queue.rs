//! Bounded queues and latest-value slots between tasks.
//!
//! Messages carry the time they become visible. On the real clock that is when they were
//! sent; on the virtual clock it is when the producing job completes (start + modelled
//! execution time), so a slow model's output really arrives late.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use serde::Serialize;

use crate::spec::{OverflowPolicy, QueueSpec, ms_to_ns};
use crate::trigger::Trigger;

/// A message and the time (ns) from which consumers may see it.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    pub at_ns: u64,
    pub value: T,
}

/// What became of a push.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PushOutcome {
    Queued,
    /// Queued after evicting the oldest message (`drop_oldest`).
    EvictedOldest,
    /// Refused: the queue was full (`drop_newest`, or `block` past its timeout).
    Refused,
}

#[derive(Debug)]
struct Shared<T> {
    name: String,
    capacity: usize,
    policy: OverflowPolicy,
    block_timeout: Duration,
    messages: Mutex<VecDeque<Stamped<T>>>,
    room: Condvar,
    trigger: Option<Trigger>,
    pushed: AtomicU64,
    popped: AtomicU64,
    dropped: AtomicU64,
    high_water: AtomicU64,
}

/// A bounded multi-producer, multi-consumer queue; clones share the same queue.
#[derive(Debug)]
pub struct Queue<T> {
    shared: Arc<Shared<T>>,
}

impl<T> Clone for Queue<T> {
    fn clone(&self) -> Self {
        Self {
            shared: Arc::clone(&self.shared),
        }
    }
}

/// Counters of a queue, for the run report.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct QueueReport {
    pub name: String,
    pub capacity: usize,
    pub policy: OverflowPolicy,
    pub pushed: u64,
    pub popped: u64,
    pub dropped: u64,
    pub high_water: u64,
}

fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panicking producer cannot leave a VecDeque half-written, so a poisoned lock is safe
    // to keep using.
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl<T> Queue<T> {
    /// A queue with the capacity and policy of `spec`; storage is allocated once, here.
    pub fn new(name: &str, spec: &QueueSpec) -> Self {
        Self::build(name, spec, None)
    }

    /// A queue whose pushes release an event-triggered task.
    pub fn triggering(name: &str, spec: &QueueSpec, trigger: &Trigger) -> Self {
        Self::build(name, spec, Some(trigger.clone()))
    }

    fn build(name: &str, spec: &QueueSpec, trigger: Option<Trigger>) -> Self {
        let capacity = spec.capacity.max(1);
        Self {
            shared: Arc::new(Shared {
                name: name.to_owned(),
                capacity,
                policy: spec.policy,
                block_timeout: Duration::from_nanos(ms_to_ns(spec.block_timeout_ms)),
                messages: Mutex::new(VecDeque::with_capacity(capacity)),
                room: Condvar::new(),
                trigger,
                pushed: AtomicU64::new(0),
                popped: AtomicU64::new(0),
                dropped: AtomicU64::new(0),
                high_water: AtomicU64::new(0),
            }),
        }
    }

    /// Sends `value`, visible from `at_ns`. Never grows the queue past its capacity.
    pub fn push(&self, at_ns: u64, value: T) -> PushOutcome {
        let s = &*self.shared;
        let mut messages = lock(&s.messages);
        let mut outcome = PushOutcome::Queued;
        if messages.len() >= s.capacity {
            match s.policy {
                OverflowPolicy::DropOldest => {
                    messages.pop_front();
                    outcome = PushOutcome::EvictedOldest;
                }
                OverflowPolicy::DropNewest => {
                    s.dropped.fetch_add(1, Ordering::Relaxed);
                    return PushOutcome::Refused;
                }
                OverflowPolicy::Block => {
                    let (guard, wait) = s
                        .room
                        .wait_timeout_while(messages, s.block_timeout, |m| m.len() >= s.capacity)
                        .unwrap_or_else(|poisoned| poisoned.into_inner());
                    messages = guard;
                    if wait.timed_out() && messages.len() >= s.capacity {
                        s.dropped.fetch_add(1, Ordering::Relaxed);
                        return PushOutcome::Refused;
                    }
                }
            }
            if outcome == PushOutcome::EvictedOldest {
                s.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        messages.push_back(Stamped { at_ns, value });
        s.high_water
            .fetch_max(messages.len() as u64, Ordering::Relaxed);
        drop(messages);
        s.pushed.fetch_add(1, Ordering::Relaxed);
        if let Some(trigger) = &s.trigger {
            trigger.fire(at_ns);
        }
        outcome
    }

    /// The oldest message visible at `now_ns`, if any.
    pub fn pop(&self, now_ns: u64) -> Option<Stamped<T>> {
        let s = &*self.shared;
        let mut messages = lock(&s.messages);
        if messages.front().is_some_and(|m| m.at_ns <= now_ns) {
            let message = messages.pop_front();
            drop(messages);
            s.popped.fetch_add(1, Ordering::Relaxed);
            s.room.notify_one();
            message
        } else {
            None
        }
    }

    pub fn len(&self) -> usize {
        lock(&self.shared.messages).len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn report(&self) -> QueueReport {
        let s = &*self.shared;
        QueueReport {
            name: s.name.clone(),
            capacity: s.capacity,
            policy: s.policy,
            pushed: s.pushed.load(Ordering::Relaxed),
            popped: s.popped.load(Ordering::Relaxed),
            dropped: s.dropped.load(Ordering::Relaxed),
            high_water: s.high_water.load(Ordering::Relaxed),
        }
    }
}

/// The newest value of something (a pose, a plan): readers never see a stale queue.
#[derive(Debug)]
pub struct Slot<T> {
    // The two newest values, so a value published for a later time does not hide the
    // one that is still current.
    values: Arc<Mutex<heapless::Deque<Stamped<T>, 2>>>,
    published: Arc<AtomicU64>,
}

impl<T> Clone for Slot<T> {
    fn clone(&self) -> Self {
        Self {
            values: Arc::clone(&self.values),
            published: Arc::clone(&self.published),
        }
    }
}

impl<T> Default for Slot<T> {
    fn default() -> Self {
        Self {
            values: Arc::new(Mutex::new(heapless::Deque::new())),
            published: Arc::new(AtomicU64::new(0)),
        }
    }
}

impl<T: Clone> Slot<T> {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn publish(&self, at_ns: u64, value: T) {
        let mut values = lock(&self.values);
        if values.is_full() {
            values.pop_front();
        }
        // Room was just made: the push cannot fail.
        let _ = values.push_back(Stamped { at_ns, value });
        self.published.fetch_add(1, Ordering::Release);
    }

    /// The newest value visible at `now_ns`.
    pub fn latest(&self, now_ns: u64) -> Option<Stamped<T>> {
        let values = lock(&self.values);
        values.iter().rev().find(|v| v.at_ns <= now_ns).cloned()
    }

    /// How many values were ever published: readers compare it to see news cheaply.
    pub fn version(&self) -> u64 {
        self.published.load(Ordering::Acquire)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(capacity: usize, policy: OverflowPolicy) -> QueueSpec {
        QueueSpec {
            block_timeout_ms: 5.0,
            ..QueueSpec::new(capacity, policy)
        }
    }

    #[test]
    fn drop_oldest_keeps_the_newest_and_counts() {
        let q = Queue::new("q", &spec(2, OverflowPolicy::DropOldest));
        assert_eq!(q.push(0, 1), PushOutcome::Queued);
        assert_eq!(q.push(0, 2), PushOutcome::Queued);
        assert_eq!(q.push(0, 3), PushOutcome::EvictedOldest);
        assert_eq!(q.pop(0).map(|m| m.value), Some(2));
        assert_eq!(q.pop(0).map(|m| m.value), Some(3));
        assert_eq!(q.pop(0), None);
        let r = q.report();
        assert_eq!((r.pushed, r.popped, r.dropped, r.high_water), (3, 2, 1, 2));
    }

    #[test]
    fn drop_newest_refuses_and_counts() {
        let q = Queue::new("q", &spec(2, OverflowPolicy::DropNewest));
        q.push(0, 1);
        q.push(0, 2);
        assert_eq!(q.push(0, 3), PushOutcome::Refused);
        assert_eq!(q.pop(0).map(|m| m.value), Some(1));
        assert_eq!(q.report().dropped, 1);
        assert_eq!(q.len(), 1);
    }

    #[test]
    fn block_waits_for_room_then_gives_up() {
        let q = Queue::new("q", &spec(1, OverflowPolicy::Block));
        q.push(0, 1);
        // Nobody consumes: the push times out and is refused, counted.
        assert_eq!(q.push(0, 2), PushOutcome::Refused);
        assert_eq!(q.report().dropped, 1);
        // A consumer on another thread makes room while the producer waits.
        let long = Queue::new(
            "long",
            &QueueSpec {
                block_timeout_ms: 10_000.0,
                ..QueueSpec::new(1, OverflowPolicy::Block)
            },
        );
        long.push(0, 10);
        let producer = long.clone();
        let handle = std::thread::spawn(move || producer.push(0, 11));
        #[allow(clippy::disallowed_methods)] // lets the producer reach its wait
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(
            long.len(),
            1,
            "a blocked producer must not overfill the queue"
        );
        assert_eq!(long.pop(0).map(|m| m.value), Some(10));
        assert_eq!(handle.join().ok(), Some(PushOutcome::Queued));
        assert_eq!(long.pop(0).map(|m| m.value), Some(11));
    }

    #[test]
    fn messages_stay_hidden_until_their_time() {
        let q = Queue::new("q", &spec(4, OverflowPolicy::DropOldest));
        q.push(100, "late");
        assert_eq!(q.pop(99), None);
        assert_eq!(q.pop(100).map(|m| m.value), Some("late"));
    }

    #[test]
    fn pushes_fire_the_trigger_at_the_message_time() {
        let trigger = Trigger::new();
        let q = Queue::triggering("q", &spec(4, OverflowPolicy::DropOldest), &trigger);
        q.push(70, 1);
        q.push(50, 2);
        assert_eq!(trigger.earliest_ns(), Some(50));
    }

    #[test]
    fn slot_returns_the_newest_visible_value() {
        let slot = Slot::new();
        assert_eq!(slot.latest(0), None);
        slot.publish(10, "a");
        slot.publish(20, "b");
        assert_eq!(slot.latest(15).map(|v| v.value), Some("a"));
        assert_eq!(slot.latest(25).map(|v| v.value), Some("b"));
        slot.publish(30, "c");
        assert_eq!(slot.latest(25).map(|v| v.value), Some("b"));
        assert_eq!(slot.version(), 3);
    }
}
