//! Forest: a seeded woodland in the spirit of the paper's Unity world.
//!
//! 250 m square at the paper's size: canopy with clearings; a river meandering west to east
//! with a grassy bank; two trails running south to north, each crossing the river on a bridge;
//! a lake with an open shore; small ponds; houses of three kinds: beside a trail
//! (`trail_house`), on the lake shore (`lake_house`), and far from both (`house`, the
//! distractors). A larger forest has a river and two trails per paper-sized band across it,
//! and lakes, clearings, ponds and houses in proportion to its area.

use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::raster::{Blob, Paint, Raster, distance_to_polyline, segment_intersection, value_noise};
use super::{Generated, Ids, TEXEL_M, WorldKind, class};
use crate::SimError;

/// The paper's size.
pub(super) const NATIVE_SIZE_M: f32 = 250.0;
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
    size_m: f32,
}

/// The nearest of `lines`.
fn distance_to_any(p: Vec2, lines: &[Vec<Vec2>]) -> f32 {
    lines
        .iter()
        .map(|l| distance_to_polyline(p, l))
        .fold(f32::INFINITY, f32::min)
}

/// How far outside the nearest of `lakes`.
fn outside_all(p: Vec2, lakes: &[Blob]) -> f32 {
    lakes
        .iter()
        .map(|l| l.distance_outside(p))
        .fold(f32::INFINITY, f32::min)
}

