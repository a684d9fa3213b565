//! halo's MAVLink link against a vehicle written with pymavlink (tests/peers), over UDP on
//! loopback: pymavlink decodes every frame and checks every signature; its report says what
//! it received, and this side checks the whole exchange: mission upload with a dropped
//! request, hops, the link-loss failsafe and recovery.
#![allow(clippy::unwrap_used)]

mod common;

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use halo_runtime::{Clock, RealClock};
use halo_tasks::config::{CommandMode, FailsafeAction};
use halo_tasks::link::wire::Signer;
use halo_tasks::link::wire::transport::Endpoint;
use halo_tasks::link::{
    Admitted, AutopilotLink, Enu, Fence, Geodetic, Guard, HealthEvent, Hop, LinkDriver, LinkEvent,
    LinkSettings, LocalFrame, Polygon, SigningKey,
};
use serde_json::Value;

const MS: u64 = 1_000_000;
const KEY: [u8; 32] = [0x5A; 32];

/// The peer, with pymavlink from where scripts/setup.sh installs it.
fn spawn_peer(args: &[&str]) -> (Child, u16) {
    spawn_script("mavlink_vehicle.py", "pymavlink", args)
}

/// A peer script of tests/peers with its package (`needs`) from .py-peers; the first line
/// it prints is its UDP port.
fn spawn_script(script: &str, needs: &str, args: &[&str]) -> (Child, u16) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let site = root.join(".py-peers");
    assert!(
        site.join(needs).is_dir(),
        "{needs} is not in {}: run scripts/setup.sh",
        site.display()
    );
    let mut child = Command::new("python3")
        .arg(root.join("tests/peers").join(script))
        .args(args)
        .env("PYTHONPATH", &site)
        .env("MAVLINK20", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut first = String::new();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    stdout.read_line(&mut first).unwrap();
    let port = first.trim().parse().unwrap();
    child.stdout = Some(stdout.into_inner());
    (child, port)
}

fn report(mut child: Child) -> Value {
    let mut text = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    assert!(child.wait().unwrap().success(), "the peer failed: {text}");
    serde_json::from_str(&text).unwrap()
}

fn guard() -> Guard {
    let h = 300.0;
    Guard::new(Fence {
        frame: LocalFrame::new(Geodetic {
            lat_deg: 39.9522,
            lon_deg: -75.1932,
            alt_m: 10.0,
        }),
        inclusion: Polygon {
            vertices: vec![[-h, -h], [h, -h], [h, h], [-h, h]],
        },
        exclusions: Vec::new(),
        min_altitude_m: 10.0,
        max_altitude_m: 120.0,
        margin_m: 2.0,
    })
}

fn link(port: u16, mode: CommandMode, failsafe: FailsafeAction) -> LinkDriver {
    link_with(
        port,
        mode,
        failsafe,
        Some(Signer::new(SigningKey::from_bytes(KEY), 0)),
    )
}

fn link_with(
    port: u16,
    mode: CommandMode,
    failsafe: FailsafeAction,
    signer: Option<Signer>,
) -> LinkDriver {
    let require_signing = signer.is_some();
    let settings = LinkSettings {
        mode,
        system_id: 1,
        component_id: 191,
        heartbeat_period_ns: 200 * MS,
        // Loose enough for the cross tests, where this side runs under emulation.
        heartbeat_timeout_ns: 1000 * MS,
        failsafe,
        retry_timeout_ns: 400 * MS,
        retries: 5,
        signer,
        require_signing,
    };
    let transport = Endpoint::parse(&format!("udpout:127.0.0.1:{port}"))
        .unwrap()
        .open()
        .unwrap();
    LinkDriver::new(AutopilotLink::new(settings), transport)
}

/// Steps the link until an event matches (returning all events seen), or panics.
fn until(
    driver: &mut LinkDriver,
    clock: &RealClock,
    what: &str,
    done: impl Fn(&LinkEvent) -> bool,
) -> Vec<LinkEvent> {
    let deadline = clock.now_ns() + 15_000 * MS;
    let mut seen = Vec::new();
    while clock.now_ns() < deadline {
        driver.step(clock, Duration::from_millis(10)).unwrap();
        let events = driver.link_mut().take_events();
        let hit = events.iter().any(&done);
        seen.extend(events);
        if hit {
            return seen;
        }
    }
    panic!("no {what} within 15 s; saw {seen:?}");
}

fn waypoints(guard: &mut Guard) -> Vec<Admitted> {
    [(0.0, 0.0), (60.0, 20.0), (120.0, -40.0)]
        .iter()
        .map(|&(e, n)| guard.admit(&Enu { e, n, u: 40.0 }).unwrap())
        .collect()
}

