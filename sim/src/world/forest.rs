//! Forest: a seeded woodland in the spirit of the paper's Unity world.
//!
//! About 250 m square of canopy with clearings; a river meandering west to east with a grassy
//! bank; two trails running south to north, each crossing the river on a bridge; a lake with
//! an open shore; small ponds; houses of three kinds: beside a trail (`trail_house`), on the
//! lake shore (`lake_house`), and far from both (`house`, the distractors).

use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::raster::{Blob, Paint, Raster, distance_to_polyline, segment_intersection, value_noise};
use super::{Generated, Ids, TEXEL_M, class};
use crate::SimError;

const SIZE_M: f32 = 250.0;
const RIVER_HALF_M: f32 = 4.5;
const BANK_HALF_M: f32 = 8.0;
const TRAIL_HALF_M: f32 = 1.5;
const HOUSE_HALF: Vec2 = Vec2::new(4.0, 3.0);

struct Forest {
    rng: ChaCha8Rng,
    r: Raster,
    ids: Ids,
    seed: u64,
    houses: Vec<Vec2>,
}

pub(super) fn generate(seed: u64) -> Result<Generated, SimError> {
    let n = (SIZE_M / TEXEL_M) as usize;
    let canopy = Paint {
        class: class("forest_canopy"),
        instance: 0,
        height_m: 15.0,
    };
    let mut f = Forest {
        rng: ChaCha8Rng::seed_from_u64(seed ^ 0x00f0_4e57),
        r: Raster::new(n, n, TEXEL_M, canopy),
        ids: Ids::new(),
        seed,
        houses: Vec::new(),
    };
    let river = f.meander(false, 0.35, 0.65, 22.0);
    let lake = f.place_lake(&river)?;
    let trail_a = f.trail(0.15, 0.4, &lake);
    let trail_b = f.trail(0.6, 0.85, &lake);

    // Paint from the bottom layer up; `only_over` keeps later layers off earlier water.
    let canopy_class = class("forest_canopy");
    let clearing = class("clearing");
    f.r.only_over = vec![canopy_class];
    f.clearings(&[&river, &trail_a, &trail_b], &lake);
    let shore = Blob {
        radius: lake.radius + 6.0,
        ..lake.clone()
    };
    f.r.fill_blob(
        &shore,
        Paint {
            class: clearing,
            instance: 0,
            height_m: 0.0,
        },
    );
    f.r.only_over = vec![canopy_class, clearing];
    let bank = f.paint("riverbank", 0.0);
    f.r.fill_polyline(&river, BANK_HALF_M, bank);
    f.r.only_over.clear();
    let water = f.paint("river", -0.8);
    f.r.fill_polyline(&river, RIVER_HALF_M, water);
    let lake_paint = f.paint("lake", -0.5);
    f.r.fill_blob(&lake, lake_paint);
    f.ponds(&river, &lake, &[&trail_a, &trail_b]);
    let (river_class, lake_class) = (class("river"), class("lake"));
    f.r.only_over = vec![canopy_class, clearing, class("riverbank")];
    for trail in [&trail_a, &trail_b] {
        let paint = f.paint("trail", 0.0);
        f.r.fill_polyline(trail, TRAIL_HALF_M, paint);
    }
    f.r.only_over.clear();
    let mut bridges = 0;
    for trail in [&trail_a, &trail_b] {
        bridges += f.bridges(trail, &river);
    }
    if bridges == 0
        || f.r.class.iter().all(|c| *c != lake_class)
        || f.r.class.iter().all(|c| *c != river_class)
    {
        return Err(f.fail("no bridge, lake or river"));
    }
    f.trail_houses(&[&trail_a, &trail_b], &river, &lake)?;
    f.lake_houses(&[&trail_a, &trail_b], &river, &lake)?;
    f.far_houses(&[&trail_a, &trail_b], &river, &lake)?;

    // Crowns: broad swells and individual tree tops, 10 to 23 m.
    let s = seed as u32;
    f.r.reheight_class(canopy_class, |p| {
        10.0 + 8.0 * value_noise(p, 9.0, s) + 5.0 * value_noise(p, 2.5, s ^ 0x5a5a)
    });
    let start = trail_a[0] + Vec2::new(0.0, 10.0);
    let Forest { r, ids, .. } = f;
    Ok(Generated {
        raster: r,
        instance_classes: ids.into_classes(),
        default_start: start,
    })
}

impl Forest {
    fn fail(&self, reason: &str) -> SimError {
        SimError::Generation {
            world: "forest",
            seed: self.seed,
            reason: reason.to_owned(),
        }
    }

    fn paint(&mut self, name: &str, height_m: f32) -> Paint {
        let class = class(name);
        Paint {
            class,
            instance: self.ids.next(class),
            height_m,
        }
    }

