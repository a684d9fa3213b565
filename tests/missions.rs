//! Whole missions on the virtual clock: the six Table II missions end within the time limit,
//! and a seed always gives the same run.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use halo_sim::config::SimSetup;
use halo_sim::missions::{TABLE_II, mission};
use halo_sim::run::{MissionResult, RunOptions, run_mission};
use halo_tasks::perception::{MiniLmEncoder, TextEncoder};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The sim profile plus the mission, with model paths anchored at the repository.
fn config_for(name: &str, seed: u64) -> SimSetup {
    let m = mission(name).unwrap();
    let mut toml = format!(
        "[sim]\nworld = \"{}\"\nseed = {seed}\n[mission]\ntasks = [\n",
        m.world.name()
    );
    for t in m.tasks {
        let goals: Vec<String> = t.goals.iter().map(|g| format!("\"{g}\"")).collect();
        toml += &format!(
            "  {{ text = \"{}\", goals = [{}] }},\n",
            t.text,
            goals.join(", ")
        );
    }
    toml += "]\n[mapping]\nbackend = \"cpu\"\n";
    let profile = std::fs::read_to_string(root().join("config/sim.toml")).unwrap();
    let no_files: &[&Path] = &[];
    let mut config =
        SimSetup::load_with_overrides(("config/sim.toml", &profile), no_files, &[("test", &toml)])
            .unwrap();
    let text = &mut config.halo.perception.text_encoder;
    text.model = root().join(&text.model);
    text.tokenizer = root().join(&text.tokenizer);
    text.cache_dir = std::env::temp_dir().join("halo-test-embedding-cache");
    config
}

