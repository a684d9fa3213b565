//! Inbound MAVLink throughput: what the link task can parse, verify and dispatch per second.
//! Baseline side by side: the same frames unsigned (no SHA-256), and half the stream garbage
//! (the resynchronising path).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use halo_tasks::config::{CommandMode, FailsafeAction};
use halo_tasks::link::wire::msg::{
    GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState,
    MavType,
};
use halo_tasks::link::wire::{Outbound, Signer};
use halo_tasks::link::{AutopilotLink, LinkSettings, SigningKey};

const FRAMES: usize = 1000;

/// One heartbeat, then positions: one frame per element.
fn telemetry(signer: Option<Signer>) -> Vec<Vec<u8>> {
    let mut out = Outbound::new(1, 1, signer);
    let mut frames = vec![Vec::new()];
    out.encode(
        &MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }),
        &mut frames[0],
    );
    for k in 1..FRAMES {
        let mut bytes = Vec::new();
        out.encode(
            &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: k as u32,
                lat: 399_522_000 + k as i32,
                lon: -751_932_000,
                alt: 50_000,
                relative_alt: 40_000,
                ..GLOBAL_POSITION_INT_DATA::DEFAULT
            }),
            &mut bytes,
        );
        frames.push(bytes);
    }
    frames
}

fn settings(signer: Option<Signer>) -> LinkSettings {
    LinkSettings {
        mode: CommandMode::Reposition,
        system_id: 1,
        component_id: 191,
        heartbeat_period_ns: 1_000_000_000,
        heartbeat_timeout_ns: 5_000_000_000,
        failsafe: FailsafeAction::Hold,
        retry_timeout_ns: 1_500_000_000,
        retries: 5,
        require_signing: signer.is_some(),
        signer,
    }
}

fn inbound(c: &mut Criterion) {
    let signer = Signer::new(SigningKey::from_bytes([3; 32]), 0);
    let signed = telemetry(Some(signer.clone())).concat();
    let frames = telemetry(None);
    let plain = frames.concat();
    // Each frame followed by as many random bytes as it has.
    let mut noisy = Vec::new();
    let mut state = 0x1234_5678_u32;
    for frame in &frames {
        noisy.extend_from_slice(frame);
        for _ in 0..frame.len() {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            noisy.push(state as u8);
        }
    }

    let mut group = c.benchmark_group("link_inbound");
    group.throughput(Throughput::Elements(FRAMES as u64));
    group.bench_function("signed", |b| {
        b.iter(|| {
            // A fresh link each time: replayed timestamps would be refused as stale.
            let mut link = AutopilotLink::new(settings(Some(signer.clone())));
            link.on_bytes(black_box(&signed), 0);
            assert_eq!(link.stats().messages_in, FRAMES as u64);
            link.take_events().len()
        });
    });
    group.bench_function("unsigned", |b| {
        b.iter(|| {
            let mut link = AutopilotLink::new(settings(None));
            link.on_bytes(black_box(&plain), 0);
            link.take_events().len()
        });
    });
    group.bench_function("unsigned_half_garbage", |b| {
        b.iter(|| {
            let mut link = AutopilotLink::new(settings(None));
            link.on_bytes(black_box(&noisy), 0);
            link.inbound_counts().garbage_bytes
        });
    });
    group.finish();
}

criterion_group!(benches, inbound);
criterion_main!(benches);
