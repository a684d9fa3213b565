//! Bytes from the autopilot to messages, counting everything it drops.
//!
//! The mavlink crate's readers skip bad frames silently; the flight link has to report them
//! (a noisy radio, a baud-rate mismatch, an attacker), so framing and the signature check are
//! done here and the crate does the CRC tables, the signature hash and the message parsing.

use std::collections::HashMap;

use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message};
use serde::Serialize;

use crate::{SIGNATURE_LEN, STX_V1, STX_V2, Signer, signature_timestamp_now};

const HEADER_LEN: usize = 10;
const CRC_LEN: usize = 2;
const IFLAG_SIGNED: u8 = 0x01;
/// A new signing stream may start at most this far (10 us units) behind our clock: the
/// MAVLink spec's one minute.
const NEW_STREAM_WINDOW: u64 = 60 * 100_000;

/// What the inbound path dropped, by reason, and what it let through.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct InboundCounts {
    pub bytes: u64,
    pub frames: u64,
    /// Bytes skipped while looking for a frame start, including those of bad frames.
    pub garbage_bytes: u64,
    pub crc_failures: u64,
    /// Frame starts whose message id the common dialect does not define, so no CRC can
    /// check them: noise, or another dialect's messages (ArduPilot's own); their bytes count
    /// as garbage.
    pub unknown_messages: u64,
    /// Frames whose CRC held but whose payload did not parse.
    pub parse_failures: u64,
    /// MAVLink 1 frames: halo speaks MAVLink 2 only.
    pub mavlink1_frames: u64,
    /// Frames with incompatibility flags this implementation does not know (the spec says
    /// drop them).
    pub unsupported_flags: u64,
    pub unsigned_rejected: u64,
    pub bad_signatures: u64,
    pub stale_timestamps: u64,
}

impl InboundCounts {
    /// Every frame or byte run refused, whatever the reason.
    pub fn rejected(&self) -> u64 {
        self.crc_failures
            + self.unknown_messages
            + self.parse_failures
            + self.mavlink1_frames
            + self.unsupported_flags
            + self.unsigned_rejected
            + self.bad_signatures
            + self.stale_timestamps
    }
}

/// How inbound signatures are treated.
#[derive(Debug, Clone)]
pub enum InboundSigning {
    /// Signatures are not checked (signing disabled).
    Ignore,
    /// Signed frames must verify; unsigned ones pass unless `require`.
    Verify { signer: Signer, require: bool },
}

/// Incremental MAVLink 2 parser over any byte stream (UDP datagrams, serial reads).
#[derive(Debug)]
pub struct Inbound {
    pending: Vec<u8>,
    signing: InboundSigning,
    /// Last accepted timestamp per (link id, system, component): replays are refused.
    streams: HashMap<(u8, u8, u8), u64>,
    counts: InboundCounts,
}

impl Inbound {
    pub fn new(signing: InboundSigning) -> Self {
        Self {
            pending: Vec::with_capacity(2 * MAX_FRAME_LEN),
            signing,
            streams: HashMap::new(),
            counts: InboundCounts::default(),
        }
    }

    pub fn counts(&self) -> &InboundCounts {
        &self.counts
    }

    /// Bytes held back as the start of an incomplete frame (less than one frame).
    pub fn pending_len(&self) -> usize {
        self.pending.len()
    }