    /// A wandering line across the world: west to east (`north == false`) or south to north,
    /// starting and ending between fractions `lo` and `hi` of the other axis.
    fn meander(&mut self, north: bool, lo: f32, hi: f32, swing_m: f32) -> Vec<Vec2> {
        let base = self.rng.random_range(lo..hi) * SIZE_M;
        let phase = self.rng.random_range(0.0f32..6.3);
        let wavelength = self.rng.random_range(90.0f32..160.0);
        let mut drift = 0.0;
        let mut points = Vec::new();
        let mut t = -10.0;
        while t <= SIZE_M + 10.0 {
            drift = (drift + self.rng.random_range(-3.0f32..3.0f32)).clamp(-15.0, 15.0);
            let offset = swing_m * (t / wavelength * std::f32::consts::TAU + phase).sin() + drift;
            let across = (base + offset).clamp(25.0, SIZE_M - 25.0);
            points.push(if north {
                Vec2::new(across, t)
            } else {
                Vec2::new(t, across)
            });
            t += 8.0;
        }
        points
    }

    fn place_lake(&mut self, river: &[Vec2]) -> Result<Blob, SimError> {
        for _ in 0..200 {
            let radius = self.rng.random_range(20.0f32..28.0);
            let centre = Vec2::new(
                self.rng.random_range(45.0f32..SIZE_M - 45.0),
                self.rng.random_range(45.0f32..SIZE_M - 45.0),
            );
            let blob = Blob {
                centre,
                radius,
                harmonics: vec![
                    (
                        self.rng.random_range(0.05f32..0.15),
                        self.rng.random_range(0.0f32..6.3),
                    ),
                    (
                        self.rng.random_range(0.02f32..0.08),
                        self.rng.random_range(0.0f32..6.3),
                    ),
                ],
            };
            if distance_to_polyline(centre, river) > blob.max_radius() + 6.0 + BANK_HALF_M + 8.0 {
                return Ok(blob);
            }
        }
        Err(self.fail("no room for the lake"))
    }

    /// A south-to-north trail kept clear of the lake shore.
    fn trail(&mut self, lo: f32, hi: f32, lake: &Blob) -> Vec<Vec2> {
        let mut points = self.meander(true, lo, hi, 12.0);
        let keep_out = lake.max_radius() + 14.0;
        for p in &mut points {
            let d = *p - lake.centre;
            if d.length() < keep_out {
                *p = lake.centre + d.normalize_or(Vec2::X) * keep_out;
            }
        }
        points
    }

    fn clearings(&mut self, lines: &[&Vec<Vec2>], lake: &Blob) {
        let clearing = self.paint("clearing", 0.0);
        let count = self.rng.random_range(3..=5);
        let mut made = 0;
        for _ in 0..50 {
            if made == count {
                break;
            }
            let centre = Vec2::new(
                self.rng.random_range(20.0f32..SIZE_M - 20.0),
                self.rng.random_range(20.0f32..SIZE_M - 20.0),
            );
            let radius = self.rng.random_range(7.0f32..14.0);
            if lines
                .iter()
                .any(|l| distance_to_polyline(centre, l) < radius + 6.0)
                || lake.distance_outside(centre) < radius + 12.0
            {
                continue;
            }
            let blob = Blob {
                centre,
                radius,
                harmonics: vec![(0.15, self.rng.random_range(0.0f32..6.3)), (0.08, 2.0)],
            };
            self.r.fill_blob(&blob, clearing);
            made += 1;
        }
    }

    fn ponds(&mut self, river: &[Vec2], lake: &Blob, trails: &[&Vec<Vec2>]) {
        let mut made = 0;
        for _ in 0..60 {
            if made == 2 {
                break;
            }
            let centre = Vec2::new(
                self.rng.random_range(20.0f32..SIZE_M - 20.0),
                self.rng.random_range(20.0f32..SIZE_M - 20.0),
            );
            let radius = self.rng.random_range(3.5f32..6.5);
            if distance_to_polyline(centre, river) < 25.0
                || lake.distance_outside(centre) < 30.0
                || trails
                    .iter()
                    .any(|t| distance_to_polyline(centre, t) < 10.0)
            {
                continue;
            }
            let blob = Blob {
                centre,
                radius,
                harmonics: vec![(0.1, self.rng.random_range(0.0f32..6.3))],
            };
            let paint = self.paint("pond", -0.3);
            self.r.fill_blob(&blob, paint);
            made += 1;
        }
    }

