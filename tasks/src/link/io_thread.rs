//! The link's own I/O thread: it owns the transport, answers the autopilot as its bytes
//! arrive, and leaves the periodic link task only the decisions.
//!
//! A mission upload is a conversation: the autopilot asks for item N only after item N-1
//! arrived. Stepped once per link-task job (100 ms by default) it moved one item per job, so
//! 100 items took 10 s; answering inside the job instead would overrun the link task's budget
//! on the Orin (1 ms of a 20 ms period). This thread blocks on the socket with a short
//! timeout, runs the state machine on each datagram at once (MISSION_REQUEST -> MISSION_ITEM
//! in one wake-up) and sends what the link task queued (a hop, the upload's start) within one
//! timeout. The link task locks the state machine only to read it and queue commands.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use halo_runtime::{Clock, RealClock};

use super::autopilot::AutopilotLink;
use super::wire::transport::Transport;
use crate::{Error, LinkError};

/// Large enough for a UDP datagram of many frames.
const READ_BUFFER: usize = 64 * 1024;
/// How long one wait on the socket lasts: the latest a queued command leaves, and how often
/// the heartbeat and the timeouts are looked at when the link is quiet.
const WAIT: Duration = Duration::from_millis(2);

/// After a failed read or write, this long before the next try.
const RETRY_AFTER_NS: u64 = 50_000_000;
/// A transport that fails this long with nothing getting through is gone: the run stops on
/// it, and the autopilot's own link-loss failsafe acts. A shorter fault (an interrupted
/// call, a USB serial adapter's EIO while it re-enumerates) is retried.
const GIVE_UP_AFTER_NS: u64 = 5_000_000_000;

/// The run of transport failures the I/O thread is in, if any.
#[derive(Debug, Default)]
struct Faults {
    failing_since_ns: Option<u64>,
    count: u64,
}

impl Faults {
    /// Records `result`'s failure; `Err` once failures have lasted `GIVE_UP_AFTER_NS`.
    fn check<T, E: Into<Error>>(
        &mut self,
        result: Result<T, E>,
        link: &Mutex<AutopilotLink>,
        clock: &RealClock,
    ) -> Result<Option<T>, Error> {
        match result {
            Ok(value) => {
                self.failing_since_ns = None;
                Ok(Some(value))
            }
            Err(e) => {
                let e: Error = e.into();
                let now_ns = clock.now_ns();
                let since = *self.failing_since_ns.get_or_insert(now_ns);
                if now_ns - since >= GIVE_UP_AFTER_NS {
                    return Err(e);
                }
                self.count += 1;
                let why = e.to_string();
                if self.count.is_power_of_two() {
                    tracing::warn!(
                        "link transport failed ({} so far), retrying: {why}",
                        self.count
                    );
                }
                lock(link).note_transport_error(&why);
                clock.sleep_until(now_ns + RETRY_AFTER_NS);
                Ok(None)
            }
        }
    }
}

/// The running I/O thread and the state machine it shares with the link task.
pub struct LinkIo {
    link: Arc<Mutex<AutopilotLink>>,
    failure: Arc<Mutex<Option<Error>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    clock: RealClock,
    describe: String,
}

impl std::fmt::Debug for LinkIo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkIo")
            .field("transport", &self.describe)
            .finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl LinkIo {
    /// Starts the thread on `transport`. Every stamp the state machine sees comes from one
    /// wall clock, [`LinkIo::now_ns`]: the autopilot lives in real time whatever clock the
    /// mission runs on.
    pub fn spawn(link: AutopilotLink, mut transport: Box<dyn Transport>) -> Result<Self, Error> {
        let describe = transport.describe();
        let clock = RealClock::new();
        let link = Arc::new(Mutex::new(link));
        let failure = Arc::new(Mutex::new(None));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (link, failure, stop) =
                (Arc::clone(&link), Arc::clone(&failure), Arc::clone(&stop));
            std::thread::Builder::new()
                .name("halo-link-io".to_owned())
                .spawn(move || {
                    if let Err(e) = serve(&link, transport.as_mut(), &clock, &stop) {
                        tracing::error!("link I/O on {}: {e}", transport.describe());
                        *lock(&failure) = Some(e);
                    }
                })
                .map_err(|e| LinkError::Config(format!("cannot start the link I/O thread: {e}")))?
        };
        Ok(Self {
            link,
            failure,
            stop,
            thread: Some(thread),
            clock,
            describe,
        })
    }

    /// The link's clock, for stamping what the link task queues.
    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }

    /// The state machine, locked: read it, queue a command; the thread sends it.
    pub fn link(&self) -> MutexGuard<'_, AutopilotLink> {
        lock(&self.link)
    }

    /// The transport's failure, once: the thread has stopped and the link is gone.
    pub fn take_failure(&self) -> Option<Error> {
        lock(&self.failure).take()
    }
}

