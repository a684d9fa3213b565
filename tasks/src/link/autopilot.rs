//! The onboard side of the conversation with the autopilot, without I/O: bytes and clock
//! readings in, bytes and events out. The same code runs against a UDP socket in flight, a
//! pymavlink peer in the tests and a byte vector in the fuzz target.
//!
//! Every position that leaves here is an [`Admitted`], which only the geofence guard makes.

use mavlink::dialects::common::{
    ATTITUDE_DATA, COMMAND_ACK_DATA, COMMAND_INT_DATA, COMMAND_LONG_DATA, GLOBAL_POSITION_INT_DATA,
    HEARTBEAT_DATA, MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MavAutopilot,
    MavCmd, MavDoRepositionFlags, MavFrame, MavMessage, MavMissionResult, MavModeFlag, MavResult,
    MavState, MavType,
};
use serde::Serialize;

use super::Admitted;
use super::health::{HealthEvent, LinkHealth, LinkState};
use super::pose_history::{Attitude, PoseAt, PoseHistory};
use super::upload::{MissionUpload, UploadSend, UploadStep};
use super::wire::{Inbound, InboundCounts, InboundSigning, MavHeader, Outbound, Signer};
use crate::config::{CommandMode, FailsafeAction, LinkConfig};
use crate::{Error, LinkError};

/// The link's timing and identity, from `[link]`.
#[derive(Debug, Clone)]
pub struct LinkSettings {
    pub mode: CommandMode,
    pub system_id: u8,
    pub component_id: u8,
    pub heartbeat_period_ns: u64,
    pub heartbeat_timeout_ns: u64,
    pub failsafe: FailsafeAction,
    pub retry_timeout_ns: u64,
    pub retries: u32,
    pub signer: Option<Signer>,
    pub require_signing: bool,
}

impl LinkSettings {
    /// `signer` is the loaded key when `link.signing.enabled` (the caller reads the file).
    pub fn from_config(config: &LinkConfig, signer: Option<Signer>) -> Self {
        Self {
            mode: config.mode,
            system_id: config.system_id,
            component_id: config.component_id,
            heartbeat_period_ns: (1e9 / config.heartbeat_hz) as u64,
            heartbeat_timeout_ns: (config.heartbeat_timeout_s * 1e9) as u64,
            failsafe: config.failsafe,
            retry_timeout_ns: (config.retry_timeout_ms * 1e6) as u64,
            retries: config.retries,
            require_signing: config.signing.require && signer.is_some(),
            signer,
        }
    }
}

/// One step of the route: where to go, and in `mission` mode which uploaded item it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hop {
    pub position: Admitted,
    pub mission_seq: Option<u16>,
}

/// The autopilot's position as it reports it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReportedPosition {
    pub time_boot_ms: u32,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub relative_alt_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    Health(HealthEvent),
    UploadDone,
    UploadFailed(String),
    HopAccepted,
    HopFailed(String),
    /// The autopilot confirmed the link-loss action.
    FailsafeAcked,
    Position(ReportedPosition),
    Attitude {
        roll: f32,
        pitch: f32,
        yaw: f32,
    },
    MissionCurrent(u16),
    ItemReached(u16),
    /// halo holds its hops while the vehicle is where it is, and says why (raised by the
    /// flight link's guard, not the autopilot).
    Held(String),
    /// The vehicle is back where hops may go out.
    Resumed,
}

/// What went over the link, for the deadline report and the flight log.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct LinkStats {
    pub messages_in: u64,
    pub frames_out: u64,
    pub heartbeats_sent: u64,
    pub autopilot_heartbeats: u64,
    pub hops_sent: u64,
    pub hops_acked: u64,
    pub hops_failed: u64,
    /// Hops asked for while the link was not healthy: never sent.
    pub hops_held: u64,
    pub commands_resent: u64,
    pub failsafe_commands_sent: u64,
    pub uploads_done: u64,
    /// Milliseconds from MISSION_COUNT to the autopilot's MISSION_ACK, of the last upload
    /// that finished.
    pub last_upload_ms: Option<u64>,
    /// Reads and writes the transport failed (an interrupted call, a serial port's EIO):
    /// retried; only a transport that fails for seconds on end stops the run.
    pub transport_errors: u64,
    pub last_transport_error: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Purpose {
    Hop,
    Failsafe,
}

#[derive(Debug, Clone)]
struct PendingCommand {
    msg: MavMessage,
    command: MavCmd,
    purpose: Purpose,
    sent_at_ns: u64,
    retries_left: u32,
}

