//! Render time per frame (the rasterizer beside the ray caster it replaced), world generation
//! time.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use halo_sim::camera::{level_attitude, world_from_body};
use halo_sim::{NadirCamera, World, WorldKind};
use halo_tasks::config::CameraConfig;

fn render(c: &mut Criterion) {
    let camera = NadirCamera::new(&CameraConfig::default()).expect("camera");
    let mut frame = camera.new_frame();
    for kind in [WorldKind::PolyCity, WorldKind::Forest] {
        let world = World::generate(kind, 0).expect("world");
        let centre = world.bounds().size() * 0.5;
        let pose =
            camera.world_from_camera(&world_from_body(centre.extend(40.0), level_attitude(1.57)));
        // A pose near a corner, so part of the view is outside the world.
        let corner = camera.world_from_camera(&world_from_body(
            Vec3::new(15.0, 15.0, 40.0),
            level_attitude(0.3),
        ));
        for (name, pose) in [("centre", pose), ("corner", corner)] {
            c.bench_function(&format!("render_640x480_{kind}_{name}"), |b| {
                b.iter(|| {
                    camera
                        .render(black_box(&world), &pose, 0, &mut frame)
                        .expect("render")
                })
            });
            // The per-pixel ray caster, the renderer before the rasterizer: the baseline.
            c.bench_function(&format!("ray_cast_640x480_{kind}_{name}"), |b| {
                b.iter(|| {
                    camera
                        .render_ray_cast(black_box(&world), &pose, 0, &mut frame)
                        .expect("render")
                })
            });
        }
    }
}

fn generate(c: &mut Criterion) {
    let mut group = c.benchmark_group("generate");
    group.sample_size(10);
    for kind in [WorldKind::PolyCity, WorldKind::Forest] {
        group.bench_function(kind.name(), |b| {
            b.iter(|| World::generate(kind, black_box(7)).expect("world"))
        });
    }
    group.finish();
}

criterion_group!(benches, render, generate);
criterion_main!(benches);
