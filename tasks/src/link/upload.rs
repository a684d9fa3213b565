//! The MAVLink mission-upload protocol as a state machine without I/O (the link task maps
//! messages in and out): MISSION_COUNT, then one MISSION_ITEM_INT per MISSION_REQUEST_INT
//! the autopilot sends, until its MISSION_ACK. The last message is resent after each
//! timeout, up to the retry limit (MAVLink's mission protocol: 1500 ms, 5 retries).

/// What to send next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UploadSend {
    Count(u16),
    Item(u16),
}

/// The outcome of feeding the uploader one event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UploadStep {
    Send(UploadSend),
    /// Nothing to do (e.g. a duplicate request already answered in flight).
    Wait,
    Done,
    Failed(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Idle,
    Sending {
        last: UploadSend,
        sent_at_ns: u64,
        retries_left: u32,
    },
    Finished,
}

#[derive(Debug, Clone)]
pub struct MissionUpload {
    count: u16,
    timeout_ns: u64,
    retries: u32,
    phase: Phase,
    resent: u64,
}

impl MissionUpload {
    pub fn new(count: u16, timeout_ns: u64, retries: u32) -> Self {
        Self {
            count,
            timeout_ns,
            retries,
            phase: Phase::Idle,
            resent: 0,
        }
    }

    /// Messages sent again after a timeout, over the upload.
    pub fn resent(&self) -> u64 {
        self.resent
    }

    pub fn is_finished(&self) -> bool {
        self.phase == Phase::Finished
    }

    fn send(&mut self, what: UploadSend, now_ns: u64, retries_left: u32) -> UploadStep {
        self.phase = Phase::Sending {
            last: what,
            sent_at_ns: now_ns,
            retries_left,
        };
        UploadStep::Send(what)
    }

    pub fn start(&mut self, now_ns: u64) -> UploadStep {
        self.send(UploadSend::Count(self.count), now_ns, self.retries)
    }

    /// MISSION_REQUEST_INT(seq) from the autopilot.
    pub fn on_request(&mut self, seq: u16, now_ns: u64) -> UploadStep {
        if !matches!(self.phase, Phase::Sending { .. }) {
            return UploadStep::Wait;
        }
        if seq >= self.count {
            self.phase = Phase::Finished;
            return UploadStep::Failed(format!(
                "the autopilot requested item {seq} of a {}-item mission",
                self.count
            ));
        }
        // A request (even a repeated one) is progress: the retry budget starts over.
        self.send(UploadSend::Item(seq), now_ns, self.retries)
    }

    /// MISSION_ACK from the autopilot: `accepted` is MAV_MISSION_ACCEPTED; otherwise `result`
    /// names the MAV_MISSION_RESULT.
    pub fn on_ack(&mut self, accepted: bool, result: &str) -> UploadStep {
        if !matches!(self.phase, Phase::Sending { .. }) {
            return UploadStep::Wait;
        }
        self.phase = Phase::Finished;
        if accepted {
            UploadStep::Done
        } else {
            UploadStep::Failed(format!("the autopilot refused the mission: {result}"))
        }
    }

    /// Call at the link task's rate: resends the last message after a timeout.
    pub fn poll(&mut self, now_ns: u64) -> UploadStep {
        let Phase::Sending {
            last,
            sent_at_ns,
            retries_left,
        } = self.phase
        else {
            return UploadStep::Wait;
        };
        if now_ns.saturating_sub(sent_at_ns) < self.timeout_ns {
            return UploadStep::Wait;
        }
        if retries_left == 0 {
            self.phase = Phase::Finished;
            return UploadStep::Failed(format!(
                "no answer to {last:?} after {} retries",
                self.retries
            ));
        }
        self.resent += 1;
        self.send(last, now_ns, retries_left - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_full_upload_with_a_lost_request_retried() {
        let mut up = MissionUpload::new(3, 1500 * MS, 5);
        assert_eq!(up.start(0), UploadStep::Send(UploadSend::Count(3)));
        assert_eq!(
            up.on_request(0, 10 * MS),
            UploadStep::Send(UploadSend::Item(0))
        );
        // The autopilot's request for item 1 is lost: item 0 goes again after the timeout,
        // and the autopilot asks for 1 once more.
        assert_eq!(up.poll(1000 * MS), UploadStep::Wait);
        assert_eq!(up.poll(1510 * MS), UploadStep::Send(UploadSend::Item(0)));
        assert_eq!(
            up.on_request(1, 1520 * MS),
            UploadStep::Send(UploadSend::Item(1))
        );
        assert_eq!(
            up.on_request(2, 1530 * MS),
            UploadStep::Send(UploadSend::Item(2))
        );
        assert_eq!(up.on_ack(true, "MAV_MISSION_ACCEPTED"), UploadStep::Done);
        assert!(up.is_finished());
        assert_eq!(up.resent(), 1);
    }

    #[test]
    fn silence_fails_after_the_retries_and_bad_answers_fail_at_once() {
        let mut up = MissionUpload::new(2, 1500 * MS, 2);
        up.start(0);
        assert_eq!(up.poll(1500 * MS), UploadStep::Send(UploadSend::Count(2)));
        assert_eq!(up.poll(3000 * MS), UploadStep::Send(UploadSend::Count(2)));
        assert!(matches!(up.poll(4500 * MS), UploadStep::Failed(_)));

        let mut up = MissionUpload::new(2, 1500 * MS, 2);
        up.start(0);
        assert!(matches!(up.on_request(7, MS), UploadStep::Failed(m) if m.contains("item 7")));

        let mut up = MissionUpload::new(2, 1500 * MS, 2);
        up.start(0);
        up.on_request(0, MS);
        let refused = up.on_ack(false, "MAV_MISSION_NO_SPACE");
        assert!(matches!(refused, UploadStep::Failed(m) if m.contains("NO_SPACE")));
    }
}
