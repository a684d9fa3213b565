//! PolyCity: a seeded city block grid in the spirit of the paper's Unity world.
//!
//! 280 m square at the paper's size (any size: the landmarks scale with the area): a road grid with sidewalks; blocks of buildings of varied heights; cars
//! of several colours parked on the streets and in a parking lot (a few of them blue); a park
//! with picnic tables and benches and a second park with a pond and benches only; a football
//! stadium over two merged blocks; a pool; a car accident, a roadblock and pedestrian crossings
//! on the roads; a construction site.

use glam::Vec2;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::raster::{Blob, Paint, Raster};
use super::{Generated, Ids, TEXEL_M, class};
use crate::SimError;

/// The paper's size; other sizes scale the landmarks with the area.
pub(super) const NATIVE_SIZE_M: f32 = 280.0;
const ROAD_HALF_M: f32 = 4.0;
/// Road plus the sidewalk on each side, from the centreline.
const CURB_HALF_M: f32 = 6.0;
/// Flight altitude is 40 m: keep every roof at least 8 m below it.
const MAX_BUILDING_M: f32 = 32.0;
const CAR_HALF: Vec2 = Vec2::new(2.2, 0.9);

#[derive(Debug, Clone, Copy)]
struct Block {
    col: usize,
    row: usize,
    lo: Vec2,
    hi: Vec2,
}

impl Block {
    fn size(&self) -> Vec2 {
        self.hi - self.lo
    }
    fn centre(&self) -> Vec2 {
        (self.lo + self.hi) * 0.5
    }
}

/// A stretch of road between two intersections (or an intersection and the edge).
#[derive(Debug, Clone, Copy)]
struct Segment {
    a: Vec2,
    b: Vec2,
}

impl Segment {
    fn along(&self) -> Vec2 {
        (self.b - self.a).normalize_or_zero()
    }
    fn length(&self) -> f32 {
        self.a.distance(self.b)
    }
    fn angle(&self) -> f32 {
        let d = self.along();
        d.y.atan2(d.x)
    }
}

struct City {
    rng: ChaCha8Rng,
    r: Raster,
    ids: Ids,
    size_m: f32,
}

/// A city `size_m` square with `sets` of the landmarks (a stadium, a park of each kind, a
/// parking lot, a pool, a construction site, an accident, a roadblock, 2 to 4 blue cars);
/// blocks left over hold buildings.
pub(super) fn generate(seed: u64, size_m: f32, sets: usize) -> Result<Generated, SimError> {
    let n = (size_m / TEXEL_M) as usize;
    let grass = Paint {
        class: class("grass"),
        instance: 0,
        height_m: 0.0,
    };
    let mut city = City {
        rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0070_1c17),
        r: Raster::new(n, n, TEXEL_M, grass),
        ids: Ids::new(),
        size_m,
    };
    let fail = |reason: &str| SimError::Generation {
        world: "polycity",
        seed,
        reason: reason.to_owned(),
    };

    let xs = road_lines(&mut city.rng, size_m);
    let ys = road_lines(&mut city.rng, size_m);
    city.paint_roads(&xs, &ys);
    let blocks = blocks_between(&xs, &ys, size_m);

    // The stadium needs two blocks side by side (the road between them is built over).
    let pairs: Vec<(usize, usize)> = (0..blocks.len())
        .flat_map(|a| (0..blocks.len()).map(move |b| (a, b)))
        .filter(|&(a, b)| {
            let (p, q) = (blocks[a], blocks[b]);
            p.row == q.row
                && q.col == p.col + 1
                && p.size().y >= 34.0
                && p.size().x >= 30.0
                && q.size().x >= 30.0
        })
        .collect();
    let mut pairs = pairs;
    let mut taken: Vec<usize> = Vec::new();
    for _ in 0..sets {
        let &(sa, sb) = pairs
            .get(city.rng.random_range(0..pairs.len().max(1)))
            .ok_or_else(|| fail("no room for the stadium"))?;
        city.stadium(blocks[sa].lo, blocks[sb].hi);
        taken.extend([sa, sb]);
        pairs.retain(|(a, b)| !taken.contains(a) && !taken.contains(b));
    }

    let mut rest: Vec<Block> = blocks
        .iter()
        .enumerate()
        .filter(|(k, _)| !taken.contains(k))
        .map(|(_, b)| *b)
        .collect();
    rest.shuffle(&mut city.rng);
    let (usable, strips): (Vec<Block>, Vec<Block>) = rest
        .into_iter()
        .partition(|b| b.size().min_element() >= 22.0);
    if usable.len() < 5 * sets {
        return Err(fail(&format!("fewer than {} usable blocks", 5 * sets)));
    }
    let mut lot_cars = Vec::new();
    for set in usable.chunks_exact(5).take(sets) {
        city.picnic_park(set[0]);
        city.pond_park(set[1]);
        lot_cars.extend(city.parking_lot(set[2]));
        city.pool_block(set[3]);
        city.construction_site(set[4]);
    }
    for b in &usable[5 * sets..] {
        city.buildings(*b);
    }
    for b in &strips {
        city.green_strip(*b);
    }

    let segments = road_segments(&xs, &ys, &city.r, size_m);
    if segments.len() < 3 {
        return Err(fail("too few road segments"));
    }
    let mut order: Vec<usize> = (0..segments.len()).collect();
    order.shuffle(&mut city.rng);
    let long: Vec<usize> = order
        .iter()
        .copied()
        .filter(|k| segments[*k].length() >= 30.0)
        .collect();
    if long.len() < 2 * sets {
        return Err(fail("too few long road segments"));
    }
    for pair in long.chunks_exact(2).take(sets) {
        city.car_accident(segments[pair[0]]);
        city.roadblock(segments[pair[1]]);
    }
    city.pedestrian_crossings(&xs, &ys);
    let mut cars = city.street_car_slots(&segments);
    let street_count = cars.len();
    cars.extend(lot_cars);
    city.paint_cars(&cars, street_count, sets)
        .map_err(|r| fail(&r))?;

    let City { r, ids, .. } = city;
    Ok(Generated {
        raster: r,
        instance_classes: ids.into_classes(),
        default_start: Vec2::new(xs[0], ys[0]),
    })
}

