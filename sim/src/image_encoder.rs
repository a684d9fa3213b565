//! The simulated dense image encoder: what a ViT-style feature model would see, built from the
//! real text encoder.
//!
//! Each pixel's feature is the text embedding of its surface's caption (an instance uses
//! caption `instance % captions`); features are averaged over `patch_px` x `patch_px` patches
//! as a ViT pools its tokens; each patch is mixed with the mean of its 8 neighbours
//! (`neighbour_mix`) so it carries its surroundings ("a house near the lake" needs the lake
//! next to the house); Gaussian noise (`noise_sigma` per channel) is added and the result
//! re-normalised. The noise is seeded by the encoder seed and the frame's timestamp, so a frame
//! always encodes the same way.

use crate::config::SimImageEncoderConfig;
use halo_tasks::config::PerceptionConfig;
use halo_tasks::perception::{PatchFeatures, TextEncoder, l2_normalize};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::SimError;
use crate::camera::Frame;
use crate::world::{CLASSES, ClassId, World};

#[derive(Debug, Clone)]
pub struct SimImageEncoder {
    mix: f32,
    noise_sigma: f32,
    seed: u64,
    patch_px: u32,
    dim: usize,
    /// Embeddings of the captions in use, `dim` each.
    embeddings: Vec<f32>,
    /// Per class id: first caption index into `embeddings`, caption count.
    class_captions: Vec<(u32, u32)>,
    /// Per-patch pooled features before mixing (scratch, reused).
    pooled: Vec<f32>,
    /// Caption histogram of one patch (scratch, reused).
    histogram: Vec<(u32, u32)>,
}

impl SimImageEncoder {
    /// Embeds the captions of every class present in `world` (and of `void`) once through
    /// `text` (which caches them).
    pub fn new(
        world: &World,
        text: &dyn TextEncoder,
        perception: &PerceptionConfig,
        config: &SimImageEncoderConfig,
        seed: u64,
    ) -> Result<Self, SimError> {
        let dim = text.dim();
        if perception.feature_dim as usize != dim {
            return Err(SimError::Config(format!(
                "perception.feature_dim is {}, the text encoder gives {dim}",
                perception.feature_dim
            )));
        }
        if perception.patch_px == 0 {
            return Err(SimError::Config(
                "perception.patch_px must be >= 1".to_owned(),
            ));
        }
        let mut classes = world.classes_present();
        if !classes.contains(&ClassId::VOID) {
            classes.insert(0, ClassId::VOID);
        }
        let mut embeddings = Vec::new();
        let mut class_captions = vec![(0u32, 0u32); CLASSES.len()];
        let mut next = 0u32;
        for class in &classes {
            let captions = class.info().captions;
            for caption in captions {
                let v = text.embed(caption)?;
                if v.len() != dim {
                    return Err(SimError::Size(format!(
                        "embedding of {caption:?} has {} values, expected {dim}",
                        v.len()
                    )));
                }
                embeddings.extend_from_slice(&v);
            }
            class_captions[usize::from(class.0)] = (next, captions.len() as u32);
            next += captions.len() as u32;
        }
        // Classes absent from this world look like void (they cannot be seen anyway).
        let void = class_captions[0];
        for c in &mut class_captions {
            if c.1 == 0 {
                *c = void;
            }
        }
        Ok(Self {
            mix: config.neighbour_mix as f32,
            noise_sigma: config.noise_sigma as f32,
            seed,
            patch_px: perception.patch_px,
            dim,
            embeddings,
            class_captions,
            pooled: Vec::new(),
            histogram: Vec::with_capacity(64),
        })
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn patch_px(&self) -> u32 {
        self.patch_px
    }

    fn caption_index(&self, class: ClassId, instance: u32) -> u32 {
        let (first, count) = self.class_captions[usize::from(class.0)];
        first + instance % count.max(1)
    }

    /// The caption a surface is described by.
    pub fn caption_of(&self, class: ClassId, instance: u32) -> &'static str {
        let captions = class.info().captions;
        captions[instance as usize % captions.len()]
    }

