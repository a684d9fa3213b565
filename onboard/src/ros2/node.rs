//! The ROS 2 node: one DDS participant with a publisher per topic and the task
//! subscription. QoS per topic (ARCHITECTURE.md): grids, route, trajectory, markers and
//! events are latched (reliable, transient local) so RViz2 or a late node gets the last
//! ones at once; pose, TF and `/clock` are reliable and volatile (they match best-effort
//! subscribers too).

use halo_runtime::Stopwatch;
use halo_tasks::config::Ros2Config;
use halo_tasks::mission::Work;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};
use serde::Serialize;

use super::convert;
use super::events::{Event, EventCursor};
use super::msgs::{
    Clock, MarkerArray, OccupancyGrid, Path, PoseStamped, RosMessage, StringMsg, TfMessage, Time,
};
use crate::OnboardError;
use crate::platform::{Bridge, Platform};
use crate::state::MissionState;

/// Where message stamps come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeBase {
    /// `halo sim`: the virtual clock, published on `/clock` (RViz2 with use_sim_time).
    Simulated,
    /// `halo fly`: the runtime clock from `epoch_ns`, Unix time of its zero.
    Unix { epoch_ns: u64 },
}

/// What the node did, for the run's report.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct BridgeCounts {
    pub domain_id: u16,
    pub published: u64,
    pub publish_failures: u64,
    pub map_messages: u64,
    /// Building and publishing the two grids, per map period (wall clock).
    pub map_publish_ms_mean: f64,
    pub map_publish_ms_max: f64,
    pub tasks_received: u64,
    pub tasks_refused: u64,
    /// Messages on the task topic that did not decode.
    pub bad_messages: u64,
    pub last_failure: Option<String>,
}

struct Publishers {
    known: Publisher<OccupancyGrid>,
    relevancy: Publisher<OccupancyGrid>,
    pose: Publisher<PoseStamped>,
    tf: Publisher<TfMessage>,
    route: Publisher<Path>,
    trajectory: Publisher<Path>,
    markers: Publisher<MarkerArray>,
    events: Publisher<StringMsg>,
    clock: Option<Publisher<Clock>>,
}

pub struct RosNode {
    config: Ros2Config,
    time: TimeBase,
    publishers: Publishers,
    tasks: Subscription<StringMsg>,
    cursor: EventCursor,
    next_map_ns: u64,
    route_version: Option<u64>,
    map_publish_ms_total: f64,
    counts: BridgeCounts,
    // Dropped last: the entities above belong to them.
    _node: Node,
    _context: Context,
}

impl std::fmt::Debug for RosNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosNode")
            .field("node", &self.config.node_name)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

fn latched() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

fn streamed(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

fn ros2_error(key: &str, what: impl std::fmt::Display) -> OnboardError {
    OnboardError::Ros2(format!("ros2.{key}: {what}"))
}

/// `topic` under `namespace` unless it is absolute.
fn full_name(namespace: &str, topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_owned()
    } else {
        format!("{}/{topic}", namespace.trim_end_matches('/'))
    }
}

/// The domain: the config's, else `ROS_DOMAIN_ID`, else 0.
fn domain_id(config: &Ros2Config) -> Result<u16, OnboardError> {
    if let Some(id) = config.domain_id {
        // Checked at load, but a config built in code is not: RustDDS's port arithmetic
        // overflows past 232.
        if id > 232 {
            return Err(ros2_error(
                "domain_id",
                format!("expected 0..=232, got {id}"),
            ));
        }
        return Ok(id);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(text) if !text.trim().is_empty() => text
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|id| *id <= 232)
            .ok_or_else(|| {
                OnboardError::Ros2(format!("ROS_DOMAIN_ID: expected 0..=232, got {text:?}"))
            }),
        _ => Ok(0),
    }
}

