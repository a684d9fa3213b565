//! The only place in halo that reads the OS clock.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Monotonic time in nanoseconds since the clock's own epoch (its creation).
pub trait Clock: Send + Sync + std::fmt::Debug {
    fn now_ns(&self) -> u64;
}

/// The OS's monotonic clock.
#[derive(Debug, Clone, Copy)]
pub struct RealClock {
    epoch: Instant,
}

impl RealClock {
    #[allow(clippy::disallowed_methods)] // the runtime owns the wall clock
    pub fn new() -> Self {
        Self {
            epoch: Instant::now(),
        }
    }

    /// Blocks until this clock reads `ns` (at once if it already does): pacing a virtual
    /// timeline to the wall, e.g. a simulation that drives a real autopilot.
    #[allow(clippy::disallowed_methods)] // the runtime owns waiting
    pub fn sleep_until(&self, ns: u64) {
        let now = self.now_ns();
        if ns > now {
            std::thread::sleep(Duration::from_nanos(ns - now));
        }
    }

    /// The instant `ns` after this clock's epoch, for absolute-time waits.
    pub fn instant_at(&self, ns: u64) -> Instant {
        self.epoch + Duration::from_nanos(ns)
    }
}

impl Default for RealClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for RealClock {
    #[allow(clippy::disallowed_methods)] // the runtime owns the wall clock
    fn now_ns(&self) -> u64 {
        // u64 nanoseconds last 584 years: the cast cannot truncate in practice.
        Instant::now().duration_since(self.epoch).as_nanos() as u64
    }
}

/// Wall-clock time in microseconds since the Unix epoch, for protocols whose timestamps are
/// calendar time (MAVLink signing); 0 if the system clock reads before 1970.
#[allow(clippy::disallowed_methods)] // the runtime owns the wall clock
pub fn unix_time_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// Simulated time, moved only by whoever owns the timeline (the virtual scheduler).
#[derive(Debug, Clone, Default)]
pub struct VirtualClock {
    now_ns: Arc<AtomicU64>,
}

impl VirtualClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves time forward to `ns`; time never runs backwards.
    pub fn advance_to(&self, ns: u64) {
        self.now_ns.fetch_max(ns, Ordering::AcqRel);
    }
}

impl Clock for VirtualClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.load(Ordering::Acquire)
    }
}

/// Measures real compute time of a piece of work, whatever clock the run uses:
/// the deadline monitor wants measured cost even on the virtual clock.
#[derive(Debug, Clone, Copy)]
pub struct Stopwatch {
    started: Instant,
}

impl Stopwatch {
    #[allow(clippy::disallowed_methods)] // the runtime owns the wall clock
    pub fn start() -> Self {
        Self {
            started: Instant::now(),
        }
    }

    pub fn elapsed_ns(&self) -> u64 {
        self.started.elapsed().as_nanos() as u64
    }

    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn virtual_time_moves_only_forward() {
        let clock = VirtualClock::new();
        clock.advance_to(10);
        clock.advance_to(5);
        assert_eq!(clock.now_ns(), 10);
        let shared = clock.clone();
        shared.advance_to(20);
        assert_eq!(clock.now_ns(), 20);
    }

    #[test]
    fn real_time_is_monotonic() {
        let clock = RealClock::new();
        let a = clock.now_ns();
        let b = clock.now_ns();
        assert!(b >= a);
    }
}
