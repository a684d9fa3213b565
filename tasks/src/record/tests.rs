#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use serde_json::{Value, json};

use super::foxglove::{self, CellType, GridLayout};
use super::*;
use crate::link::Geodetic;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("halo-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Topic -> (schema name, messages) as the mcap reader sees the file.
fn read_back(path: &Path) -> (BTreeMap<String, (String, Vec<Value>)>, mcap::Summary) {
    let bytes = std::fs::read(path).unwrap();
    let mut topics: BTreeMap<String, (String, Vec<Value>)> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let schema = message.channel.schema.as_ref().unwrap().name.clone();
        let value: Value = serde_json::from_slice(&message.data).unwrap();
        topics
            .entry(message.channel.topic.clone())
            .or_insert_with(|| (schema, Vec::new()))
            .1
            .push(value);
    }
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    (topics, summary)
}

#[test]
fn messages_come_back_with_their_schemas_and_counts() {
    let path = scratch("roundtrip.mcap");
    let mut recorder = FlightRecorder::create(&path, "halo test").unwrap();
    let origin = Geodetic {
        lat_deg: 39.95,
        lon_deg: -75.19,
        alt_m: 10.0,
    };
    for k in 0..5u64 {
        let fix = foxglove::location_fix(k * 200_000_000, "gps", &origin, 1.5, 3.0);
        recorder
            .write("/gps", Schema::LocationFix, k * 200_000_000, &fix)
            .unwrap();
    }
    let layout = GridLayout {
        frame_id: "world",
        origin_m: [-10.0, -20.0],
        cell_size_m: 0.5,
        columns: 3,
        field: "known",
        cell_type: CellType::Uint8,
    };
    let cells = [0u8, 1, 1, 0, 0, 1];
    recorder
        .write(
            "/map/known",
            Schema::Grid,
            7,
            &foxglove::grid(7, &layout, &cells),
        )
        .unwrap();
    assert_eq!(recorder.counts()["/gps"], 5);
    recorder.finish().unwrap();
    recorder.finish().unwrap();

    let (topics, summary) = read_back(&path);
    let (schema, fixes) = &topics["/gps"];
    assert_eq!(schema, "foxglove.LocationFix");
    assert_eq!(fixes.len(), 5);
    assert_eq!(
        fixes[3]["timestamp"],
        json!({"sec": 0, "nsec": 600_000_000})
    );
    assert_eq!(fixes[0]["position_covariance"][8], json!(9.0));
    let (schema, grids) = &topics["/map/known"];
    assert_eq!(schema, "foxglove.Grid");
    assert_eq!(grids[0]["row_stride"], json!(3));
    use base64::Engine;
    let data = base64::engine::general_purpose::STANDARD
        .decode(grids[0]["data"].as_str().unwrap())
        .unwrap();
    assert_eq!(data, cells);
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, 6);
    assert_eq!(stats.channel_count, 2);
    let schema_text = &summary
        .schemas
        .values()
        .find(|s| s.name == "foxglove.Grid")
        .unwrap()
        .data;
    let schema: Value = serde_json::from_slice(schema_text).unwrap();
    assert!(schema["properties"]["column_count"].is_object());
}

#[test]
fn a_dropped_recorder_still_leaves_a_finished_log() {
    let path = scratch("dropped.mcap");
    {
        let mut recorder = FlightRecorder::create(&path, "halo test").unwrap();
        let event = foxglove::log(1, foxglove::Level::Warning, "test", "about to drop");
        recorder.write("/events", Schema::Log, 1, &event).unwrap();
    }
    let (topics, summary) = read_back(&path);
    assert_eq!(topics["/events"].1[0]["level"], json!(3));
    assert_eq!(summary.stats.unwrap().message_count, 1);
}

#[test]
fn misuse_is_an_error_naming_the_file_not_a_panic() {
    let path = scratch("misuse.mcap");
    let mut recorder = FlightRecorder::create(&path, "halo test").unwrap();
    let at = Geodetic {
        lat_deg: 0.0,
        lon_deg: 0.0,
        alt_m: 0.0,
    };
    let fix = foxglove::location_fix(0, "gps", &at, 1.0, 1.0);
    recorder
        .write("/gps", Schema::LocationFix, 0, &fix)
        .unwrap();
    let wrong = recorder.write("/gps", Schema::Grid, 1, &fix).unwrap_err();
    assert!(wrong.to_string().contains("misuse.mcap"), "{wrong}");
    assert!(
        wrong.to_string().contains("foxglove.LocationFix"),
        "{wrong}"
    );
    recorder.finish().unwrap();
    let late = recorder
        .write("/gps", Schema::LocationFix, 2, &fix)
        .unwrap_err();
    assert!(late.to_string().contains("finished"), "{late}");

    let missing = FlightRecorder::create(Path::new("/proc/no/such/dir/x.mcap"), "t").unwrap_err();
    assert!(missing.to_string().contains("/proc/no/such"), "{missing}");
}
