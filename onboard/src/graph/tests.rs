#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};

use halo_kernels::GridGeometry;
use halo_runtime::VirtualScheduler;
use halo_tasks::config::HaloConfig;
use halo_tasks::geometry::GeometryReport;
use halo_tasks::mission::{MapCore, Termination};
use halo_tasks::perception::PatchFeatures;
use halo_tasks::perception::fixtures::FlatText;

use super::*;
use crate::{Camera, Captured, Endpoints, GeometrySource, MissionState, OnboardError};
use crate::{Perception, Platform, Reconstructed, Vehicle};

/// A platform with nothing to see: only the wiring is under test.
struct Bare;

impl Platform for Bare {
    type Frame = ();
    type Error = OnboardError;
    fn begin_task(
        &mut self,
        _: usize,
        _: &str,
        _: u64,
    ) -> Result<Option<Box<dyn Termination>>, OnboardError> {
        Ok(None)
    }
    fn end_task(&mut self, _: usize, _: bool, _: &str, _: u64, _: &MapCore) {}
}

struct NoCamera;
impl Camera<Bare> for NoCamera {
    fn capture(
        &mut self,
        _: &Mutex<MissionState<Bare>>,
        _: u64,
    ) -> Result<Option<Captured<()>>, OnboardError> {
        Ok(None)
    }
}
struct NoPerception;
impl Perception<Bare> for NoPerception {
    fn input_pixels(&self, _: &Captured<()>) -> f64 {
        0.0
    }
    fn encode(&mut self, _: &Captured<()>, _: &mut PatchFeatures) -> Result<(), OnboardError> {
        Ok(())
    }
}
struct NoGeometry;
impl GeometrySource<Bare> for NoGeometry {
    fn push(&mut self, _: Captured<()>, _: PatchFeatures) -> Result<Reconstructed, OnboardError> {
        Ok(Reconstructed::default())
    }
    fn report(&self) -> Option<GeometryReport> {
        None
    }
    fn needs_motion_to_start(&self) -> bool {
        false
    }
}
struct Still;
impl Vehicle<Bare> for Still {
    fn step(&mut self, s: &mut MissionState<Bare>, _: u64, _: u64) -> Result<(), OnboardError> {
        s.set_position([0.0, 0.0]);
        Ok(())
    }
}

fn state(config: &HaloConfig) -> Arc<Mutex<MissionState<Bare>>> {
    Arc::new(Mutex::new(mission(config)))
}

fn grid() -> GridGeometry {
    GridGeometry {
        origin_x: -50.0,
        origin_y: -50.0,
        cell_size: 1.0,
        width: 100,
        height: 100,
    }
}

fn mission(config: &HaloConfig) -> MissionState<Bare> {
    let core = MapCore::for_grid(config, grid(), 64 * 48, &FlatText(4)).unwrap();
    MissionState::new(
        config.clone(),
        core,
        Arc::new(FlatText(4)),
        vec!["find a car".to_owned()],
        Bare,
    )
}

/// A bridge that gives the mission one task on its first job, as a ROS 2 node would.
struct GivesOneTask;

