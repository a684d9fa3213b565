//! MAVLink 2 on the wire: framing and signatures in ([`Inbound`]), encoding and signing out
//! ([`Outbound`]), the signing key ([`SigningKey`]) and the byte transports ([`transport`]).
//! The message types are the mavlink crate's common dialect.
//!
//! A crate of its own, apart from halo's models and kernels, so that the fuzz target on the
//! inbound path (fuzz/) builds in a minute.

mod error;
mod inbound;
mod outbound;
mod signing_key;
pub mod transport;

pub use inbound::{Inbound, InboundCounts, InboundSigning, MAX_FRAME_LEN};
pub use mavlink::MavHeader;
pub use mavlink::dialects::common as msg;
pub use outbound::Outbound;

pub use error::WireError;
pub use signing_key::SigningKey;

pub(crate) const STX_V2: u8 = 0xFD;
pub(crate) const STX_V1: u8 = 0xFE;
/// Link id, 6-byte timestamp, 6-byte signature.
pub(crate) const SIGNATURE_LEN: usize = 13;

/// Microseconds from the Unix epoch to MAVLink's signing epoch, 2015-01-01 00:00 UTC.
const SIGNING_EPOCH_UNIX_US: u64 = 1_420_070_400_000_000;

/// MAVLink signing's clock: 10 us units since 2015-01-01 UTC, from the wall clock (the
/// spec's timestamps are wall time so that a restarted peer is not taken for a replay).
pub fn signature_timestamp_now() -> u64 {
    halo_runtime::unix_time_us().saturating_sub(SIGNING_EPOCH_UNIX_US) / 10
}

/// The shared secret and link id that sign outgoing frames and check incoming ones.
#[derive(Clone)]
pub struct Signer {
    key: SigningKey,
    link_id: u8,
}

impl std::fmt::Debug for Signer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print the secret.
        f.debug_struct("Signer")
            .field("link_id", &self.link_id)
            .finish_non_exhaustive()
    }
}

impl Signer {
    pub fn new(key: SigningKey, link_id: u8) -> Self {
        Self { key, link_id }
    }

    pub fn key(&self) -> &[u8; 32] {
        self.key.bytes()
    }

    pub fn link_id(&self) -> u8 {
        self.link_id
    }
}

#[cfg(test)]
mod tests;
