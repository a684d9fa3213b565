//! Seeded procedural 2.5-D worlds: per 0.25 m texel a surface height, a surface class and an
//! instance id.
//!
//! World frame: x east, y north, z up, metres; the world covers `[0, size.x] x [0, size.y]`
//! with its south-west corner at the origin; the ground plane is z = 0. Outside the world the
//! ground plane continues with class [`ClassId::VOID`].

pub mod classes;
mod forest;
mod instances;
mod polycity;
pub mod raster;

use std::fmt;
use std::str::FromStr;

use glam::Vec2;

pub use classes::{CLASSES, ClassId, ClassInfo, UsedIn};
pub use instances::Instance;
use raster::Raster;

use crate::SimError;

/// Edge of a texel, metres.
pub const TEXEL_M: f32 = 0.25;

/// The sizes a world may take: below 200 m the paper's landmarks do not fit; a 2 km world's
/// raster is 64 M texels (about 0.8 GB).
pub const MIN_SIZE_M: f32 = 200.0;
pub const MAX_SIZE_M: f32 = 2000.0;

/// Which generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WorldKind {
    /// 280 m square at the paper's size: road grid, buildings, cars, parks, stadium, pool, ...
    PolyCity,
    /// 250 m square at the paper's size: canopy, trails, a river with bridges, a lake, houses,
    /// clearings.
    Forest,
}

impl WorldKind {
    /// Names as the config (`sim.world`) and the CLI spell them.
    pub const NAMES: &'static [&'static str] = &["polycity", "forest"];

    pub fn name(self) -> &'static str {
        match self {
            WorldKind::PolyCity => "polycity",
            WorldKind::Forest => "forest",
        }
    }

    /// The side of the paper's world, metres.
    pub fn native_size_m(self) -> f32 {
        match self {
            WorldKind::PolyCity => polycity::NATIVE_SIZE_M,
            WorldKind::Forest => forest::NATIVE_SIZE_M,
        }
    }
}

impl fmt::Display for WorldKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for WorldKind {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, SimError> {
        match s {
            "polycity" => Ok(WorldKind::PolyCity),
            "forest" => Ok(WorldKind::Forest),
            _ => Err(SimError::UnknownWorld {
                name: s.to_owned(),
                expected: WorldKind::NAMES,
            }),
        }
    }
}

/// Axis-aligned world rectangle, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Vec2,
    pub max: Vec2,
}

impl Bounds {
    pub fn contains(&self, p: Vec2) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    pub fn clamp(&self, p: Vec2) -> Vec2 {
        p.clamp(self.min, self.max)
    }

    pub fn size(&self) -> Vec2 {
        self.max - self.min
    }
}

/// Square blocks of texels with their highest surface, so a ray can skip air quickly.
#[derive(Debug, Clone)]
pub(crate) struct HeightBlocks {
    /// Block edge in texels (a power of two).
    pub shift: u32,
    pub cols: usize,
    pub rows: usize,
    pub max_m: Vec<f32>,
}

impl HeightBlocks {
    fn build(raster: &Raster, shift: u32) -> Self {
        let b = 1usize << shift;
        let cols = raster.width.div_ceil(b);
        let rows = raster.height.div_ceil(b);
        let mut max_m = vec![f32::NEG_INFINITY; cols * rows];
        for j in 0..raster.height {
            let row = &raster.height_m[j * raster.width..(j + 1) * raster.width];
            let out = &mut max_m[(j >> shift) * cols..(j >> shift) * cols + cols];
            for (i, h) in row.iter().enumerate() {
                let m = &mut out[i >> shift];
                *m = m.max(*h);
            }
        }
        Self {
            shift,
            cols,
            rows,
            max_m,
        }
    }
}

/// A generated world. Immutable once generated.
#[derive(Debug, Clone)]
pub struct World {
    kind: WorldKind,
    seed: u64,
    raster: Raster,
    pub(crate) blocks: HeightBlocks,
    instances: Vec<Instance>,
    default_start: Vec2,
    max_height_m: f32,
}

