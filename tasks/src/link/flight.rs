//! The planner's waypoints to the autopilot: each one is snapped to the safe waypoint graph,
//! the next node along the graph's shortest path becomes the hop, the guard admits it (or
//! it is refused and counted), and the link sends it when the previous hop is settled. The
//! same object drives `halo sim --mavlink` and `halo fly`.

use serde::Serialize;

use super::autopilot::{AutopilotLink, Hop, LinkEvent, LinkSettings, LinkStats, ReportedPosition};
use super::fence::{Fence, Guard, GuardCounts, VehicleHold, Violation};
use super::geodesy::{Enu, Geodetic};
use super::graph::WaypointGraph;
use super::health::LinkState;
use super::io_thread::LinkIo;
use super::pose_history::PoseAt;
use super::wire::transport::Endpoint;
use super::wire::{InboundCounts, Signer, SigningKey};
use crate::config::{CommandMode, LinkConfig};
use crate::{Error, LinkError};

/// What the link did over a run, for the run report.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FlightLinkReport {
    pub url: String,
    pub mode: String,
    pub state: String,
    pub graph_nodes: usize,
    pub hops_planned: u64,
    pub link: LinkStats,
    pub guard: GuardCounts,
    pub inbound: InboundCounts,
    pub uploads_failed: u64,
    pub hops_failed: u64,
    /// Link jobs that held their hop because of where the vehicle was, by reason.
    pub holds: HoldCounts,
    /// The hold in force when the report was taken.
    pub held: Option<VehicleHold>,
}

/// Link jobs that held a hop, by the reason.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct HoldCounts {
    pub no_position: u64,
    pub outside_fence: u64,
    pub far_from_area: u64,
}

pub struct FlightLink {
    io: LinkIo,
    guard: Guard,
    graph: WaypointGraph,
    mode: CommandMode,
    altitude_m: f64,
    url: String,
    uploaded: bool,
    upload_started: bool,
    /// The graph node last sent as a hop.
    sent_node: Option<usize>,
    hops_planned: u64,
    uploads_failed: u64,
    hops_failed: u64,
    max_vehicle_distance_m: f64,
    held: Option<VehicleHold>,
    holds: HoldCounts,
}

impl std::fmt::Debug for FlightLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlightLink")
            .field("url", &self.url)
            .field("mode", &self.mode)
            .field("sent_node", &self.sent_node)
            .finish_non_exhaustive()
    }
}

/// The signer the config asks for: a key file when signing is on (the default).
pub fn signer_from_config(config: &LinkConfig) -> Result<Option<Signer>, Error> {
    if !config.signing.enabled {
        return Ok(None);
    }
    let path = config.signing.key_file.as_ref().ok_or_else(|| {
        LinkError::Config(
            "link.signing.enabled needs link.signing.key_file (32 bytes, or 64 hex digits, \
             readable only by you); or set link.signing.enabled = false"
                .to_owned(),
        )
    })?;
    Ok(Some(Signer::new(
        SigningKey::load(path)?,
        config.signing.link_id,
    )))
}

impl FlightLink {
    /// Opens `url` (`udpout:`, `udpin:`, `serial:`) with the config's settings and key.
    pub fn open(
        config: &LinkConfig,
        url: &str,
        fence: Fence,
        graph: WaypointGraph,
        altitude_m: f64,
    ) -> Result<Self, Error> {
        let signer = signer_from_config(config)?;
        let transport = Endpoint::parse(url)?.open()?;
        let link = AutopilotLink::new(LinkSettings::from_config(config, signer));
        Ok(Self {
            io: LinkIo::spawn(link, transport)?,
            guard: Guard::new(fence),
            graph,
            mode: config.mode,
            altitude_m,
            url: url.to_owned(),
            uploaded: false,
            upload_started: false,
            sent_node: None,
            hops_planned: 0,
            uploads_failed: 0,
            hops_failed: 0,
            max_vehicle_distance_m: config.max_vehicle_distance_m,
            held: None,
            holds: HoldCounts::default(),
        })
    }

