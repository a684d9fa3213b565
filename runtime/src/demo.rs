//! Synthetic task sets for checking that a rate configuration is schedulable on a target.

use crate::clock::{Clock, RealClock};
use crate::task::{JobContext, Task};

/// A task that does `work_ns` of busy work per job, `spike_factor` times as much every
/// `spike_every` jobs. On the real clock it spins; on the virtual clock it declares the
/// work as its modelled execution time (unless the spec already models one).
#[derive(Debug)]
pub struct BusyTask {
    work_ns: u64,
    spike_every: u32,
    spike_factor: f64,
    jobs: u64,
    clock: RealClock,
}

impl BusyTask {
    pub fn new(work_ns: u64, spike_every: u32, spike_factor: f64) -> Self {
        Self {
            work_ns,
            spike_every,
            spike_factor,
            jobs: 0,
            clock: RealClock::new(),
        }
    }

    fn work_of_this_job(&self) -> u64 {
        let spike = self.spike_every > 0 && self.jobs.is_multiple_of(u64::from(self.spike_every));
        if spike {
            (self.work_ns as f64 * self.spike_factor) as u64
        } else {
            self.work_ns
        }
    }
}

impl Task for BusyTask {
    fn run(&mut self, job: &mut JobContext<'_>) {
        self.jobs += 1;
        let work = self.work_of_this_job();
        if job.is_virtual() {
            if job.modelled_exec_ns.is_none() {
                job.set_modelled_exec_ns(work);
            }
        } else {
            let until = self.clock.now_ns() + work;
            while self.clock.now_ns() < until {
                std::hint::spin_loop();
            }
        }
    }
}
