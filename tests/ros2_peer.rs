//! halo on a ROS 2 graph (`--ros2`) against an independent peer: a Cyclone DDS participant
//! in Python (tests/peers/ros2_peer.py) with the ROS 2 message types declared on its side
//! (tests/peers/ros2_msgs.py), and a camera and GPS publisher (tests/peers/ros2_camera.py).
#![cfg(feature = "ros2")]
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use halo_sim::World;
use halo_sim::config::SimSetup;
use serde_json::Value;

/// A domain of this test run's own (100..160, the camera test's 160..220), so runs side by
/// side on one machine never meet.
fn test_domain() -> u16 {
    100 + (std::process::id() % 60) as u16
}

/// Where a blue car stands in PolyCity at seed 0: a mission that starts there finds its
/// first task at once, and halo then waits for the peer's.
fn blue_car_xy() -> [f32; 2] {
    let setup = SimSetup::from_layers(&[("world.toml", "[sim]\nworld = \"polycity\"\nseed = 0\n")])
        .unwrap();
    let world = World::from_config(&setup.sim).unwrap();
    world
        .instances_of("blue_car")
        .next()
        .unwrap()
        .centroid
        .to_array()
}

fn near(a: &Value, b: &Value, tolerance: f64) -> bool {
    let (ax, ay) = (a[0].as_f64().unwrap(), a[1].as_f64().unwrap());
    let (bx, by) = (b[0].as_f64().unwrap(), b[1].as_f64().unwrap());
    (ax - bx).hypot(ay - by) <= tolerance
}

