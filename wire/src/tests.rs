#![allow(clippy::unwrap_used)]

use mavlink::dialects::common::{
    COMMAND_INT_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag,
    MavState, MavType,
};

use mavlink::{MAVLinkV1MessageRaw, MAVLinkV2MessageRaw};

use super::*;

/// A fixed-seed generator (SplitMix64), so the noise, and what it happens to contain, is
/// the same on every run.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 7,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn reposition(k: i32) -> MavMessage {
    MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        x: 399_522_000 + k,
        y: -751_932_000 - k,
        z: 40.0,
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        ..COMMAND_INT_DATA::DEFAULT
    })
}

fn signer(byte: u8) -> Signer {
    Signer::new(SigningKey::from_bytes([byte; 32]), 3)
}

fn verify(byte: u8, require: bool) -> Inbound {
    Inbound::new(InboundSigning::Verify {
        signer: signer(byte),
        require,
    })
}

fn frames(out: &mut Outbound, msgs: &[MavMessage]) -> Vec<Vec<u8>> {
    msgs.iter()
        .map(|m| {
            let mut f = Vec::new();
            out.encode(m, &mut f);
            f
        })
        .collect()
}

fn decode_all(inbound: &mut Inbound, bytes: &[u8]) -> Vec<MavMessage> {
    let mut got = Vec::new();
    inbound.push(bytes, &mut got);
    got.into_iter().map(|(_, m)| m).collect()
}

#[test]
fn frames_round_trip_split_at_every_byte() {
    let msgs = [heartbeat(), reposition(1), reposition(2)];
    for signed in [false, true] {
        let mut out = Outbound::new(1, 191, signed.then(|| signer(9)));
        let stream: Vec<u8> = frames(&mut out, &msgs).concat();
        for cut in 0..=stream.len() {
            let mut inbound = if signed {
                verify(9, true)
            } else {
                Inbound::new(InboundSigning::Ignore)
            };
            let mut got = Vec::new();
            inbound.push(&stream[..cut], &mut got);
            inbound.push(&stream[cut..], &mut got);
            assert_eq!(got.len(), 3, "signed {signed}, cut at {cut}");
            assert_eq!(got[0].0.component_id, 191);
            assert_eq!(got[1].1, msgs[1]);
            assert_eq!(inbound.counts().rejected(), 0);
            assert_eq!(inbound.counts().garbage_bytes, 0);
        }
    }
}

#[test]
fn garbage_and_corrupt_frames_are_dropped_counted_and_do_not_hide_good_ones() {
    let mut out = Outbound::new(1, 191, None);
    let good = frames(&mut out, &[heartbeat(), reposition(5), heartbeat()]);
    let mut corrupt = good[1].clone();
    corrupt[14] ^= 0x40; // a payload byte: the CRC no longer holds
    let mut rng = SplitMix64(11);
    let noise: Vec<u8> = (0..5000).map(|_| rng.next() as u8).collect();

    let mut stream = noise[..2000].to_vec();
    stream.extend_from_slice(&good[0]);
    stream.extend_from_slice(&corrupt);
    stream.extend_from_slice(&noise[2000..]);
    stream.extend_from_slice(&good[2]);
    // A start byte late in the noise makes the parser wait for its length's worth of bytes
    // (the last frame is inside them); on a stream the bytes that follow settle it.
    let tail = [0u8; MAX_FRAME_LEN];
    let mut inbound = Inbound::new(InboundSigning::Ignore);
    let mut got = decode_all(&mut inbound, &stream);
    got.extend(decode_all(&mut inbound, &tail));
    // Noise passes for a frame only with a 16-bit CRC match of a known id; with this seed it
    // does not, so exactly the two good frames come out.
    assert_eq!(got, vec![heartbeat(), heartbeat()]);
    let c = inbound.counts();
    assert!(c.crc_failures >= 1, "{c:?}");
    assert!(c.garbage_bytes >= 5000, "{c:?}");
    assert_eq!(c.frames, 2);
    assert_eq!(c.bytes, (stream.len() + tail.len()) as u64);
}

