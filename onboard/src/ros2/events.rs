//! Mission events as JSON text on a `std_msgs/String` topic: any ROS 2 language reads them
//! without a message package of ours. One object per message, with an `event` field.

use serde::Serialize;

use crate::platform::Platform;
use crate::state::{MissionState, TaskQueued};

/// One mission event. `number` counts tasks from 1, as the logs do.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    TaskQueued {
        number: usize,
        text: String,
    },
    TaskRefused {
        text: String,
        reason: String,
    },
    TaskStarted {
        number: usize,
        text: String,
        t_s: f64,
    },
    TaskEnded {
        number: usize,
        text: String,
        found: bool,
        reason: String,
        t_s: f64,
    },
    Hold {
        reason: String,
        t_s: f64,
    },
    HoldCleared {
        t_s: f64,
    },
    Failsafe {
        reason: String,
        t_s: f64,
    },
    RunEnded {
        reason: String,
        t_s: f64,
    },
}

impl Event {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self)
            .unwrap_or_else(|e| format!("{{\"event\":\"error\",\"why\":\"{e}\"}}"))
    }

    /// The answer to a task that came in.
    pub fn of_queued(text: &str, queued: &TaskQueued) -> Self {
        match queued {
            TaskQueued::After { number } | TaskQueued::Started { number } => Self::TaskQueued {
                number: *number,
                text: text.trim().to_owned(),
            },
            TaskQueued::Refused(reason) => Self::TaskRefused {
                text: text.to_owned(),
                reason: reason.clone(),
            },
        }
    }
}

/// What of the state has already gone out as events.
#[derive(Debug, Default)]
pub struct EventCursor {
    results_sent: usize,
    started_sent: usize,
    hold_sent: Option<(String, bool)>,
}

impl EventCursor {
    /// The events since the last call, in the order they happened.
    pub fn since<P: Platform>(&mut self, s: &MissionState<P>, now_ns: u64) -> Vec<Event> {
        let t_s = now_ns as f64 * 1e-9;
        let mut events = Vec::new();
        // Each ended task was started first, even if both happened between two jobs.
        while self.results_sent < s.results.len() {
            let r = &s.results[self.results_sent];
            let number = self.results_sent + 1;
            if self.started_sent < number {
                events.push(Event::TaskStarted {
                    number,
                    text: r.text.clone(),
                    t_s: r.started_s,
                });
                self.started_sent = number;
            }
            events.push(Event::TaskEnded {
                number,
                text: r.text.clone(),
                found: r.found,
                reason: r.reason.clone(),
                t_s: r.ended_s,
            });
            self.results_sent += 1;
        }
        if let Some(text) = s.task()
            && self.started_sent <= s.task_index
        {
            self.started_sent = s.task_index + 1;
            events.push(Event::TaskStarted {
                number: s.task_index + 1,
                text: text.to_owned(),
                t_s,
            });
        }
        let hold = s.hold.as_ref().map(|h| (h.reason.clone(), h.failsafe_sent));
        if hold != self.hold_sent {
            match (&self.hold_sent, &hold) {
                (_, None) => events.push(Event::HoldCleared { t_s }),
                (Some((was, _)), Some((reason, true))) if was == reason => {
                    events.push(Event::Failsafe {
                        reason: reason.clone(),
                        t_s,
                    });
                }
                (_, Some((reason, failsafe))) => {
                    events.push(Event::Hold {
                        reason: reason.clone(),
                        t_s,
                    });
                    if *failsafe {
                        events.push(Event::Failsafe {
                            reason: reason.clone(),
                            t_s,
                        });
                    }
                }
            }
            self.hold_sent = hold;
        }
        events
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_are_tagged_json() {
        let e = Event::TaskQueued {
            number: 2,
            text: "find a blue car".to_owned(),
        };
        assert_eq!(
            e.to_json(),
            r#"{"event":"task_queued","number":2,"text":"find a blue car"}"#
        );
        let refused = Event::of_queued(" ", &TaskQueued::Refused("an empty task".to_owned()));
        assert!(refused.to_json().starts_with(r#"{"event":"task_refused""#));
    }
}
