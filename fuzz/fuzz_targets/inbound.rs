//! The inbound MAVLink path on arbitrary bytes: it must never panic, never hold more than one
//! frame's worth of bytes back, and on a stream give the same messages and counts however
//! the reads split the bytes.
//!
//! Input: byte 0 picks the mode (bit 0: verify signatures with `require`; bit 1: datagrams,
//! where every read ends its frame); byte 1 seeds the read sizes; the rest is the traffic.
#![no_main]

use halo_wire::msg::MavMessage;
use halo_wire::{Inbound, InboundSigning, MAX_FRAME_LEN, MavHeader, Signer, SigningKey};
use libfuzzer_sys::fuzz_target;

fn inbound(verify: bool) -> Inbound {
    if verify {
        let signer = Signer::new(SigningKey::from_bytes([0x5A; 32]), 0);
        Inbound::new(InboundSigning::Verify {
            signer,
            require: true,
        })
    } else {
        Inbound::new(InboundSigning::Ignore)
    }
}

/// Read sizes from 1 to 64 bytes, from a small generator seeded by the input.
fn reads(traffic: &[u8], seed: u8) -> impl Iterator<Item = &[u8]> {
    let mut state = u32::from(seed) | 1;
    let mut rest = traffic;
    std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
        let n = (1 + (state >> 16) as usize % 64).min(rest.len());
        let (read, tail) = rest.split_at(n);
        rest = tail;
        Some(read)
    })
}

fuzz_target!(|data: &[u8]| {
    let [mode, seed, traffic @ ..] = data else {
        return;
    };
    let verify = mode & 1 == 1;
    let datagrams = mode & 2 == 2;

    let mut split = inbound(verify);
    let mut split_out: Vec<(MavHeader, MavMessage)> = Vec::new();
    for read in reads(traffic, *seed) {
        split.push(read, &mut split_out);
        assert!(
            split.pending_len() < MAX_FRAME_LEN,
            "held back a frame and more"
        );
        if datagrams {
            split.end_datagram();
            assert_eq!(split.pending_len(), 0);
        }
    }
    let counts = split.counts();
    assert_eq!(counts.bytes, traffic.len() as u64);
    assert_eq!(counts.frames, split_out.len() as u64);
    // The smallest MAVLink 2 frame is 12 bytes.
    assert!(split_out.len() * 12 <= traffic.len());
    if datagrams {
        return;
    }
    let mut whole = inbound(verify);
    let mut whole_out = Vec::new();
    whole.push(traffic, &mut whole_out);
    assert_eq!(
        whole_out.len(),
        split_out.len(),
        "reads changed what decoded"
    );
    for ((a_header, a), (b_header, b)) in whole_out.iter().zip(&split_out) {
        assert_eq!(a_header, b_header);
        // Not `a == b`: a payload may decode to a NaN float, and NaN != NaN. The debug
        // form prints every other float exactly (shortest round trip, -0.0 included).
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "reads changed a message");
    }
    assert_eq!(whole.counts(), split.counts(), "reads changed the counts");
    assert_eq!(whole.pending_len(), split.pending_len());
});
