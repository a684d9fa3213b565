//! The real text encoder against the worlds' captions: the language side of the simulator.
//! Needs the MiniLM model (scripts/fetch-models.sh): fails with that hint when `CI` is set,
//! skips loudly otherwise.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use halo_sim::missions::MISSIONS;
use halo_sim::{ClassId, World, WorldKind};
use halo_tasks::config::TextEncoderConfig;
use halo_tasks::perception::{MiniLmEncoder, TextEncoder, cosine};

fn encoder() -> Option<MiniLmEncoder> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let defaults = TextEncoderConfig::default();
    let config = TextEncoderConfig {
        model: root.join(&defaults.model),
        tokenizer: root.join(&defaults.tokenizer),
        cache_dir: std::env::temp_dir().join("halo-test-embedding-cache"),
        ..defaults
    };
    match MiniLmEncoder::load(&config) {
        Ok(e) => Some(e),
        Err(e) if std::env::var_os("CI").is_none() && !config.model.is_file() => {
            eprintln!("SKIPPED: MiniLM model absent ({e}); set CI to make this a failure");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// Every (class, caption) of the classes present in a world.
fn captions(world: &World) -> Vec<(ClassId, &'static str)> {
    world
        .classes_present()
        .into_iter()
        .flat_map(|c| c.info().captions.iter().map(move |t| (c, *t)))
        .collect()
}

#[test]
fn find_a_blue_car_is_closest_to_the_blue_car_caption() {
    let Some(encoder) = encoder() else { return };
    let world = World::generate(WorldKind::PolyCity, 0).unwrap();
    let task = encoder.embed("find a blue car").unwrap();
    let blue = encoder.embed("a blue car parked on a street").unwrap();
    let blue_score = cosine(&task, &blue);
    let mut runner_up = (f32::MIN, "");
    for (class, caption) in captions(&world) {
        if class.name() == "blue_car" {
            continue;
        }
        let score = cosine(&task, &encoder.embed(caption).unwrap());
        if score > runner_up.0 {
            runner_up = (score, caption);
        }
    }
    println!(
        "find a blue car: blue car {blue_score:.3}, best other {:.3} ({:?})",
        runner_up.0, runner_up.1
    );
    assert!(blue_score > runner_up.0, "{blue_score} vs {runner_up:?}");
}

/// For each mission task, how its goal captions rank among all captions of its world
/// (reported; the goal must beat the world's median caption by a margin).
#[test]
fn mission_tasks_prefer_their_goal_captions() {
    let Some(encoder) = encoder() else { return };
    for kind in [WorldKind::PolyCity, WorldKind::Forest] {
        let world = World::generate(kind, 0).unwrap();
        let all = captions(&world);
        let embedded: Vec<(ClassId, Vec<f32>)> = all
            .iter()
            .map(|(c, t)| (*c, encoder.embed(t).unwrap()))
            .collect();
        for mission in MISSIONS.iter().filter(|m| m.world == kind) {
            for task in mission.tasks {
                let q = encoder.embed(task.text).unwrap();
                let mut scores: Vec<(f32, ClassId)> =
                    embedded.iter().map(|(c, e)| (cosine(&q, e), *c)).collect();
                scores.sort_by(|a, b| b.0.total_cmp(&a.0));
                let rank = scores
                    .iter()
                    .position(|(_, c)| task.goals.contains(&c.name()))
                    .unwrap();
                let goal = scores[rank].0;
                let median = scores[scores.len() / 2].0;
                println!(
                    "{kind} {:?}: goal rank {} of {}, cos {goal:.3}, top {:.3} ({}), median {median:.3}",
                    task.text,
                    rank + 1,
                    scores.len(),
                    scores[0].0,
                    scores[0].1.name()
                );
                assert!(
                    goal > median + 0.1,
                    "{:?}: goal {goal} vs median {median}",
                    task.text
                );
            }
        }
    }
}