/// A participant on the configured domain and a node `name` under the namespace.
pub(super) fn join(config: &Ros2Config, name: &str) -> Result<(Context, Node, u16), OnboardError> {
    let domain = domain_id(config)?;
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).map_err(|e| {
        ros2_error(
            "domain_id",
            format!("no DDS participant on domain {domain}: {e:?}"),
        )
    })?;
    let node_name =
        NodeName::new(&config.namespace, name).map_err(|e| ros2_error("node_name", e))?;
    let node = context
        .new_node(node_name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| ros2_error("node_name", format!("{e:?}")))?;
    Ok((context, node, domain))
}

/// The DDS topic of `M` at `topic` (absolute, or under the namespace); `key` names the
/// setting in errors.
fn topic_of<M: RosMessage>(
    node: &Node,
    namespace: &str,
    (key, topic): (&str, &str),
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, OnboardError> {
    let name = Name::parse(&full_name(namespace, topic)).map_err(|e| ros2_error(key, e))?;
    node.create_topic(&name, MessageTypeName::new(M::PACKAGE, M::NAME), qos)
        .map_err(|e| ros2_error(key, format!("{e:?}")))
}

/// A subscription to `M` at `topic`.
pub(super) fn subscription<M: RosMessage + serde::de::DeserializeOwned + 'static>(
    node: &mut Node,
    namespace: &str,
    at: (&str, &str),
    qos: &QosProfile,
) -> Result<Subscription<M>, OnboardError> {
    let topic = topic_of::<M>(node, namespace, at, qos)?;
    node.create_subscription(&topic, None)
        .map_err(|e| ros2_error(at.0, format!("{e:?}")))
}

fn publisher<M: RosMessage>(
    node: &mut Node,
    namespace: &str,
    at: (&str, &str),
    qos: &QosProfile,
) -> Result<Publisher<M>, OnboardError> {
    let topic = topic_of::<M>(node, namespace, at, qos)?;
    node.create_publisher(&topic, None)
        .map_err(|e| ros2_error(at.0, format!("{e:?}")))
}

/// Publishes `message` on `publisher`, counting it (or its failure) in `counts`.
fn publish<M: serde::Serialize>(
    counts: &mut BridgeCounts,
    name: &str,
    publisher: &Publisher<M>,
    message: M,
) {
    match publisher.publish(message) {
        Ok(()) => counts.published += 1,
        Err(e) => {
            counts.publish_failures += 1;
            let why = format!("{name}: {e}");
            // Logged at the 1st, 2nd, 4th...: a dead link is seen without a line a message.
            if counts.publish_failures.is_power_of_two() {
                tracing::warn!(
                    "ROS 2 publish failed ({} so far): {why}",
                    counts.publish_failures
                );
            }
            counts.last_failure = Some(why);
        }
    }
}

impl RosNode {
    /// Joins the graph: a participant on the configured domain, a node, its publishers and
    /// the task subscription. Refused, naming the setting, when a name is not a ROS name.
    pub fn open(config: &Ros2Config, time: TimeBase) -> Result<Self, OnboardError> {
        let (context, mut node, domain) = join(config, &config.node_name)?;
        let ns = config.namespace.as_str();
        let t = &config.topics;
        let publishers = Publishers {
            known: publisher(
                &mut node,
                ns,
                ("topics.known_map", &t.known_map),
                &latched(),
            )?,
            relevancy: publisher(
                &mut node,
                ns,
                ("topics.relevancy_map", &t.relevancy_map),
                &latched(),
            )?,
            pose: publisher(&mut node, ns, ("topics.pose", &t.pose), &streamed(10))?,
            tf: publisher(&mut node, ns, ("tf", "/tf"), &streamed(100))?,
            route: publisher(&mut node, ns, ("topics.route", &t.route), &latched())?,
            trajectory: publisher(
                &mut node,
                ns,
                ("topics.trajectory", &t.trajectory),
                &latched(),
            )?,
            markers: publisher(&mut node, ns, ("topics.markers", &t.markers), &latched())?,
            events: publisher(
                &mut node,
                ns,
                ("topics.events", &t.events),
                &latched().history(History::KeepLast { depth: 100 }),
            )?,
            clock: match time {
                TimeBase::Simulated => {
                    Some(publisher(&mut node, ns, ("clock", "/clock"), &streamed(1))?)
                }
                TimeBase::Unix { .. } => None,
            },
        };
        let tasks = subscription(&mut node, ns, ("topics.task", &t.task), &streamed(10))?;
        tracing::info!(
            domain,
            node = %format!("{}/{}", ns.trim_end_matches('/'), config.node_name),
            "ROS 2: on the graph"
        );
        Ok(Self {
            config: config.clone(),
            time,
            publishers,
            tasks,
            cursor: EventCursor::default(),
            next_map_ns: 0,
            route_version: None,
            map_publish_ms_total: 0.0,
            counts: BridgeCounts {
                domain_id: domain,
                ..BridgeCounts::default()
            },
            _node: node,
            _context: context,
        })
    }