/// Road centrelines along one axis: irregular spacing, a margin to the edges.
fn road_lines(rng: &mut ChaCha8Rng, size_m: f32) -> Vec<f32> {
    let mut lines = vec![rng.random_range(10.0f32..16.0)];
    loop {
        let next = lines[lines.len() - 1] + rng.random_range(50.0f32..62.0);
        if next > size_m - 30.0 {
            return lines;
        }
        lines.push(next);
    }
}

fn blocks_between(xs: &[f32], ys: &[f32], size_m: f32) -> Vec<Block> {
    let edges = |lines: &[f32]| -> Vec<(f32, f32)> {
        let mut cuts = vec![0.0];
        cuts.extend_from_slice(lines);
        cuts.push(size_m);
        (0..cuts.len() - 1)
            .map(|k| {
                let lo = if k == 0 {
                    cuts[k]
                } else {
                    cuts[k] + CURB_HALF_M
                };
                let hi = if k + 2 == cuts.len() {
                    cuts[k + 1]
                } else {
                    cuts[k + 1] - CURB_HALF_M
                };
                (lo, hi)
            })
            .collect()
    };
    let (cols, rows) = (edges(xs), edges(ys));
    let mut blocks = Vec::new();
    for (row, &(y0, y1)) in rows.iter().enumerate() {
        for (col, &(x0, x1)) in cols.iter().enumerate() {
            if x1 - x0 > 4.0 && y1 - y0 > 4.0 {
                blocks.push(Block {
                    col,
                    row,
                    lo: Vec2::new(x0, y0),
                    hi: Vec2::new(x1, y1),
                });
            }
        }
    }
    blocks
}

/// Segments between consecutive intersections along every road, keeping those still road.
fn road_segments(xs: &[f32], ys: &[f32], r: &Raster, size_m: f32) -> Vec<Segment> {
    let road = class("road");
    let mut out = Vec::new();
    let cuts = |lines: &[f32]| {
        let mut c = vec![0.0];
        c.extend_from_slice(lines);
        c.push(size_m);
        c
    };
    let (cx, cy) = (cuts(xs), cuts(ys));
    for &x in xs {
        for w in cy.windows(2) {
            out.push(Segment {
                a: Vec2::new(x, w[0]),
                b: Vec2::new(x, w[1]),
            });
        }
    }
    for &y in ys {
        for w in cx.windows(2) {
            out.push(Segment {
                a: Vec2::new(w[0], y),
                b: Vec2::new(w[1], y),
            });
        }
    }
    out.retain(|s| r.class_at((s.a + s.b) * 0.5) == road);
    out
}

