//! Messages to bytes: MAVLink 2 frames with a running sequence number, signed when the link
//! has a key.

use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, MavHeader};

use crate::{Signer, signature_timestamp_now};

#[derive(Debug)]
pub struct Outbound {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    signer: Option<Signer>,
    /// Signing timestamps must grow strictly per stream, even several frames per 10 us.
    last_stamp: u64,
    frames: u64,
}

impl Outbound {
    pub fn new(system_id: u8, component_id: u8, signer: Option<Signer>) -> Self {
        Self {
            system_id,
            component_id,
            sequence: 0,
            signer,
            last_stamp: 0,
            frames: 0,
        }
    }

    pub fn frames(&self) -> u64 {
        self.frames
    }

    pub fn is_signing(&self) -> bool {
        self.signer.is_some()
    }

    /// Appends one frame carrying `msg` to `out`.
    pub fn encode(&mut self, msg: &MavMessage, out: &mut Vec<u8>) {
        let header = MavHeader {
            system_id: self.system_id.into(),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        let mut raw = MAVLinkV2MessageRaw::new();
        match &self.signer {
            Some(signer) => {
                raw.serialize_message_for_signing(header, msg);
                let stamp = signature_timestamp_now().max(self.last_stamp + 1);
                self.last_stamp = stamp;
                *raw.signature_link_id_mut() = signer.link_id();
                raw.signature_timestamp_bytes_mut()
                    .copy_from_slice(&stamp.to_le_bytes()[..6]);
                let mut signature = [0u8; 6];
                raw.calculate_signature(signer.key(), &mut signature);
                raw.signature_value_mut().copy_from_slice(&signature);
            }
            None => raw.serialize_message(header, msg),
        }
        out.extend_from_slice(raw.raw_bytes());
        self.sequence = self.sequence.wrapping_add(1);
        self.frames += 1;
    }
}