    pub fn counts(&self) -> &BridgeCounts {
        &self.counts
    }

    fn stamp(&self, now_ns: u64) -> Time {
        match self.time {
            TimeBase::Simulated => Time::from_ns(now_ns),
            TimeBase::Unix { epoch_ns } => Time::from_ns(epoch_ns + now_ns),
        }
    }

    fn event(&mut self, event: &Event) {
        // With the wall time it went out: mission time is virtual in simulation, and a
        // subscriber may want to know how old an event is.
        let mut value = serde_json::to_value(event).unwrap_or_default();
        value["unix_s"] = serde_json::json!(halo_runtime::unix_time_us() as f64 * 1e-6);
        publish(
            &mut self.counts,
            "events",
            &self.publishers.events,
            StringMsg {
                data: value.to_string(),
            },
        );
    }

    /// Tasks that came in, queued or refused, each answered on the events topic.
    fn take_tasks<P: Platform>(
        &mut self,
        s: &mut MissionState<P>,
        now_ns: u64,
    ) -> Result<(), P::Error> {
        // A bounded drain: a flood of tasks waits for the next job.
        for _ in 0..16 {
            match self.tasks.take() {
                Ok(Some((message, _))) => {
                    self.counts.tasks_received += 1;
                    let queued = s.queue_task(&message.data, now_ns)?;
                    let event = Event::of_queued(&message.data, &queued);
                    if matches!(event, Event::TaskRefused { .. }) {
                        self.counts.tasks_refused += 1;
                        tracing::warn!("ROS 2 task refused: {}", event.to_json());
                    }
                    self.event(&event);
                }
                Ok(None) => break,
                Err(e) => {
                    self.counts.bad_messages += 1;
                    let why = format!("topics.task: a message that does not decode: {e:?}");
                    if self.counts.bad_messages.is_power_of_two() {
                        tracing::warn!("{why} ({} so far)", self.counts.bad_messages);
                    }
                    self.counts.last_failure = Some(why);
                }
            }
        }
        Ok(())
    }

    fn events<P: Platform>(&mut self, s: &MissionState<P>, now_ns: u64) {
        for event in self.cursor.since(s, now_ns) {
            self.event(&event);
        }
    }

    fn pose<P: Platform>(&mut self, s: &MissionState<P>, now_ns: u64) {
        let Some(map_from_body) = s.estimated_world_from_body else {
            return;
        };
        let stamp = self.stamp(now_ns);
        let (map, body) = (&self.config.map_frame, &self.config.body_frame);
        let pose = convert::pose(stamp, map, &map_from_body);
        let tf = TfMessage {
            transforms: vec![convert::transform(stamp, map, body, &map_from_body)],
        };
        publish(&mut self.counts, "pose", &self.publishers.pose, pose);
        publish(&mut self.counts, "tf", &self.publishers.tf, tf);
    }