impl City {
    fn paint(&mut self, name: &str, height_m: f32) -> Paint {
        let class = class(name);
        Paint {
            class,
            instance: self.ids.next(class),
            height_m,
        }
    }

    fn paint_roads(&mut self, xs: &[f32], ys: &[f32]) {
        let size_m = self.size_m;
        let sidewalk = self.paint("sidewalk", 0.15);
        let road = self.paint("road", 0.0);
        let full = |c: f32, half: f32, vertical: bool| {
            if vertical {
                (Vec2::new(c - half, 0.0), Vec2::new(c + half, size_m))
            } else {
                (Vec2::new(0.0, c - half), Vec2::new(size_m, c + half))
            }
        };
        for (half, paint) in [(CURB_HALF_M, sidewalk), (ROAD_HALF_M, road)] {
            for &x in xs {
                let (lo, hi) = full(x, half, true);
                self.r.fill_rect(lo, hi, paint);
            }
            for &y in ys {
                let (lo, hi) = full(y, half, false);
                self.r.fill_rect(lo, hi, paint);
            }
        }
    }

    fn stadium(&mut self, lo: Vec2, hi: Vec2) {
        self.r.fill_rect(
            lo,
            hi,
            Paint {
                class: class("grass"),
                instance: 0,
                height_m: 0.0,
            },
        );
        let centre = (lo + hi) * 0.5;
        let room = hi - lo - Vec2::splat(4.0);
        let pitch_h = (room.y - 12.0).min(40.0);
        let pitch = Vec2::new((pitch_h * 1.55).min(room.x - 12.0), pitch_h) * 0.5;
        let outer = self.paint("stadium_stands", 12.0);
        self.r
            .fill_rect(centre - pitch - 5.0, centre + pitch + 5.0, outer);
        let inner = Paint {
            height_m: 6.0,
            ..outer
        };
        self.r
            .fill_rect(centre - pitch - 2.5, centre + pitch + 2.5, inner);
        let field = self.paint("football_stadium", 0.05);
        self.r.fill_rect(centre - pitch, centre + pitch, field);
    }

    fn tree(&mut self, centre: Vec2) {
        let radius = self.rng.random_range(1.8f32..3.5);
        let h = self.rng.random_range(6.0f32..12.0);
        let paint = self.paint("tree", h);
        self.r.fill_disc(centre, radius, paint);
    }

    fn random_in(&mut self, lo: Vec2, hi: Vec2) -> Vec2 {
        Vec2::new(
            self.rng.random_range(lo.x..hi.x.max(lo.x + 0.01)),
            self.rng.random_range(lo.y..hi.y.max(lo.y + 0.01)),
        )
    }

