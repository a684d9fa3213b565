//! Link health and the link-loss failsafe, as a clock-driven state machine (no I/O, so the
//! same code runs on the real clock in flight and on the virtual clock in tests): the
//! autopilot's heartbeat missing for longer than the timeout stops new hops and asks for the
//! configured action until it is acknowledged or the link returns; a heartbeat recovers.

use crate::config::FailsafeAction;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// No heartbeat seen yet.
    Connecting,
    Healthy,
    /// Heartbeat lost at `since_ns`; `action_acked` once the autopilot confirmed the action.
    Lost {
        since_ns: u64,
        action_acked: bool,
    },
}

/// What the link task should do after an update.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HealthEvent {
    Connected,
    /// The heartbeat is overdue: stop hops, command the failsafe action.
    Lost {
        last_heartbeat_ns: u64,
        action: FailsafeAction,
    },
    Recovered {
        outage_ns: u64,
    },
}

#[derive(Debug, Clone)]
pub struct LinkHealth {
    timeout_ns: u64,
    action: FailsafeAction,
    last_heartbeat_ns: Option<u64>,
    state: LinkState,
    losses: u64,
}

impl LinkHealth {
    pub fn new(timeout_ns: u64, action: FailsafeAction) -> Self {
        Self {
            timeout_ns,
            action,
            last_heartbeat_ns: None,
            state: LinkState::Connecting,
            losses: 0,
        }
    }

    pub fn state(&self) -> LinkState {
        self.state
    }

    pub fn losses(&self) -> u64 {
        self.losses
    }

    /// New hops may go out only while the link is healthy.
    pub fn may_send_hops(&self) -> bool {
        self.state == LinkState::Healthy
    }

    /// The failsafe action still has to be (re)sent: lost and not yet acknowledged.
    pub fn action_pending(&self) -> Option<FailsafeAction> {
        matches!(
            self.state,
            LinkState::Lost {
                action_acked: false,
                ..
            }
        )
        .then_some(self.action)
    }

    pub fn on_action_acked(&mut self) {
        if let LinkState::Lost { since_ns, .. } = self.state {
            self.state = LinkState::Lost {
                since_ns,
                action_acked: true,
            };
        }
    }

    pub fn on_heartbeat(&mut self, now_ns: u64) -> Option<HealthEvent> {
        self.last_heartbeat_ns = Some(now_ns);
        let event = match self.state {
            LinkState::Connecting => Some(HealthEvent::Connected),
            LinkState::Lost { since_ns, .. } => Some(HealthEvent::Recovered {
                outage_ns: now_ns.saturating_sub(since_ns),
            }),
            LinkState::Healthy => None,
        };
        self.state = LinkState::Healthy;
        event
    }

    /// Call at the link task's rate: reports the loss once, when the timeout passes.
    pub fn poll(&mut self, now_ns: u64) -> Option<HealthEvent> {
        let last = self.last_heartbeat_ns?;
        if self.state == LinkState::Healthy && now_ns.saturating_sub(last) > self.timeout_ns {
            self.state = LinkState::Lost {
                since_ns: now_ns,
                action_acked: false,
            };
            self.losses += 1;
            return Some(HealthEvent::Lost {
                last_heartbeat_ns: last,
                action: self.action,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_missing_heartbeat_stops_hops_until_it_returns() {
        let mut h = LinkHealth::new(5 * S, FailsafeAction::ReturnToLaunch);
        assert!(
            !h.may_send_hops(),
            "nothing goes out before the autopilot is seen"
        );
        assert_eq!(h.on_heartbeat(0), Some(HealthEvent::Connected));
        for t in 1..=5 {
            assert_eq!(h.on_heartbeat(t * S), None);
            assert_eq!(h.poll(t * S + S / 2), None);
        }
        assert!(h.may_send_hops());
        // Last heartbeat at 5 s: still healthy at 10 s, lost just after.
        assert_eq!(h.poll(10 * S), None);
        assert_eq!(
            h.poll(10 * S + 1),
            Some(HealthEvent::Lost {
                last_heartbeat_ns: 5 * S,
                action: FailsafeAction::ReturnToLaunch
            })
        );
        assert_eq!(h.poll(11 * S), None, "the loss is reported once");
        assert!(!h.may_send_hops());
        assert_eq!(h.action_pending(), Some(FailsafeAction::ReturnToLaunch));
        h.on_action_acked();
        assert_eq!(h.action_pending(), None);
        assert_eq!(
            h.on_heartbeat(13 * S),
            Some(HealthEvent::Recovered {
                outage_ns: 3 * S - 1
            })
        );
        assert!(h.may_send_hops());
        assert_eq!(h.losses(), 1);
    }
}
