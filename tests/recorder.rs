//! The flight recorder through the binary, read back with the `mcap` Python package (not our
//! reader): the expected channels with Foxglove's schemas, counts that match what the run
//! says it wrote, and a log that is finalised when the run is interrupted by SIGINT.
#![allow(clippy::unwrap_used)]

mod common;

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::Stdio;

use common::{halo, halo_command, models_present, python_peer};
use serde_json::Value;

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("halo-recorder-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn read_log(path: &Path) -> Value {
    python_peer("read_mcap.py", &[path.to_str().unwrap()])
}

const EXPECTED: [(&str, &str); 10] = [
    ("/gps", "foxglove.LocationFix"),
    ("/pose/truth", "foxglove.PoseInFrame"),
    ("/pose/estimate", "foxglove.PoseInFrame"),
    ("/trajectory", "foxglove.PosesInFrame"),
    ("/map/known", "foxglove.Grid"),
    ("/map/relevancy", "foxglove.Grid"),
    ("/plan/route", "foxglove.GeoJSON"),
    ("/fence", "foxglove.GeoJSON"),
    ("/events", "foxglove.Log"),
    ("/deadlines", "halo.DeadlineReport"),
];

#[test]
fn a_sim_run_writes_a_log_that_mcap_reads_back() {
    if !models_present() {
        return;
    }
    let dir = scratch_dir("run");
    let log = dir.join("flight.mcap");
    let out = halo(&[
        "sim",
        "--time-limit",
        "30",
        "--no-progress",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.code() == Some(0) || out.status.code() == Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let result: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    let ours = &result["flight_log"];
    assert_eq!(ours["path"], log.to_str().unwrap());
    let report = read_log(&log);
    let topics = &report["topics"];
    for (topic, schema) in EXPECTED {
        let t = &topics[topic];
        assert_eq!(t["schema"], schema, "{topic}: {t}");
        assert_eq!(t["schema_encoding"], "jsonschema", "{topic}");
        assert_eq!(t["message_encoding"], "json", "{topic}");
        assert_eq!(t["decoded"], t["summary_count"], "{topic}");
        assert_eq!(
            t["decoded"], ours["messages"][topic],
            "{topic}: ours and mcap's"
        );
        assert_eq!(
            t["missing_properties"],
            Value::Array(vec![]),
            "{topic}: {t}"
        );
        assert!(t["decoded"].as_u64().unwrap() >= 1, "{topic}");
    }
    assert_eq!(report["channel_count"], EXPECTED.len());
    // Poses at the record task's 5 Hz over 30 s of simulated time.
    let poses = topics["/pose/truth"]["decoded"].as_u64().unwrap();
    assert!((145..=160).contains(&poses), "{poses} poses");
    // The receiver's 5 Hz fixes reach the estimator; the recorder logs the newest one it
    // has not logged at each 5 Hz sample, so at most one per pose.
    let fixes = topics["/gps"]["decoded"].as_u64().unwrap();
    assert!(
        fixes >= 10 && fixes <= poses + 1,
        "{fixes} fixes, {poses} poses"
    );
    let fix = &topics["/gps"]["first"];
    assert!(
        (fix["latitude"].as_f64().unwrap() - 39.9496).abs() < 0.01,
        "{fix}"
    );
    assert!(
        (fix["longitude"].as_f64().unwrap() + 75.1862).abs() < 0.01,
        "{fix}"
    );
    for grid in ["/map/known", "/map/relevancy"] {
        let t = &topics[grid];
        assert_eq!(t["bad_grids"], 0, "{grid}");
        assert!(t["last"]["rows"].as_u64().unwrap() > 10, "{grid}: {t}");
    }
    let deadlines = &topics["/deadlines"]["last"]["report"];
    let tasks: Vec<&str> = deadlines["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    assert!(
        tasks.contains(&"record") && tasks.contains(&"vehicle"),
        "{tasks:?}"
    );
    let fence: Value =
        serde_json::from_str(topics["/fence"]["first"]["geojson"].as_str().unwrap()).unwrap();
    assert_eq!(fence["type"], "FeatureCollection");
}

#[test]
fn an_interrupted_run_still_finalises_its_log() {
    if !models_present() {
        return;
    }
    let dir = scratch_dir("interrupt");
    let log = dir.join("flight.mcap");
    let mut child = halo_command(&[
        "sim",
        "--mission",
        "polycity-hard",
        "--no-progress",
        "--record",
        log.to_str().unwrap(),
    ])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    // Wait until the mission is under way.
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    while !seen.contains("task 1 begins") {
        let mut line = String::new();
        assert!(
            stderr.read_line(&mut line).unwrap() > 0,
            "no task began: {seen}"
        );
        seen += &line;
    }
    let pid = child.id().to_string();
    let signalled = std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap();
    assert!(signalled.success());
    let mut rest = String::new();
    stderr.read_to_string(&mut rest).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{seen}{rest}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("stopped: interrupted"), "{stdout}");
    let report = read_log(&log);
    let topics = &report["topics"];
    assert_eq!(topics["/deadlines"]["decoded"], 1, "{report}");
    let last_event = topics["/events"]["last"]["message"].as_str().unwrap();
    assert_eq!(last_event, "run ends: interrupted");
}