#[derive(Debug)]
struct Upload {
    machine: MissionUpload,
    items: Vec<Admitted>,
    started_ns: u64,
}

#[derive(Debug)]
pub struct AutopilotLink {
    settings: LinkSettings,
    inbound: Inbound,
    outbound: Outbound,
    health: LinkHealth,
    /// (system, component) of the autopilot, from its first heartbeat.
    autopilot: Option<(u8, u8)>,
    upload: Option<Upload>,
    pending: Option<PendingCommand>,
    next_heartbeat_ns: u64,
    /// A refused failsafe command is tried again, but no faster than the retry timeout.
    next_failsafe_ns: u64,
    last_position: Option<ReportedPosition>,
    /// Recent positions and attitudes, for a frame's pose at its own time.
    history: PoseHistory,
    stats: LinkStats,
    /// Frames to send, one per datagram on UDP.
    out: Vec<Vec<u8>>,
    received: Vec<(MavHeader, MavMessage)>,
    events: Vec<LinkEvent>,
}

impl AutopilotLink {
    pub fn new(settings: LinkSettings) -> Self {
        let inbound = Inbound::new(match &settings.signer {
            Some(signer) => InboundSigning::Verify {
                signer: signer.clone(),
                require: settings.require_signing,
            },
            None => InboundSigning::Ignore,
        });
        let outbound = Outbound::new(
            settings.system_id,
            settings.component_id,
            settings.signer.clone(),
        );
        Self {
            health: LinkHealth::new(settings.heartbeat_timeout_ns, settings.failsafe),
            settings,
            inbound,
            outbound,
            autopilot: None,
            upload: None,
            pending: None,
            next_heartbeat_ns: 0,
            next_failsafe_ns: 0,
            last_position: None,
            history: PoseHistory::default(),
            stats: LinkStats::default(),
            out: Vec::new(),
            received: Vec::new(),
            events: Vec::new(),
        }
    }

    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    /// The vehicle at `t_ns` (this link's clock), from the reports around it.
    pub fn pose_at(&self, t_ns: u64) -> Option<PoseAt> {
        self.history.at(t_ns)
    }

    /// The I/O thread's transport failed once; it retries.
    pub fn note_transport_error(&mut self, why: &str) {
        self.stats.transport_errors += 1;
        self.stats.last_transport_error = Some(why.to_owned());
    }

    pub fn inbound_counts(&self) -> &InboundCounts {
        self.inbound.counts()
    }

    pub fn state(&self) -> LinkState {
        self.health.state()
    }

    pub fn autopilot(&self) -> Option<(u8, u8)> {
        self.autopilot
    }

    pub fn last_position(&self) -> Option<ReportedPosition> {
        self.last_position
    }

    /// A hop or the failsafe command is waiting for its COMMAND_ACK.
    pub fn command_in_flight(&self) -> bool {
        self.pending.is_some()
    }

    pub fn upload_in_progress(&self) -> bool {
        self.upload.is_some()
    }

    /// Frames to hand to the transport, in order.
    pub fn take_output(&mut self) -> Vec<Vec<u8>> {
        std::mem::take(&mut self.out)
    }

    pub fn take_events(&mut self) -> Vec<LinkEvent> {
        std::mem::take(&mut self.events)
    }

    /// Bytes from the transport, in any chunking.
    pub fn on_bytes(&mut self, bytes: &[u8], now_ns: u64) {
        let mut received = std::mem::take(&mut self.received);
        self.inbound.push(bytes, &mut received);
        for (header, msg) in received.drain(..) {
            self.stats.messages_in += 1;
            self.handle(header, msg, now_ns);
        }
        self.received = received;
    }

    /// One UDP datagram: frames never span datagrams.
    pub fn on_datagram(&mut self, bytes: &[u8], now_ns: u64) {
        self.on_bytes(bytes, now_ns);
        self.inbound.end_datagram();
    }

    /// Call at the link task's rate: heartbeat, link-loss detection, retries.
    pub fn poll(&mut self, now_ns: u64) {
        if now_ns >= self.next_heartbeat_ns {
            self.send_heartbeat();
            self.next_heartbeat_ns = now_ns + self.settings.heartbeat_period_ns;
        }
        if let Some(event) = self.health.poll(now_ns) {
            // Whatever hop was in flight must not be retried into a link we cannot see.
            if matches!(
                self.pending,
                Some(PendingCommand {
                    purpose: Purpose::Hop,
                    ..
                })
            ) {
                self.pending = None;
            }
            self.events.push(LinkEvent::Health(event));
        }
        self.poll_upload(now_ns);
        self.poll_command(now_ns);
        if let Some(action) = self.health.action_pending()
            && self.pending.is_none()
            && now_ns >= self.next_failsafe_ns
        {
            self.send_failsafe(action, now_ns);
        }
    }

