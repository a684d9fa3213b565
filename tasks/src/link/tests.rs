#![allow(clippy::unwrap_used)]

use std::path::Path;

use super::*;
use crate::planning::atsp::SplitMix64;

/// Degrees per metre near the origin (good to ~1e-3 over a few hundred metres).
const LAT0: f64 = 39.9522;
const LON0: f64 = -75.1932;

fn geo(e: f64, n: f64) -> [f64; 2] {
    let frame = LocalFrame::new(Geodetic {
        lat_deg: LAT0,
        lon_deg: LON0,
        alt_m: 0.0,
    });
    let g = frame.to_geodetic(&Enu { e, n, u: 0.0 });
    [g.lat_deg, g.lon_deg]
}

fn waypoint_item(e: f64, n: f64) -> String {
    let [lat, lon] = geo(e, n);
    format!(
        r#"{{"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": true,
            "params": [0, 0, 0, null, {lat}, {lon}, 40]}}"#
    )
}

fn ring(points: &[(f64, f64)]) -> String {
    let v: Vec<String> = points
        .iter()
        .map(|(e, n)| {
            let [lat, lon] = geo(*e, *n);
            format!("[{lat}, {lon}]")
        })
        .collect();
    format!("[{}]", v.join(", "))
}

/// A 300 x 200 m field, a no-fly square in its middle, waypoints around it.
fn plan_text(waypoints: &[(f64, f64)], extra_item: Option<&str>) -> String {
    let mut items: Vec<String> = waypoints
        .iter()
        .map(|(e, n)| waypoint_item(*e, *n))
        .collect();
    if let Some(item) = extra_item {
        items.push(item.to_owned());
    }
    format!(
        r#"{{"fileType": "Plan", "version": 1,
           "mission": {{"items": [{}], "plannedHomePosition": [{LAT0}, {LON0}, 0]}},
           "geoFence": {{"version": 2, "circles": [], "polygons": [
              {{"inclusion": true, "version": 1, "polygon": {}}},
              {{"inclusion": false, "version": 1, "polygon": {}}}]}}}}"#,
        items.join(", "),
        ring(&[
            (-10.0, -10.0),
            (290.0, -10.0),
            (290.0, 190.0),
            (-10.0, 190.0)
        ]),
        ring(&[(120.0, 60.0), (160.0, 60.0), (160.0, 120.0), (120.0, 120.0)]),
    )
}

/// West and east of the zone (0, 1), then a ring around it, neighbours ~60 m apart.
const AROUND: [(f64, f64); 8] = [
    (60.0, 90.0),
    (220.0, 90.0),
    (140.0, 20.0),
    (140.0, 160.0),
    (80.0, 30.0),
    (200.0, 150.0),
    (200.0, 30.0),
    (80.0, 150.0),
];

fn load(text: &str) -> Result<Plan, crate::Error> {
    Plan::parse(text, Path::new("field.plan"))
}

fn fence_of(plan: &Plan) -> Fence {
    Fence {
        frame: plan.frame,
        inclusion: plan.inclusion.clone(),
        exclusions: plan.exclusions.clone(),
        min_altitude_m: 10.0,
        max_altitude_m: 120.0,
        margin_m: 0.5,
    }
}

#[test]
fn edges_through_a_no_fly_zone_are_dropped_and_routes_go_around() {
    let plan = load(&plan_text(&AROUND, None)).unwrap();
    assert_eq!(plan.waypoints.len(), 8);
    let fence = fence_of(&plan);
    let graph = WaypointGraph::from_plan(&plan, &fence, &GraphRules::default()).unwrap();
    // 60,90 -> 220,90 is 160 m and through the zone: the path goes around it.
    let path = graph.path(0, 1).unwrap();
    assert!(path.len() > 2, "{path:?}");
    let straight = 160.0;
    assert!(graph.path_length_m(0, 1) > straight);
    for pair in path.windows(2) {
        let (a, b) = (graph.nodes()[pair[0]].enu, graph.nodes()[pair[1]].enu);
        assert!((a[0] - b[0]).hypot(a[1] - b[1]) <= 100.0);
        assert!(
            fence.exclusions[0].segment_distance(a, b) >= 5.0,
            "{a:?} {b:?}"
        );
    }
    // Snapping: a planner output near waypoint 3 routes from the node nearest the vehicle.
    let hops = graph.route([58.0, 95.0], [139.0, 163.0]).unwrap();
    assert_eq!(hops.first(), Some(&graph.nodes()[0].enu));
    assert_eq!(hops.last(), Some(&graph.nodes()[3].enu));
}