    /// Sends the configured failsafe to the autopilot now (a lost camera).
    pub fn command_failsafe(&mut self) {
        let now_ns = self.io.now_ns();
        self.io.link().command_failsafe(now_ns);
    }

    /// The vehicle at `t_ns` on the caller's clock (whose time now is `now_ns`): the
    /// autopilot's reports around it, interpolated.
    pub fn pose_at(&self, t_ns: u64, now_ns: u64) -> Option<PoseAt> {
        let link_now_ns = self.io.now_ns();
        let back_ns = now_ns.saturating_sub(t_ns);
        self.io.link().pose_at(link_now_ns.saturating_sub(back_ns))
    }

    /// Where the autopilot last said the vehicle is.
    pub fn last_position(&self) -> Option<ReportedPosition> {
        self.io.link().last_position()
    }

    fn at(&self, xy: [f64; 2]) -> Enu {
        Enu {
            e: xy[0],
            n: xy[1],
            u: self.altitude_m,
        }
    }

    /// Where the autopilot says the vehicle is, horizontally, in the plan's frame.
    fn reported_xy(&self) -> Option<[f64; 2]> {
        let p = self.last_position()?;
        let frame = &self.guard.fence().frame;
        let at = frame.to_enu(&Geodetic {
            lat_deg: p.lat_deg,
            lon_deg: p.lon_deg,
            alt_m: frame.origin().alt_m + p.relative_alt_m,
        });
        Some([at.e, at.n])
    }

    /// Whether the vehicle is where hops may go out; a new hold is logged and raised once.
    fn vehicle_clear(&mut self, events: &mut Vec<LinkEvent>) -> Option<[f64; 2]> {
        let reported = self.reported_xy();
        let hold = self
            .guard
            .fence()
            .vehicle_hold(reported, self.max_vehicle_distance_m);
        let kind = |h: &Option<VehicleHold>| h.map(|h| std::mem::discriminant(&h));
        if kind(&hold) != kind(&self.held) {
            match &hold {
                Some(h) => {
                    tracing::warn!("holding the hops: {h}");
                    events.push(LinkEvent::Held(h.to_string()));
                }
                None => {
                    tracing::info!("the vehicle is inside the fence: hops resume");
                    events.push(LinkEvent::Resumed);
                }
            }
        }
        self.held = hold;
        match hold {
            None => reported,
            Some(VehicleHold::NoPosition) => {
                self.holds.no_position += 1;
                None
            }
            Some(VehicleHold::OutsideFence { .. }) => {
                self.holds.outside_fence += 1;
                None
            }
            Some(VehicleHold::FarFromArea { .. }) => {
                self.holds.far_from_area += 1;
                None
            }
        }
    }

    /// One link job: what the link's I/O thread heard, the mission upload once the
    /// autopilot is there, and a hop towards `target_xy` (ENU metres) from `here_xy` when one
    /// is due, only while the autopilot reports the vehicle inside the fence, along a path
    /// the guard admits. The I/O thread sends what this queues.
    pub fn step(
        &mut self,
        here_xy: [f64; 2],
        target_xy: Option<[f64; 2]>,
    ) -> Result<Vec<LinkEvent>, Error> {
        if let Some(e) = self.io.take_failure() {
            return Err(e);
        }
        let mut events = self.io.link().take_events();
        for event in &events {
            match event {
                LinkEvent::UploadDone => self.uploaded = true,
                LinkEvent::UploadFailed(why) => {
                    tracing::warn!("mission upload failed: {why}; retrying");
                    self.uploads_failed += 1;
                    self.upload_started = false;
                }
                LinkEvent::HopFailed(why) => {
                    tracing::warn!("hop failed: {why}");
                    self.hops_failed += 1;
                    self.sent_node = None;
                }
                _ => {}
            }
        }
        let now_ns = self.io.now_ns();
        if self.mode == CommandMode::Mission && !self.upload_started {
            if self.io.link().autopilot().is_none() {
                return Ok(events);
            }
            let items = self.mission_items()?;
            self.io.link().upload_mission(items, now_ns)?;
            self.upload_started = true;
        }
        let ready = self.mode == CommandMode::Reposition || self.uploaded;
        let free = {
            let link = self.io.link();
            link.state() == LinkState::Healthy && !link.command_in_flight()
        };
        if let Some(target) = target_xy
            && ready
            && free
            && let Some(vehicle) = self.vehicle_clear(&mut events)
        {
            self.hop_towards(here_xy, vehicle, target, now_ns);
        }
        Ok(events)
    }