    /// Uploads the waypoint graph's nodes as the mission (`mission` mode), once.
    pub fn upload_mission(&mut self, items: Vec<Admitted>, now_ns: u64) -> Result<(), Error> {
        if self.settings.mode != CommandMode::Mission {
            return Err(
                LinkError::Upload("mission upload asked for in `reposition` mode".into()).into(),
            );
        }
        if self.autopilot.is_none() {
            return Err(LinkError::Upload(
                "no autopilot heartbeat yet: nothing to upload to".into(),
            )
            .into());
        }
        let count = u16::try_from(items.len()).map_err(|_| {
            LinkError::Upload(format!("{} mission items exceed 65535", items.len()))
        })?;
        let mut machine =
            MissionUpload::new(count, self.settings.retry_timeout_ns, self.settings.retries);
        let step = machine.start(now_ns);
        self.upload = Some(Upload {
            machine,
            items,
            started_ns: now_ns,
        });
        self.upload_step(step, now_ns);
        Ok(())
    }

    /// Sends the configured failsafe now, whatever the link's health (a lost camera: the
    /// autopilot should not fly on with nobody looking).
    pub fn command_failsafe(&mut self, now_ns: u64) {
        self.send_failsafe(self.settings.failsafe, now_ns);
    }

    /// Sends the next hop: DO_REPOSITION, or DO_SET_MISSION_CURRENT in `mission` mode. A new
    /// hop replaces one still waiting for its ACK. Refused while the link is not healthy.
    pub fn go_to(&mut self, hop: Hop, now_ns: u64) -> Result<(), Error> {
        if !self.health.may_send_hops() {
            self.stats.hops_held += 1;
            return Err(LinkError::HopHeld(format!(
                "link {:?}, no new hops until the autopilot's heartbeat is back",
                self.health.state()
            ))
            .into());
        }
        if matches!(
            self.pending,
            Some(PendingCommand {
                purpose: Purpose::Failsafe,
                ..
            })
        ) {
            self.stats.hops_held += 1;
            return Err(LinkError::HopHeld("the failsafe command is in flight".into()).into());
        }
        let (target_system, target_component) = self.target();
        let (msg, command) = match self.settings.mode {
            CommandMode::Reposition => (
                MavMessage::COMMAND_INT(COMMAND_INT_DATA {
                    // Default ground speed, switch to guided mode, keep the yaw.
                    param1: -1.0,
                    param2: MavDoRepositionFlags::MAV_DO_REPOSITION_FLAGS_CHANGE_MODE.bits() as f32,
                    param3: 0.0,
                    param4: f32::NAN,
                    x: hop.position.lat_e7(),
                    y: hop.position.lon_e7(),
                    z: hop.position.alt_m(),
                    command: MavCmd::MAV_CMD_DO_REPOSITION,
                    target_system,
                    target_component,
                    frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    current: 0,
                    autocontinue: 0,
                }),
                MavCmd::MAV_CMD_DO_REPOSITION,
            ),
            CommandMode::Mission => {
                let seq = hop.mission_seq.ok_or_else(|| {
                    LinkError::Config("`mission` mode needs the hop's mission item number".into())
                })?;
                let long = COMMAND_LONG_DATA {
                    param1: f32::from(seq),
                    command: MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
                    target_system,
                    target_component,
                    ..COMMAND_LONG_DATA::DEFAULT
                };
                (
                    MavMessage::COMMAND_LONG(long),
                    MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
                )
            }
        };
        self.send(&msg);
        self.stats.hops_sent += 1;
        self.pending = Some(PendingCommand {
            msg,
            command,
            purpose: Purpose::Hop,
            sent_at_ns: now_ns,
            retries_left: self.settings.retries,
        });
        Ok(())
    }

    fn target(&self) -> (u8, u8) {
        self.autopilot.unwrap_or((1, 1))
    }

    fn send(&mut self, msg: &MavMessage) {
        let mut frame = Vec::with_capacity(64);
        self.outbound.encode(msg, &mut frame);
        self.out.push(frame);
        self.stats.frames_out += 1;
    }