#[test]
fn signing_rejects_unsigned_wrong_key_replays_and_stale_streams() {
    let mut signed = Outbound::new(1, 1, Some(signer(4)));
    let mut plain = Outbound::new(1, 1, None);
    let mut wrong = Outbound::new(1, 2, Some(signer(5)));
    let a = frames(&mut signed, &[heartbeat(), heartbeat()]);
    let u = frames(&mut plain, &[heartbeat()]);
    let w = frames(&mut wrong, &[heartbeat()]);

    let mut inbound = verify(4, true);
    assert_eq!(decode_all(&mut inbound, &a[0]).len(), 1);
    assert_eq!(decode_all(&mut inbound, &u[0]).len(), 0);
    assert_eq!(decode_all(&mut inbound, &w[0]).len(), 0);
    // The same signed frame again: its timestamp is not newer than the stream's last.
    assert_eq!(decode_all(&mut inbound, &a[0]).len(), 0);
    assert_eq!(decode_all(&mut inbound, &a[1]).len(), 1);
    let c = inbound.counts();
    assert_eq!(
        (c.unsigned_rejected, c.bad_signatures, c.stale_timestamps),
        (1, 1, 1)
    );

    // Without `require`, unsigned frames pass but bad signatures still do not.
    let mut lenient = verify(4, false);
    assert_eq!(decode_all(&mut lenient, &u[0]).len(), 1);
    assert_eq!(decode_all(&mut lenient, &w[0]).len(), 0);

    // A new stream whose clock is more than a minute behind ours is a replay.
    let mut old = MAVLinkV2MessageRaw::new();
    old.serialize_message_for_signing(
        MavHeader {
            system_id: 1,
            component_id: 9,
            sequence: 0,
        },
        &heartbeat(),
    );
    let stamp = signature_timestamp_now() - 2 * 60 * 100_000;
    *old.signature_link_id_mut() = 3;
    old.signature_timestamp_bytes_mut()
        .copy_from_slice(&stamp.to_le_bytes()[..6]);
    let mut sig = [0u8; 6];
    old.calculate_signature(&[4u8; 32], &mut sig);
    old.signature_value_mut().copy_from_slice(&sig);
    let mut fresh = verify(4, true);
    assert_eq!(decode_all(&mut fresh, old.raw_bytes()).len(), 0);
    assert_eq!(fresh.counts().stale_timestamps, 1);
}

#[test]
fn unknown_messages_are_scanned_through_and_mavlink1_is_refused() {
    // A frame of an id the common dialect does not define (ArduPilot's AHRS, 163): no CRC
    // can check it, so it is scanned through as garbage, and the frame after it survives.
    let mut foreign = vec![STX_V2, 4, 0, 0, 0, 1, 1, 163, 0, 0, 1, 2, 3, 4, 0xAA, 0xBB];
    let mut out = Outbound::new(1, 1, None);
    let hb = frames(&mut out, &[heartbeat()]).remove(0);
    foreign.extend_from_slice(&hb);
    let mut inbound = Inbound::new(InboundSigning::Ignore);
    assert_eq!(decode_all(&mut inbound, &foreign), vec![heartbeat()]);
    assert_eq!(inbound.counts().unknown_messages, 1);
    assert_eq!(inbound.counts().garbage_bytes, 16);

    let mut v1 = MAVLinkV1MessageRaw::new();
    v1.serialize_message(
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        },
        &heartbeat(),
    );
    let mut inbound = Inbound::new(InboundSigning::Ignore);
    assert!(decode_all(&mut inbound, v1.raw_bytes()).is_empty());
    assert_eq!(inbound.counts().mavlink1_frames, 1);
}

#[test]
fn outgoing_signatures_grow_strictly_within_one_tick() {
    let mut out = Outbound::new(1, 191, Some(signer(1)));
    let f = frames(&mut out, &vec![heartbeat(); 50]);
    let stamps: Vec<u64> = f
        .iter()
        .map(|b| {
            let n = b.len();
            let mut t = [0u8; 8];
            t[..6].copy_from_slice(&b[n - 12..n - 6]);
            u64::from_le_bytes(t)
        })
        .collect();
    assert!(stamps.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(out.frames(), 50);
}

proptest::proptest! {
    // A fixed seed: the same cases every run, as everything else here.
    #![proptest_config(proptest::prelude::ProptestConfig {
        cases: 256,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x4d41_564c),
        ..proptest::prelude::ProptestConfig::default()
    })]

    /// Whatever bytes surround them, valid frames come out in order, and the parser's
    /// buffer never grows past two frames.
    #[test]
    fn any_byte_soup_keeps_the_frames_in_it(
        noise in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..600),
        cuts in proptest::collection::vec(0usize..1200, 0..8),
    ) {
        let mut out = Outbound::new(1, 1, None);
        let good = frames(&mut out, &[heartbeat(), reposition(7)]);
        let mut stream = good[0].clone();
        stream.extend_from_slice(&noise);
        stream.extend_from_slice(&good[1]);
        stream.extend_from_slice(&good[0]);
        // Bytes after, so a start byte late in the noise cannot leave the parser waiting.
        stream.extend_from_slice(&[0u8; MAX_FRAME_LEN]);
        let mut inbound = Inbound::new(InboundSigning::Ignore);
        let mut got = Vec::new();
        let mut at = 0;
        let mut sorted = cuts.clone();
        sorted.sort_unstable();
        for cut in sorted.into_iter().map(|c| c.min(stream.len())) {
            if cut > at {
                inbound.push(&stream[at..cut], &mut got);
                at = cut;
            }
            proptest::prop_assert!(inbound.pending_len() <= 2 * MAX_FRAME_LEN);
        }
        inbound.push(&stream[at..], &mut got);
        let msgs: Vec<MavMessage> = got.into_iter().map(|(_, m)| m).collect();
        // The good frames, in order (noise may add a frame only by a 1-in-65536 CRC match).
        let mut want = [heartbeat(), reposition(7), heartbeat()].into_iter().peekable();
        for m in &msgs {
            if want.peek() == Some(m) {
                want.next();
            }
        }
        proptest::prop_assert!(want.next().is_none(), "lost a frame: {:?}", msgs);
        proptest::prop_assert_eq!(inbound.counts().bytes, stream.len() as u64);
    }
}
