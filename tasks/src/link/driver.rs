//! The link on a real transport: one [`LinkDriver::step`] per link-task job moves bytes
//! between the socket (or serial port) and the [`AutopilotLink`] state machine.

use std::time::Duration;

use halo_runtime::Clock;

use super::autopilot::AutopilotLink;
use super::wire::transport::Transport;
use crate::Error;

/// Large enough for a UDP datagram of many frames.
const READ_BUFFER: usize = 64 * 1024;

pub struct LinkDriver {
    link: AutopilotLink,
    transport: Box<dyn Transport>,
    buffer: Vec<u8>,
}

impl std::fmt::Debug for LinkDriver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkDriver")
            .field("transport", &self.transport.describe())
            .field("link", &self.link)
            .finish()
    }
}

impl LinkDriver {
    pub fn new(link: AutopilotLink, transport: Box<dyn Transport>) -> Self {
        Self {
            link,
            transport,
            buffer: vec![0; READ_BUFFER],
        }
    }

    pub fn link(&self) -> &AutopilotLink {
        &self.link
    }

    pub fn link_mut(&mut self) -> &mut AutopilotLink {
        &mut self.link
    }

    pub fn describe(&self) -> String {
        self.transport.describe()
    }

    /// Sends what is queued, reads for at most `wait` (then whatever else is already
    /// there, up to a bound so a flood cannot hold the task), and runs the state machine.
    /// Bytes are stamped when they arrive, not when the step began, so the heartbeat
    /// timeout is measured from the heartbeat itself.
    pub fn step(&mut self, clock: &dyn Clock, wait: Duration) -> Result<(), Error> {
        self.flush()?;
        let mut timeout = wait;
        for _ in 0..64 {
            let n = self.transport.recv(&mut self.buffer, timeout)?;
            if n == 0 {
                break;
            }
            let now_ns = clock.now_ns();
            if self.transport.is_datagram() {
                self.link.on_datagram(&self.buffer[..n], now_ns);
            } else {
                self.link.on_bytes(&self.buffer[..n], now_ns);
            }
            timeout = Duration::ZERO;
        }
        self.link.poll(clock.now_ns());
        self.flush()
    }

    fn flush(&mut self) -> Result<(), Error> {
        for frame in self.link.take_output() {
            self.transport.send(&frame)?;
        }
        Ok(())
    }
}