    fn send_heartbeat(&mut self) {
        let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        self.send(&heartbeat);
        self.stats.heartbeats_sent += 1;
    }

    fn send_failsafe(&mut self, action: FailsafeAction, now_ns: u64) {
        let (target_system, target_component) = self.target();
        let (msg, command) = match action {
            // INT32_MAX latitude and longitude: "here" (no position is sent, so nothing for
            // the guard to judge); NaN altitude: keep it.
            FailsafeAction::Hold => (
                MavMessage::COMMAND_INT(COMMAND_INT_DATA {
                    param1: -1.0,
                    param4: f32::NAN,
                    x: i32::MAX,
                    y: i32::MAX,
                    z: f32::NAN,
                    command: MavCmd::MAV_CMD_DO_REPOSITION,
                    target_system,
                    target_component,
                    frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    ..COMMAND_INT_DATA::DEFAULT
                }),
                MavCmd::MAV_CMD_DO_REPOSITION,
            ),
            FailsafeAction::ReturnToLaunch => (
                MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                    command: MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
                    target_system,
                    target_component,
                    ..COMMAND_LONG_DATA::DEFAULT
                }),
                MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
            ),
        };
        self.send(&msg);
        self.stats.failsafe_commands_sent += 1;
        self.next_failsafe_ns = now_ns + self.settings.retry_timeout_ns;
        self.pending = Some(PendingCommand {
            msg,
            command,
            purpose: Purpose::Failsafe,
            sent_at_ns: now_ns,
            // Resent for as long as the link stays lost and unacknowledged.
            retries_left: u32::MAX,
        });
    }

    fn poll_command(&mut self, now_ns: u64) {
        let Some(pending) = &mut self.pending else {
            return;
        };
        if now_ns.saturating_sub(pending.sent_at_ns) < self.settings.retry_timeout_ns {
            return;
        }
        if pending.purpose == Purpose::Failsafe && self.health.action_pending().is_none() {
            // Recovered meanwhile: the action is moot.
            self.pending = None;
            return;
        }
        if pending.retries_left == 0 {
            let command = pending.command;
            self.pending = None;
            self.stats.hops_failed += 1;
            self.events.push(LinkEvent::HopFailed(format!(
                "no COMMAND_ACK for {command:?} after {} retries",
                self.settings.retries
            )));
            return;
        }
        pending.retries_left -= 1;
        pending.sent_at_ns = now_ns;
        let msg = pending.msg.clone();
        self.stats.commands_resent += 1;
        self.send(&msg);
    }

    fn poll_upload(&mut self, now_ns: u64) {
        if let Some(upload) = &mut self.upload {
            let step = upload.machine.poll(now_ns);
            self.upload_step(step, now_ns);
        }
    }

    fn upload_step(&mut self, step: UploadStep, now_ns: u64) {
        let Some(upload) = &self.upload else {
            return;
        };
        let (target_system, target_component) = self.target();
        match step {
            UploadStep::Wait => {}
            UploadStep::Send(UploadSend::Count(count)) => {
                self.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count,
                    target_system,
                    target_component,
                }));
            }
            UploadStep::Send(UploadSend::Item(seq)) => {
                let item = upload.items[usize::from(seq)];
                self.send(&MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
                    param4: f32::NAN,
                    x: item.lat_e7(),
                    y: item.lon_e7(),
                    z: item.alt_m(),
                    seq,
                    command: MavCmd::MAV_CMD_NAV_WAYPOINT,
                    target_system,
                    target_component,
                    frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    current: 0,
                    // halo chooses every next item itself (DO_SET_MISSION_CURRENT).
                    autocontinue: 0,
                    ..MISSION_ITEM_INT_DATA::DEFAULT
                }));
            }
            UploadStep::Done => {
                self.stats.last_upload_ms =
                    Some(now_ns.saturating_sub(upload.started_ns) / 1_000_000);
                self.upload = None;
                self.stats.uploads_done += 1;
                self.events.push(LinkEvent::UploadDone);
            }
            UploadStep::Failed(why) => {
                self.upload = None;
                self.events.push(LinkEvent::UploadFailed(why));
            }
        }
    }

    fn handle(&mut self, header: MavHeader, msg: MavMessage, now_ns: u64) {
        let from = (header.system_id as u8, header.component_id);
        if let MavMessage::HEARTBEAT(hb) = &msg {
            self.on_heartbeat(from, hb, now_ns);
            return;
        }
        if self.autopilot != Some(from) {
            return;
        }
        match msg {
            MavMessage::GLOBAL_POSITION_INT(p) => self.on_position(&p, now_ns),
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                roll, pitch, yaw, ..
            }) => {
                if [roll, pitch, yaw].iter().all(|a| a.is_finite()) {
                    let attitude = Attitude { roll, pitch, yaw };
                    self.history.push_attitude(now_ns, attitude);
                }
                self.events.push(LinkEvent::Attitude { roll, pitch, yaw });
            }
            MavMessage::MISSION_CURRENT(m) => self.events.push(LinkEvent::MissionCurrent(m.seq)),
            MavMessage::MISSION_ITEM_REACHED(m) => {
                self.events.push(LinkEvent::ItemReached(m.seq));
            }
            MavMessage::MISSION_REQUEST_INT(r) => self.on_request(r.seq, now_ns),
            // The deprecated float request still comes from older stacks: answer it the same.
            #[allow(deprecated)]
            MavMessage::MISSION_REQUEST(r) => self.on_request(r.seq, now_ns),
            MavMessage::MISSION_ACK(MISSION_ACK_DATA { mavtype, .. }) => {
                if let Some(upload) = &mut self.upload {
                    let accepted = mavtype == MavMissionResult::MAV_MISSION_ACCEPTED;
                    let step = upload.machine.on_ack(accepted, &format!("{mavtype:?}"));
                    self.upload_step(step, now_ns);
                }
            }
            MavMessage::COMMAND_ACK(ack) => self.on_command_ack(&ack),
            _ => {}
        }
    }

    fn on_heartbeat(&mut self, from: (u8, u8), hb: &HEARTBEAT_DATA, now_ns: u64) {
        let is_autopilot = hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
            && !matches!(
                hb.mavtype,
                MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
            );
        if !is_autopilot {
            return;
        }
        if self.autopilot.is_none() {
            tracing::info!(system = from.0, component = from.1, "autopilot found");
            self.autopilot = Some(from);
        }
        if self.autopilot != Some(from) {
            return;
        }
        self.stats.autopilot_heartbeats += 1;
        if let Some(event) = self.health.on_heartbeat(now_ns) {
            if matches!(event, HealthEvent::Recovered { .. })
                && matches!(
                    self.pending,
                    Some(PendingCommand {
                        purpose: Purpose::Failsafe,
                        ..
                    })
                )
            {
                self.pending = None;
            }
            self.events.push(LinkEvent::Health(event));
        }
    }

    fn on_position(&mut self, p: &GLOBAL_POSITION_INT_DATA, now_ns: u64) {
        let position = ReportedPosition {
            time_boot_ms: p.time_boot_ms,
            lat_deg: f64::from(p.lat) * 1e-7,
            lon_deg: f64::from(p.lon) * 1e-7,
            relative_alt_m: f64::from(p.relative_alt) * 1e-3,
        };
        self.last_position = Some(position);
        self.history.push_position(now_ns, position);
        self.events.push(LinkEvent::Position(position));
    }

    fn on_request(&mut self, seq: u16, now_ns: u64) {
        if let Some(upload) = &mut self.upload {
            let step = upload.machine.on_request(seq, now_ns);
            self.upload_step(step, now_ns);
        }
    }

    fn on_command_ack(&mut self, ack: &COMMAND_ACK_DATA) {
        let Some(pending) = &mut self.pending else {
            return;
        };
        if pending.command != ack.command {
            return;
        }
        match ack.result {
            MavResult::MAV_RESULT_IN_PROGRESS => {
                // Accepted and running: stop resending, wait for the final ACK.
                pending.retries_left = 0;
                pending.sent_at_ns = u64::MAX / 2;
            }
            MavResult::MAV_RESULT_ACCEPTED => {
                let purpose = pending.purpose;
                self.pending = None;
                match purpose {
                    Purpose::Hop => {
                        self.stats.hops_acked += 1;
                        self.events.push(LinkEvent::HopAccepted);
                    }
                    Purpose::Failsafe => {
                        self.health.on_action_acked();
                        self.events.push(LinkEvent::FailsafeAcked);
                    }
                }
            }
            refused => {
                let purpose = pending.purpose;
                let command = pending.command;
                self.pending = None;
                if purpose == Purpose::Hop {
                    self.stats.hops_failed += 1;
                    self.events
                        .push(LinkEvent::HopFailed(format!("{command:?}: {refused:?}")));
                }
                // A refused failsafe is sent again on the next poll: the link is still lost.
            }
        }
    }
}
