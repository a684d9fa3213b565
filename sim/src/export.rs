//! Writes a world for people to look at: a PNG coloured by class (north up, one pixel per
//! texel, shaded by height) with a legend, and a JSON list of the classes and instances.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::SimError;
use crate::figure::draw_text;
use crate::world::World;

/// The files [`write_world`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldFiles {
    pub png: PathBuf,
    pub json: PathBuf,
}

#[derive(Serialize)]
struct ClassRecord {
    id: u8,
    name: &'static str,
    colour: [u8; 3],
    captions: &'static [&'static str],
}

#[derive(Serialize)]
struct InstanceRecord {
    id: u32,
    class: &'static str,
    centroid_m: [f32; 2],
    bbox_min_m: [f32; 2],
    bbox_max_m: [f32; 2],
    area_m2: f32,
    max_height_m: f32,
}

#[derive(Serialize)]
struct WorldRecord {
    world: &'static str,
    seed: u64,
    frame: &'static str,
    size_m: [f32; 2],
    texel_m: f32,
    default_start_m: [f32; 2],
    classes: Vec<ClassRecord>,
    instances: Vec<InstanceRecord>,
}

/// Writes `<kind>_seed<seed>.png` and `<kind>_seed<seed>.json` into `dir` (created if needed).
/// `value` as pretty JSON at `path`, errors naming the file.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), SimError> {
    let text = serde_json::to_string_pretty(value).map_err(|source| SimError::Json {
        path: path.to_owned(),
        source,
    })?;
    std::fs::write(path, text).map_err(|source| SimError::Io {
        path: path.to_owned(),
        source,
    })
}

pub fn write_world(world: &World, dir: &Path) -> Result<WorldFiles, SimError> {
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let stem = format!("{}_seed{}", world.kind(), world.seed());
    let png = dir.join(format!("{stem}.png"));
    let json = dir.join(format!("{stem}.json"));
    render_map(world)
        .save(&png)
        .map_err(|source| SimError::Image {
            path: png.clone(),
            source,
        })?;
    let record = world_record(world);
    let text = serde_json::to_string_pretty(&record).map_err(|source| SimError::Json {
        path: json.clone(),
        source,
    })?;
    std::fs::write(&json, text).map_err(|source| SimError::Io {
        path: json.clone(),
        source,
    })?;
    Ok(WorldFiles { png, json })
}

fn world_record(world: &World) -> WorldRecord {
    let v2 = |v: glam::Vec2| [v.x, v.y];
    WorldRecord {
        world: world.kind().name(),
        seed: world.seed(),
        frame: "x east, y north, metres, origin at the south-west corner",
        size_m: v2(world.bounds().size()),
        texel_m: world.texel_m(),
        default_start_m: v2(world.default_start_xy()),
        classes: world
            .classes_present()
            .into_iter()
            .map(|c| ClassRecord {
                id: c.0,
                name: c.name(),
                colour: c.info().colour,
                captions: c.info().captions,
            })
            .collect(),
        instances: world
            .instances()
            .iter()
            .map(|i| InstanceRecord {
                id: i.id,
                class: i.class_name(),
                centroid_m: v2(i.centroid),
                bbox_min_m: v2(i.bbox_min),
                bbox_max_m: v2(i.bbox_max),
                area_m2: i.area_m2,
                max_height_m: i.max_height_m,
            })
            .collect(),
    }
}

/// The map image: class colours, brighter where higher, with the legend on the right.
pub fn render_map(world: &World) -> image::RgbImage {
    const ROW_PX: u32 = 22;
    const LEGEND_PX: u32 = 300;
    let (w, h) = world.size_texels();
    let classes = world.classes_present();
    let img_h = (h as u32).max(classes.len() as u32 * ROW_PX + 20);
    let mut img =
        image::RgbImage::from_pixel(w as u32 + LEGEND_PX, img_h, image::Rgb([255, 255, 255]));
    let top = world.max_height_m().max(1.0);
    for j in 0..h {
        for i in 0..w {
            let k = j * w + i;
            let class = world.classes()[k];
            let shade = 0.8 + 0.35 * (world.heights()[k].max(0.0) / top);
            let rgb = class
                .info()
                .colour
                .map(|c| (f32::from(c) * shade).min(255.0) as u8);
            // Row 0 of the world is its southern edge; images are drawn north up.
            img.put_pixel(i as u32, (h - 1 - j) as u32, image::Rgb(rgb));
        }
    }
    let x0 = w as u32 + 12;
    for (n, class) in classes.iter().enumerate() {
        let y = 10 + n as u32 * ROW_PX;
        for dy in 0..16 {
            for dx in 0..16 {
                img.put_pixel(x0 + dx, y + dy, image::Rgb(class.info().colour));
            }
        }
        let count = world
            .instances()
            .iter()
            .filter(|i| i.class == *class)
            .count();
        let label = if count > 0 {
            format!("{} {count}", class.name())
        } else {
            class.name().to_owned()
        };
        draw_text(&mut img, (x0 + 24) as i32, y as i32, &label, 16, [0, 0, 0]);
    }
    img
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::world::WorldKind;

    #[test]
    fn writes_png_and_instance_list() {
        let world = World::generate(WorldKind::PolyCity, 3).unwrap();
        let dir = std::env::temp_dir().join(format!("halo-export-{}", std::process::id()));
        let files = write_world(&world, &dir).unwrap();
        let png = image::open(&files.png).unwrap();
        assert_eq!(png.width(), 1120 + 300);
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&files.json).unwrap()).unwrap();
        assert_eq!(json["world"], "polycity");
        assert_eq!(json["seed"], 3);
        let instances = json["instances"].as_array().unwrap();
        assert_eq!(instances.len(), world.instances().len());
        assert!(instances.iter().any(|i| i["class"] == "blue_car"));
        let first = &instances[0];
        for key in ["id", "class", "centroid_m", "bbox_min_m", "bbox_max_m"] {
            assert!(!first[key].is_null(), "{key}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