    /// Lawn, a cross of paths, trees, a picnic area of tables, benches beside the paths.
    fn picnic_park(&mut self, b: Block) {
        let lawn = self.paint("park", 0.0);
        self.r.fill_rect(b.lo, b.hi, lawn);
        let c = b.centre();
        let path = Paint {
            class: class("sidewalk"),
            instance: lawn.instance,
            height_m: 0.05,
        };
        self.r.fill_rect(
            Vec2::new(b.lo.x, c.y - 1.0),
            Vec2::new(b.hi.x, c.y + 1.0),
            path,
        );
        self.r.fill_rect(
            Vec2::new(c.x - 1.0, b.lo.y),
            Vec2::new(c.x + 1.0, b.hi.y),
            path,
        );
        // Picnic area in one quadrant, trees in the others.
        let quadrant = self.rng.random_range(0..4);
        let q_lo = |q: usize| {
            Vec2::new(
                if q.is_multiple_of(2) { b.lo.x } else { c.x },
                if q < 2 { b.lo.y } else { c.y },
            )
        };
        for q in 0..4 {
            let lo = q_lo(q) + 3.0;
            let hi = lo + (b.size() * 0.5 - 6.0).max(Vec2::splat(1.0));
            if q == quadrant {
                let tables = self.rng.random_range(4..=6);
                for k in 0..tables {
                    let at = lo + Vec2::new(2.0 + (k % 3) as f32 * 5.0, 2.0 + (k / 3) as f32 * 5.0);
                    let angle = self.rng.random_range(-0.3f32..0.3);
                    let paint = self.paint("picnic_table", 0.8);
                    self.r
                        .fill_obb(at.min(hi), Vec2::new(1.0, 0.8), angle, paint);
                }
            } else {
                for _ in 0..self.rng.random_range(2..=4) {
                    let at = self.random_in(lo + 2.0, hi - 2.0);
                    self.tree(at);
                }
            }
        }
        let benches = self.rng.random_range(3..=5);
        for k in 0..benches {
            let horizontal = k % 2 == 0;
            let t = self.rng.random_range(0.15f32..0.4) * if k % 4 < 2 { 1.0 } else { -1.0 };
            let (at, angle) = if horizontal {
                (Vec2::new(c.x + t * b.size().x, c.y + 2.0), 0.0)
            } else {
                (
                    Vec2::new(c.x + 2.0, c.y + t * b.size().y),
                    std::f32::consts::FRAC_PI_2,
                )
            };
            let paint = self.paint("bench", 0.5);
            self.r.fill_obb(at, Vec2::new(0.9, 0.3), angle, paint);
        }
    }

    /// A second park with a pond and benches but no picnic tables: a distractor.
    fn pond_park(&mut self, b: Block) {
        let lawn = self.paint("park", 0.0);
        self.r.fill_rect(b.lo, b.hi, lawn);
        let c = b.centre();
        let radius = (b.size().min_element() * 0.22).min(8.0);
        let blob = Blob {
            centre: c,
            radius,
            harmonics: vec![(0.12, self.rng.random_range(0.0f32..6.0)), (0.06, 1.0)],
        };
        let pond = self.paint("pond", -0.3);
        self.r.fill_blob(&blob, pond);
        for k in 0..self.rng.random_range(2..=4) {
            let a = k as f32 * 1.7 + self.rng.random_range(0.0f32..0.5);
            let at = c + Vec2::from_angle(a) * (blob.max_radius() + 2.5);
            let paint = self.paint("bench", 0.5);
            self.r.fill_obb(
                at,
                Vec2::new(0.9, 0.3),
                a + std::f32::consts::FRAC_PI_2,
                paint,
            );
        }
        for _ in 0..self.rng.random_range(3..=6) {
            let at = self.random_in(b.lo + 3.0, b.hi - 3.0);
            if at.distance(c) > blob.max_radius() + 5.0 {
                self.tree(at);
            }
        }
    }

    /// Lot surface and its car slots (painted later with the street cars).
    fn parking_lot(&mut self, b: Block) -> Vec<(Vec2, f32)> {
        let lot = self.paint("parking_lot", 0.02);
        self.r.fill_rect(b.lo, b.hi, lot);
        let mut slots = Vec::new();
        let mut y = b.lo.y + 2.0;
        while y + 5.0 < b.hi.y - 1.0 {
            let mut x = b.lo.x + 2.0;
            while x + 2.6 < b.hi.x - 1.0 {
                if self.rng.random_bool(0.6) {
                    slots.push((Vec2::new(x + 1.3, y + 2.5), std::f32::consts::FRAC_PI_2));
                }
                x += 2.6;
            }
            y += 8.0;
        }
        slots
    }

    fn building(&mut self, lo: Vec2, hi: Vec2) {
        let margin = self.rng.random_range(1.5f32..3.5);
        let (lo, hi) = (lo + margin, hi - margin);
        if (hi - lo).min_element() < 4.0 {
            return;
        }
        // Mostly low and mid rise, a few towers.
        let h = if self.rng.random_bool(0.2) {
            self.rng.random_range(20.0f32..MAX_BUILDING_M)
        } else {
            self.rng.random_range(5.0f32..18.0)
        };
        let paint = self.paint("building", h);
        self.r.fill_rect(lo, hi, paint);
    }