impl World {
    /// Generates world `kind` from `seed`: the same seed gives the same world, bit for bit.
    pub fn generate(kind: WorldKind, seed: u64) -> Result<World, SimError> {
        Self::generate_sized(kind, seed, kind.native_size_m())
    }

    /// [`World::generate`] at another size: `size_m` square, its landmarks scaled with the area
    /// (the paper's size gives the same world as [`World::generate`]).
    pub fn generate_sized(kind: WorldKind, seed: u64, size_m: f32) -> Result<World, SimError> {
        Self::generate_with(kind, seed, size_m, None)
    }

    /// [`World::generate_sized`] with `landmark_sets` of the paper's landmarks instead of one
    /// per paper-sized area (`None`). One set in a 1 km world puts the paper's goals in 13 to
    /// 16 times its area: the world where a blind sweep's cost grows with the area.
    pub fn generate_with(
        kind: WorldKind,
        seed: u64,
        size_m: f32,
        landmark_sets: Option<u32>,
    ) -> Result<World, SimError> {
        if !(MIN_SIZE_M..=MAX_SIZE_M).contains(&size_m) {
            return Err(SimError::Config(format!(
                "sim.world_size_m: {size_m} m is outside {MIN_SIZE_M}..={MAX_SIZE_M} m"
            )));
        }
        if landmark_sets == Some(0) {
            return Err(SimError::Config(
                "sim.landmark_sets: expected at least 1, got 0".to_owned(),
            ));
        }
        let sets = landmark_sets.map_or_else(|| area_sets(kind, size_m), |n| n as usize);
        let generated = match kind {
            WorldKind::PolyCity => polycity::generate(seed, size_m, sets)?,
            WorldKind::Forest => forest::generate(seed, size_m, landmark_sets)?,
        };
        Ok(Self::from_parts(kind, seed, generated))
    }

    /// [`World::generate`] by name (`"polycity"` or `"forest"`).
    pub fn generate_named(name: &str, seed: u64) -> Result<World, SimError> {
        Self::generate(name.parse()?, seed)
    }

    /// The world that `sim.world`, `sim.seed`, `sim.world_size_m` and `sim.landmark_sets`
    /// name.
    pub fn from_config(config: &crate::config::SimConfig) -> Result<World, SimError> {
        let kind: WorldKind = config.world.parse()?;
        Self::generate_with(kind, config.seed, config.size_m(kind), config.landmark_sets)
    }

    fn from_parts(kind: WorldKind, seed: u64, generated: Generated) -> World {
        let Generated {
            raster,
            instance_classes,
            default_start,
        } = generated;
        let instances = instances::collect(&raster, &instance_classes);
        let blocks = HeightBlocks::build(&raster, 3);
        let max_height_m = raster.height_m.iter().copied().fold(0.0, f32::max);
        World {
            kind,
            seed,
            raster,
            blocks,
            instances,
            default_start,
            max_height_m,
        }
    }

    /// A world from a hand-painted raster (unit tests of the camera and the encoder).
    #[cfg(test)]
    pub(crate) fn from_raster(raster: Raster) -> World {
        let top = raster.instance.iter().copied().max().unwrap_or(0) as usize;
        let mut instance_classes = vec![ClassId::VOID; top + 1];
        for (id, class) in raster.instance.iter().zip(&raster.class) {
            instance_classes[*id as usize] = *class;
        }
        let default_start = raster.size_m() * 0.5;
        Self::from_parts(
            WorldKind::PolyCity,
            0,
            Generated {
                raster,
                instance_classes,
                default_start,
            },
        )
    }