    /// A bridge wherever the trail crosses the river, along the trail.
    fn bridges(&mut self, trail: &[Vec2], river: &[Vec2]) -> usize {
        let mut count = 0;
        for t in trail.windows(2) {
            for w in river.windows(2) {
                if let Some(at) = segment_intersection(t[0], t[1], w[0], w[1]) {
                    let dir = (t[1] - t[0]).normalize_or(Vec2::Y);
                    let paint = self.paint("bridge", 1.5);
                    self.r.fill_obb(
                        at,
                        Vec2::new(BANK_HALF_M + 1.0, 1.8),
                        dir.y.atan2(dir.x),
                        paint,
                    );
                    count += 1;
                }
            }
        }
        count
    }

    /// A house in its own small clearing, unless it would touch water, a trail, a bridge or
    /// another house.
    fn try_house(&mut self, name: &str, centre: Vec2, angle: f32) -> bool {
        let margin = Vec2::splat(12.0);
        if !(centre.cmpge(margin).all() && centre.cmple(Vec2::splat(SIZE_M) - margin).all()) {
            return false;
        }
        if self.houses.iter().any(|h| h.distance(centre) < 20.0) {
            return false;
        }
        let dry = [class("forest_canopy"), class("clearing")];
        if !self.r.obb_is_only(centre, HOUSE_HALF + 0.5, angle, &dry) {
            return false;
        }
        let yard = Paint {
            class: class("clearing"),
            instance: 0,
            height_m: 0.0,
        };
        self.r.only_over = vec![class("forest_canopy")];
        self.r.fill_obb(centre, HOUSE_HALF + 4.0, angle, yard);
        self.r.only_over.clear();
        let h = self.rng.random_range(5.0f32..7.5);
        let paint = self.paint(name, h);
        self.r.fill_obb(centre, HOUSE_HALF, angle, paint);
        self.houses.push(centre);
        true
    }

    fn trail_houses(
        &mut self,
        trails: &[&Vec<Vec2>],
        river: &[Vec2],
        lake: &Blob,
    ) -> Result<(), SimError> {
        let want = self.rng.random_range(2..=3);
        let mut made = 0;
        for _ in 0..300 {
            if made == want {
                return Ok(());
            }
            let trail = trails[self.rng.random_range(0..trails.len())];
            let k = self.rng.random_range(3..trail.len() - 4);
            let dir = (trail[k + 1] - trail[k]).normalize_or(Vec2::Y);
            let side = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let at = trail[k] + dir.perp() * side * (TRAIL_HALF_M + 2.5 + HOUSE_HALF.y);
            if distance_to_polyline(at, river) < 20.0 || lake.distance_outside(at) < 25.0 {
                continue;
            }
            if self.try_house("trail_house", at, dir.y.atan2(dir.x)) {
                made += 1;
            }
        }
        if made == 0 {
            Err(self.fail("no house along the trail"))
        } else {
            Ok(())
        }
    }

    fn lake_houses(
        &mut self,
        trails: &[&Vec<Vec2>],
        river: &[Vec2],
        lake: &Blob,
    ) -> Result<(), SimError> {
        let want = self.rng.random_range(1..=2);
        let mut made = 0;
        for _ in 0..300 {
            if made == want {
                return Ok(());
            }
            let angle = self.rng.random_range(0.0f32..std::f32::consts::TAU);
            let dir = Vec2::from_angle(angle);
            let at = lake.centre + dir * (lake.radius_at(angle) + 2.0 + HOUSE_HALF.y);
            if trails.iter().any(|t| distance_to_polyline(at, t) < 15.0)
                || distance_to_polyline(at, river) < 20.0
            {
                continue;
            }
            // Long side facing the water.
            if self.try_house("lake_house", at, angle + std::f32::consts::FRAC_PI_2) {
                made += 1;
            }
        }
        if made == 0 {
            Err(self.fail("no house near the lake"))
        } else {
            Ok(())
        }
    }

    /// Houses far from trails and water, so "house along the trail" needs the trail.
    fn far_houses(
        &mut self,
        trails: &[&Vec<Vec2>],
        river: &[Vec2],
        lake: &Blob,
    ) -> Result<(), SimError> {
        let want = self.rng.random_range(2..=4);
        let mut made = 0;
        for _ in 0..400 {
            if made == want {
                break;
            }
            let at = Vec2::new(
                self.rng.random_range(15.0f32..SIZE_M - 15.0),
                self.rng.random_range(15.0f32..SIZE_M - 15.0),
            );
            if trails.iter().any(|t| distance_to_polyline(at, t) < 22.0)
                || distance_to_polyline(at, river) < 22.0
                || lake.distance_outside(at) < 35.0
            {
                continue;
            }
            let angle = self.rng.random_range(0.0f32..3.1);
            if self.try_house("house", at, angle) {
                made += 1;
            }
        }
        if made == 0 {
            Err(self.fail("no distractor house"))
        } else {
            Ok(())
        }
    }
}
