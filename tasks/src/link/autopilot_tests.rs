//! The link state machine against a scripted autopilot on the virtual clock.
#![allow(clippy::unwrap_used)]

use mavlink::dialects::common::{
    COMMAND_ACK_DATA, HEARTBEAT_DATA, MISSION_ACK_DATA, MISSION_REQUEST_INT_DATA, MavAutopilot,
    MavCmd, MavMessage, MavMissionResult, MavModeFlag, MavResult, MavState, MavType,
};

use super::wire::{Inbound, InboundSigning, Outbound, Signer};
use super::*;
use crate::config::{CommandMode, FailsafeAction};

const MS: u64 = 1_000_000;

fn settings(mode: CommandMode, failsafe: FailsafeAction, signer: Option<Signer>) -> LinkSettings {
    LinkSettings {
        mode,
        system_id: 1,
        component_id: 191,
        heartbeat_period_ns: 1000 * MS,
        heartbeat_timeout_ns: 3000 * MS,
        failsafe,
        retry_timeout_ns: 1500 * MS,
        retries: 5,
        require_signing: signer.is_some(),
        signer,
    }
}

/// The autopilot's side: encodes what it says, decodes what halo sent.
struct Vehicle {
    out: Outbound,
    inbound: Inbound,
}

impl Vehicle {
    fn new(signer: Option<Signer>) -> Self {
        Self {
            inbound: Inbound::new(match &signer {
                Some(s) => InboundSigning::Verify {
                    signer: s.clone(),
                    require: true,
                },
                None => InboundSigning::Ignore,
            }),
            out: Outbound::new(1, 1, signer),
        }
    }

    fn say(&mut self, link: &mut AutopilotLink, msg: MavMessage, now_ns: u64) {
        let mut bytes = Vec::new();
        self.out.encode(&msg, &mut bytes);
        link.on_bytes(&bytes, now_ns);
    }

    fn heartbeat(&mut self, link: &mut AutopilotLink, now_ns: u64) {
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        self.say(link, hb, now_ns);
    }

    fn ack(&mut self, link: &mut AutopilotLink, command: MavCmd, now_ns: u64) {
        let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result: MavResult::MAV_RESULT_ACCEPTED,
        });
        self.say(link, ack, now_ns);
    }

    /// What halo sent since the last call, decoded (and signature-checked).
    fn heard(&mut self, link: &mut AutopilotLink) -> Vec<MavMessage> {
        let mut got = Vec::new();
        for frame in link.take_output() {
            self.inbound.push(&frame, &mut got);
        }
        got.into_iter().map(|(_, m)| m).collect()
    }
}

fn admitted(k: usize) -> Admitted {
    let square = |h: f64| Polygon {
        vertices: vec![[-h, -h], [h, -h], [h, h], [-h, h]],
    };
    let mut guard = Guard::new(Fence {
        frame: LocalFrame::new(Geodetic {
            lat_deg: 39.9522,
            lon_deg: -75.1932,
            alt_m: 10.0,
        }),
        inclusion: square(200.0),
        exclusions: Vec::new(),
        min_altitude_m: 10.0,
        max_altitude_m: 120.0,
        margin_m: 2.0,
    });
    guard
        .admit(&Enu {
            e: 10.0 * k as f64,
            n: 5.0,
            u: 40.0,
        })
        .unwrap()
}

fn connected(mode: CommandMode, failsafe: FailsafeAction) -> (AutopilotLink, Vehicle) {
    let signer = Signer::new(SigningKey::from_bytes([7; 32]), 0);
    let mut link = AutopilotLink::new(settings(mode, failsafe, Some(signer.clone())));
    let mut vehicle = Vehicle::new(Some(signer));
    link.poll(0);
    let first = vehicle.heard(&mut link);
    assert!(matches!(first[..], [MavMessage::HEARTBEAT(_)]), "{first:?}");
    vehicle.heartbeat(&mut link, 10 * MS);
    assert_eq!(
        link.take_events(),
        vec![LinkEvent::Health(HealthEvent::Connected)]
    );
    assert_eq!(link.autopilot(), Some((1, 1)));
    (link, vehicle)
}

#[test]
fn mission_upload_retries_a_lost_request_then_hops_by_set_current() {
    let (mut link, mut v) = connected(CommandMode::Mission, FailsafeAction::Hold);
    let items: Vec<Admitted> = (0..3).map(admitted).collect();
    link.upload_mission(items.clone(), 20 * MS).unwrap();
    let sent = v.heard(&mut link);
    assert!(matches!(sent[..], [MavMessage::MISSION_COUNT(ref c)] if c.count == 3));

    let request = |seq| {
        MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: 1,
            target_component: 191,
        })
    };
    v.say(&mut link, request(0), 30 * MS);
    let sent = v.heard(&mut link);
    let MavMessage::MISSION_ITEM_INT(item) = &sent[0] else {
        panic!("{sent:?}")
    };
    assert_eq!(
        (item.seq, item.x, item.y),
        (0, items[0].lat_e7(), items[0].lon_e7())
    );
    // The request for item 1 is lost: after the timeout item 0 goes again.
    link.poll(1000 * MS);
    assert!(
        v.heard(&mut link)
            .iter()
            .all(|m| !matches!(m, MavMessage::MISSION_ITEM_INT(_)))
    );
    v.heartbeat(&mut link, 1100 * MS);
    link.poll(1540 * MS);
    let resent = v.heard(&mut link);
    assert!(
        resent
            .iter()
            .any(|m| matches!(m, MavMessage::MISSION_ITEM_INT(i) if i.seq == 0)),
        "{resent:?}"
    );
    for seq in 1..3 {
        v.say(&mut link, request(seq), 1600 * MS);
    }
    let items_sent = v.heard(&mut link);
    assert_eq!(items_sent.len(), 2);
    v.say(
        &mut link,
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: 1,
            target_component: 191,
            mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
        }),
        1700 * MS,
    );
    assert!(link.take_events().contains(&LinkEvent::UploadDone));

    let hop = Hop {
        position: items[2],
        mission_seq: Some(2),
    };
    link.go_to(hop, 1800 * MS).unwrap();
    let sent = v.heard(&mut link);
    assert!(matches!(&sent[..], [MavMessage::COMMAND_LONG(c)]
        if c.command == MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT && c.param1 == 2.0));
    v.ack(&mut link, MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT, 1810 * MS);
    assert_eq!(link.take_events(), vec![LinkEvent::HopAccepted]);
    assert_eq!(link.stats().hops_acked, 1);
    assert_eq!(link.stats().commands_resent, 0);
}