    fn route<P: Platform>(&mut self, s: &MissionState<P>, now_ns: u64) {
        if self.route_version == Some(s.route_version()) {
            return;
        }
        self.route_version = Some(s.route_version());
        let mut points: Vec<[f32; 2]> = s.here_m.into_iter().collect();
        points.extend_from_slice(&s.route);
        let altitude = s.config.vehicle.altitude_m;
        let path = convert::path(
            self.stamp(now_ns),
            &self.config.map_frame,
            &points,
            altitude,
        );
        publish(&mut self.counts, "route", &self.publishers.route, path);
    }

    fn maps<P: Platform>(&mut self, s: &MissionState<P>, now_ns: u64) {
        let watch = Stopwatch::start();
        let stamp = self.stamp(now_ns);
        let frame = self.config.map_frame.clone();
        let core = &s.core;
        let known = convert::known_grid(stamp, &frame, &core.map);
        let relevancy = convert::relevancy_grid(stamp, &frame, &core.map, &core.relevancy);
        publish(&mut self.counts, "known_map", &self.publishers.known, known);
        publish(
            &mut self.counts,
            "relevancy_map",
            &self.publishers.relevancy,
            relevancy,
        );
        let ms = watch.elapsed_ns() as f64 * 1e-6;
        self.counts.map_messages += 1;
        self.map_publish_ms_total += ms;
        self.counts.map_publish_ms_mean =
            self.map_publish_ms_total / self.counts.map_messages as f64;
        self.counts.map_publish_ms_max = self.counts.map_publish_ms_max.max(ms);

        let altitude = s.config.vehicle.altitude_m;
        let trajectory = convert::path(stamp, &frame, &s.trajectory, altitude);
        publish(
            &mut self.counts,
            "trajectory",
            &self.publishers.trajectory,
            trajectory,
        );
        let markers = convert::markers(
            stamp,
            &frame,
            core.frontiers.clusters(),
            core.planner.target(),
            s.config.planner.region_size_m,
        );
        publish(
            &mut self.counts,
            "markers",
            &self.publishers.markers,
            markers,
        );
    }
}

impl<P: Platform> Bridge<P> for RosNode {
    fn step(&mut self, s: &mut MissionState<P>, now_ns: u64) -> Result<(), P::Error> {
        if let Some(clock) = &self.publishers.clock {
            publish(
                &mut self.counts,
                "clock",
                clock,
                Clock {
                    clock: Time::from_ns(now_ns),
                },
            );
        }
        self.take_tasks(s, now_ns)?;
        self.events(s, now_ns);
        self.pose(s, now_ns);
        self.route(s, now_ns);
        if now_ns >= self.next_map_ns {
            self.next_map_ns = now_ns + (self.config.map_period_s * 1e9) as u64;
            self.maps(s, now_ns);
            // Charged on the virtual clock with the job: two grids serialised.
            let cells = s.core.map.geometry().cell_count() as f64;
            s.core.add_work(&Work {
                cells: 2.0 * cells,
                ..Work::default()
            });
        }
        Ok(())
    }

    fn finish(&mut self, s: &MissionState<P>, now_ns: u64, stop_reason: &str) {
        self.events(s, now_ns);
        self.pose(s, now_ns);
        // From where the vehicle is now, whether or not the plan changed since.
        self.route_version = None;
        self.route(s, now_ns);
        self.maps(s, now_ns);
        self.event(&Event::RunEnded {
            reason: stop_reason.to_owned(),
            t_s: now_ns as f64 * 1e-9,
        });
    }

    fn report(&self) -> serde_json::Value {
        serde_json::to_value(&self.counts).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn a_domain_past_232_is_an_error_not_a_panic() {
        let config = Ros2Config {
            domain_id: Some(300),
            ..Ros2Config::default()
        };
        let e = RosNode::open(&config, TimeBase::Simulated).unwrap_err();
        assert!(e.to_string().contains("ros2.domain_id"), "{e}");
    }

    #[test]
    fn relative_topics_go_under_the_namespace() {
        assert_eq!(full_name("/halo", "map/known"), "/halo/map/known");
        assert_eq!(full_name("/", "pose"), "/pose");
        assert_eq!(full_name("/halo", "/tf"), "/tf");
    }
}