fn encoder(config: &SimSetup) -> Option<Arc<dyn TextEncoder>> {
    match MiniLmEncoder::load(&config.halo.perception.text_encoder) {
        Ok(e) => Some(Arc::new(e)),
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("SKIPPED: {e} (set CI to make this a failure)");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// Run options with no progress lines.
fn options(mission_name: &str, out_dir: Option<PathBuf>) -> RunOptions {
    RunOptions {
        out_dir,
        mission_name: mission_name.to_owned(),
        progress: None,
        ..RunOptions::default()
    }
}

fn run(name: &str, seed: u64, out: Option<PathBuf>) -> Option<MissionResult> {
    let config = config_for(name, seed);
    let text = encoder(&config)?;
    let options = options(name, out);
    Some(run_mission(&config, text, options).unwrap())
}

#[test]
fn table_ii_missions_end_within_the_time_limit() {
    for name in TABLE_II {
        let Some(r) = run(name, 0, None) else { return };
        let m = mission(name).unwrap();
        eprintln!(
            "{name}: success {} mean CR {:.3} sim {:.0} s wall {:.1} s ({:.0}x)",
            r.success, r.mean_cr, r.sim_time_s, r.wall_time_s, r.realtime_factor
        );
        assert_eq!(
            r.tasks.len(),
            m.tasks.len(),
            "{name}: every task gets a result"
        );
        assert!(r.sim_time_s <= 1801.0, "{name}: ran {} s", r.sim_time_s);
        for t in &r.tasks {
            eprintln!(
                "  {:<40} {} CR {:.3} ({})",
                t.text, t.success, t.cr, t.reason
            );
            assert!(!t.reason.is_empty());
            assert!(t.cr >= 0.0 && t.cr <= 1.0);
            if t.success {
                assert!(t.cr > 0.0, "{name}: a found task has a positive CR");
            }
        }
        assert!(r.frames_fused > 0);
        assert_eq!(r.frames_failed, 0, "{name}: {:?}", r.last_frame_failure);
        assert!(r.deadlines.stop_reason.is_some());
        // Feature memory follows the explored area: D = 384 f16 is 768 bytes a cell.
        assert!(
            r.feature_bytes_per_m2 <= 1024.0,
            "{name}: {:.0} feature bytes per explored m^2",
            r.feature_bytes_per_m2
        );
    }
}

#[test]
fn a_mission_that_cannot_finish_ends_with_a_reason() {
    // PolyCity has no lake: the oracle never fires, and the run must end at the limit.
    let mut config = config_for("polycity-easy", 1);
    config.halo.mission.tasks = vec![halo_tasks::config::TaskConfig {
        text: "find a lake".to_owned(),
        goals: vec!["lake".to_owned()],
    }];
    config.halo.mission.time_limit_s = 60.0;
    let Some(text) = encoder(&config) else { return };
    let options = options("no-lake", None);
    let r = run_mission(&config, text, options).unwrap();
    assert!(!r.success);
    assert_eq!(r.tasks.len(), 1);
    assert!(!r.tasks[0].success);
    assert_eq!(r.tasks[0].cr, 0.0);
    assert!(
        r.tasks[0].reason == "time limit" || r.tasks[0].reason.starts_with("exhausted"),
        "{}",
        r.tasks[0].reason
    );
    assert!(r.sim_time_s <= 62.0, "{}", r.sim_time_s);
    assert!(
        r.feature_bytes_per_m2 <= 1024.0,
        "a short mission holds {:.0} feature bytes per explored m^2",
        r.feature_bytes_per_m2
    );
}

#[test]
fn a_misspelt_goal_class_is_refused_by_name() {
    let mut config = config_for("polycity-easy", 0);
    config.halo.mission.tasks[0].goals = vec!["blue_carr".to_owned()];
    let Some(text) = encoder(&config) else { return };
    let options = options("typo", None);
    let e = run_mission(&config, text, options).unwrap_err().to_string();
    assert!(e.contains("blue_carr"), "{e}");
}

/// result.json without the fields that measure the machine rather than the run.
fn deterministic_part(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("wall_time_s");
    o.remove("realtime_factor");
    for task in o["deadlines"]["tasks"].as_array_mut().unwrap() {
        let t = task.as_object_mut().unwrap();
        t.remove("compute");
        t.remove("budget_overruns");
        t.remove("measured_over_modelled");
    }
    v
}

#[test]
fn the_same_seed_gives_the_same_result() {
    let base = std::env::temp_dir().join(format!("halo-determinism-{}", std::process::id()));
    let (a, b) = (base.join("a"), base.join("b"));
    if run("polycity-easy", 3, Some(a.clone())).is_none() {
        return;
    }
    run("polycity-easy", 3, Some(b.clone())).unwrap();
    let (ra, rb) = (
        deterministic_part(&a.join("result.json")),
        deterministic_part(&b.join("result.json")),
    );
    assert_eq!(ra, rb);
    assert!(a.join("final_map.png").is_file());
    assert!(a.join("task1.png").is_file());
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn a_mission_maps_with_the_learned_geometry() {
    // The same two minutes of a mission, mapped from the renderer's depth and from the
    // learned-geometry pipeline (simulated F3DR, GPS scale, ICP, pose graph).
    let mut truth_config = config_for("polycity-easy", 0);
    truth_config.halo.mission.time_limit_s = 120.0;
    let mut learned_config = truth_config.clone();
    learned_config.halo.mapping.geometry = halo_tasks::config::GeometrySource::F3dr;
    let Some(text) = encoder(&truth_config) else {
        return;
    };
    let run = |config: &SimSetup, name: &str| {
        let options = options(name, None);
        run_mission(config, Arc::clone(&text), options).unwrap()
    };
    let truth = run(&truth_config, "truth-geometry");
    let learned = run(&learned_config, "learned-geometry");
    assert!(truth.geometry.is_none());
    let report = learned.geometry.clone().unwrap();
    eprintln!(
        "truth: {} frames, {:.0} m2; f3dr: {} frames, {:.0} m2, {report:?}",
        truth.frames_fused, truth.explored_m2, learned.frames_fused, learned.explored_m2
    );
    assert!(report.batches >= 3, "{report:?}");
    assert!(
        report.gps_accepted > 0 && report.scale_from_gps > 0,
        "{report:?}"
    );
    // Frames reach the map once their batch ran: at most a batch and a first batch behind.
    assert!(learned.frames_fused > 0);
    assert!(
        learned.frames_fused + 10 >= report.frames,
        "{} fused of {}",
        learned.frames_fused,
        report.frames
    );
    assert!(
        learned.explored_m2 > 0.5 * truth.explored_m2,
        "learned geometry explored {:.0} m2, truth {:.0} m2",
        learned.explored_m2,
        truth.explored_m2
    );
    let reconstruct = learned
        .deadlines
        .tasks
        .iter()
        .find(|t| t.name == "reconstruct")
        .unwrap();
    assert!(reconstruct.completions > 0, "{reconstruct:?}");
    assert_eq!(reconstruct.deadline_misses, 0, "{reconstruct:?}");
    // One graph: with true geometry `reconstruct` is a depth sensor's pass-through, a job per
    // frame that runs no network; with the learned one each batch takes the network's time.
    let passthrough = truth
        .deadlines
        .tasks
        .iter()
        .find(|t| t.name == "reconstruct")
        .unwrap();
    assert!(
        passthrough.completions > 0 && passthrough.completions <= truth.frames_fused,
        "{passthrough:?}"
    );
    assert!(
        passthrough.exec.max_ms < 1.0 && reconstruct.exec.max_ms > 100.0,
        "{passthrough:?} {reconstruct:?}"
    );
}

#[test]
fn a_task_that_begins_at_its_goal_scores_one() {
    // The same goal twice: the second task begins where the first was found, within the goal
    // radius, and is found without leaving.
    let mut config = config_for("polycity-easy", 0);
    let task = config.halo.mission.tasks[0].clone();
    config.halo.mission.tasks = vec![task.clone(), task];
    let Some(text) = encoder(&config) else { return };
    let options = options("twice", None);
    let r = run_mission(&config, text, options).unwrap();
    assert_eq!(r.tasks.len(), 2);
    let (first, second) = (&r.tasks[0], &r.tasks[1]);
    assert!(first.success && !first.started_at_goal, "{first:?}");
    assert!(second.success && second.started_at_goal, "{second:?}");
    assert_eq!(second.optimal_m, 0.0);
    assert_eq!(second.cr, 1.0);
    // The second task rescored the whole map it began with: one relevance job far longer
    // than the per-frame ones.
    let relevance = r
        .deadlines
        .tasks
        .iter()
        .find(|t| t.name == "relevance")
        .unwrap();
    assert!(
        relevance.exec.max_ms > 3.0 * relevance.exec.p50_ms,
        "{:?}",
        relevance.exec
    );
}

#[test]
fn jobs_are_charged_by_the_cost_model_and_late_ones_are_misses() {
    let mut config = config_for("polycity-easy", 0);
    config.halo.mission.time_limit_s = 40.0;
    // Fuse's modelled time per frame is ~13 ms on the dev profile: a 5 ms deadline makes
    // every fuse job late, and nothing else.
    config.halo.runtime.tasks.fuse.deadline_ms = Some(5.0);
    config.halo.runtime.tasks.fuse.budget_ms = Some(5.0);
    let Some(text) = encoder(&config) else { return };
    let r = run_mission(&config, Arc::clone(&text), options("late-fuse", None)).unwrap();
    let task = |r: &MissionResult, name: &str| {
        r.deadlines
            .tasks
            .iter()
            .find(|t| t.name == name)
            .unwrap()
            .clone()
    };
    let fuse = task(&r, "fuse");
    assert!(fuse.completions > 0);
    assert_eq!(fuse.deadline_misses, fuse.completions, "{fuse:?}");
    assert!(fuse.exec.p50_ms > 5.0, "{:?}", fuse.exec);
    for t in &r.deadlines.tasks {
        if t.name != "fuse" {
            assert_eq!(t.deadline_misses, 0, "{}: {t:?}", t.name);
        }
    }
    // Every task that ran was charged some time, and the ratio to what this machine
    // measured is reported.
    for t in &r.deadlines.tasks {
        assert!(t.exec.max_ms > 0.0, "{}: no modelled time", t.name);
        assert!(t.measured_over_modelled.is_some(), "{}", t.name);
    }
    assert_eq!(r.cost_profile, "dev");

    // The Orin profile: the encoder's published 113 ms per 640x480 frame, plus its fixed part.
    config.halo.runtime.tasks.fuse = halo_tasks::config::HaloConfig::default().runtime.tasks.fuse;
    config.halo.runtime.cost_profile = halo_tasks::mission::CostProfile::Orin;
    let r = run_mission(&config, text, options("orin", None)).unwrap();
    let perceive = task(&r, "perceive");
    assert!(
        (perceive.exec.p50_ms - 114.0).abs() < 0.5,
        "{:?}",
        perceive.exec
    );
    assert_eq!(r.cost_profile, "orin");
}

#[test]
fn a_gps_bias_moves_what_the_planner_sees_but_not_the_scores() {
    // Every fix 8 m east of the truth: the map, the planner and the autopilot all live in the
    // estimate's frame, so the vehicle still reaches the goal the oracle sees at its truth.
    let mut config = config_for("polycity-easy", 0);
    config.sim.gps.bias_m = [8.0, 0.0, 0.0];
    let Some(text) = encoder(&config) else { return };
    let r = run_mission(&config, text, options("gps-bias", None)).unwrap();
    let [east, north] = r.estimate_error.mean_m;
    assert!(
        (east - 8.0).abs() < 1.0 && north.abs() < 1.0,
        "{:?}",
        r.estimate_error
    );
    assert!(r.success, "{:?}", r.tasks);
    let task = &r.tasks[0];
    // Scored on the truth: the optimal path from the true start, the true path flown.
    let unbiased = config_for("polycity-easy", 0);
    let text = encoder(&unbiased).unwrap();
    let clean = run_mission(&unbiased, text, options("no-bias", None)).unwrap();
    assert_eq!(task.start_m, clean.tasks[0].start_m);
    assert_eq!(task.optimal_m, clean.tasks[0].optimal_m);
    assert!(task.travelled_m >= task.optimal_m);
    assert!(
        clean.estimate_error.mean_m[0].abs() < 1.0,
        "{:?}",
        clean.estimate_error
    );
}