    /// Every graph node, admitted, in node order (a hop's mission item is its node index):
    /// a node the guard refuses makes the graph unusable, and says which.
    fn mission_items(&mut self) -> Result<Vec<super::fence::Admitted>, Error> {
        let nodes: Vec<([f64; 2], String)> = self
            .graph
            .nodes()
            .iter()
            .map(|n| (n.enu, n.label.clone()))
            .collect();
        nodes
            .into_iter()
            .map(|(xy, label)| {
                let p = self.at(xy);
                self.guard.admit(&p).map_err(|v| {
                    LinkError::Refused {
                        label,
                        altitude_m: self.altitude_m,
                        reason: format!("{v:?}"),
                    }
                    .into()
                })
            })
            .collect()
    }

    /// The next hop along the graph from `here` (the estimate) to `target`, flown straight
    /// from `vehicle` (where the autopilot says it is).
    fn hop_towards(&mut self, here: [f64; 2], vehicle: [f64; 2], target: [f64; 2], now_ns: u64) {
        let (Some(from), Some(to)) = (self.graph.nearest(here), self.graph.nearest(target)) else {
            return;
        };
        let Some(path) = self.graph.path(from, to) else {
            return;
        };
        // The node after the one we are at, or the goal node itself once there.
        let node = path.get(1).copied().unwrap_or(to);
        if self.sent_node == Some(node) {
            return;
        }
        let p = self.at(self.graph.nodes()[node].enu);
        let position = match self.guard.admit_hop(vehicle, &p) {
            Ok(position) => position,
            Err(violation) => {
                tracing::warn!(?violation, "hop refused by the guard");
                // A refused node is not tried again; a refused path is, once the vehicle
                // has moved.
                if !matches!(
                    violation,
                    Violation::PathLeavesInclusion | Violation::PathEntersExclusion
                ) {
                    self.sent_node = Some(node);
                }
                return;
            }
        };
        let mission_seq = match self.mode {
            CommandMode::Mission => u16::try_from(node).ok(),
            CommandMode::Reposition => None,
        };
        self.hops_planned += 1;
        match self.io.link().go_to(
            Hop {
                position,
                mission_seq,
            },
            now_ns,
        ) {
            Ok(()) => self.sent_node = Some(node),
            Err(e) => tracing::debug!("{e}"),
        }
    }

    pub fn report(&self) -> FlightLinkReport {
        let link = self.io.link();
        FlightLinkReport {
            url: self.url.clone(),
            mode: format!("{:?}", self.mode).to_lowercase(),
            state: format!("{:?}", link.state()).to_lowercase(),
            graph_nodes: self.graph.nodes().len(),
            hops_planned: self.hops_planned,
            link: link.stats().clone(),
            guard: self.guard.counts().clone(),
            inbound: link.inbound_counts().clone(),
            uploads_failed: self.uploads_failed,
            hops_failed: self.hops_failed,
            holds: self.holds.clone(),
            held: self.held,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signing_without_a_key_file_says_which_keys_to_set() {
        let mut config = LinkConfig::default();
        config.signing.enabled = true;
        config.signing.key_file = None;
        let Err(e) = signer_from_config(&config) else {
            panic!("signing with no key must be refused");
        };
        let text = e.to_string();
        assert!(
            text.contains("link.signing.key_file") && text.contains("link.signing.enabled = false"),
            "{text}"
        );
        config.signing.enabled = false;
        assert!(matches!(signer_from_config(&config), Ok(None)));
    }
}