/// A forest `size_m` square with `landmark_sets` of the lakes, houses and clearings (`None`:
/// one per paper-sized area) and rivers and trail pairs in bands across it (one per paper's
/// side, or the square root of the sets given, so a sparse forest has as few crossings).
pub(super) fn generate(
    seed: u64,
    size_m: f32,
    landmark_sets: Option<u32>,
) -> Result<Generated, SimError> {
    let n = (size_m / TEXEL_M) as usize;
    let side_bands = ((size_m / NATIVE_SIZE_M).round() as usize).max(1);
    let sets = landmark_sets.map_or_else(
        || super::area_sets(WorldKind::Forest, size_m),
        |n| n as usize,
    );
    let bands = match landmark_sets {
        // Not sqrt(area sets) by default: its rounding differs from the side's at some sizes,
        // and the default worlds stay as they were generated before the option.
        None => side_bands,
        Some(s) => ((s as f32).sqrt().round() as usize).clamp(1, side_bands),
    };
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
        size_m,
    };
    let band = |i: usize, lo: f32, hi: f32| {
        (
            (i as f32 + lo) / bands as f32,
            (i as f32 + hi) / bands as f32,
        )
    };
    let rivers: Vec<Vec<Vec2>> = (0..bands)
        .map(|i| {
            let (lo, hi) = band(i, 0.35, 0.65);
            f.meander(false, lo, hi, 22.0)
        })
        .collect();
    let mut lakes: Vec<Blob> = Vec::new();
    for _ in 0..sets {
        let lake = f.place_lake(&rivers, &lakes)?;
        lakes.push(lake);
    }
    let mut trails: Vec<Vec<Vec2>> = Vec::new();
    for i in 0..bands {
        for (lo, hi) in [(0.15, 0.4), (0.6, 0.85)] {
            let (lo, hi) = band(i, lo, hi);
            let trail = f.trail(lo, hi, &lakes);
            trails.push(trail);
        }
    }
    let lines: Vec<Vec<Vec2>> = rivers.iter().chain(&trails).cloned().collect();

    // Paint from the bottom layer up; `only_over` keeps later layers off earlier water.
    let canopy_class = class("forest_canopy");
    let clearing = class("clearing");
    f.r.only_over = vec![canopy_class];
    f.clearings(&lines, &lakes, sets);
    for lake in &lakes {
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
    }
    f.r.only_over = vec![canopy_class, clearing];
    for river in &rivers {
        let bank = f.paint("riverbank", 0.0);
        f.r.fill_polyline(river, BANK_HALF_M, bank);
    }
    f.r.only_over.clear();
    for river in &rivers {
        let water = f.paint("river", -0.8);
        f.r.fill_polyline(river, RIVER_HALF_M, water);
    }
    for lake in &lakes {
        let lake_paint = f.paint("lake", -0.5);
        f.r.fill_blob(lake, lake_paint);
    }
    f.ponds(&rivers, &lakes, &trails, sets);
    let (river_class, lake_class) = (class("river"), class("lake"));
    f.r.only_over = vec![canopy_class, clearing, class("riverbank")];
    for trail in &trails {
        let paint = f.paint("trail", 0.0);
        f.r.fill_polyline(trail, TRAIL_HALF_M, paint);
    }
    f.r.only_over.clear();
    let mut bridges = 0;
    for trail in &trails {
        for river in &rivers {
            bridges += f.bridges(trail, river);
        }
    }
    if bridges == 0
        || f.r.class.iter().all(|c| *c != lake_class)
        || f.r.class.iter().all(|c| *c != river_class)
    {
        return Err(f.fail("no bridge, lake or river"));
    }
    f.trail_houses(&trails, &rivers, &lakes, sets)?;
    f.lake_houses(&trails, &rivers, &lakes, sets)?;
    f.far_houses(&trails, &rivers, &lakes, sets)?;

    // Crowns: broad swells and individual tree tops, 10 to 23 m.
    let s = seed as u32;
    f.r.reheight_class(canopy_class, |p| {
        10.0 + 8.0 * value_noise(p, 9.0, s) + 5.0 * value_noise(p, 2.5, s ^ 0x5a5a)
    });
    let start = trails[0][0] + Vec2::new(0.0, 10.0);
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
        let size_m = self.size_m;
        let base = self.rng.random_range(lo..hi) * size_m;
        let phase = self.rng.random_range(0.0f32..6.3);
        let wavelength = self.rng.random_range(90.0f32..160.0);
        let mut drift = 0.0;
        let mut points = Vec::new();
        let mut t = -10.0;
        while t <= size_m + 10.0 {
            drift = (drift + self.rng.random_range(-3.0f32..3.0f32)).clamp(-15.0, 15.0);
            let offset = swing_m * (t / wavelength * std::f32::consts::TAU + phase).sin() + drift;
            let across = (base + offset).clamp(25.0, size_m - 25.0);
            points.push(if north {
                Vec2::new(across, t)
            } else {
                Vec2::new(t, across)
            });
            t += 8.0;
        }
        points
    }

    /// A lake clear of the rivers and of the lakes already placed.
    fn place_lake(&mut self, rivers: &[Vec<Vec2>], lakes: &[Blob]) -> Result<Blob, SimError> {
        let size_m = self.size_m;
        for _ in 0..200 {
            let radius = self.rng.random_range(20.0f32..28.0);
            let centre = Vec2::new(
                self.rng.random_range(45.0f32..size_m - 45.0),
                self.rng.random_range(45.0f32..size_m - 45.0),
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
            let apart = lakes
                .iter()
                .all(|l| l.centre.distance(centre) > l.max_radius() + blob.max_radius() + 60.0);
            if apart
                && distance_to_any(centre, rivers) > blob.max_radius() + 6.0 + BANK_HALF_M + 8.0
            {
                return Ok(blob);
            }
        }
        Err(self.fail("no room for the lake"))
    }

    /// A south-to-north trail kept clear of the lake shores.
    fn trail(&mut self, lo: f32, hi: f32, lakes: &[Blob]) -> Vec<Vec2> {
        let mut points = self.meander(true, lo, hi, 12.0);
        for lake in lakes {
            let keep_out = lake.max_radius() + 14.0;
            for p in &mut points {
                let d = *p - lake.centre;
                if d.length() < keep_out {
                    *p = lake.centre + d.normalize_or(Vec2::X) * keep_out;
                }
            }
        }
        points
    }

    fn clearings(&mut self, lines: &[Vec<Vec2>], lakes: &[Blob], sets: usize) {
        let clearing = self.paint("clearing", 0.0);
        let size_m = self.size_m;
        let count: usize = (0..sets).map(|_| self.rng.random_range(3..=5)).sum();
        let mut made = 0;
        for _ in 0..50 * sets {
            if made == count {
                break;
            }
            let centre = Vec2::new(
                self.rng.random_range(20.0f32..size_m - 20.0),
                self.rng.random_range(20.0f32..size_m - 20.0),
            );
            let radius = self.rng.random_range(7.0f32..14.0);
            if distance_to_any(centre, lines) < radius + 6.0
                || outside_all(centre, lakes) < radius + 12.0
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

    fn ponds(&mut self, rivers: &[Vec<Vec2>], lakes: &[Blob], trails: &[Vec<Vec2>], sets: usize) {
        let size_m = self.size_m;
        let mut made = 0;
        for _ in 0..60 * sets {
            if made == 2 * sets {
                break;
            }
            let centre = Vec2::new(
                self.rng.random_range(20.0f32..size_m - 20.0),
                self.rng.random_range(20.0f32..size_m - 20.0),
            );
            let radius = self.rng.random_range(3.5f32..6.5);
            if distance_to_any(centre, rivers) < 25.0
                || outside_all(centre, lakes) < 30.0
                || distance_to_any(centre, trails) < 10.0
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
        if !(centre.cmpge(margin).all() && centre.cmple(Vec2::splat(self.size_m) - margin).all()) {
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
        trails: &[Vec<Vec2>],
        rivers: &[Vec<Vec2>],
        lakes: &[Blob],
        sets: usize,
    ) -> Result<(), SimError> {
        let want: usize = (0..sets).map(|_| self.rng.random_range(2..=3)).sum();
        let mut made = 0;
        for _ in 0..300 * sets {
            if made == want {
                return Ok(());
            }
            let trail = &trails[self.rng.random_range(0..trails.len())];
            let k = self.rng.random_range(3..trail.len() - 4);
            let dir = (trail[k + 1] - trail[k]).normalize_or(Vec2::Y);
            let side = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let at = trail[k] + dir.perp() * side * (TRAIL_HALF_M + 2.5 + HOUSE_HALF.y);
            if distance_to_any(at, rivers) < 20.0 || outside_all(at, lakes) < 25.0 {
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
        trails: &[Vec<Vec2>],
        rivers: &[Vec<Vec2>],
        lakes: &[Blob],
        sets: usize,
    ) -> Result<(), SimError> {
        let want: usize = (0..sets).map(|_| self.rng.random_range(1..=2)).sum();
        let mut made = 0;
        for attempt in 0..300 * sets {
            if made == want {
                return Ok(());
            }
            // Round the lakes in turn (the one lake at the paper's size).
            let lake = &lakes[attempt % lakes.len()];
            let angle = self.rng.random_range(0.0f32..std::f32::consts::TAU);
            let dir = Vec2::from_angle(angle);
            let at = lake.centre + dir * (lake.radius_at(angle) + 2.0 + HOUSE_HALF.y);
            if distance_to_any(at, trails) < 15.0 || distance_to_any(at, rivers) < 20.0 {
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
        trails: &[Vec<Vec2>],
        rivers: &[Vec<Vec2>],
        lakes: &[Blob],
        sets: usize,
    ) -> Result<(), SimError> {
        let size_m = self.size_m;
        let want: usize = (0..sets).map(|_| self.rng.random_range(2..=4)).sum();
        let mut made = 0;
        for _ in 0..400 * sets {
            if made == want {
                break;
            }
            let at = Vec2::new(
                self.rng.random_range(15.0f32..size_m - 15.0),
                self.rng.random_range(15.0f32..size_m - 15.0),
            );
            if distance_to_any(at, trails) < 22.0
                || distance_to_any(at, rivers) < 22.0
                || outside_all(at, lakes) < 35.0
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
