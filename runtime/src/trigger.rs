//! Wakes an event-triggered task when its input arrives.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use crossbeam::channel::{Receiver, Sender, bounded};

const NONE: u64 = u64::MAX;

#[derive(Debug)]
struct Inner {
    /// Earliest visibility time of input not yet handed to the task.
    earliest_ns: AtomicU64,
    wake_tx: Sender<()>,
    wake_rx: Receiver<()>,
}

/// Shared between the producers of an event task's inputs and the scheduler.
#[derive(Debug, Clone)]
pub struct Trigger {
    inner: Arc<Inner>,
}

impl Default for Trigger {
    fn default() -> Self {
        Self::new()
    }
}

impl Trigger {
    pub fn new() -> Self {
        // One pending wake-up is enough: the task drains everything that arrived.
        let (wake_tx, wake_rx) = bounded(1);
        Self {
            inner: Arc::new(Inner {
                earliest_ns: AtomicU64::new(NONE),
                wake_tx,
                wake_rx,
            }),
        }
    }

    /// Input becomes visible at `at_ns`.
    pub fn fire(&self, at_ns: u64) {
        self.inner.earliest_ns.fetch_min(at_ns, Ordering::AcqRel);
        let _ = self.inner.wake_tx.try_send(());
    }

    pub fn earliest_ns(&self) -> Option<u64> {
        match self.inner.earliest_ns.load(Ordering::Acquire) {
            NONE => None,
            ns => Some(ns),
        }
    }

    /// Claims the pending input if it is visible at `now_ns`, returning its time.
    pub(crate) fn take_due(&self, now_ns: u64) -> Option<u64> {
        let earliest = &self.inner.earliest_ns;
        let mut current = earliest.load(Ordering::Acquire);
        while current != NONE && current <= now_ns {
            match earliest.compare_exchange(current, NONE, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => return Some(current),
                Err(seen) => current = seen,
            }
        }
        None
    }

    /// Blocks until fired or `deadline`; true when fired.
    pub(crate) fn wait_until(&self, deadline: Instant) -> bool {
        self.inner.wake_rx.recv_deadline(deadline).is_ok()
    }
}