#[test]
fn a_lost_heartbeat_holds_hops_sends_the_failsafe_and_recovers() {
    let (mut link, mut v) = connected(CommandMode::Reposition, FailsafeAction::ReturnToLaunch);
    let hop = Hop {
        position: admitted(1),
        mission_seq: None,
    };
    link.go_to(hop, 100 * MS).unwrap();
    let sent = v.heard(&mut link);
    assert!(matches!(&sent[..], [MavMessage::COMMAND_INT(c)]
        if c.command == MavCmd::MAV_CMD_DO_REPOSITION && c.x == hop.position.lat_e7()));
    // No ACK: resent after 1.5 s.
    v.heartbeat(&mut link, 1000 * MS);
    link.poll(1700 * MS);
    assert_eq!(link.stats().commands_resent, 1);
    v.ack(&mut link, MavCmd::MAV_CMD_DO_REPOSITION, 1750 * MS);
    assert!(link.take_events().contains(&LinkEvent::HopAccepted));
    v.heard(&mut link);

    // Silence from 1000 ms; the 3 s timeout passes at 4000 ms, polled every 50 ms.
    let mut t = 1800 * MS;
    let mut lost_at = None;
    while t < 6000 * MS && lost_at.is_none() {
        link.poll(t);
        if link
            .take_events()
            .iter()
            .any(|e| matches!(e, LinkEvent::Health(HealthEvent::Lost { .. })))
        {
            lost_at = Some(t);
        }
        t += 50 * MS;
    }
    let lost_at = lost_at.unwrap();
    assert!(lost_at > 4000 * MS && lost_at <= 4050 * MS, "{lost_at}");
    let sent = v.heard(&mut link);
    assert!(
        sent.iter().any(|m| matches!(m, MavMessage::COMMAND_LONG(c)
            if c.command == MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH)),
        "the failsafe goes out in the same poll that sees the loss: {sent:?}"
    );
    assert!(link.go_to(hop, lost_at + MS).is_err());
    assert_eq!(link.stats().hops_held, 1);
    // Unacknowledged: resent after the retry timeout, not every poll.
    link.poll(lost_at + 100 * MS);
    assert!(
        v.heard(&mut link)
            .iter()
            .all(|m| !matches!(m, MavMessage::COMMAND_LONG(_)))
    );
    link.poll(lost_at + 1600 * MS);
    assert_eq!(link.stats().failsafe_commands_sent, 1);
    assert_eq!(link.stats().commands_resent, 2);
    assert!(
        v.heard(&mut link)
            .iter()
            .any(|m| matches!(m, MavMessage::COMMAND_LONG(c)
        if c.command == MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH))
    );
    v.ack(
        &mut link,
        MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
        lost_at + 1700 * MS,
    );
    assert!(link.take_events().contains(&LinkEvent::FailsafeAcked));
    link.poll(lost_at + 5000 * MS);
    assert!(
        v.heard(&mut link)
            .iter()
            .all(|m| matches!(m, MavMessage::HEARTBEAT(_))),
        "nothing but heartbeats once the action is acknowledged"
    );

    v.heartbeat(&mut link, lost_at + 6000 * MS);
    assert!(matches!(
        link.take_events()[..],
        [LinkEvent::Health(HealthEvent::Recovered { .. })]
    ));
    link.go_to(hop, lost_at + 6100 * MS).unwrap();
}

#[test]
fn frames_from_others_and_garbage_change_nothing() {
    let (mut link, mut v) = connected(CommandMode::Reposition, FailsafeAction::Hold);
    // A ground station's heartbeat (another system) is not the autopilot's.
    let mut gcs = Vehicle::new(Some(Signer::new(SigningKey::from_bytes([7; 32]), 0)));
    gcs.out = Outbound::new(
        255,
        190,
        Some(Signer::new(SigningKey::from_bytes([7; 32]), 0)),
    );
    gcs.heartbeat(&mut link, 20 * MS);
    assert_eq!(link.autopilot(), Some((1, 1)));
    assert_eq!(link.stats().autopilot_heartbeats, 1);
    // An unsigned frame while signing is required: refused before it is read.
    let mut unsigned = Outbound::new(1, 1, None);
    let mut bytes = Vec::new();
    unsigned.encode(
        &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            result: MavResult::MAV_RESULT_ACCEPTED,
        }),
        &mut bytes,
    );
    bytes.extend((0..3000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8));
    link.on_datagram(&bytes, 30 * MS);
    assert_eq!(link.inbound_counts().unsigned_rejected, 1);
    assert!(link.inbound_counts().garbage_bytes > 2000);
    assert_eq!(link.state(), LinkState::Healthy);
    v.heartbeat(&mut link, 40 * MS);
    assert_eq!(link.stats().autopilot_heartbeats, 2);
}
