//! `halo experiment table2` end to end on a CI-sized protocol: one short mission, every
//! planner; the files it promises, resuming, and shards merging to the same runs.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use common::{halo, models_present, scratch};

fn table2(out: &Path, extra: &[&str]) -> String {
    let missions = scratch(
        "experiment-missions.toml",
        "[[missions]]\nname = \"tiny\"\nbuiltin = \"polycity-easy\"\n",
    );
    let config = scratch("experiment-short.toml", "[mission]\ntime_limit_s = 40.0\n");
    let mut args = vec![
        "experiment",
        "table2",
        "--seeds",
        "1",
        "--starts",
        "1",
        "--missions",
        missions.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let run = halo(&args);
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(run.status.success(), "{stderr}");
    stderr
}

/// runs.jsonl without the one machine-dependent field.
fn runs_without_wall_time(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
    text.lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("wall_time_s");
            v
        })
        .collect()
}

fn is_png(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|b| b.starts_with(b"\x89PNG\r\n\x1a\n"))
}

#[test]
fn a_small_table2_writes_its_tables_and_plots_resumes_and_merges() {
    if !models_present() {
        return;
    }
    let base = std::env::temp_dir().join(format!("halo-experiment-test-{}", std::process::id()));
    let whole: PathBuf = base.join("whole");
    let first = table2(&whole, &["--jobs", "2"]);
    assert!(first.contains("6 computed, 0 resumed, 0 failed"), "{first}");

    let md = std::fs::read_to_string(whole.join("table2.md")).unwrap();
    for heading in [
        "Coverage",
        "Frontier",
        "FUEL",
        "VLFM",
        "HALO",
        "| tiny |",
        "## Language signal before the goal is seen",
        "## HALO against each planner, paired on seed and start point",
    ] {
        assert!(
            md.contains(heading),
            "{heading} missing from table2.md:\n{md}"
        );
    }
    let csv = std::fs::read_to_string(whole.join("table2.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6, "{csv}");
    let runs = runs_without_wall_time(&whole);
    assert_eq!(runs.len(), 6);
    assert!(runs.iter().all(|r| r.get("trajectory_m").is_none()));
    // Every task carries its signal record, its path split into search and approach.
    for r in &runs {
        for t in r["tasks"].as_array().unwrap() {
            let signal = &t["signal"];
            let split =
                signal["search_m"].as_f64().unwrap() + signal["approach_m"].as_f64().unwrap();
            assert!(
                (split - t["travelled_m"].as_f64().unwrap()).abs() < 1e-6,
                "{t}"
            );
        }
    }
    assert!(is_png(&whole.join("cr_bars.png")));
    let svg = std::fs::read_to_string(whole.join("cr_bars.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("Gain (ours)"),
        "{svg}"
    );
    assert!(is_png(&whole.join("trajectories_tiny.png")));

    // Finished runs are not recomputed.
    let again = table2(&whole, &["--jobs", "1"]);
    assert!(again.contains("0 computed, 6 resumed"), "{again}");

    // Two shards on one job each, merged: the same runs as the whole on two jobs.
    let a = base.join("shard0");
    let b = base.join("shard1");
    table2(&a, &["--jobs", "1", "--shard", "0/2"]);
    table2(&b, &["--jobs", "1", "--shard", "1/2"]);
    let merged = base.join("merged");
    let out = halo(&[
        "experiment",
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(runs_without_wall_time(&merged), runs);

    // The oracle ends a task within 30 m of a goal's centre, so at 31 m of its bounds every
    // run that found the blue car passed one.
    // A run stored in two folders (the whole and a shard) counts once.
    let out = halo(&[
        "experiment",
        "passes",
        whole.to_str().unwrap(),
        a.to_str().unwrap(),
        "--classes",
        "blue_car,road",
        "--radius-m",
        "31",
    ]);
    let md = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: Vec<Vec<&str>> = md
        .lines()
        .filter(|l| l.starts_with("| tiny |"))
        .map(|l| l.split('|').map(str::trim).collect())
        .collect();
    assert_eq!(rows.len(), 6, "{md}");
    for row in &rows {
        let planner = row[2];
        assert_eq!(row[3], "1", "{planner}: one run per planner\n{md}");
        let found = runs
            .iter()
            .filter(|r| r["planner"] == planner && r["tasks"][0]["reason"] == "found")
            .count();
        let passing: usize = row[7].parse().unwrap();
        assert!(passing >= found, "{planner}: {passing} < {found}\n{md}");
    }
    let missing = halo(&[
        "experiment",
        "passes",
        base.join("nowhere").to_str().unwrap(),
        "--classes",
        "road",
    ]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no runs/ folder"));
    assert!(
        !base.join("nowhere").exists(),
        "reading must not create the folder"
    );
    for (flag, value) in [("--radius-m", "nan"), ("--classes", "lake_hut")] {
        let mut args = vec!["experiment", "passes", whole.to_str().unwrap(), flag, value];
        if flag != "--classes" {
            args.extend(["--classes", "road"]);
        }
        let bad = halo(&args);
        let stderr = String::from_utf8_lossy(&bad.stderr);
        let named = if flag == "--classes" { value } else { flag };
        assert!(
            !bad.status.success() && stderr.contains(named),
            "{flag} {value}: {stderr}"
        );
    }
    std::fs::remove_dir_all(&base).unwrap();
}