#[test]
fn an_unconnected_waypoint_is_a_load_error_naming_it() {
    let mut far = AROUND.to_vec();
    far.push((285.0, 5.0));
    let plan = load(&plan_text(&far, None)).unwrap();
    // 88 m from its nearest neighbour: over a 70 m edge limit, every other waypoint is not.
    let rules = GraphRules {
        max_edge_m: 70.0,
        ..GraphRules::default()
    };
    match WaypointGraph::from_plan(&plan, &fence_of(&plan), &rules) {
        Err(crate::Error::Link(crate::LinkError::WaypointGraph(why))) => {
            assert!(why.contains("waypoint 8 (mission.items[8])"), "{why}");
        }
        other => panic!("expected a waypoint graph error, got {other:?}"),
    }
}

#[test]
fn malformed_plans_are_refused_with_the_file_and_field() {
    match load("{ not json") {
        Err(crate::Error::Link(crate::LinkError::Plan { path, .. })) => {
            assert!(path.ends_with("field.plan"), "{}", path.display());
        }
        other => panic!("expected a plan error, got {other:?}"),
    }
    let survey = r#"{"type": "ComplexItem", "complexItemType": "survey"}"#;
    let e = load(&plan_text(&AROUND, Some(survey)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("mission.items[8]") && e.contains("ComplexItem"),
        "{e}"
    );
    let nan = r#"{"type": "SimpleItem", "command": 16, "params": [0, 0, 0, null, 91.5, 0, 40]}"#;
    let e = load(&plan_text(&AROUND, Some(nan)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("mission.items[8]"), "{e}");
    let no_fence = plan_text(&AROUND, None).replace("\"inclusion\": true", "\"inclusion\": false");
    let e = load(&no_fence).unwrap_err().to_string();
    assert!(e.contains("exactly one inclusion fence"), "{e}");
}

#[test]
fn a_grid_graph_fills_the_fence_and_avoids_the_zone() {
    let plan = load(&plan_text(&[], None)).unwrap();
    let fence = fence_of(&plan);
    let graph = WaypointGraph::grid(&fence, 20.0, &GraphRules::default()).unwrap();
    assert!(graph.nodes().len() > 100);
    for n in graph.nodes() {
        assert!(fence.exclusions[0].segment_distance(n.enu, n.enu) >= 5.0);
    }
    let hops = graph.route([0.0, 90.0], [280.0, 90.0]).unwrap();
    assert!(hops.len() > 2);
}

/// Winding number: an implementation independent of the guard's crossing-number test.
fn winding_inside(poly: &Polygon, p: [f64; 2]) -> bool {
    let v = &poly.vertices;
    let mut w = 0i32;
    for i in 0..v.len() {
        let (a, b) = (v[i], v[(i + 1) % v.len()]);
        let side = (b[0] - a[0]) * (p[1] - a[1]) - (p[0] - a[0]) * (b[1] - a[1]);
        if a[1] <= p[1] {
            if b[1] > p[1] && side > 0.0 {
                w += 1;
            }
        } else if b[1] <= p[1] && side < 0.0 {
            w -= 1;
        }
    }
    w != 0
}

/// The solver's fixed-seed generator, for a million reproducible cases.
struct Rng(SplitMix64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0.next()
    }

    fn unit(&mut self) -> f64 {
        self.0.unit()
    }

    /// Mostly plausible planner outputs, with NaN, infinities, huge values and points on or
    /// within a hair of every fence edge mixed in.
    fn planner_value(&mut self, fence: &Fence, axis: usize) -> f64 {
        match self.next() % 10 {
            0 => [
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                1e300,
                -1e300,
                f64::MAX,
            ][(self.next() % 6) as usize],
            1 | 2 => {
                let polys: Vec<&Polygon> = std::iter::once(&fence.inclusion)
                    .chain(fence.exclusions.iter())
                    .collect();
                let poly = polys[(self.next() % polys.len() as u64) as usize];
                let k = (self.next() % poly.vertices.len() as u64) as usize;
                let (a, b) = (
                    poly.vertices[k],
                    poly.vertices[(k + 1) % poly.vertices.len()],
                );
                let t = self.unit();
                let jitter = (self.unit() - 0.5)
                    * 2.0
                    * [0.0, 1e-9, 1e-3, 0.49, 0.51, 3.0][(self.next() % 6) as usize];
                a[axis] + t * (b[axis] - a[axis]) + jitter
            }
            _ => -100.0 + 500.0 * self.unit(),
        }
    }
}

/// A 200 m square field with a no-fly square in its middle, 5 m margins.
fn square_field() -> Fence {
    let square = |lo: f64, hi: f64| Polygon {
        vertices: vec![[lo, lo], [hi, lo], [hi, hi], [lo, hi]],
    };
    Fence {
        frame: LocalFrame::new(Geodetic {
            lat_deg: LAT0,
            lon_deg: LON0,
            alt_m: 0.0,
        }),
        inclusion: square(0.0, 200.0),
        exclusions: vec![square(80.0, 120.0)],
        min_altitude_m: 10.0,
        max_altitude_m: 120.0,
        margin_m: 5.0,
    }
}

#[test]
fn a_vehicle_outside_the_fence_or_far_away_holds_the_hops() {
    let fence = square_field();
    assert_eq!(fence.vehicle_hold(Some([50.0, 50.0]), 1000.0), None);
    assert_eq!(
        fence.vehicle_hold(None, 1000.0),
        Some(VehicleHold::NoPosition)
    );
    assert_eq!(
        fence.vehicle_hold(Some([f64::NAN, 3.0]), 1000.0),
        Some(VehicleHold::NoPosition)
    );
    assert_eq!(
        fence.vehicle_hold(Some([-30.0, 50.0]), 1000.0),
        Some(VehicleHold::OutsideFence { distance_m: 30.0 })
    );
    let Some(VehicleHold::FarFromArea { distance_m }) =
        fence.vehicle_hold(Some([6.0e6, 50.0]), 1000.0)
    else {
        panic!("6,000 km away must be far from the area");
    };
    assert!((distance_m - (6.0e6 - 200.0)).abs() < 1e-3, "{distance_m}");
}

#[test]
fn a_hop_whose_path_crosses_a_no_fly_zone_or_the_fence_is_refused() {
    let fence = square_field();
    let mut guard = Guard::new(fence.clone());
    let at = |e: f64, n: f64| Enu { e, n, u: 40.0 };
    // Around the no-fly square: fine; through it: refused, though both ends are fine.
    assert!(guard.admit_hop([20.0, 20.0], &at(20.0, 180.0)).is_ok());
    assert_eq!(
        guard.admit_hop([20.0, 100.0], &at(180.0, 100.0)),
        Err(Violation::PathEntersExclusion)
    );
    // Grazing the no-fly square inside its margin.
    assert_eq!(
        guard.admit_hop([20.0, 77.0], &at(180.0, 77.0)),
        Err(Violation::PathEntersExclusion)
    );
    // From outside the fence in: refused (the vehicle check holds it earlier anyway).
    assert_eq!(
        guard.admit_hop([-50.0, 50.0], &at(50.0, 50.0)),
        Err(Violation::PathLeavesInclusion)
    );
    assert_eq!(guard.counts().path, 3);
    // A concave fence: an L whose inner corner the straight path would cut.
    let l_shape = Fence {
        inclusion: Polygon {
            vertices: vec![
                [0.0, 0.0],
                [200.0, 0.0],
                [200.0, 60.0],
                [60.0, 60.0],
                [60.0, 200.0],
                [0.0, 200.0],
            ],
        },
        exclusions: Vec::new(),
        ..fence
    };
    let mut guard = Guard::new(l_shape);
    assert_eq!(
        guard.admit_hop([180.0, 30.0], &at(30.0, 180.0)),
        Err(Violation::PathLeavesInclusion)
    );
    assert!(guard.admit_hop([180.0, 30.0], &at(30.0, 30.0)).is_ok());
}

#[test]
fn a_million_random_planner_outputs_send_no_violation() {
    let plan = load(&plan_text(&AROUND, None)).unwrap();
    let fence = fence_of(&plan);
    let graph = WaypointGraph::grid(&fence, 25.0, &GraphRules::default()).unwrap();
    let mut guard = Guard::new(fence.clone());
    let mut rng = Rng(SplitMix64(7));
    // Under instruction-by-instruction emulation (the cross tests) a tenth is enough.
    let cases: u64 = std::env::var("HALO_GUARD_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let mut sent = 0u64;
    for case in 0..cases {
        let p = Enu {
            e: rng.planner_value(&fence, 0),
            n: rng.planner_value(&fence, 1),
            u: match rng.next() % 4 {
                0 => [f64::NAN, -5.0, 9.99, 10.0, 120.0, 120.01, 1e9][(rng.next() % 7) as usize],
                _ => 40.0,
            },
        };
        // Every tenth case goes the whole way: snapped to the graph, each hop guarded.
        let hops: Vec<Enu> = if case % 10 == 0 {
            graph
                .route([0.0, 0.0], [p.e, p.n])
                .unwrap_or_default()
                .into_iter()
                .map(|[e, n]| Enu { e, n, u: p.u })
                .collect()
        } else {
            vec![p]
        };
        // Every third case flies its hops from a random vehicle position: the path is
        // checked too.
        let vehicle =
            (case % 3 == 1).then(|| [rng.planner_value(&fence, 0), rng.planner_value(&fence, 1)]);
        if let Some(v) = vehicle
            && fence.vehicle_hold(Some(v), 1000.0).is_none()
        {
            assert!(winding_inside(&fence.inclusion, v), "{v:?} held nothing");
        }
        for hop in hops {
            let admitted = match vehicle {
                Some(v) => guard.admit_hop(v, &hop),
                None => guard.admit(&hop),
            };
            let Ok(admitted) = admitted else {
                continue;
            };
            sent += 1;
            // Re-derive what went out and check it with independent code.
            let out = fence.frame.to_enu(&Geodetic {
                lat_deg: f64::from(admitted.lat_e7()) * 1e-7,
                lon_deg: f64::from(admitted.lon_e7()) * 1e-7,
                alt_m: 0.0,
            });
            let xy = [out.e, out.n];
            let alt = f64::from(admitted.alt_m());
            assert!(
                winding_inside(&fence.inclusion, xy),
                "sent {xy:?} outside the fence"
            );
            assert!(
                fence.exclusions.iter().all(|x| !winding_inside(x, xy)),
                "sent {xy:?} into a no-fly zone"
            );
            assert!((10.0..=120.0).contains(&alt), "sent altitude {alt}");
            // The straight path from the vehicle, sampled, never leaves the fence nor
            // enters a no-fly zone.
            if let Some(v) = vehicle {
                for k in 0..=32 {
                    let t = f64::from(k) / 32.0;
                    let q = [v[0] + t * (xy[0] - v[0]), v[1] + t * (xy[1] - v[1])];
                    assert!(
                        winding_inside(&fence.inclusion, q),
                        "path {v:?} -> {xy:?} leaves the fence at {q:?}"
                    );
                    assert!(
                        fence.exclusions.iter().all(|x| !winding_inside(x, q)),
                        "path {v:?} -> {xy:?} enters a no-fly zone at {q:?}"
                    );
                }
            }
        }
    }
    let c = guard.counts();
    assert_eq!(c.admitted, sent);
    assert!(
        c.not_finite > 0
            && c.outside_inclusion > 0
            && c.inside_exclusion > 0
            && c.altitude > 0
            && c.path > 0,
        "{c:?}"
    );
    assert!(sent > cases / 10, "the test must also send plenty: {c:?}");
}

#[test]
fn an_exported_plan_reads_back_with_the_same_route_and_fences() {
    let plan = load(&plan_text(&AROUND, None)).unwrap();
    let fence = fence_of(&plan);
    let graph = WaypointGraph::from_plan(&plan, &fence, &GraphRules::default()).unwrap();
    let path = graph.route([60.0, 90.0], [220.0, 90.0]).unwrap();
    let text = super::export::plan_json(&fence, &path, 40.0).to_string();
    let back = load(&text).unwrap();
    assert_eq!(back.waypoints.len(), path.len());
    for (w, p) in back.waypoints.iter().zip(&path) {
        let e = back.horizontal_enu(&w.position);
        assert!(
            (e.e - p[0]).abs() < 1e-3 && (e.n - p[1]).abs() < 1e-3,
            "{e:?} vs {p:?}"
        );
    }
    assert_eq!(back.exclusions.len(), 1);
    for (a, b) in back
        .inclusion
        .vertices
        .iter()
        .zip(&fence.inclusion.vertices)
    {
        assert!((a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3);
    }
    let geo = super::export::geojson(&fence, &path);
    let features = geo["features"].as_array().unwrap();
    assert_eq!(features.len(), 3);
    let ring = features[0]["geometry"]["coordinates"][0]
        .as_array()
        .unwrap();
    assert_eq!(ring.first(), ring.last(), "GeoJSON rings are closed");
    assert!(
        (ring[0][0].as_f64().unwrap() - LON0).abs() < 0.01,
        "longitude first"
    );
}

#[test]
fn a_fence_too_large_for_its_grid_is_refused_before_any_allocation() {
    let mut fence = square_field();
    fence.exclusions.clear();
    // 5 km at 25 m: 40,401 points, over the 2,000 the all-pairs paths take.
    fence.inclusion.vertices = vec![[0.0, 0.0], [5000.0, 0.0], [5000.0, 5000.0], [0.0, 5000.0]];
    let e = WaypointGraph::grid(&fence, 25.0, &GraphRules::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("at most 2000") && e.contains("grid_spacing_m"),
        "{e}"
    );
    // A vertex a degree off (100 km): refused by the point count, before the grid is built.
    fence.inclusion.vertices[2] = [100_000.0, 100_000.0];
    let e = WaypointGraph::grid(&fence, 25.0, &GraphRules::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("far over the 2000 waypoints"), "{e}");
}
