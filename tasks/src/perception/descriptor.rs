//! A whole-image descriptor for place recognition (loop-closure candidates), pooled from the
//! dense encoder's patch features.
//!
//! A nadir camera sees a revisited place under any yaw (a survey's return lane is flown the
//! other way), so the pooling is rotation invariant: the mean feature of the patches in the
//! image's inscribed centre disc and the mean of the ring around it, each made unit and
//! concatenated (scaled so the whole is unit). Two rings keep some layout that one global
//! mean would lose (a house in the centre with lawn around is not lawn with a house at the
//! edge). Patches outside the inscribed circle are left out: their set changes with yaw.

use super::image::PatchFeatures;
use super::text::l2_normalize;

/// The descriptor of `features` (`2 * dim` values, unit length), or `None` when the map is
/// empty, too small to hold a ring, or carries no signal (all zero or non-finite).
pub fn place_descriptor(features: &PatchFeatures) -> Option<Vec<f32>> {
    let (rows, cols, dim) = (features.rows, features.cols, features.dim);
    if rows < 2 || cols < 2 || dim == 0 || features.data.len() < rows * cols * dim {
        return None;
    }
    // Patch centres in patch units, from the image centre.
    let (centre_r, centre_c) = (rows as f32 / 2.0, cols as f32 / 2.0);
    let outer = rows.min(cols) as f32 / 2.0;
    let inner = outer / 2.0_f32.sqrt(); // equal areas inside and in the ring
    let mut pooled = vec![0.0f32; 2 * dim];
    let mut counts = [0u32; 2];
    for r in 0..rows {
        for c in 0..cols {
            let dr = r as f32 + 0.5 - centre_r;
            let dc = c as f32 + 0.5 - centre_c;
            let radius = (dr * dr + dc * dc).sqrt();
            if radius > outer {
                continue;
            }
            let feature = features.feature(r, c);
            if feature.iter().any(|v| !v.is_finite()) {
                continue;
            }
            let ring = usize::from(radius > inner);
            counts[ring] += 1;
            for (sum, v) in pooled[ring * dim..(ring + 1) * dim].iter_mut().zip(feature) {
                *sum += v;
            }
        }
    }
    if counts.contains(&0) {
        return None;
    }
    for half in pooled.chunks_mut(dim) {
        l2_normalize(half);
    }
    let norm = pooled.iter().map(|v| v * v).sum::<f32>().sqrt();
    if !(norm.is_finite() && norm > 0.0) {
        return None;
    }
    pooled.iter_mut().for_each(|v| *v /= norm);
    Some(pooled)
}

/// Euclidean distance between two descriptors (0 the same, 2 opposite for unit vectors);
/// `None` when their lengths differ.
pub fn descriptor_distance(a: &[f32], b: &[f32]) -> Option<f32> {
    (a.len() == b.len()).then(|| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f32>()
            .sqrt()
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    /// A map whose patch at (r, c) is the unit vector of `label(r, c)`.
    fn map(rows: usize, cols: usize, label: impl Fn(usize, usize) -> usize) -> PatchFeatures {
        let mut f = PatchFeatures::new(rows, cols, 4, 16);
        for r in 0..rows {
            for c in 0..cols {
                f.feature_mut(r, c)[label(r, c)] = 1.0;
            }
        }
        f
    }

    #[test]
    fn a_half_turn_of_the_view_gives_the_same_descriptor_and_another_scene_does_not() {
        let (rows, cols) = (12, 16);
        // A house (label 1) left of centre on lawn (0), a road (2) along the top.
        let scene = |r: usize, c: usize| match (r, c) {
            (0..=1, _) => 2,
            (5..=7, 5..=7) => 1,
            _ => 0,
        };
        let view = place_descriptor(&map(rows, cols, scene)).unwrap();
        let turned =
            place_descriptor(&map(rows, cols, |r, c| scene(rows - 1 - r, cols - 1 - c))).unwrap();
        assert_eq!(view.len(), 8);
        let norm: f32 = view.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "{norm}");
        assert!(descriptor_distance(&view, &turned).unwrap() < 1e-5);
        // The same classes, the house moved to the edge: the rings tell them apart.
        let moved = place_descriptor(&map(rows, cols, |r, c| match (r, c) {
            (0..=1, _) => 2,
            (8..=10, 1..=3) => 1,
            _ => 0,
        }))
        .unwrap();
        let water = place_descriptor(&map(rows, cols, |_, _| 3)).unwrap();
        let d_moved = descriptor_distance(&view, &moved).unwrap();
        let d_water = descriptor_distance(&view, &water).unwrap();
        assert!(d_moved > 0.1, "{d_moved}");
        assert!(d_water > d_moved && d_water > 1.2, "{d_water}");
    }

    #[test]
    fn empty_tiny_or_non_finite_maps_have_no_descriptor() {
        assert!(place_descriptor(&PatchFeatures::default()).is_none());
        assert!(place_descriptor(&map(1, 8, |_, _| 0)).is_none());
        let mut nan = map(6, 6, |_, _| 0);
        nan.data.iter_mut().for_each(|v| *v = f32::NAN);
        assert!(place_descriptor(&nan).is_none());
        let zero = PatchFeatures::new(6, 6, 4, 16);
        assert!(place_descriptor(&zero).is_none());
        assert!(descriptor_distance(&[1.0], &[1.0, 0.0]).is_none());
    }
}