    fn buildings(&mut self, b: Block) {
        let mut lots = vec![(b.lo, b.hi)];
        for _ in 0..self.rng.random_range(1..=3) {
            let Some(k) = (0..lots.len()).max_by(|a, c| {
                let area = |l: &(Vec2, Vec2)| (l.1 - l.0).x * (l.1 - l.0).y;
                area(&lots[*a]).total_cmp(&area(&lots[*c]))
            }) else {
                break;
            };
            let (lo, hi) = lots.swap_remove(k);
            let size = hi - lo;
            if size.max_element() < 24.0 {
                lots.push((lo, hi));
                break;
            }
            let t = self.rng.random_range(0.35f32..0.65);
            if size.x >= size.y {
                let x = lo.x + size.x * t;
                lots.push((lo, Vec2::new(x, hi.y)));
                lots.push((Vec2::new(x, lo.y), hi));
            } else {
                let y = lo.y + size.y * t;
                lots.push((lo, Vec2::new(hi.x, y)));
                lots.push((Vec2::new(lo.x, y), hi));
            }
        }
        for (lo, hi) in lots {
            self.building(lo, hi);
        }
    }

    fn pool_block(&mut self, b: Block) {
        let c = b.centre();
        let wide = b.size().x >= b.size().y;
        let (pool_half, build_half) = if wide {
            (
                (b.lo, Vec2::new(c.x, b.hi.y)),
                (Vec2::new(c.x, b.lo.y), b.hi),
            )
        } else {
            (
                (b.lo, Vec2::new(b.hi.x, c.y)),
                (Vec2::new(b.lo.x, c.y), b.hi),
            )
        };
        self.building(build_half.0, build_half.1);
        let deck = self.paint("sidewalk", 0.1);
        let (lo, hi) = (pool_half.0 + 2.0, pool_half.1 - 2.0);
        self.r.fill_rect(lo, hi, deck);
        let centre = (lo + hi) * 0.5;
        let half = Vec2::new(
            self.rng.random_range(8.0f32..11.0),
            self.rng.random_range(4.0f32..5.5),
        )
        .min((hi - lo) * 0.5 - 2.0);
        let pool = self.paint("pool", -0.4);
        self.r.fill_rect(centre - half, centre + half, pool);
    }

    fn construction_site(&mut self, b: Block) {
        let site = self.paint("construction_site", 0.1);
        self.r.fill_rect(b.lo, b.hi, site);
        // A half-built frame: walls 9 m high around an open floor.
        let lo = b.lo + 3.0;
        let hi = b.lo + b.size() * 0.55;
        self.r.fill_rect(
            lo,
            hi,
            Paint {
                height_m: 9.0,
                ..site
            },
        );
        self.r.fill_rect(
            lo + 0.6,
            hi - 0.6,
            Paint {
                height_m: 0.4,
                ..site
            },
        );
        for _ in 0..2 {
            let at = self.random_in(b.lo + b.size() * 0.6, b.hi - 3.0);
            let angle = self.rng.random_range(0.0f32..3.1);
            self.r.fill_obb(
                at,
                Vec2::new(2.5, 1.4),
                angle,
                Paint {
                    height_m: 3.0,
                    ..site
                },
            );
        }
        let pile = self.random_in(
            b.lo + Vec2::new(b.size().x * 0.6, 3.0),
            b.hi - Vec2::new(3.0, b.size().y * 0.6),
        );
        self.r.fill_disc(
            pile,
            3.0,
            Paint {
                height_m: 2.5,
                ..site
            },
        );
    }

    fn green_strip(&mut self, b: Block) {
        let count = (b.size().x * b.size().y / 120.0) as usize;
        for _ in 0..count.min(12) {
            let at = self.random_in(b.lo + 2.0, b.hi - 2.0);
            self.tree(at);
        }
    }

    /// Two cars at odd angles and debris, one instance.
    fn car_accident(&mut self, s: Segment) {
        let t = self.rng.random_range(0.35f32..0.65);
        let c = s.a + (s.b - s.a) * t;
        let (along, across, angle) = (s.along(), s.along().perp(), s.angle());
        let debris = self.paint("car_accident", 0.1);
        self.r.fill_obb(c, Vec2::new(4.5, 3.0), angle, debris);
        let car = Paint {
            height_m: 1.4,
            ..debris
        };
        self.r.fill_obb(c + along * 1.6, CAR_HALF, angle + 0.5, car);
        self.r
            .fill_obb(c - along * 1.8 + across * 1.0, CAR_HALF, angle + 2.0, car);
    }

