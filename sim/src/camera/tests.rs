#![allow(clippy::unwrap_used)]

use glam::{Affine3A, Mat3, Vec2, Vec3};
use halo_tasks::config::CameraConfig;

use super::*;
use crate::world::raster::{Paint, Raster};
use crate::world::{ClassId, World};

const GRASS: ClassId = ClassId(1);
const BUILDING: ClassId = ClassId(4);

fn flat_world(size_m: f32) -> Raster {
    let n = (size_m / 0.25) as usize;
    Raster::new(
        n,
        n,
        0.25,
        Paint {
            class: GRASS,
            instance: 0,
            height_m: 0.0,
        },
    )
}

fn nadir_pose(camera: &NadirCamera, at: Vec3) -> Affine3A {
    camera.world_from_camera(&world_from_body(at, level_attitude(0.0)))
}

#[test]
fn nadir_body_from_camera_matches_halo_rows() {
    let r = body_from_camera(90.0);
    let rows = Mat3::from_cols(
        Vec3::new(0.0, -1.0, 0.0),
        Vec3::new(-1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -1.0),
    )
    .transpose();
    assert!(r.abs_diff_eq(rows, 1e-6), "{r:?}");
    assert!((r.determinant() - 1.0).abs() < 1e-6);
}

#[test]
fn flat_ground_at_40_m_gives_depth_40_at_the_principal_point() {
    let camera = NadirCamera::new(&CameraConfig::default()).unwrap();
    let world = World::from_raster(flat_world(200.0));
    let pose = nadir_pose(&camera, Vec3::new(100.0, 100.0, 40.0));
    let mut frame = camera.new_frame();
    camera.render(&world, &pose, 7, &mut frame).unwrap();
    let centre = frame.index(320, 240);
    assert!(
        (frame.depth_m[centre] - 40.0).abs() < 1e-4,
        "{}",
        frame.depth_m[centre]
    );
    // A flat floor under a nadir camera is at 40 m depth in every pixel.
    assert!(frame.depth_m.iter().all(|d| (d - 40.0).abs() < 1e-3));
    assert!(frame.class.iter().all(|c| *c == GRASS));
    assert_eq!(frame.t_ns, 7);
}

#[test]
fn box_of_known_height_gives_the_right_depth() {
    let camera = NadirCamera::new(&CameraConfig::default()).unwrap();
    let mut raster = flat_world(200.0);
    raster.fill_rect(
        Vec2::new(95.0, 95.0),
        Vec2::new(105.0, 105.0),
        Paint {
            class: BUILDING,
            instance: 5,
            height_m: 12.0,
        },
    );
    let world = World::from_raster(raster);
    let pose = nadir_pose(&camera, Vec3::new(100.0, 100.0, 40.0));
    let mut frame = camera.new_frame();
    camera.render(&world, &pose, 0, &mut frame).unwrap();
    let centre = frame.index(320, 240);
    assert!(
        (frame.depth_m[centre] - 28.0).abs() < 1e-4,
        "{}",
        frame.depth_m[centre]
    );
    assert_eq!(frame.class[centre], BUILDING);
    assert_eq!(frame.instance[centre], 5);
    // From beside the box (its west wall faces the camera), every pixel's back-projected point
    // lies on the surface: on a top (z = height there) or on a wall of the box (x or y on its
    // edge, z between 0 and 12).
    let pose = nadir_pose(&camera, Vec3::new(85.0, 100.0, 40.0));
    camera.render(&world, &pose, 0, &mut frame).unwrap();
    let mut walls = 0;
    for v in 0..frame.height {
        for u in 0..frame.width {
            let k = frame.index(u, v);
            let p = camera.back_project(&pose, Vec2::new(u as f32, v as f32), frame.depth_m[k]);
            let on_top = (p.z - world.height_at(p.truncate())).abs() < 1e-3;
            let on_wall = p.z > -1e-3
                && p.z < 12.001
                && [p.x - 95.0, p.x - 105.0, p.y - 95.0, p.y - 105.0]
                    .iter()
                    .any(|e| e.abs() < 1e-3);
            assert!(on_top || on_wall, "pixel ({u}, {v}) -> {p}");
            walls += usize::from(on_wall && !on_top);
        }
    }
    assert!(
        walls > 100,
        "the box walls should be visible off-centre, saw {walls} pixels"
    );
}

