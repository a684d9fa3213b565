//! `halo sim` and `halo fly` run one mission graph: wired on each platform, the tasks, their
//! timing and the queues are the same, apart from the platforms' own endpoints.

#![allow(clippy::unwrap_used)]

mod common;

use std::sync::Arc;

use halo_onboard::WiredTask;
use halo_onboard::flight::{FlightOptions, ImageSource, SourceFrame, prepare_flight};
use halo_sim::config::SimSetup;
use halo_sim::run::{RunOptions, prepare_mission};
use halo_tasks::link::Geodetic;
use halo_tasks::perception::TextEncoder;
use halo_tasks::perception::fixtures::FlatText;

#[derive(Debug)]
struct NoFrames;

impl ImageSource for NoFrames {
    fn next_frame(&mut self, _now_ns: u64) -> Result<Option<SourceFrame>, halo_tasks::Error> {
        Ok(None)
    }
    fn exhausted(&self) -> bool {
        true
    }
    fn skipped(&self) -> u64 {
        0
    }
}

fn shape(tasks: &[WiredTask]) -> Vec<(&'static str, u64, u64, bool)> {
    let mut shape: Vec<_> = tasks
        .iter()
        .map(|t| {
            (
                t.decl.name,
                t.spec.period_ns,
                t.spec.deadline_ns,
                t.decl.locks_state,
            )
        })
        .collect();
    shape.sort();
    shape
}

#[test]
fn sim_and_fly_wire_the_same_mission_graph() {
    let dir = std::env::temp_dir().join(format!("halo-one-graph-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let layer = common::tiny_models_layer(&dir) + "[link.signing]\nenabled = false\n";
    let setup = SimSetup::from_layers(&[("one-graph.toml", &layer)]).unwrap();
    let config = &setup.halo;
    let origin = Geodetic {
        lat_deg: 39.95,
        lon_deg: -75.19,
        alt_m: 10.0,
    };
    let plan = common::write_area_plan(&dir, origin, [-100.0, -100.0], [100.0, 100.0]);

    let text: Arc<dyn TextEncoder> = Arc::new(FlatText(8));
    let sim = prepare_mission(&setup, Arc::clone(&text), &mut RunOptions::default()).unwrap();
    let mut options = FlightOptions {
        plan,
        mavlink: Some("udpout:127.0.0.1:9".to_owned()),
        ..FlightOptions::default()
    };
    let fly = prepare_flight(config, text, Box::new(NoFrames), &mut options).unwrap();

    // The link is the flight platform's endpoint (the simulator's only with --mavlink).
    let sim_shape = shape(&sim.built.tasks);
    let fly_shape: Vec<_> = shape(&fly.built.tasks)
        .into_iter()
        .filter(|t| t.0 != "link")
        .collect();
    assert_eq!(sim_shape, fly_shape);
    assert!(shape(&fly.built.tasks).iter().any(|t| t.0 == "link"));
    assert_eq!(sim.built.queues, fly.built.queues);
    // Every entry of runtime.tasks but the optional ones (link, record) is wired in both.
    assert_eq!(sim_shape.len(), 10, "{sim_shape:?}");
}

/// The mission's code cannot reach the simulator's truth: neither the algorithms nor the
/// mission graph depend on `halo-sim`, in any dependency table.
#[test]
fn nothing_the_mission_runs_depends_on_the_simulator() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for krate in ["tasks", "onboard", "runtime", "kernels", "wire"] {
        let path = root.join(krate).join("Cargo.toml");
        let manifest: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
        for table in ["dependencies", "dev-dependencies", "build-dependencies"] {
            if let Some(deps) = manifest.get(table).and_then(|t| t.as_table()) {
                assert!(
                    !deps.contains_key("halo-sim"),
                    "{}: {table} names halo-sim",
                    path.display()
                );
            }
        }
    }
}