#[test]
fn a_ros2_peer_sees_the_mission_latched_and_gives_it_a_task() {
    if !common::models_present() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("halo-ros2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let domain = test_domain();
    let [x, y] = blue_car_xy();
    let layer = dir.join("ros2.toml");
    std::fs::write(
        &layer,
        format!(
            "[sim]\nstart_xy_m = [{x}, {y}]\n\
             [ros2]\ndomain_id = {domain}\nawait_tasks = true\nlinger_s = 6.0\nmap_period_s = 1.0\n"
        ),
    )
    .unwrap();
    let peer = Command::new("python3")
        .arg(root.join("tests/peers/ros2_peer.py"))
        .args(["--domain", &domain.to_string(), "--task", "find a red car"])
        .args(["--duration-s", "90"])
        .env("PYTHONPATH", root.join(".py-peers"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out_dir = dir.join("out");
    let out = common::halo(&[
        "sim",
        "--world",
        "polycity",
        "--seed",
        "0",
        "--task",
        "find a blue car",
        "--goal",
        "blue_car",
        "--time-limit",
        "15",
        "--config",
        layer.to_str().unwrap(),
        "--no-progress",
        "--no-record",
        "--ros2",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(matches!(out.status.code(), Some(0 | 3)), "{stderr}");
    let peer = peer.wait_with_output().unwrap();
    assert!(
        peer.status.success(),
        "peer: {}\n{}",
        String::from_utf8_lossy(&peer.stderr),
        stderr
    );
    let peer: Value = serde_json::from_slice(&peer.stdout).unwrap();
    eprintln!(
        "task round trip {} s, event latencies {} s, first messages at {}",
        peer["task_ack_round_trip_s"], peer["event_latency_s"], peer["first_received_s"]
    );
    let result: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("result.json")).unwrap())
            .unwrap();

    // Every topic arrived and decoded with the peer's own type declarations.
    for (topic, count) in peer["counts"].as_object().unwrap() {
        assert!(count.as_u64().unwrap() > 0, "nothing on {topic}: {peer}");
    }
    // The grids are the map result.json describes.
    let map = &result["map"];
    for grid in ["known_map", "relevancy_map", "late_known_map"] {
        let g = &peer[grid];
        assert_eq!(g["width"], map["width"], "{grid}: {g}");
        assert_eq!(g["height"], map["height"], "{grid}: {g}");
        assert_eq!(g["resolution"], map["cell_size_m"], "{grid}: {g}");
        assert!(near(&g["origin"], &map["origin_m"], 1e-3), "{grid}: {g}");
        assert_eq!(g["frame_id"], "map");
    }
    assert!(peer["known_map"]["known"].as_u64().unwrap() > 0, "{peer}");
    assert!(
        peer["relevancy_map"]["max"].as_i64().unwrap() <= 100,
        "{peer}"
    );
    // A subscriber that joined after the run got the final, latched map.
    assert_eq!(
        peer["late_known_map"]["known"], peer["known_map"]["known"],
        "{peer}"
    );
    // The pose, TF and the flown path end where the vehicle did (estimate against truth).
    let flown = result["trajectory_m"].as_array().unwrap();
    let end = flown.last().unwrap();
    assert!(
        near(&peer["pose"], end, 10.0),
        "pose {} vs {end}",
        peer["pose"]
    );
    assert!(near(&peer["trajectory_end"], end, 10.0), "{peer}");
    assert_eq!(peer["pose_frame"], "map");
    assert_eq!(peer["tf"], serde_json::json!(["map", "base_link"]));
    // The flown path and the route left are those result.json reports (the estimate's).
    let published = peer["trajectory_length"].as_f64().unwrap();
    let estimated = result["estimated_path_m"].as_f64().unwrap();
    assert!(
        (published - estimated).abs() < 0.01,
        "published {published} m, result {estimated} m"
    );
    let route = peer["route_lengths"].as_array().unwrap();
    let last_route = route.last().unwrap().as_f64().unwrap();
    let route_left = result["route_left_m"].as_f64().unwrap();
    assert!(
        (last_route - route_left).abs() < 0.01,
        "route {last_route} m, result {route_left} m"
    );
    assert!(
        peer["route_lengths"]
            .as_array()
            .unwrap()
            .iter()
            .any(|l| l.as_f64().unwrap() > 1.0),
        "{peer}"
    );
    assert!(peer["clock_s"].as_f64().unwrap() >= 14.0, "{peer}");

    // The peer's task was acknowledged, begun, and scored like the mission file's.
    let events: Vec<String> = peer["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| format!("{}:{}", e["event"].as_str().unwrap(), e["number"]))
        .collect();
    assert_eq!(
        events,
        [
            "task_started:1",
            "task_ended:1",
            "task_queued:2",
            "task_started:2",
            "task_ended:2",
            "run_ended:null",
        ],
        "{peer}"
    );
    let started = &peer["events"][3];
    assert_eq!(started["text"], "find a red car", "{started}");
    let tasks = result["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 2, "{result}");
    assert_eq!(tasks[0]["success"], true, "{}", tasks[0]);
    assert_eq!(tasks[1]["text"], "find a red car");
    assert_eq!(tasks[1]["goals"], serde_json::json!(["red_car"]));
    let ros2 = &result["ros2"];
    assert_eq!(ros2["tasks_received"], 1, "{ros2}");
    assert_eq!(ros2["publish_failures"], 0, "{ros2}");
    assert_eq!(ros2["domain_id"], domain, "{ros2}");
}

/// `halo fly --ros2-camera`'s source against a camera and GPS on the graph: frames of both
/// kinds decode to the peer's pixels with a fix attached; each bad message is counted under
/// its reason, and nothing stops the source.
#[test]
fn the_ros2_camera_takes_frames_and_fixes_and_counts_bad_messages() {
    use halo_onboard::flight::ImageSource;
    use halo_onboard::ros2::RosCamera;
    use halo_runtime::{Clock, RealClock};
    use halo_tasks::config::Ros2Config;

    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if !root.join(".py-peers/cyclonedds").is_dir() && std::env::var_os("CI").is_none() {
        eprintln!("SKIPPED: .py-peers/cyclonedds absent (bash scripts/setup.sh)");
        return;
    }
    let domain = test_domain() + 60;
    let mut config = Ros2Config {
        domain_id: Some(domain),
        ..Ros2Config::default()
    };
    config.camera.image = "/cam/image_raw".to_owned();
    let mut raw = RosCamera::open(&config).unwrap();
    config.camera.image = "/cam/image_raw/compressed".to_owned();
    config.camera.compressed = true;
    config.node_name = "halo_compressed".to_owned();
    let mut compressed = RosCamera::open(&config).unwrap();
    let peer = Command::new("python3")
        .arg(root.join("tests/peers/ros2_camera.py"))
        .args(["--domain", &domain.to_string(), "--seconds", "3"])
        .env("PYTHONPATH", root.join(".py-peers"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let clock = RealClock::new();
    let (mut raw_frames, mut compressed_frames) = (Vec::new(), Vec::new());
    // The camera task's 2 Hz and faster: both sources polled until the peer is done.
    let mut next = 0;
    for _ in 0..400 {
        next += 50_000_000;
        clock.sleep_until(next);
        raw_frames.extend(raw.next_frame(clock.now_ns()).unwrap());
        compressed_frames.extend(compressed.next_frame(clock.now_ns()).unwrap());
        if next > 5_000_000_000 && raw.silent_for_ns(clock.now_ns()).unwrap() > 1_000_000_000 {
            break;
        }
    }
    let peer = peer.wait_with_output().unwrap();
    assert!(
        peer.status.success(),
        "{}",
        String::from_utf8_lossy(&peer.stderr)
    );
    let peer: Value = serde_json::from_slice(&peer.stdout).unwrap();
    let rgb: Vec<u8> = peer["rgb"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as u8)
        .collect();
    for (kind, frames) in [("raw", &raw_frames), ("compressed", &compressed_frames)] {
        assert!(frames.len() >= 5, "{kind}: {} frames", frames.len());
        for f in frames {
            assert_eq!((f.width, f.height), (8, 6), "{kind}");
            assert_eq!(*f.rgb, rgb, "{kind}: the peer's pixels, as RGB");
        }
        assert!(
            frames.iter().filter(|f| f.fix.is_some()).count() >= frames.len() / 2,
            "{kind}"
        );
        let fix = frames.iter().find_map(|f| f.fix).unwrap();
        assert!((fix.lat_deg - 39.95).abs() < 1e-9 && (fix.alt_m - 40.0).abs() < 1e-9);
    }
    let dropped = |c: &RosCamera, why: &str| c.counts().dropped.get(why).copied().unwrap_or(0);
    assert_eq!(dropped(&raw, "encoding yuv422"), 1, "{:?}", raw.counts());
    assert_eq!(dropped(&raw, "size"), 1, "{:?}", raw.counts());
    assert_eq!(dropped(&raw, "no fix"), 1, "{:?}", raw.counts());
    assert_eq!(
        dropped(&compressed, "undecodable jpeg"),
        1,
        "{:?}",
        compressed.counts()
    );
    assert!(raw.counts().frames as usize >= raw_frames.len());
}