    fn roadblock(&mut self, s: Segment) {
        let t = self.rng.random_range(0.25f32..0.75);
        let c = s.a + (s.b - s.a) * t;
        let paint = self.paint("roadblock", 1.0);
        for k in [-1.5f32, 1.5] {
            self.r.fill_obb(
                c + s.along() * k,
                Vec2::new(0.3, ROAD_HALF_M - 0.2),
                s.angle(),
                paint,
            );
        }
    }

    fn pedestrian_crossings(&mut self, xs: &[f32], ys: &[f32]) {
        let road = class("road");
        let count = self.rng.random_range(3..=4);
        let mut made = 0;
        for _ in 0..40 {
            if made == count {
                break;
            }
            let at = Vec2::new(
                xs[self.rng.random_range(0..xs.len())],
                ys[self.rng.random_range(0..ys.len())],
            );
            let dir = [Vec2::X, Vec2::Y, Vec2::NEG_X, Vec2::NEG_Y][self.rng.random_range(0..4)];
            let c = at + dir * (CURB_HALF_M + 2.0);
            if self.r.class_at(c) != road || self.r.class_at(c + dir * 2.0) != road {
                continue;
            }
            let paint = self.paint("pedestrian_crossing", 0.01);
            self.r.only_over = vec![road];
            self.r
                .fill_obb(c, Vec2::new(1.5, ROAD_HALF_M), dir.y.atan2(dir.x), paint);
            self.r.only_over.clear();
            made += 1;
        }
    }

    /// Kerbside parking places along every segment, on both sides.
    fn street_car_slots(&mut self, segments: &[Segment]) -> Vec<(Vec2, f32)> {
        let road = class("road");
        let mut slots = Vec::new();
        for s in segments {
            for side in [-1.0f32, 1.0] {
                let mut d = 9.0;
                while d < s.length() - 9.0 {
                    let c = s.a + s.along() * d + s.along().perp() * (side * (ROAD_HALF_M - 1.2));
                    // Room for the car plus a margin, all of it on the road.
                    let room = CAR_HALF + Vec2::new(0.3, 0.2);
                    if self.rng.random_bool(0.45) && self.r.obb_is_only(c, room, s.angle(), &[road])
                    {
                        slots.push((c, s.angle()));
                        d += 6.0;
                    }
                    d += self.rng.random_range(2.0f32..10.0);
                }
            }
        }
        slots
    }

    /// Colours the cars: 2 to 4 blue ones on the streets per landmark set, the rest drawn from
    /// other colours.
    fn paint_cars(
        &mut self,
        cars: &[(Vec2, f32)],
        street_count: usize,
        sets: usize,
    ) -> Result<(), String> {
        const OTHERS: [(&str, u32); 5] = [
            ("white_car", 30),
            ("black_car", 20),
            ("silver_car", 25),
            ("red_car", 13),
            ("yellow_car", 6),
        ];
        if street_count < 6 {
            return Err(format!("only {street_count} street parking places"));
        }
        let mut street: Vec<usize> = (0..street_count).collect();
        street.shuffle(&mut self.rng);
        let blue_count: usize = (0..sets).map(|_| self.rng.random_range(2..=4)).sum();
        if street_count <= blue_count {
            return Err(format!("only {street_count} street parking places"));
        }
        let total: u32 = OTHERS.iter().map(|o| o.1).sum();
        for (k, &(at, angle)) in cars.iter().enumerate() {
            let name = if street[..blue_count].contains(&k) {
                "blue_car"
            } else {
                let mut pick = self.rng.random_range(0..total);
                let mut chosen = OTHERS[0].0;
                for (name, weight) in OTHERS {
                    if pick < weight {
                        chosen = name;
                        break;
                    }
                    pick -= weight;
                }
                chosen
            };
            // A red car is guaranteed as the distractor of "find the red car"/"find a blue car".
            let name = if k == street[blue_count] {
                "red_car"
            } else {
                name
            };
            let paint = self.paint(name, 1.5);
            self.r.fill_obb(at, CAR_HALF, angle, paint);
        }
        Ok(())
    }
}
