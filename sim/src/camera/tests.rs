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
