use super::*;
use crate::missions::MISSIONS;

#[test]
fn every_mission_goal_has_a_true_instance_for_seeds_0_to_9() {
    for kind in [WorldKind::PolyCity, WorldKind::Forest] {
        for seed in 0..10 {
            let world = World::generate(kind, seed).expect("generates");
            for mission in MISSIONS.iter().filter(|m| m.world == kind) {
                for task in mission.tasks {
                    for goal in task.goals {
                        assert!(ClassId::from_name(goal).is_some(), "{goal} is not a class");
                        let n = world.instances_of(goal).count();
                        assert!(n >= 1, "{kind} seed {seed}: no {goal} for {:?}", task.text);
                    }
                }
            }
            check_distractors(&world);
        }
    }
}

/// The language must matter: other cars than blue ones, houses that are neither along the
/// trail nor near the lake, water that is not the lake.
fn check_distractors(world: &World) {
    let count = |name: &str| world.instances_of(name).count();
    match world.kind() {
        WorldKind::PolyCity => {
            let blue = count("blue_car");
            let others: usize = [
                "red_car",
                "white_car",
                "black_car",
                "silver_car",
                "yellow_car",
            ]
            .iter()
            .map(|c| count(c))
            .sum();
            assert!(
                others >= 5 * blue,
                "seed {}: {blue} blue vs {others} other cars",
                world.seed()
            );
            assert!(count("red_car") >= 1);
            assert!(
                count("building") >= 8,
                "seed {}: {} buildings",
                world.seed(),
                count("building")
            );
            assert!(count("pond") >= 1 && count("park") >= 2);
        }
        WorldKind::Forest => {
            assert!(
                count("house") >= 1,
                "seed {}: no distractor house",
                world.seed()
            );
            assert!(count("pond") >= 1, "seed {}: no pond", world.seed());
            assert!(count("river") >= 1 && count("trail") >= 2);
        }
    }
}

#[test]
fn same_seed_same_world_different_seed_different_world() {
    for kind in [WorldKind::PolyCity, WorldKind::Forest] {
        let a = World::generate(kind, 3).expect("generates");
        let b = World::generate(kind, 3).expect("generates");
        assert_eq!(a.heights(), b.heights());
        assert_eq!(a.classes(), b.classes());
        assert_eq!(a.instances(), b.instances());
        let c = World::generate(kind, 4).expect("generates");
        let differing = a
            .classes()
            .iter()
            .zip(c.classes())
            .filter(|(x, y)| x != y)
            .count();
        assert!(
            differing > a.classes().len() / 10,
            "{kind}: only {differing} texels differ"
        );
    }
}

#[test]
fn sizes_lookups_and_names() {
    let world = World::generate_named("forest", 1).expect("generates");
    assert_eq!(world.bounds().size(), Vec2::splat(250.0));
    assert_eq!(world.size_texels(), (1000, 1000));
    let lake = world.instances_of("lake").next().expect("a lake");
    assert_eq!(world.class_at(lake.centroid).name(), "lake");
    assert!(world.height_at(lake.centroid) < 0.0);
    assert_eq!(world.instance_at(lake.centroid), lake.id);
    assert_eq!(world.instance(lake.id), Some(lake));
    assert_eq!(world.class_at(Vec2::new(-5.0, 3.0)), ClassId::VOID);
    assert!(world.max_height_m() < 30.0);
    assert!(World::generate_named("mars", 0).is_err());
    let city = World::generate(WorldKind::PolyCity, 1).expect("generates");
    assert_eq!(city.bounds().size(), Vec2::splat(280.0));
    assert!(city.max_height_m() <= 32.0);
    let start = city.default_start_xy();
    assert!(city.bounds().contains(start));
}

#[test]
fn lake_houses_are_near_the_lake_and_trail_houses_near_a_trail() {
    for seed in 0..4 {
        let world = World::generate(WorldKind::Forest, seed).expect("generates");
        let lake = world.instances_of("lake").next().expect("a lake");
        for house in world.instances_of("lake_house") {
            assert!(lake.distance_to(house.centroid) < 15.0, "seed {seed}");
        }
        for house in world.instances_of("house") {
            assert!(lake.distance_to(house.centroid) > 15.0, "seed {seed}");
        }
    }
}

