//! halo on a ROS 2 graph (`--ros2`) against an independent peer: a Cyclone DDS participant
//! in Python (tests/peers/ros2_peer.py) with the ROS 2 message types declared on its side.
#![cfg(feature = "ros2")]
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use halo_sim::World;
use halo_sim::config::SimSetup;
use serde_json::Value;

/// A domain of this test run's own, so runs side by side on one machine never meet.
fn test_domain() -> u16 {
    100 + (std::process::id() % 100) as u16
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