#[test]
fn project_then_back_project_returns_the_point() {
    let camera = NadirCamera::new(&CameraConfig::default()).unwrap();
    let body = world_from_body(
        Vec3::new(12.0, -7.0, 41.5),
        Quat::from_euler(glam::EulerRot::ZYX, 0.7, 0.03, -0.02),
    );
    let pose = camera.world_from_camera(&body);
    for p in [
        Vec3::new(12.0, -7.0, 0.0),
        Vec3::new(30.0, 5.0, 3.0),
        Vec3::new(-5.0, -20.0, 10.0),
    ] {
        let (pixel, depth) = camera.project(&pose, p).unwrap();
        let back = camera.back_project(&pose, pixel, depth);
        assert!(back.distance(p) < 1e-3, "{p} -> {pixel} {depth} -> {back}");
    }
    // Nothing behind the camera projects.
    assert!(camera.project(&pose, Vec3::new(12.0, -7.0, 80.0)).is_none());
}

#[test]
fn image_top_points_forward_and_right_points_right() {
    // Heading north (yaw pi/2): forward is north, right is east.
    let camera = NadirCamera::new(&CameraConfig::default()).unwrap();
    let pose = camera.world_from_camera(&world_from_body(
        Vec3::new(0.0, 0.0, 40.0),
        level_attitude(std::f32::consts::FRAC_PI_2),
    ));
    let (north, _) = camera.project(&pose, Vec3::new(0.0, 10.0, 0.0)).unwrap();
    let (east, _) = camera.project(&pose, Vec3::new(10.0, 0.0, 0.0)).unwrap();
    assert!(north.y < 240.0 && (north.x - 320.0).abs() < 1e-3, "{north}");
    assert!(east.x > 320.0 && (east.y - 240.0).abs() < 1e-3, "{east}");
}

#[test]
fn outside_the_world_is_void_ground_and_sizes_are_checked() {
    let camera = NadirCamera::new(&CameraConfig::default()).unwrap();
    let world = World::from_raster(flat_world(20.0));
    let pose = nadir_pose(&camera, Vec3::new(10.0, 10.0, 40.0));
    let mut frame = camera.new_frame();
    camera.render(&world, &pose, 0, &mut frame).unwrap();
    assert_eq!(frame.class[frame.index(320, 240)], GRASS);
    assert_eq!(frame.class[0], ClassId::VOID);
    assert!((frame.depth_m[0] - 40.0).abs() < 1e-3);
    let small = CameraConfig {
        width_px: 64,
        height_px: 48,
        cx_px: 32.0,
        cy_px: 24.0,
        ..CameraConfig::default()
    };
    let mut wrong = NadirCamera::new(&small).unwrap().new_frame();
    assert!(camera.render(&world, &pose, 0, &mut wrong).is_err());
}

#[test]
fn pitched_camera_sees_the_horizon_as_no_hit() {
    let config = CameraConfig {
        pitch_down_deg: 10.0,
        max_range_m: 150.0,
        ..CameraConfig::default()
    };
    let camera = NadirCamera::new(&config).unwrap();
    let world = World::from_raster(flat_world(100.0));
    let pose = nadir_pose(&camera, Vec3::new(50.0, 50.0, 40.0));
    let mut frame = camera.new_frame();
    camera.render(&world, &pose, 0, &mut frame).unwrap();
    assert!(frame.depth_m[frame.index(320, 0)].is_nan());
    let bottom = frame.depth_m[frame.index(320, 479)];
    assert!(bottom.is_finite() && bottom > 40.0, "{bottom}");
}