    pub fn kind(&self) -> WorldKind {
        self.kind
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn bounds(&self) -> Bounds {
        Bounds {
            min: Vec2::ZERO,
            max: self.raster.size_m(),
        }
    }

    pub fn texel_m(&self) -> f32 {
        self.raster.texel_m
    }

    /// Size in texels (columns east, rows north).
    pub fn size_texels(&self) -> (usize, usize) {
        (self.raster.width, self.raster.height)
    }

    /// Highest surface anywhere (at least 0).
    pub fn max_height_m(&self) -> f32 {
        self.max_height_m
    }

    /// Where a mission starts unless the config says otherwise (x east, y north).
    pub fn default_start_xy(&self) -> Vec2 {
        self.default_start
    }

    /// Texel index (`row * columns + column`) of the texel containing `p`, if inside.
    pub fn texel_index(&self, p: Vec2) -> Option<usize> {
        self.raster
            .texel_of(p)
            .map(|(i, j)| j * self.raster.width + i)
    }

    /// Surface height at `p`; 0 outside the world.
    pub fn height_at(&self, p: Vec2) -> f32 {
        self.texel_index(p).map_or(0.0, |k| self.raster.height_m[k])
    }

    /// Surface class at `p`; [`ClassId::VOID`] outside the world.
    pub fn class_at(&self, p: Vec2) -> ClassId {
        self.texel_index(p)
            .map_or(ClassId::VOID, |k| self.raster.class[k])
    }

    /// Instance id at `p`; 0 (no instance) outside the world and on background surfaces.
    pub fn instance_at(&self, p: Vec2) -> u32 {
        self.texel_index(p).map_or(0, |k| self.raster.instance[k])
    }

    /// Per-texel heights, row-major from the south-west corner.
    pub fn heights(&self) -> &[f32] {
        &self.raster.height_m
    }

    /// Per-texel classes, row-major from the south-west corner.
    pub fn classes(&self) -> &[ClassId] {
        &self.raster.class
    }

    /// Per-texel instance ids, row-major from the south-west corner.
    pub fn instance_ids(&self) -> &[u32] {
        &self.raster.instance
    }

    /// Classes that occur in this world, in id order.
    pub fn classes_present(&self) -> Vec<ClassId> {
        let mut seen = [false; 256];
        for c in &self.raster.class {
            seen[usize::from(c.0)] = true;
        }
        ClassId::all().filter(|c| seen[usize::from(c.0)]).collect()
    }

    /// The class called `name`.
    pub fn class_id(&self, name: &str) -> Result<ClassId, SimError> {
        ClassId::from_name(name).ok_or_else(|| SimError::UnknownClass(name.to_owned()))
    }

    /// Every instance, by increasing id.
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    pub fn instance(&self, id: u32) -> Option<&Instance> {
        self.instances
            .binary_search_by_key(&id, |i| i.id)
            .ok()
            .map(|k| &self.instances[k])
    }

    /// Instances of the class called `class_name` (none for an unknown name).
    pub fn instances_of<'a>(
        &'a self,
        class_name: &'a str,
    ) -> impl Iterator<Item = &'a Instance> + 'a {
        self.instances
            .iter()
            .filter(move |i| i.class.name() == class_name)
    }

    pub(crate) fn raster(&self) -> &Raster {
        &self.raster
    }
}

/// Landmark sets in a world `size_m` square by default: one per paper-sized area, at least
/// one, so a goal's density stays the paper's.
pub fn area_sets(kind: WorldKind, size_m: f32) -> usize {
    ((size_m / kind.native_size_m()).powi(2).round() as usize).max(1)
}

/// What a generator hands back.
pub(crate) struct Generated {
    pub raster: Raster,
    /// Class of each allocated instance id (index = id; id 0 unused).
    pub instance_classes: Vec<ClassId>,
    pub default_start: Vec2,
}

/// Hands out instance ids and remembers each one's class.
#[derive(Debug)]
pub(crate) struct Ids {
    classes: Vec<ClassId>,
}

impl Ids {
    pub fn new() -> Self {
        Self {
            classes: vec![ClassId::VOID],
        }
    }

    pub fn next(&mut self, class: ClassId) -> u32 {
        self.classes.push(class);
        u32::try_from(self.classes.len() - 1).unwrap_or(u32::MAX)
    }

    pub fn into_classes(self) -> Vec<ClassId> {
        self.classes
    }
}

/// The id of a class that the generators know to exist (the table is static).
pub(crate) fn class(name: &str) -> ClassId {
    // Invariant: generators only name classes of the static table; a typo fails every test.
    ClassId::from_name(name).unwrap_or_else(|| panic!("class {name:?} missing from CLASSES"))
}

#[cfg(test)]
mod tests;