    /// The (noise-free, unit) embedding of a surface's caption.
    pub fn embedding_of(&self, class: ClassId, instance: u32) -> &[f32] {
        let k = self.caption_index(class, instance) as usize * self.dim;
        &self.embeddings[k..k + self.dim]
    }

    /// Encodes `frame` into `out`: `(height / patch_px) x (width / patch_px)` patches of `dim`
    /// (a partial patch at the right or bottom edge is dropped, as a ViT crops).
    pub fn encode(&mut self, frame: &Frame, out: &mut PatchFeatures) -> Result<(), SimError> {
        let p = self.patch_px as usize;
        let (w, h) = (frame.width as usize, frame.height as usize);
        if frame.class.len() != w * h || frame.instance.len() != w * h {
            return Err(SimError::Size(format!(
                "frame {w}x{h} has {} class pixels",
                frame.class.len()
            )));
        }
        let (rows, cols, dim) = (h / p, w / p, self.dim);
        out.resize(rows, cols, dim, self.patch_px);
        self.pooled.resize(rows * cols * dim, 0.0);

        // 1. Pool: per patch, a histogram of captions, then their weighted mean.
        let inv_area = 1.0 / (p * p) as f32;
        for r in 0..rows {
            for c in 0..cols {
                self.histogram.clear();
                for v in r * p..(r + 1) * p {
                    let row = v * w;
                    for u in c * p..(c + 1) * p {
                        let caption =
                            self.caption_index(frame.class[row + u], frame.instance[row + u]);
                        match self.histogram.iter_mut().find(|(k, _)| *k == caption) {
                            Some(entry) => entry.1 += 1,
                            None => self.histogram.push((caption, 1)),
                        }
                    }
                }
                let target = &mut self.pooled[(r * cols + c) * dim..(r * cols + c + 1) * dim];
                target.fill(0.0);
                for &(caption, count) in &self.histogram {
                    let weight = count as f32 * inv_area;
                    let e = &self.embeddings[caption as usize * dim..(caption as usize + 1) * dim];
                    for (t, x) in target.iter_mut().zip(e) {
                        *t += weight * x;
                    }
                }
            }
        }

        // 2. Mix with the mean of the 8 neighbours inside the image, 3. noise, 4. normalise.
        let mut rng =
            ChaCha8Rng::seed_from_u64(self.seed ^ frame.t_ns.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        for r in 0..rows {
            for c in 0..cols {
                let mut neighbours = 0usize;
                let feature = out.feature_mut(r, c);
                feature.fill(0.0);
                for dr in -1i64..=1 {
                    for dc in -1i64..=1 {
                        let (nr, nc) = (r as i64 + dr, c as i64 + dc);
                        if (dr, dc) == (0, 0)
                            || nr < 0
                            || nc < 0
                            || nr >= rows as i64
                            || nc >= cols as i64
                        {
                            continue;
                        }
                        neighbours += 1;
                        let k = (nr as usize * cols + nc as usize) * dim;
                        for (f, x) in feature.iter_mut().zip(&self.pooled[k..k + dim]) {
                            *f += x;
                        }
                    }
                }
                let own = &self.pooled[(r * cols + c) * dim..(r * cols + c + 1) * dim];
                let (mix, scale) = if neighbours > 0 {
                    (self.mix, self.mix / neighbours as f32)
                } else {
                    (0.0, 0.0)
                };
                for (f, x) in feature.iter_mut().zip(own) {
                    *f = (1.0 - mix) * x + scale * *f;
                }
                if self.noise_sigma > 0.0 {
                    for f in feature.iter_mut() {
                        let n: f32 = StandardNormal.sample(&mut rng);
                        *f += self.noise_sigma * n;
                    }
                }
                l2_normalize(feature);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use glam::{Vec2, Vec3};
    use halo_tasks::config::CameraConfig;
    use halo_tasks::perception::cosine;

    use super::*;
    use crate::camera::{NadirCamera, level_attitude, world_from_body};
    use crate::world::raster::{Paint, Raster};

    /// A stand-in encoder: a deterministic pseudo-random unit vector per text.
    struct HashEncoder;

    impl TextEncoder for HashEncoder {
        fn dim(&self) -> usize {
            384
        }
        fn model_id(&self) -> &str {
            "hash"
        }
        fn embed(&self, text: &str) -> Result<Vec<f32>, halo_tasks::Error> {
            let seed = text
                .bytes()
                .fold(7u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut v: Vec<f32> = (0..384).map(|_| StandardNormal.sample(&mut rng)).collect();
            l2_normalize(&mut v);
            Ok(v)
        }
    }

    fn scene() -> (World, Frame) {
        let grass = ClassId::from_name("grass").unwrap();
        let pool = ClassId::from_name("pool").unwrap();
        let mut raster = Raster::new(
            400,
            400,
            0.25,
            Paint {
                class: grass,
                instance: 0,
                height_m: 0.0,
            },
        );
        raster.fill_rect(
            Vec2::new(40.0, 50.0),
            Vec2::new(60.0, 60.0),
            Paint {
                class: pool,
                instance: 3,
                height_m: -0.4,
            },
        );
        let world = World::from_raster(raster);
        let camera = NadirCamera::new(&CameraConfig::default()).unwrap();
        let pose = camera.world_from_camera(&world_from_body(
            Vec3::new(50.0, 50.0, 40.0),
            level_attitude(0.0),
        ));
        let mut frame = camera.new_frame();
        camera.render(&world, &pose, 1_000, &mut frame).unwrap();
        (world, frame)
    }

    #[test]
    fn patches_carry_their_caption_and_their_surroundings() {
        let (world, frame) = scene();
        let config = SimImageEncoderConfig {
            noise_sigma: 0.0,
            ..SimImageEncoderConfig::default()
        };
        let mut encoder = SimImageEncoder::new(
            &world,
            &HashEncoder,
            &PerceptionConfig::default(),
            &config,
            1,
        )
        .unwrap();
        let mut out = PatchFeatures::default();
        encoder.encode(&frame, &mut out).unwrap();
        assert_eq!((out.rows, out.cols, out.dim), (30, 40, 384));
        let pool = encoder
            .embedding_of(ClassId::from_name("pool").unwrap(), 3)
            .to_vec();
        let grass = encoder
            .embedding_of(ClassId::from_name("grass").unwrap(), 0)
            .to_vec();
        // Find a patch deep inside the pool and one far from it.
        let mut best_pool: f32 = -1.0;
        let mut best_grass: f32 = -1.0;
        let mut edge_grass_with_pool: f32 = 0.0;
        for r in 0..out.rows {
            for c in 0..out.cols {
                let f = out.feature(r, c);
                assert!((f.iter().map(|x| x * x).sum::<f32>() - 1.0).abs() < 1e-4);
                best_pool = best_pool.max(cosine(f, &pool));
                best_grass = best_grass.max(cosine(f, &grass));
                if cosine(f, &grass) > 0.8 {
                    edge_grass_with_pool = edge_grass_with_pool.max(cosine(f, &pool));
                }
            }
        }
        assert!(
            best_pool > 0.99 && best_grass > 0.99,
            "{best_pool} {best_grass}"
        );
        // Grass patches next to the pool carry some of it.
        assert!(edge_grass_with_pool > 0.2, "{edge_grass_with_pool}");
    }

    #[test]
    fn deterministic_per_seed_and_frame() {
        let (world, frame) = scene();
        let config = SimImageEncoderConfig::default();
        let encode = |seed| {
            let mut e = SimImageEncoder::new(
                &world,
                &HashEncoder,
                &PerceptionConfig::default(),
                &config,
                seed,
            )
            .unwrap();
            let mut out = PatchFeatures::default();
            e.encode(&frame, &mut out).unwrap();
            out
        };
        assert_eq!(encode(5), encode(5));
        assert_ne!(encode(5), encode(6));
        let bad = PerceptionConfig {
            feature_dim: 1152,
            ..PerceptionConfig::default()
        };
        assert!(SimImageEncoder::new(&world, &HashEncoder, &bad, &config, 0).is_err());
    }
}