/// Pixels on which the rasterizer and the ray caster may disagree, as a fraction of the frame,
/// from poses as a flight has them: rays within about a millimetre of a column's edge, where
/// the caster's walk (which steps 1e-4 m into each cell) and the rasterizer's edge tests pick
/// different neighbours (a wall's shading or the next texel's texture). Measured worst over
/// the poses below: 75 of 307,200 pixels (0.024 %), 6 of them with another depth.
const MAX_DIFFERING_PIXELS: f64 = 0.0005;
/// A camera exactly over a texel corner with yaw exactly 0 puts whole lines of pixel rays
/// exactly through columns' corners and edges: every such ray is a tie that rounding decides,
/// differently in each renderer (measured 0.46 %). Flights never hold such poses.
const MAX_DIFFERING_PIXELS_GRID_ALIGNED: f64 = 0.01;
/// Depth agreement where both see the same texel: rounding only (relative).
const DEPTH_RELATIVE_TOLERANCE: f32 = 1e-4;
#[derive(Debug, Default)]
struct Disagreement {
    depth: usize,
    class: usize,
    instance: usize,
    rgb: usize,
    worst_depth_m: f32,
}

fn compare(a: &Frame, b: &Frame) -> Disagreement {
    let mut d = Disagreement::default();
    for k in 0..a.pixel_count() {
        let (x, y) = (a.depth_m[k], b.depth_m[k]);
        let same_depth = (x.is_nan() && y.is_nan())
            || (x - y).abs() <= DEPTH_RELATIVE_TOLERANCE * x.abs().max(y.abs());
        if !same_depth {
            d.depth += 1;
            if x.is_finite() && y.is_finite() {
                d.worst_depth_m = d.worst_depth_m.max((x - y).abs());
            } else {
                d.worst_depth_m = f32::INFINITY;
            }
        }
        d.class += usize::from(a.class[k] != b.class[k]);
        d.instance += usize::from(a.instance[k] != b.instance[k]);
        d.rgb += usize::from(a.rgb[k] != b.rgb[k]);
    }
    d
}

#[test]
fn rasterized_frames_match_the_ray_caster() {
    let camera = NadirCamera::new(&CameraConfig::default()).unwrap();
    let (mut fast, mut reference) = (camera.new_frame(), camera.new_frame());
    let n = fast.pixel_count() as f64;
    let mut worst = 0.0f64;
    for kind in [crate::WorldKind::PolyCity, crate::WorldKind::Forest] {
        let world = World::generate(kind, 1).unwrap();
        let size = world.bounds().size();
        let mut poses = Vec::new();
        for (k, (fx, fy)) in [
            (0.5131, 0.4967),
            (0.1, 0.1),
            (0.9, 0.3),
            (0.3, 0.85),
            (0.02, 0.6),
        ]
        .into_iter()
        .enumerate()
        {
            let at = Vec3::new(size.x * fx, size.y * fy, [40.0, 40.0, 55.0, 45.0, 40.0][k]);
            poses.push(world_from_body(at, level_attitude(0.3 + k as f32 * 1.1)));
        }
        // Roll and pitch as a real airframe has them.
        poses.push(world_from_body(
            Vec3::new(size.x * 0.4, size.y * 0.6, 40.0),
            Quat::from_euler(glam::EulerRot::ZYX, 2.0, 0.05, -0.04),
        ));
        for body in poses {
            let pose = camera.world_from_camera(&body);
            let used = camera.render(&world, &pose, 3, &mut fast).unwrap();
            assert_eq!(used, Renderer::Rasterized, "{kind} at {pose:?}");
            camera
                .render_ray_cast(&world, &pose, 3, &mut reference)
                .unwrap();
            let d = compare(&fast, &reference);
            let differing = d.depth.max(d.class).max(d.instance).max(d.rgb) as f64 / n;
            println!("{kind} at {}: {d:?}", body.translation);
            worst = worst.max(differing);
            assert_eq!(fast.t_ns, 3);
            assert_eq!(fast.world_from_camera, pose);
        }
    }
    println!(
        "rasterizer against ray caster: at most {:.5} of pixels differ",
        worst
    );
    assert!(
        worst <= MAX_DIFFERING_PIXELS,
        "{worst} of the pixels differ"
    );
}

