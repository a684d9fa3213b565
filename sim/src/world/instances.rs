//! Instances found in a painted raster: class, centroid, bounding box, area.

use glam::Vec2;

use super::classes::ClassId;
use super::raster::Raster;

/// One object of the world (a car, a house, the lake, ...), as it ended up after painting.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    pub id: u32,
    pub class: ClassId,
    /// Mean position of its texels (x east, y north), metres.
    pub centroid: Vec2,
    /// Axis-aligned bounds of its texels, metres.
    pub bbox_min: Vec2,
    pub bbox_max: Vec2,
    pub area_m2: f32,
    pub max_height_m: f32,
}

impl Instance {
    pub fn class_name(&self) -> &'static str {
        self.class.name()
    }

    /// Horizontal distance from `p` to the instance's bounding box (0 inside).
    pub fn distance_to(&self, p: Vec2) -> f32 {
        (p.clamp(self.bbox_min, self.bbox_max) - p).length()
    }
}

/// One pass over the raster; instances painted over entirely are dropped.
pub(super) fn collect(raster: &Raster, instance_classes: &[ClassId]) -> Vec<Instance> {
    #[derive(Clone, Copy)]
    struct Acc {
        n: u64,
        sum: (f64, f64),
        lo: (usize, usize),
        hi: (usize, usize),
        top: f32,
    }
    let empty = Acc {
        n: 0,
        sum: (0.0, 0.0),
        lo: (usize::MAX, usize::MAX),
        hi: (0, 0),
        top: f32::MIN,
    };
    let mut acc = vec![empty; instance_classes.len()];
    for j in 0..raster.height {
        for i in 0..raster.width {
            let k = j * raster.width + i;
            let id = raster.instance[k] as usize;
            if id == 0 || id >= acc.len() {
                continue;
            }
            let a = &mut acc[id];
            a.n += 1;
            a.sum.0 += i as f64;
            a.sum.1 += j as f64;
            a.lo = (a.lo.0.min(i), a.lo.1.min(j));
            a.hi = (a.hi.0.max(i), a.hi.1.max(j));
            a.top = a.top.max(raster.height_m[k]);
        }
    }
    let t = raster.texel_m;
    acc.iter()
        .enumerate()
        .filter(|(_, a)| a.n > 0)
        .map(|(id, a)| Instance {
            id: id as u32,
            class: instance_classes[id],
            centroid: Vec2::new(
                ((a.sum.0 / a.n as f64 + 0.5) * f64::from(t)) as f32,
                ((a.sum.1 / a.n as f64 + 0.5) * f64::from(t)) as f32,
            ),
            bbox_min: Vec2::new(a.lo.0 as f32, a.lo.1 as f32) * t,
            bbox_max: Vec2::new(a.hi.0 as f32 + 1.0, a.hi.1 as f32 + 1.0) * t,
            area_m2: a.n as f32 * t * t,
            max_height_m: a.top,
        })
        .collect()
}
