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
    while !stop.load(Ordering::Relaxed) {
        let queued = lock(link).take_output();
        for frame in queued {
            transport.send(&frame)?;
        }
        let n = transport.recv(&mut buffer, WAIT)?;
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
            transport.send(&frame)?;
        }
    }
    Ok(())
}