impl Drop for LinkIo {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take()
            && thread.join().is_err()
        {
            tracing::error!("the link I/O thread on {} panicked", self.describe);
        }
    }
}

/// Until `stop`: send what is queued, wait for bytes, feed them in, let the machine act on
/// time (heartbeat, retries, failsafe), send what it answered.
fn serve(
    link: &Mutex<AutopilotLink>,
    transport: &mut dyn Transport,
    clock: &RealClock,
    stop: &AtomicBool,
) -> Result<(), Error> {
    let mut buffer = vec![0; READ_BUFFER];
    let datagrams = transport.is_datagram();
    let mut faults = Faults::default();
    while !stop.load(Ordering::Relaxed) {
        let queued = lock(link).take_output();
        for frame in queued {
            // A frame that failed to go is lost; the link's retries resend what matters.
            faults.check(transport.send(&frame), link, clock)?;
        }
        let Some(n) = faults.check(transport.recv(&mut buffer, WAIT), link, clock)? else {
            continue;
        };
        let now_ns = clock.now_ns();
        let answer = {
            let mut link = lock(link);
            if n > 0 {
                if datagrams {
                    link.on_datagram(&buffer[..n], now_ns);
                } else {
                    link.on_bytes(&buffer[..n], now_ns);
                }
            }
            link.poll(now_ns);
            link.take_output()
        };
        for frame in answer {
            faults.check(transport.send(&frame), link, clock)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::config::{CommandMode, FailsafeAction};
    use crate::link::autopilot::LinkSettings;

    /// A transport whose reads fail `failures` times, then go quiet.
    struct Flaky {
        failures: u32,
    }

    impl Transport for Flaky {
        fn send(&mut self, _: &[u8]) -> Result<(), halo_wire::WireError> {
            Ok(())
        }
        fn recv(&mut self, _: &mut [u8], _: Duration) -> Result<usize, halo_wire::WireError> {
            if self.failures == 0 {
                return Ok(0);
            }
            self.failures -= 1;
            Err(halo_wire::WireError::Link(
                "serial:/dev/ttyTHS1: read: EIO".to_owned(),
            ))
        }
        fn describe(&self) -> String {
            "flaky".to_owned()
        }
        fn is_datagram(&self) -> bool {
            false
        }
    }

    fn link() -> AutopilotLink {
        AutopilotLink::new(LinkSettings {
            mode: CommandMode::Reposition,
            system_id: 1,
            component_id: 191,
            heartbeat_period_ns: 1_000_000_000,
            heartbeat_timeout_ns: 3_000_000_000,
            failsafe: FailsafeAction::Hold,
            retry_timeout_ns: 1_500_000_000,
            retries: 5,
            signer: None,
            require_signing: false,
        })
    }

    #[test]
    fn a_transport_that_fails_briefly_is_retried_not_fatal() {
        let io = LinkIo::spawn(link(), Box::new(Flaky { failures: 3 })).unwrap();
        let clock = RealClock::new();
        clock.sleep_until(400_000_000);
        assert!(
            io.take_failure().is_none(),
            "three failed reads end nothing"
        );
        let stats = io.link().stats().clone();
        assert_eq!(stats.transport_errors, 3);
        assert!(stats.last_transport_error.unwrap().contains("EIO"));
    }
}