impl crate::Bridge<Bare> for GivesOneTask {
    fn step(&mut self, s: &mut MissionState<Bare>, now_ns: u64) -> Result<(), OnboardError> {
        if s.tasks().len() == 1 {
            s.queue_task("find the pool", now_ns)?;
        }
        Ok(())
    }
    fn finish(&mut self, _: &MissionState<Bare>, _: u64, _: &str) {}
    fn report(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
}

fn wire(config: &HaloConfig, recorder: bool) -> Built<Bare> {
    wire_on(config, &state(config), recorder)
}

/// The graph on `state`, with the optional endpoints (recorder, bridge) or without.
fn wire_on(
    config: &HaloConfig,
    state: &Arc<Mutex<MissionState<Bare>>>,
    optional: bool,
) -> Built<Bare> {
    let dir = std::env::temp_dir().join(format!("halo-graph-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fence = halo_tasks::link::Fence {
        frame: halo_tasks::link::LocalFrame::new(halo_tasks::link::Geodetic {
            lat_deg: 39.95,
            lon_deg: -75.19,
            alt_m: 10.0,
        }),
        inclusion: halo_tasks::link::Polygon {
            vertices: vec![[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]],
        },
        exclusions: Vec::new(),
        min_altitude_m: 10.0,
        max_altitude_m: 120.0,
        margin_m: 5.0,
    };
    let recorder = optional
        .then(|| crate::MissionLog::create(&dir.join("graph.mcap"), "test", &fence, 1.0).unwrap());
    let endpoints = Endpoints {
        camera: Box::new(NoCamera),
        perception: Box::new(NoPerception),
        geometry: Box::new(NoGeometry),
        vehicle: Box::new(Still),
        link: None,
        recorder,
        bridge: optional.then(|| Box::new(GivesOneTask) as Box<dyn crate::Bridge<Bare>>),
        progress: None,
        interrupt: None,
    };
    build(config, state, &Arc::new(Mutex::new(None)), endpoints).unwrap()
}

#[test]
fn every_declared_task_is_wired_once_with_its_configured_timing() {
    let config = HaloConfig::default();
    let built = wire(&config, true);
    let names: Vec<&str> = built.tasks.iter().map(|t| t.decl.name).collect();
    let unique: BTreeSet<&str> = names.iter().copied().collect();
    assert_eq!(names.len(), unique.len(), "{names:?}");
    // Everything but the link, which this platform lacks.
    let expected: BTreeSet<&str> = MISSION_GRAPH
        .iter()
        .map(|t| t.name)
        .filter(|n| *n != "link")
        .collect();
    assert_eq!(unique, expected);
    for t in &built.tasks {
        let timing = build::timing_of(&config.runtime.tasks, t.decl.name).unwrap();
        assert_eq!(
            t.spec,
            timing.to_spec(t.decl.name).unwrap(),
            "{}",
            t.decl.name
        );
        assert_eq!(
            t.spec.is_event(),
            t.decl.release == Release::Event,
            "{}",
            t.decl.name
        );
    }
    // Without the optional endpoints, only the optional tasks go.
    let bare = wire(&config, false);
    let bare: BTreeSet<&str> = bare.tasks.iter().map(|t| t.decl.name).collect();
    let missing: Vec<&str> = expected.difference(&bare).copied().collect();
    assert_eq!(missing, ["record", "ros2"]);
}

#[test]
fn the_bridge_task_runs_and_its_task_is_queued() {
    let config = HaloConfig::default();
    let shared = state(&config);
    let built = wire_on(&config, &shared, true);
    let mut scheduler = VirtualScheduler::new(built.graph, 2);
    let report = scheduler.run_until(1_000_000_000);
    let ros2 = report.tasks.iter().find(|t| t.name == "ros2").unwrap();
    assert!(ros2.completions >= 9, "10 Hz: {ros2:?}");
    let s = shared.lock().unwrap();
    assert_eq!(s.tasks(), ["find a car", "find the pool"]);
    assert_eq!(s.task(), Some("find a car"), "queued behind the open task");
}

#[test]
fn a_task_is_refused_when_empty_or_late_and_begun_at_once_when_awaited() {
    let config = HaloConfig::default();
    let mut s = mission(&config).with_await_tasks(true);
    assert_eq!(
        s.queue_task("  ", 0).unwrap(),
        crate::TaskQueued::Refused("an empty task".to_owned())
    );
    // Awaiting: the first task ends, the mission waits; a new task begins at once.
    s.start_task(0, 0).unwrap();
    s.end_task(true, "found", 1).unwrap();
    assert_eq!(
        (s.task(), &s.finished),
        (None, &None),
        "waiting, not finished"
    );
    assert_eq!(
        s.queue_task("find the pool", 2).unwrap(),
        crate::TaskQueued::Started { number: 2 }
    );
    assert_eq!(s.task(), Some("find the pool"));
    // Once the mission has ended, nothing more is taken.
    s.finished = Some("time limit".to_owned());
    assert!(matches!(
        s.queue_task("find a bench", 3).unwrap(),
        crate::TaskQueued::Refused(_)
    ));
}

#[test]
fn a_task_found_by_a_job_released_before_it_began_ends_when_it_began() {
    let config = HaloConfig::default();
    let mut s = mission(&config);
    s.start_task(0, 0).unwrap();
    s.queue_task("find the pool", 0).unwrap();
    s.end_task(true, "found", 5_000).unwrap();
    // The relevance job released at 4,000 ns sees task 2's goal after task 1 ended.
    s.end_task(true, "found", 4_000).unwrap();
    let task_2 = &s.results[1];
    assert_eq!((task_2.started_s, task_2.ended_s), (5e-6, 5e-6));
}

#[test]
fn every_runtime_task_entry_is_a_declared_task() {
    // `runtime.tasks` as the config file spells it: each key names a task of the graph.
    let tasks = serde_json::to_value(&HaloConfig::default().runtime.tasks).unwrap();
    let keys: BTreeSet<String> = tasks.as_object().unwrap().keys().cloned().collect();
    let listed: BTreeSet<String> = HaloConfig::default()
        .runtime
        .tasks
        .all()
        .iter()
        .map(|(n, _)| (*n).to_owned())
        .collect();
    assert_eq!(keys, listed, "SystemTasks::all lists every key");
    let declared: BTreeSet<String> = MISSION_GRAPH.iter().map(|t| t.name.to_owned()).collect();
    assert_eq!(keys, declared);
}

#[test]
fn the_declared_graph_is_connected_and_each_queue_has_one_writer_and_one_reader() {
    for q in ["frames", "perceived", "observations"] {
        let writers = MISSION_GRAPH.iter().filter(|t| t.output == Some(q)).count();
        let readers = MISSION_GRAPH.iter().filter(|t| t.input == Some(q)).count();
        assert_eq!((writers, readers), (1, 1), "{q}");
    }
    for t in MISSION_GRAPH.iter().filter(|t| t.release == Release::Event) {
        let released =
            t.input.is_some() || MISSION_GRAPH.iter().any(|u| u.releases.contains(&t.name));
        assert!(released, "nothing releases {}", t.name);
    }
    for t in &MISSION_GRAPH {
        for r in t.releases {
            let target = decl(r).unwrap();
            assert_eq!(target.release, Release::Event, "{} releases {r}", t.name);
        }
    }
    // The reconstructor's batches take seconds onboard: it never holds the shared state.
    assert!(!decl("reconstruct").unwrap().locks_state);
}

#[test]
fn a_bare_mission_runs_on_the_virtual_clock_to_its_time_limit() {
    let config = HaloConfig::default();
    let built = wire(&config, false);
    let mut scheduler = VirtualScheduler::new(built.graph, 2);
    let report = scheduler.run_until(3_000_000_000);
    let vehicle = report.tasks.iter().find(|t| t.name == "vehicle").unwrap();
    assert!(vehicle.completions >= 20, "{vehicle:?}");
    assert_eq!(report.total_misses(), 0);
}

/// A text encoder that knows every word but "lakeshore" and keeps the texts it is asked.
#[derive(Default)]
struct Listening(Mutex<Vec<String>>);

impl halo_tasks::perception::TextEncoder for Listening {
    fn dim(&self) -> usize {
        4
    }
    fn model_id(&self) -> &str {
        "listening"
    }
    fn knows_word(&self, word: &str) -> bool {
        word != "lakeshore"
    }
    fn embed(&self, text: &str) -> Result<Vec<f32>, halo_tasks::Error> {
        self.0.lock().unwrap().push(text.to_owned());
        halo_tasks::perception::TextEncoder::embed(&FlatText(4), text)
    }
}

#[test]
fn the_encoder_is_asked_a_compound_it_lacks_as_two_words_unless_told_not_to() {
    for (split, asked) in [
        (true, "house on the lake shore"),
        (false, "house on the lakeshore"),
    ] {
        let mut config = HaloConfig::default();
        config.perception.relevancy.split_compounds = split;
        let core = MapCore::for_grid(&config, grid(), 64, &FlatText(4)).unwrap();
        let listening = Arc::new(Listening::default());
        let mut s = MissionState::new(
            config.clone(),
            core,
            listening.clone(),
            vec!["house on the lakeshore".to_owned()],
            Bare,
        );
        s.start_task(0, 0).unwrap();
        assert_eq!(
            *listening.0.lock().unwrap(),
            [asked],
            "split_compounds = {split}"
        );
        // The mission keeps the user's words: only the encoder is asked otherwise.
        assert_eq!(s.task(), Some("house on the lakeshore"));
    }
}