    /// Feeds `bytes`; every complete, valid message is appended to `out`. Incomplete frames
    /// wait for the next call, so reads may split frames anywhere.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<(MavHeader, MavMessage)>) {
        self.counts.bytes += bytes.len() as u64;
        let mut pending = std::mem::take(&mut self.pending);
        pending.extend_from_slice(bytes);
        let mut start = 0;
        while let Some(step) = self.next_frame(&pending[start..]) {
            match step {
                Step::Need => break,
                Step::Skip(n) => {
                    self.counts.garbage_bytes += n as u64;
                    start += n;
                }
                Step::Drop(n) => start += n,
                Step::Frame(n, header, msg) => {
                    self.counts.frames += 1;
                    out.push((header, *msg));
                    start += n;
                }
            }
        }
        pending.drain(..start);
        self.pending = pending;
    }

    /// A datagram ended: a frame cannot continue into the next one, so whatever is left
    /// is garbage (and cannot delay the frames of the next datagram).
    pub fn end_datagram(&mut self) {
        self.counts.garbage_bytes += self.pending.len() as u64;
        self.pending.clear();
    }

    fn next_frame(&mut self, buf: &[u8]) -> Option<Step> {
        if buf.is_empty() {
            return None;
        }
        match buf[0] {
            STX_V2 => Some(self.frame_v2(buf)),
            STX_V1 => Some(self.frame_v1(buf)),
            _ => Some(Step::Skip(
                buf.iter()
                    .position(|&b| b == STX_V2 || b == STX_V1)
                    .unwrap_or(buf.len()),
            )),
        }
    }

    fn frame_v1(&mut self, buf: &[u8]) -> Step {
        // STX, len, seq, sys, comp, msgid, payload, crc.
        if buf.len() < 2 {
            return Step::Need;
        }
        let len = 6 + buf[1] as usize + CRC_LEN;
        if buf.len() < len {
            return Step::Need;
        }
        let msgid = u32::from(buf[5]);
        let crc = u16::from_le_bytes([buf[len - 2], buf[len - 1]]);
        if mavlink::calculate_crc(&buf[1..len - 2], MavMessage::extra_crc(msgid)) == crc {
            self.counts.mavlink1_frames += 1;
            Step::Drop(len)
        } else {
            // Not a frame after all (or a broken one): resynchronise on the next byte.
            self.counts.crc_failures += 1;
            Step::Skip(1)
        }
    }

    fn frame_v2(&mut self, buf: &[u8]) -> Step {
        if buf.len() < 3 {
            return Step::Need;
        }
        let payload_len = buf[1] as usize;
        let iflags = buf[2];
        let signed = iflags & IFLAG_SIGNED != 0;
        let len = HEADER_LEN + payload_len + CRC_LEN + if signed { SIGNATURE_LEN } else { 0 };
        if buf.len() < len {
            return Step::Need;
        }
        let msgid = u32::from_le_bytes([buf[7], buf[8], buf[9], 0]);
        let crc_at = HEADER_LEN + payload_len;
        let crc = u16::from_le_bytes([buf[crc_at], buf[crc_at + 1]]);
        if mavlink::calculate_crc(&buf[1..crc_at], MavMessage::extra_crc(msgid)) != crc {
            // Either way, resynchronise on the next byte rather than trust the length: a
            // start byte in noise must not swallow the real frames behind it.
            if MavMessage::default_message_from_id(msgid).is_none() {
                self.counts.unknown_messages += 1;
            } else {
                self.counts.crc_failures += 1;
            }
            return Step::Skip(1);
        }
        if iflags & !IFLAG_SIGNED != 0 {
            self.counts.unsupported_flags += 1;
            return Step::Drop(len);
        }
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..len].copy_from_slice(&buf[..len]);
        if let Some(reject) = self.check_signature(&raw, signed) {
            match reject {
                Reject::Unsigned => self.counts.unsigned_rejected += 1,
                Reject::BadSignature => self.counts.bad_signatures += 1,
                Reject::Stale => self.counts.stale_timestamps += 1,
            }
            return Step::Drop(len);
        }
        match MavMessage::parse(MavlinkVersion::V2, msgid, raw.payload()) {
            Ok(msg) => {
                let header = MavHeader {
                    system_id: raw.system_id() as _,
                    component_id: raw.component_id(),
                    sequence: raw.sequence(),
                };
                Step::Frame(len, header, Box::new(msg))
            }
            Err(_) => {
                self.counts.parse_failures += 1;
                Step::Drop(len)
            }
        }
    }

    fn check_signature(&mut self, raw: &MAVLinkV2MessageRaw, signed: bool) -> Option<Reject> {
        let InboundSigning::Verify { signer, require } = &self.signing else {
            return None;
        };
        if !signed {
            return require.then_some(Reject::Unsigned);
        }
        let mut expected = [0u8; 6];
        raw.calculate_signature(signer.key(), &mut expected);
        if expected != raw.signature_value() {
            return Some(Reject::BadSignature);
        }
        let stamp = raw.signature_timestamp();
        let key = (
            raw.signature_link_id(),
            raw.system_id() as u8,
            raw.component_id(),
        );
        let fresh = match self.streams.get(&key) {
            Some(&last) => stamp > last,
            None => stamp + NEW_STREAM_WINDOW >= signature_timestamp_now(),
        };
        if !fresh {
            return Some(Reject::Stale);
        }
        self.streams.insert(key, stamp);
        None
    }
}

/// The longest MAVLink 2 frame: header, 255 payload bytes, CRC, signature.
pub const MAX_FRAME_LEN: usize = HEADER_LEN + 255 + CRC_LEN + SIGNATURE_LEN;

enum Step {
    /// The frame is not complete yet.
    Need,
    /// Not a frame: skip these bytes.
    Skip(usize),
    /// A whole frame, refused (and counted by the caller).
    Drop(usize),
    Frame(usize, MavHeader, Box<MavMessage>),
}

enum Reject {
    Unsigned,
    BadSignature,
    Stale,
}