fn check_signing(peer: &Value) {
    let total: u64 = peer["messages"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    let signing = &peer["signing"];
    assert_eq!(signing["good"].as_u64().unwrap(), total, "{peer}");
    assert_eq!(signing["bad"], 0, "{peer}");
    assert_eq!(signing["rejected"], 0, "{peer}");
    assert_eq!(peer["bad_frames"], 0, "{peer}");
    assert!(
        peer["heartbeats_from_halo"].as_u64().unwrap() >= 3,
        "{peer}"
    );
}

fn failsafe_reaction_s(peer: &Value, action: &str) -> f64 {
    let failsafe = peer["failsafe"].as_array().unwrap();
    assert!(
        !failsafe.is_empty(),
        "no failsafe command reached the peer: {peer}"
    );
    assert_eq!(failsafe[0]["action"], action);
    let after = failsafe[0]["after_last_heartbeat_s"].as_f64().unwrap();
    eprintln!("failsafe ({action}) reached the peer {after:.3} s after its last heartbeat");
    // The timeout is 1 s from halo's receipt of the heartbeat, which comes after the peer
    // sent it: never early. Late by at most a step (10 ms) plus scheduling; 2 s is a bound
    // loose enough for the cross tests, where this side runs emulated.
    assert!((1.0..2.0).contains(&after), "{after}");
    after
}

#[test]
fn mission_mode_upload_with_a_dropped_request_hops_and_return_to_launch() {
    let (peer, port) = spawn_peer(&["--key-hex", &hex(&KEY), "--drop-request", "1"]);
    let clock = RealClock::new();
    let mut driver = link(port, CommandMode::Mission, FailsafeAction::ReturnToLaunch);
    let mut guard = guard();
    let items = waypoints(&mut guard);

    until(&mut driver, &clock, "connection", |e| {
        *e == LinkEvent::Health(HealthEvent::Connected)
    });
    driver
        .link_mut()
        .upload_mission(items.clone(), clock.now_ns())
        .unwrap();
    let seen = until(&mut driver, &clock, "upload", |e| {
        matches!(e, LinkEvent::UploadDone | LinkEvent::UploadFailed(_))
    });
    assert!(seen.contains(&LinkEvent::UploadDone), "{seen:?}");

    let hop = |seq: u16| Hop {
        position: items[usize::from(seq)],
        mission_seq: Some(seq),
    };
    driver.link_mut().go_to(hop(1), clock.now_ns()).unwrap();
    until(&mut driver, &clock, "hop ACK", |e| {
        *e == LinkEvent::HopAccepted
    });
    // The peer now falls silent: the failsafe, then recovery.
    until(&mut driver, &clock, "link loss", |e| {
        matches!(e, LinkEvent::Health(HealthEvent::Lost { .. }))
    });
    assert!(driver.link_mut().go_to(hop(2), clock.now_ns()).is_err());
    until(&mut driver, &clock, "failsafe ACK", |e| {
        *e == LinkEvent::FailsafeAcked
    });
    until(&mut driver, &clock, "recovery", |e| {
        matches!(e, LinkEvent::Health(HealthEvent::Recovered { .. }))
    });
    driver.link_mut().go_to(hop(2), clock.now_ns()).unwrap();
    until(&mut driver, &clock, "hop ACK", |e| {
        *e == LinkEvent::HopAccepted
    });
    let stats = driver.link().stats().clone();
    drop(driver);

    let peer = report(peer);
    check_signing(&peer);
    assert_eq!(peer["mission_count"], 3);
    assert_eq!(peer["dropped_request"], 1);
    assert_eq!(
        peer["item_sends"]["0"], 2,
        "item 0 resent after the lost request: {peer}"
    );
    assert_eq!(peer["mission_acked"], true);
    for (k, item) in items.iter().enumerate() {
        let got = &peer["mission_items"][k.to_string()];
        assert_eq!(got[0], item.lat_e7());
        assert_eq!(got[1], item.lon_e7());
        assert_eq!(got[2].as_f64().unwrap(), 40.0);
        assert_eq!(got[3], 3, "MAV_FRAME_GLOBAL_RELATIVE_ALT");
        assert_eq!(got[4], 16, "MAV_CMD_NAV_WAYPOINT");
    }
    assert_eq!(peer["mission_current"], serde_json::json!([1, 2]));
    failsafe_reaction_s(&peer, "rtl");
    assert_eq!(stats.hops_acked, 2);
    assert_eq!(stats.hops_held, 1);
}

#[test]
fn reposition_mode_hops_and_hold_on_link_loss() {
    let (peer, port) = spawn_peer(&["--key-hex", &hex(&KEY)]);
    let clock = RealClock::new();
    let mut driver = link(port, CommandMode::Reposition, FailsafeAction::Hold);
    let mut guard = guard();
    let targets = waypoints(&mut guard);

    until(&mut driver, &clock, "connection", |e| {
        *e == LinkEvent::Health(HealthEvent::Connected)
    });
    let hop = |k: usize| Hop {
        position: targets[k],
        mission_seq: None,
    };
    driver.link_mut().go_to(hop(1), clock.now_ns()).unwrap();
    until(&mut driver, &clock, "hop ACK", |e| {
        *e == LinkEvent::HopAccepted
    });
    until(&mut driver, &clock, "failsafe ACK", |e| {
        *e == LinkEvent::FailsafeAcked
    });
    until(&mut driver, &clock, "recovery", |e| {
        matches!(e, LinkEvent::Health(HealthEvent::Recovered { .. }))
    });
    driver.link_mut().go_to(hop(2), clock.now_ns()).unwrap();
    until(&mut driver, &clock, "hop ACK", |e| {
        *e == LinkEvent::HopAccepted
    });
    let seen_position = driver.link().last_position();
    drop(driver);

    let peer = report(peer);
    check_signing(&peer);
    let repositions = peer["repositions"].as_array().unwrap();
    assert_eq!(repositions.len(), 2, "{peer}");
    for (got, want) in repositions.iter().zip([targets[1], targets[2]]) {
        assert_eq!(got[0], want.lat_e7());
        assert_eq!(got[1], want.lon_e7());
        assert_eq!(got[3], 3, "MAV_FRAME_GLOBAL_RELATIVE_ALT");
    }
    failsafe_reaction_s(&peer, "hold");
    let p = seen_position.expect("GLOBAL_POSITION_INT from the peer");
    assert!((p.lat_deg - 39.9637).abs() < 1e-6 && (p.relative_alt_m - 40.0).abs() < 1e-6);
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `halo sim --mavlink URL` for `seconds` of mission with `config`; its result.json.
fn sim_with_link(config: &Path, url: &str, seconds: &str, dir: &Path) -> Value {
    let out_dir = dir.join("out");
    let out = common::halo(&[
        "sim",
        "--config",
        config.to_str().unwrap(),
        "--time-limit",
        seconds,
        "--no-progress",
        "--no-record",
        "--mavlink",
        url,
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(
        matches!(out.status.code(), Some(0 | 3)),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out_dir.join("result.json")).unwrap()).unwrap()
}

/// `halo sim --mavlink` against the peer: the simulated mission's hops reach the vehicle,
/// signed, inside the world's fence, in the configured mode.
fn sim_drives_the_peer(mode: &str, peer_args: &[&str]) -> (Value, Value) {
    if !common::models_present() {
        return (Value::Null, Value::Null);
    }
    let dir = std::env::temp_dir().join(format!("halo-sim-mavlink-{}-{mode}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let key = dir.join("signing.key");
    std::fs::write(&key, hex(&KEY)).unwrap();
    std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    let config = dir.join("link.toml");
    std::fs::write(
        &config,
        format!(
            "[link]\nmode = \"{mode}\"\nheartbeat_timeout_s = 3.0\n[link.signing]\nkey_file = \"{}\"\nrequire = true\n",
            key.display()
        ),
    )
    .unwrap();
    let key_hex = hex(&KEY);
    // The peer reports itself inside the world unless the caller puts it elsewhere.
    let (lat, lon) = inside_world_e7();
    let mut args = vec![
        "--key-hex",
        key_hex.as_str(),
        "--silence-after",
        "1000000",
        "--duration-s",
        "120",
        "--lat-e7",
        &lat,
        "--lon-e7",
        &lon,
    ];
    args.extend_from_slice(peer_args);
    let (peer, port) = spawn_peer(&args);
    let result = sim_with_link(&config, &format!("udpout:127.0.0.1:{port}"), "12", &dir);
    let peer = report(peer);
    check_signing(&peer);
    let link = result["link"].clone();
    assert_eq!(link["mode"], mode, "{link}");
    assert_eq!(link["inbound"]["bad_signatures"], 0, "{link}");
    assert!(
        link["link"]["autopilot_heartbeats"].as_u64().unwrap() >= 5,
        "{link}"
    );
    // Paced to the wall: 12 s of mission took at least 12 s.
    assert!(result["wall_time_s"].as_f64().unwrap() >= 12.0, "{result}");
    (peer, link)
}

/// 100 m east and north of the default `sim.origin_wgs84` (the world's south-west corner):
/// inside the world, as MAVLink's degrees x 1e7.
fn inside_world_e7() -> (String, String) {
    let frame = halo_tasks::link::LocalFrame::new(halo_tasks::link::Geodetic {
        lat_deg: 39.9496,
        lon_deg: -75.1862,
        alt_m: 10.0,
    });
    let g = frame.to_geodetic(&halo_tasks::link::Enu {
        e: 100.0,
        n: 100.0,
        u: 0.0,
    });
    let e7 = |deg: f64| format!("{}", (deg * 1e7).round() as i64);
    (e7(g.lat_deg), e7(g.lon_deg))
}

/// Near the default `sim.origin_wgs84`: within the world (a few hundred metres).
fn near_origin(lat_e7: &Value, lon_e7: &Value) -> bool {
    let lat = lat_e7.as_f64().unwrap() * 1e-7;
    let lon = lon_e7.as_f64().unwrap() * 1e-7;
    (lat - 39.9496).abs() < 0.01 && (lon + 75.1862).abs() < 0.01
}

#[test]
fn sim_sends_its_hops_as_repositions() {
    let (peer, link) = sim_drives_the_peer("reposition", &[]);
    if peer.is_null() {
        return;
    }
    assert!(link["guard"]["admitted"].as_u64().unwrap() > 0, "{link}");
    let repositions = peer["repositions"].as_array().unwrap();
    assert!(repositions.len() >= 2, "{peer}");
    for r in repositions {
        assert!(near_origin(&r[0], &r[1]), "{r}");
        assert_eq!(r[3], 3, "MAV_FRAME_GLOBAL_RELATIVE_ALT: {r}");
    }
    let acked = link["link"]["hops_acked"].as_u64().unwrap();
    assert!(acked >= 1 && acked <= repositions.len() as u64, "{link}");
}

#[test]
fn sim_uploads_the_grid_graph_and_switches_mission_items() {
    let (peer, link) = sim_drives_the_peer("mission", &["--drop-request", "3"]);
    if peer.is_null() {
        return;
    }
    assert!(link["guard"]["admitted"].as_u64().unwrap() > 0, "{link}");
    let nodes = link["graph_nodes"].as_u64().unwrap();
    assert_eq!(peer["mission_count"], nodes, "{peer}");
    assert_eq!(peer["mission_acked"], true, "{peer}");
    // The peer never asked for item 3: halo timed out and sent item 2 again.
    assert_eq!(peer["item_sends"]["2"], 2, "item 2 resent: {peer}");
    for item in peer["mission_items"].as_object().unwrap().values() {
        assert!(near_origin(&item[0], &item[1]), "{item}");
    }
    let current = peer["mission_current"].as_array().unwrap();
    assert!(!current.is_empty(), "{peer}");
    assert!(
        current.iter().all(|c| c.as_u64().unwrap() < nodes),
        "{peer}"
    );
}

/// A vehicle whose autopilot reports it in another hemisphere (its home elsewhere, the
/// wrong plan, the wrong vehicle) gets no hop: halo holds, and says why.
#[test]
fn sim_holds_its_hops_while_the_vehicle_is_far_from_the_area() {
    // Sydney, the other side of the globe (in the plan's local ENU frame, over 1,000 km).
    let (peer, link) = sim_drives_the_peer(
        "reposition",
        &["--lat-e7", "-338688000", "--lon-e7", "1512093000"],
    );
    if peer.is_null() {
        return;
    }
    assert!(peer["repositions"].as_array().unwrap().is_empty(), "{peer}");
    assert_eq!(link["link"]["hops_sent"], 0, "{link}");
    assert!(
        link["holds"]["far_from_area"].as_u64().unwrap() > 0,
        "{link}"
    );
    assert_eq!(link["held"]["reason"], "far_from_area", "{link}");
    assert!(
        link["held"]["distance_m"].as_f64().unwrap() > 1.0e6,
        "{link}"
    );
}

/// A flood of garbage datagrams at the link while `halo sim --mavlink` runs: every byte is
/// counted and refused, nothing reaches the state machine, no hop goes out (no autopilot was
/// ever heard), and no task of the graph misses a deadline.
#[test]
fn a_garbage_flood_is_counted_and_starves_no_task() {
    if !common::models_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("halo-sim-flood-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("link.toml");
    std::fs::write(
        &config,
        "[link]\nmode = \"reposition\"\n[link.signing]\nenabled = false\n",
    )
    .unwrap();
    // A free port for halo to listen on (taken back at once: a race only with other tests
    // binding ports in the same instant).
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flooder = {
        let stop = std::sync::Arc::clone(&stop);
        std::thread::spawn(move || {
            let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut state = 0x1234_5678_9abc_def0_u64;
            let mut datagram = [0u8; 1024];
            let mut sent = 0u64;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                for b in datagram.iter_mut() {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    *b = state as u8;
                }
                if socket.send_to(&datagram, ("127.0.0.1", port)).is_ok() {
                    sent += 1;
                }
            }
            sent
        })
    };
    let result = sim_with_link(&config, &format!("udpin:127.0.0.1:{port}"), "8", &dir);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let sent = flooder.join().unwrap();
    let link = &result["link"];
    let inbound = &link["inbound"];
    let bytes = inbound["bytes"].as_u64().unwrap();
    assert!(bytes >= 100 * 1024, "{sent} datagrams sent, {inbound}");
    // Noise now and then passes a CRC as a MAVLink 1 frame or one with unknown flags: those
    // are refused as frames, not counted as garbage bytes. None gets through.
    let garbage = inbound["garbage_bytes"].as_u64().unwrap();
    assert!(garbage as f64 >= 0.99 * bytes as f64, "{inbound}");
    assert_eq!(inbound["frames"], 0, "{inbound}");
    assert!(inbound["crc_failures"].as_u64().unwrap() > 0, "{inbound}");
    assert_eq!(link["link"]["hops_sent"], 0, "{link}");
    assert_eq!(link["state"], "connecting", "{link}");
    for task in result["deadlines"]["tasks"].as_array().unwrap() {
        assert_eq!(task["deadline_misses"], 0, "{task}");
        assert_eq!(task["skipped_releases"], 0, "{task}");
    }
    let link_task = result["deadlines"]["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "link")
        .unwrap();
    assert!(
        link_task["completions"].as_u64().unwrap() >= 70,
        "{link_task}"
    );
}

/// The first fix of a replayed sequence, as MAVLink's degrees * 1e7.
fn first_fix_e7(replay: &Path) -> (String, String) {
    let gps = std::fs::read_to_string(replay.join("gps.csv")).unwrap();
    let row: Vec<f64> = gps
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let e7 = |deg: f64| format!("{}", (deg * 1e7).round() as i64);
    (e7(row[1]), e7(row[2]))
}

/// `halo fly` end to end: `halo sim --save-replay` records 40 s of a mission; `halo fly`
/// replays it on the real clock through a tract image encoder and a tract F3DR (tiny ONNX
/// models with the real ones' I/O, written here), maps, plans and sends its hops to the
/// pymavlink vehicle, signed and inside the recorded world's fence.
#[test]
fn fly_replays_a_recorded_sequence_against_the_peer() {
    if !common::models_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("halo-fly-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let replay = dir.join("replay");
    let out = common::halo(&[
        "sim",
        "--time-limit",
        "40",
        "--no-progress",
        "--no-record",
        "--save-replay",
        replay.to_str().unwrap(),
    ]);
    assert!(
        matches!(out.status.code(), Some(0 | 3)),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let frames = std::fs::read_to_string(replay.join("images.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert!(frames >= 15, "{frames} frames recorded");

    let (encoder, vggt) = tiny_models_for_minilm(&dir);
    let key = dir.join("signing.key");
    std::fs::write(&key, hex(&KEY)).unwrap();
    std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    let config = dir.join("fly.toml");
    std::fs::write(
        &config,
        format!(
            "[perception.image_encoder]\nmodel = \"{}\"\n\
             [geometry.model]\nbackend = \"tract\"\n\
             [geometry.model.tract]\nmodel = \"{}\"\nwidth = 64\nheight = 48\n\
             [link]\nmode = \"reposition\"\nheartbeat_timeout_s = 3.0\n\
             [link.signing]\nkey_file = \"{}\"\nrequire = true\n",
            encoder.display(),
            vggt.display(),
            key.display()
        ),
    )
    .unwrap();
    let (lat, lon) = first_fix_e7(&replay);
    let key_hex = hex(&KEY);
    let (peer, port) = spawn_peer(&[
        "--key-hex",
        &key_hex,
        "--silence-after",
        "1000000",
        "--duration-s",
        "120",
        "--idle-exit-s",
        "3",
        "--lat-e7",
        &lat,
        "--lon-e7",
        &lon,
    ]);
    let out_dir = dir.join("out");
    let out = common::halo(&[
        "fly",
        "--config",
        config.to_str().unwrap(),
        "--plan",
        replay.join("area.plan").to_str().unwrap(),
        "--mavlink",
        &format!("udpout:127.0.0.1:{port}"),
        "--task",
        "find a blue car",
        "--replay",
        replay.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let peer = report(peer);
    check_signing(&peer);
    let result: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("result.json")).unwrap())
            .unwrap();
    let f = &result["frames"];
    // On the real clock a camera task released late (CI runs builds beside the tests) takes
    // the newest frame and counts the ones it passed over; none is lost from the count.
    let taken = f["taken"].as_u64().unwrap() as usize;
    let skipped = f["skipped"].as_u64().unwrap() as usize;
    assert!(taken * 2 >= frames, "{result}");
    // The flight ends with the replay, or before it when the planner has nothing left in the
    // fence: the tiny F3DR's depth maps a small patch, and which frames it fused depends on
    // how loaded the machine is (CI ended this way on the cold build's last minutes).
    let tasks = result["tasks"].as_array().unwrap();
    let stop_reason = result["stop_reason"].as_str().unwrap();
    match stop_reason {
        "replay ended" => assert_eq!(taken + skipped, frames, "{result}"),
        "mission complete" => {
            assert!(taken + skipped < frames, "{result}");
            let reason = tasks[0]["reason"].as_str().unwrap();
            assert!(reason.starts_with("exhausted"), "{result}");
        }
        other => panic!("stopped by {other:?}: {result}"),
    }
    assert!(f["perceived"].as_u64().unwrap() >= 10, "{result}");
    assert!(f["reconstructed"].as_u64().unwrap() >= 10, "{result}");
    assert!(f["fused"].as_u64().unwrap() >= 10, "{result}");
    // The task under way when the flight ended is reported with its reason.
    assert_eq!(tasks.len(), 1, "{result}");
    assert_eq!(tasks[0]["text"], "find a blue car", "{result}");
    assert!(result["explored_m2"].as_f64().unwrap() > 0.0, "{result}");
    assert!(
        result["geometry"]["batches"].as_u64().unwrap() >= 2,
        "{result}"
    );
    let link = &result["link"];
    assert_eq!(link["inbound"]["bad_signatures"], 0, "{link}");
    assert!(link["link"]["hops_acked"].as_u64().unwrap() >= 1, "{link}");
    let repositions = peer["repositions"].as_array().unwrap();
    assert!(!repositions.is_empty(), "{peer}");
    for r in repositions {
        assert!(near_origin(&r[0], &r[1]), "{r}");
    }
    let names: Vec<String> = result["deadlines"]["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap().to_owned())
        .collect();
    for task in ["camera", "perceive", "reconstruct", "fuse", "link"] {
        assert!(names.iter().any(|n| n == task), "{names:?}");
    }
    // The flight recorder's log, read back with the `mcap` Python package.
    let log = common::python_peer(
        "read_mcap.py",
        &[out_dir.join("flight.mcap").to_str().unwrap()],
    );
    let topics = log["topics"].as_object().unwrap();
    for (topic, schema) in [
        ("/gps", "foxglove.LocationFix"),
        ("/trajectory", "foxglove.PosesInFrame"),
        ("/map/known", "foxglove.Grid"),
        ("/map/relevancy", "foxglove.Grid"),
        ("/plan/route", "foxglove.GeoJSON"),
        ("/fence", "foxglove.GeoJSON"),
        ("/events", "foxglove.Log"),
        ("/deadlines", "halo.DeadlineReport"),
    ] {
        let t = &topics[topic];
        assert_eq!(t["schema"], schema, "{topic}: {t}");
        assert_eq!(t["decoded"], t["summary_count"], "{topic}: {t}");
        assert!(t["decoded"].as_u64().unwrap() >= 1, "{topic}: {t}");
        assert_eq!(
            t["missing_properties"].as_array().unwrap().len(),
            0,
            "{topic}: {t}"
        );
        assert_eq!(t["bad_grids"], 0, "{topic}: {t}");
    }
    assert!(topics["/gps"]["decoded"].as_u64().unwrap() >= 10, "{log}");
    let last_event = topics["/events"]["last"]["message"].as_str().unwrap();
    assert_eq!(last_event, format!("run ends: {stop_reason}"));
    assert_eq!(
        result["flight_log"]["messages"]["/deadlines"], 1,
        "{result}"
    );

    let plan = std::fs::read_to_string(out_dir.join("route.plan")).unwrap();
    halo_tasks::link::Plan::parse(&plan, Path::new("route.plan")).unwrap();
    assert!(out_dir.join("route.geojson").is_file());

    // The same graph on the virtual clock, without an autopilot: twice the same result.
    let replayed: Vec<Value> = (0..2)
        .map(|k| {
            let out_dir = dir.join(format!("virtual{k}"));
            let out = common::halo(&[
                "fly",
                "--clock",
                "virtual",
                "--config",
                config.to_str().unwrap(),
                "--plan",
                replay.join("area.plan").to_str().unwrap(),
                "--task",
                "find a blue car",
                "--replay",
                replay.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
                "--no-record",
            ]);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(0), "{stderr}");
            let text = std::fs::read_to_string(out_dir.join("result.json")).unwrap();
            without_wall_time(serde_json::from_str(&text).unwrap())
        })
        .collect();
    assert_eq!(replayed[0], replayed[1]);
    let r = &replayed[0];
    assert_eq!(r["clock"], "virtual", "{r}");
    assert!(r["link"].is_null(), "{r}");
    assert_eq!(
        r["frames"]["taken"].as_u64().unwrap() as usize,
        frames,
        "{r}"
    );
    assert_eq!(r["frames"]["skipped"], 0, "{r}");
    assert!(r["frames"]["fused"].as_u64().unwrap() >= 10, "{r}");
    assert_eq!(r["frames"]["failed"], 0, "{r}");
    assert_eq!(r["stop_reason"], "replay ended", "{r}");
}

/// Tiny ONNX models with the real ones' I/O for `halo fly`: an image encoder at the default
/// camera's 640 x 480 with MiniLM's 384-d features, and a 64 x 48 F3DR.
fn tiny_models_for_minilm(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    std::fs::create_dir_all(dir).unwrap();
    let encoder = dir.join("encoder.onnx");
    std::fs::write(
        &encoder,
        halo_tasks::perception::fixtures::tiny_image_encoder_onnx(640, 480, 16, 384),
    )
    .unwrap();
    let vggt = dir.join("vggt.onnx");
    std::fs::write(
        &vggt,
        halo_tasks::perception::fixtures::tiny_vggt_onnx(64, 48, false),
    )
    .unwrap();
    (encoder, vggt)
}

/// A result with what the wall clock decides taken out: the run's wall time, and per task
/// the measured compute and the budget overruns it causes.
fn without_wall_time(mut v: Value) -> Value {
    let o = v.as_object_mut().unwrap();
    o.remove("wall_time_s");
    for task in o["deadlines"]["tasks"].as_array_mut().unwrap() {
        let t = task.as_object_mut().unwrap();
        for key in ["compute", "measured_over_modelled", "budget_overruns"] {
            t.remove(key);
        }
    }
    v
}

/// The mission upload against MAVSDK's MissionRawServer (the `mavsdk` wheel's C library):
/// every item arrives as we sent it, in the frame and with the command we meant.
#[test]
fn mavsdk_receives_the_mission_upload() {
    let (peer, port) = spawn_script("mavsdk_vehicle.py", "mavsdk", &["--duration-s", "30"]);
    let clock = RealClock::new();
    // MAVSDK does not take our signing key: this exchange is unsigned.
    let mut driver = link_with(port, CommandMode::Mission, FailsafeAction::Hold, None);
    let mut guard = guard();
    let items = waypoints(&mut guard);
    until(&mut driver, &clock, "connection", |e| {
        *e == LinkEvent::Health(HealthEvent::Connected)
    });
    driver
        .link_mut()
        .upload_mission(items.clone(), clock.now_ns())
        .unwrap();
    let seen = until(&mut driver, &clock, "upload", |e| {
        matches!(e, LinkEvent::UploadDone | LinkEvent::UploadFailed(_))
    });
    assert!(seen.contains(&LinkEvent::UploadDone), "{seen:?}");
    drop(driver);
    let peer = report(peer);
    let missions = peer["missions"].as_array().unwrap();
    assert_eq!(missions.len(), 1, "{peer}");
    let got = missions[0]["items"].as_array().unwrap();
    assert_eq!(got.len(), items.len(), "{peer}");
    for (k, (got, want)) in got.iter().zip(&items).enumerate() {
        assert_eq!(got["seq"], k, "{got}");
        assert_eq!(got["command"], 16, "MAV_CMD_NAV_WAYPOINT: {got}");
        // MISSION_ITEM_INT carries integer coordinates in the plain frame (the *_INT frames
        // are deprecated).
        assert_eq!(got["frame"], 3, "MAV_FRAME_GLOBAL_RELATIVE_ALT: {got}");
        assert_eq!(got["x"], want.lat_e7(), "{got}");
        assert_eq!(got["y"], want.lon_e7(), "{got}");
        let z = got["z"].as_f64().unwrap();
        assert!((z - f64::from(want.alt_m())).abs() < 1e-3, "{got}");
    }
}

/// `halo fly --camera`: a live GStreamer source (an in-process test pattern) flown against the
/// pymavlink vehicle, which flies towards each hop; frames are fused and hops sent over a
/// healthy link. Then the stream ends: the camera is lost, the hops hold, and the failsafe
/// reaches the vehicle.
#[cfg(feature = "gstreamer")]
#[test]
fn fly_with_a_live_camera_then_lose_it() {
    if !common::models_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("halo-live-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (encoder, vggt) = tiny_models_for_minilm(&dir);
    let config = dir.join("live.toml");
    std::fs::write(
        &config,
        format!(
            "[perception.image_encoder]\nmodel = \"{}\"\n\
             [geometry.model]\nbackend = \"tract\"\n\
             [geometry.model.tract]\nmodel = \"{}\"\nwidth = 64\nheight = 48\n\
             [mapping]\nbackend = \"cpu\"\n\
             [link]\nmode = \"reposition\"\nheartbeat_timeout_s = 3.0\n\
             camera_lost_s = 1.5\ncamera_failsafe_s = 4.0\n\
             [link.signing]\nenabled = false\n",
            encoder.display(),
            vggt.display(),
        ),
    )
    .unwrap();
    // The plan's home is the vehicle's: the fence 300 m around it.
    let origin = Geodetic {
        lat_deg: 39.9637,
        lon_deg: -75.1566,
        alt_m: 10.0,
    };
    let plan = common::write_area_plan(&dir, origin, [-300.0, -300.0], [300.0, 300.0]);
    let (peer, port) = spawn_peer(&[
        "--silence-after",
        "1000000",
        "--duration-s",
        "60",
        "--idle-exit-s",
        "3",
        "--move-mps",
        "6",
        "--lat-e7",
        "399637000",
        "--lon-e7",
        "-751566000",
    ]);
    let out_dir = dir.join("out");
    // 15 s of a moving test pattern at 10 frames a second, then the end of the stream.
    let camera = "videotestsrc is-live=true num-buffers=150 pattern=ball ! \
                  video/x-raw,width=640,height=480,framerate=10/1";
    let out = common::halo(&[
        "fly",
        "--config",
        config.to_str().unwrap(),
        "--plan",
        plan.to_str().unwrap(),
        "--camera",
        camera,
        "--mavlink",
        &format!("udpout:127.0.0.1:{port}"),
        "--task",
        "find a blue car",
        "--duration",
        "23",
        "--out",
        out_dir.to_str().unwrap(),
        "--no-record",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let peer = report(peer);
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("result.json")).unwrap())
            .unwrap();
    let frames = &r["frames"];
    assert!(frames["taken"].as_u64().unwrap() >= 10, "{frames}");
    assert!(frames["fused"].as_u64().unwrap() >= 1, "{frames}");
    assert_eq!(frames["failed"], 0, "{frames}");
    let link = &r["link"];
    assert!(link["link"]["hops_sent"].as_u64().unwrap() >= 1, "{link}");
    assert!(
        link["link"]["autopilot_heartbeats"].as_u64().unwrap() >= 10,
        "{link}"
    );
    let hops = peer["repositions"].as_array().unwrap();
    assert!(!hops.is_empty(), "{peer}");
    eprintln!(
        "live camera: {} frames taken, {} fused, {} hops sent ({} acked), failsafe {}",
        frames["taken"],
        frames["fused"],
        link["link"]["hops_sent"],
        link["link"]["hops_acked"],
        peer["failsafe"]
    );
    // The stream ended at 15 s: lost 1.5 s later, the failsafe (hold) at 4 s.
    assert!(stderr.contains("camera lost"), "{stderr}");
    let failsafe = peer["failsafe"].as_array().unwrap();
    assert!(
        failsafe.iter().any(|f| f["action"] == "hold"),
        "no failsafe hold reached the vehicle: {peer}"
    );
}

/// A camera pipeline that does not parse is refused before anything flies, naming what.
#[cfg(feature = "gstreamer")]
#[test]
fn a_camera_pipeline_that_does_not_parse_is_refused_naming_the_element() {
    let out = common::halo(&[
        "fly",
        "--plan",
        "nowhere.plan",
        "--camera",
        "nosuchcamerasrc ! video/x-raw",
        "--mavlink",
        "udpout:127.0.0.1:9",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("nosuchcamerasrc"), "{stderr}");
}