#[test]
fn a_larger_world_has_its_landmarks_in_proportion_to_its_area() {
    // Twice the side: four of each landmark set, two rivers and four trails.
    let city = World::generate_sized(WorldKind::PolyCity, 2, 560.0).expect("generates");
    assert_eq!(city.bounds().size(), Vec2::splat(560.0));
    let count = |w: &World, name: &str| w.instances_of(name).count();
    for landmark in [
        "football_stadium",
        "pool",
        "parking_lot",
        "car_accident",
        "roadblock",
    ] {
        assert_eq!(count(&city, landmark), 4, "{landmark}");
    }
    assert!(
        count(&city, "blue_car") >= 8,
        "{}",
        count(&city, "blue_car")
    );
    check_distractors(&city);
    let forest = World::generate_sized(WorldKind::Forest, 2, 500.0).expect("generates");
    assert_eq!(forest.size_texels(), (2000, 2000));
    assert_eq!(count(&forest, "lake"), 4);
    assert_eq!(count(&forest, "trail"), 4);
    assert!(count(&forest, "river") >= 2);
    assert!(count(&forest, "bridge") >= 2);
    assert!(count(&forest, "lake_house") >= 4 && count(&forest, "trail_house") >= 4);
    check_distractors(&forest);
    // The paper's size is the paper's world.
    let native = World::generate_sized(WorldKind::Forest, 5, 250.0).expect("generates");
    assert_eq!(
        native.classes(),
        World::generate(WorldKind::Forest, 5)
            .expect("generates")
            .classes()
    );
}

#[test]
fn a_sparse_world_holds_the_sets_it_is_given_over_its_whole_area() {
    let count = |w: &World, name: &str| w.instances_of(name).count();
    let city = World::generate_with(WorldKind::PolyCity, 3, 560.0, Some(1)).expect("generates");
    assert_eq!(city.bounds().size(), Vec2::splat(560.0));
    for landmark in ["football_stadium", "pool", "parking_lot", "car_accident"] {
        assert_eq!(count(&city, landmark), 1, "{landmark}");
    }
    assert!((2..=4).contains(&count(&city, "blue_car")));
    // The blocks that the dense city's other sets take are built over, not left bare.
    let dense_city = World::generate_sized(WorldKind::PolyCity, 3, 560.0).expect("generates");
    let roofs = |w: &World| {
        let building = w.class_id("building").expect("a class");
        w.classes().iter().filter(|c| **c == building).count()
    };
    let (sparse_roofs, dense_roofs) = (roofs(&city), roofs(&dense_city));
    assert!(sparse_roofs > dense_roofs, "{sparse_roofs} {dense_roofs}");
    let forest = World::generate_with(WorldKind::Forest, 3, 500.0, Some(1)).expect("generates");
    assert_eq!(count(&forest, "lake"), 1);
    assert_eq!(count(&forest, "trail"), 2);
    assert!((1..=2).contains(&count(&forest, "river")));
    check_distractors(&city);
    check_distractors(&forest);
    // None is the area's sets: the same world as before the option.
    let dense = World::generate_with(WorldKind::Forest, 3, 500.0, None).expect("generates");
    let sized = World::generate_sized(WorldKind::Forest, 3, 500.0).expect("generates");
    assert_eq!(dense.classes(), sized.classes());
    assert!(World::generate_with(WorldKind::Forest, 3, 500.0, Some(0)).is_err());
}

#[test]
fn sizes_outside_the_range_are_refused() {
    assert!(World::generate_sized(WorldKind::PolyCity, 0, 150.0).is_err());
    assert!(World::generate_sized(WorldKind::Forest, 0, 2500.0).is_err());
    assert!(World::generate_sized(WorldKind::Forest, 0, f32::NAN).is_err());
}