#[test]
fn grid_aligned_poses_differ_only_on_ties() {
    let camera = NadirCamera::new(&CameraConfig::default()).unwrap();
    let (mut fast, mut reference) = (camera.new_frame(), camera.new_frame());
    let n = fast.pixel_count() as f64;
    for kind in [crate::WorldKind::PolyCity, crate::WorldKind::Forest] {
        let world = World::generate(kind, 1).unwrap();
        let centre = world.bounds().size() * 0.5;
        let pose =
            camera.world_from_camera(&world_from_body(centre.extend(40.0), level_attitude(0.0)));
        camera.render(&world, &pose, 0, &mut fast).unwrap();
        camera
            .render_ray_cast(&world, &pose, 0, &mut reference)
            .unwrap();
        let d = compare(&fast, &reference);
        let differing = d.depth.max(d.class).max(d.instance).max(d.rgb) as f64 / n;
        println!("{kind}, grid-aligned: {d:?}");
        assert!(
            differing <= MAX_DIFFERING_PIXELS_GRID_ALIGNED,
            "{kind}: {d:?}"
        );
    }
}

#[test]
fn poses_the_rasterizer_does_not_take_are_ray_cast() {
    let mut raster = flat_world(100.0);
    raster.fill_rect(
        Vec2::new(40.0, 40.0),
        Vec2::new(60.0, 60.0),
        Paint {
            class: BUILDING,
            instance: 2,
            height_m: 30.0,
        },
    );
    let world = World::from_raster(raster);
    let nadir = NadirCamera::new(&CameraConfig::default()).unwrap();
    let mut frame = nadir.new_frame();
    let mut reference = nadir.new_frame();
    let cases = [
        ("below the roof", Vec3::new(20.0, 50.0, 25.0)),
        ("outside the world", Vec3::new(-10.0, 50.0, 40.0)),
    ];
    for (what, at) in cases {
        let camera = &nadir;
        let pose = nadir_pose(camera, at);
        let used = camera.render(&world, &pose, 0, &mut frame).unwrap();
        assert_eq!(used, Renderer::RayCast, "{what}");
        camera
            .render_ray_cast(&world, &pose, 0, &mut reference)
            .unwrap();
        assert_eq!(compare(&frame, &reference).depth, 0, "{what}");
    }
    let pitched = NadirCamera::new(&CameraConfig {
        pitch_down_deg: 10.0,
        max_range_m: 150.0,
        ..CameraConfig::default()
    })
    .unwrap();
    let pose = nadir_pose(&pitched, Vec3::new(20.0, 50.0, 40.0));
    let used = pitched.render(&world, &pose, 0, &mut frame).unwrap();
    assert_eq!(used, Renderer::RayCast, "sees the horizon");
    // From above the roof, looking down: rasterized, and the roof and its walls match.
    let pose = nadir_pose(&nadir, Vec3::new(35.3, 44.1, 40.0));
    assert_eq!(
        nadir.render(&world, &pose, 0, &mut frame).unwrap(),
        Renderer::Rasterized
    );
    nadir
        .render_ray_cast(&world, &pose, 0, &mut reference)
        .unwrap();
    let d = compare(&frame, &reference);
    // Not the colour: with yaw 0 a column of pixels lies 0.07 mm from a texel row's edge, where
    // the caster's 1e-4 m step picks the next row's texture.
    assert!(d.depth + d.class + d.instance < 20, "{d:?}");
}
