//! Metric scale of each F3DR batch.
//!
//! The network's geometry is up to an unknown scale that changes from batch to batch. Two
//! measurements of it:
//! - **GPS**: camera-centre baselines against GPS baselines (centres, not raw
//!   `camera_from_world` translations: those equal the centres only for a nadir camera with
//!   little rotation). HALO averages consecutive-frame distance ratios; with 2 m baselines
//!   and metre GPS noise each ratio is mostly noise and their mean is biased high (noise
//!   lengthens a baseline on average), so this fits the scale of the similarity between the
//!   batch's centres and its fixes instead (see [`gps_scale`]).
//! - **Overlap**: the median ratio of the previous batch's metric depth to this batch's depth
//!   over the frames both saw (as VGGT-SLAM scales submaps without GPS).
//!
//! The estimate for a batch starts from the overlap ratio (it follows the network's
//! per-batch scale exactly) and moves towards the GPS value by HALO's EMA
//! (`s <- alpha * s_gps + (1 - alpha) * s`), which averages GPS noise over batches while
//! the overlap keeps the scale from drifting.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

use crate::{Error, GeometryError};

/// How one batch's scale was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ScaleSource {
    /// First batch: from GPS alone.
    Gps,
    /// The overlap ratio nudged towards GPS.
    OverlapAndGps,
    /// The overlap ratio alone (no GPS mode, or GPS baselines too short).
    Overlap,
    /// Nothing measured it (first batch without GPS): the caller's nominal scale, which
    /// only sets the unit (so metre thresholds fit the scene); the map is not metric.
    Nominal,
}

/// Per-batch metric scale from GPS and overlap depth ratios.
#[derive(Debug, Clone)]
pub struct ScaleEstimator {
    alpha: f64,
    min_baseline_m: f64,
    use_gps: bool,
    window_frames: usize,
    last: Option<f64>,
    /// Recent frames: (centre along the F3DR chain in the current unit, GPS fix).
    window: VecDeque<(Vector3<f64>, Vector3<f64>)>,
}

impl ScaleEstimator {
    /// GPS is compared with the chained trajectory over the last `window_frames` frames.
    pub fn new(alpha: f64, min_baseline_m: f64, use_gps: bool, window_frames: usize) -> Self {
        Self {
            alpha,
            min_baseline_m,
            use_gps,
            window_frames: window_frames.max(3),
            last: None,
            window: VecDeque::with_capacity(window_frames.max(3)),
        }
    }

    /// The scale for the next batch. `centres` are the batch's camera centres in its own
    /// unit; `gps` the fixes at the same frames (metres, outliers already gated out);
    /// `overlap_ratio` the previous batch's metric depth over this batch's on shared frames;
    /// `chain_from_first` where the chain of F3DR relative poses puts this batch's first
    /// camera; frames from `fresh` on are new (not in the previous batch); `nominal` is the
    /// scale to use when nothing measures one.
    ///
    /// The first batch is scaled by GPS over its own frames. Later batches start from the
    /// overlap ratio; GPS then measures how far the chain's unit is off over the whole window
    /// (tens of metres, where a single batch spans ten), and HALO's EMA moves the scale by
    /// `alpha` of that: `s <- alpha * s_gps + (1 - alpha) * s_overlap`.
    pub fn next(
        &mut self,
        chain_from_first: &Isometry3<f64>,
        centres: &[Vector3<f64>],
        gps: &[Option<Vector3<f64>>],
        overlap_ratio: Option<f64>,
        fresh: usize,
        nominal: f64,
    ) -> Result<(f64, ScaleSource), Error> {
        if centres.len() != gps.len() {
            return Err(GeometryError::Parameter {
                name: "scale".to_owned(),
                reason: format!(
                    "{} camera centres but {} GPS slots",
                    centres.len(),
                    gps.len()
                ),
            }
            .into());
        }
        let overlap = overlap_ratio.filter(|r| r.is_finite() && *r > 0.0);
        let predicted = overlap.or(self.last);
        let (scale, source) = match predicted {
            None => match gps_scale(centres, gps, self.min_baseline_m).filter(|_| self.use_gps) {
                Some(g) => (g, ScaleSource::Gps),
                None => (nominal, ScaleSource::Nominal),
            },
            Some(s_pred) => {
                self.observe(chain_from_first, centres, gps, s_pred, fresh);
                let (chain, fixes): (Vec<_>, Vec<_>) =
                    self.window.iter().map(|(c, g)| (*c, Some(*g))).unzip();
                match gps_scale(&chain, &fixes, self.min_baseline_m).filter(|_| self.use_gps) {
                    Some(k) => {
                        let s = s_pred * (1.0 + self.alpha * (k - 1.0));
                        self.rescale_window(s / s_pred);
                        (s, ScaleSource::OverlapAndGps)
                    }
                    None => (s_pred, ScaleSource::Overlap),
                }
            }
        };
        if predicted.is_none() {
            self.observe(chain_from_first, centres, gps, scale, 0);
        }
        self.last = Some(scale);
        Ok((scale, source))
    }

    fn observe(
        &mut self,
        chain_from_first: &Isometry3<f64>,
        centres: &[Vector3<f64>],
        gps: &[Option<Vector3<f64>>],
        scale: f64,
        fresh: usize,
    ) {
        if !self.use_gps {
            return;
        }
        for (c, g) in centres.iter().zip(gps).skip(fresh) {
            let Some(g) = g else { continue };
            if self.window.len() == self.window_frames {
                self.window.pop_front();
            }
            let chained = chain_from_first * Point3::from(c * scale);
            self.window.push_back((chained.coords, *g));
        }
    }

    /// After a unit change by `factor`, the window's chained centres are re-expressed about
    /// the newest one, so old and new frames keep measuring the same unit.
    fn rescale_window(&mut self, factor: f64) {
        let Some(&(anchor, _)) = self.window.back() else {
            return;
        };
        for (c, _) in &mut self.window {
            *c = anchor + (*c - anchor) * factor;
        }
    }
}

/// Scale of the least-squares similarity taking the predicted centres onto the GPS fixes
/// (Umeyama's `trace(D S) / var(centres)`), over the frames with a fix; `None` when fewer
/// than 3 frames have one or the fixes span less than `min_baseline_m` (RMS distance from
/// their mean). Ratios of baseline lengths would be biased upwards by GPS noise (a noisy
/// baseline's length is longer on average); this is not, because the noise does not
/// correlate with the predicted centres.
pub fn gps_scale(
    centres: &[Vector3<f64>],
    gps: &[Option<Vector3<f64>>],
    min_baseline_m: f64,
) -> Option<f64> {
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = centres
        .iter()
        .zip(gps)
        .filter_map(|(c, g)| g.map(|g| (*c, g)))
        .filter(|(c, g)| c.iter().chain(g.iter()).all(|v| v.is_finite()))
        .collect();
    if pairs.len() < 3 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean_c = pairs.iter().map(|p| p.0).sum::<Vector3<f64>>() / n;
    let mean_g = pairs.iter().map(|p| p.1).sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    let (mut var_c, mut var_g) = (0.0, 0.0);
    for (c, g) in &pairs {
        let (dc, dg) = (c - mean_c, g - mean_g);
        cov += dg * dc.transpose();
        var_c += dc.norm_squared();
        var_g += dg.norm_squared();
    }
    if var_c <= 0.0 || (var_g / n).sqrt() < min_baseline_m {
        return None;
    }
    let svd = cov.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let sign = if u.determinant() * v_t.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let sv = svd.singular_values;
    let trace = sv[0] + sv[1] + sign * sv[2];
    let scale = trace / var_c;
    (scale.is_finite() && scale > 0.0).then_some(scale)
}

/// Median of `reference[i] / depth[i]` over pixels (every `stride`-th) valid in both.
pub fn median_depth_ratio(reference: &[f32], depth: &[f32], stride: usize) -> Option<f64> {
    median_depth_ratio_over(&[(reference, depth)], stride)
}

/// [`median_depth_ratio`] over several frame pairs at once (a batch's overlap frames).
pub fn median_depth_ratio_over(pairs: &[(&[f32], &[f32])], stride: usize) -> Option<f64> {
    let mut ratios: Vec<f64> = pairs
        .iter()
        .flat_map(|(reference, depth)| reference.iter().zip(depth.iter()).step_by(stride.max(1)))
        .filter(|(r, d)| r.is_finite() && d.is_finite() && **r > 0.0 && **d > 0.0)
        .map(|(r, d)| f64::from(*r) / f64::from(*d))
        .collect();
    median(&mut ratios)
}

/// Median of every `stride`-th valid (finite, positive) depth.
pub fn median_depth(depth: &[f32], stride: usize) -> Option<f64> {
    let mut valid: Vec<f64> = depth
        .iter()
        .step_by(stride.max(1))
        .filter(|d| d.is_finite() && **d > 0.0)
        .map(|d| f64::from(*d))
        .collect();
    median(&mut valid)
}

/// Too few samples (under 16) have no trustworthy median.
fn median(values: &mut [f64]) -> Option<f64> {
    if values.len() < 16 {
        return None;
    }
    let mid = values.len() / 2;
    let (_, median, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*median)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, step: f64) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|i| Vector3::new(i as f64 * step, 0.0, 0.0))
            .collect()
    }

    #[test]
    fn gps_scale_is_the_ratio_of_baselines_and_skips_short_ones() {
        let centres = line(6, 0.1);
        let gps: Vec<_> = line(6, 2.0).into_iter().map(Some).collect();
        let s = gps_scale(&centres, &gps, 1.0).expect("baselines");
        assert!((s - 20.0).abs() < 1e-9, "{s}");
        assert!(
            gps_scale(&centres, &gps, 100.0).is_none(),
            "spread too short"
        );
        let mut missing = gps.clone();
        missing.iter_mut().for_each(|g| *g = None);
        assert!(gps_scale(&centres, &missing, 1.0).is_none());
    }

    #[test]
    fn the_network_frame_may_be_rotated_and_gps_noise_does_not_bias_the_scale() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        // Centres in a frame rotated 90 deg from the world (a nadir camera's).
        let centres: Vec<_> = (0..6)
            .map(|i| Vector3::new(0.0, -0.05 * f64::from(i), 0.0))
            .collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let noise = Normal::new(0.0, 1.5).expect("sigma");
        let mut sum = 0.0;
        for _ in 0..400 {
            let gps: Vec<_> = (0..6)
                .map(|i| {
                    let mut p = Vector3::new(2.0 * f64::from(i), 0.0, 40.0);
                    p.iter_mut().for_each(|v| *v += noise.sample(&mut rng));
                    Some(p)
                })
                .collect();
            sum += gps_scale(&centres, &gps, 1.0).unwrap_or(0.0);
        }
        let mean = sum / 400.0;
        // Distance ratios of these 2-10 m baselines with 1.5 m noise average ~25 % high.
        assert!(
            (mean / 40.0 - 1.0).abs() < 0.05,
            "mean scale {mean}, truth 40"
        );
    }

    #[test]
    fn overlap_follows_the_batch_and_gps_corrects_the_unit_by_alpha() {
        let mut est = ScaleEstimator::new(0.1, 1.0, true, 30);
        let id = Isometry3::identity();
        // Batch 0: 6 frames 2 m apart, the network's unit 0.1 m per... 20 m per unit.
        let centres = line(6, 0.1);
        let gps: Vec<_> = line(6, 2.0).into_iter().map(Some).collect();
        let (s0, src0) = est.next(&id, &centres, &gps, None, 0, 1.0).expect("first");
        assert_eq!(src0, ScaleSource::Gps);
        assert!((s0 - 20.0).abs() < 1e-9);
        // Batch 1 starts at frame 3 (x = 6 m); its overlap ratio says 18, 10 % short, so the
        // chain runs 10 % short of GPS and the EMA moves a tenth of the way back.
        let chain = Isometry3::translation(6.0, 0.0, 0.0);
        let gps1: Vec<_> = (0..6)
            .map(|i| Some(Vector3::new(6.0 + 2.0 * f64::from(i), 0.0, 0.0)))
            .collect();
        let (s1, src1) = est
            .next(&chain, &centres, &gps1, Some(18.0), 3, 1.0)
            .expect("second");
        assert_eq!(src1, ScaleSource::OverlapAndGps);
        assert!(s1 > 18.0 && s1 < 20.0, "{s1}");
        let mut no_gps = ScaleEstimator::new(0.1, 1.0, false, 30);
        assert_eq!(
            no_gps.next(&id, &centres, &gps, None, 0, 1.0).expect("ok"),
            (1.0, ScaleSource::Nominal)
        );
        assert_eq!(
            no_gps
                .next(&chain, &centres, &gps, Some(1.5), 3, 1.0)
                .expect("ok"),
            (1.5, ScaleSource::Overlap)
        );
    }

    #[test]
    fn a_drifting_unit_is_held_near_the_truth() {
        let mut est = ScaleEstimator::new(0.1, 1.0, true, 30);
        // Each batch: 6 frames 0.1 units apart, truly 2 m (20 m per unit), and each overlap
        // ratio claims 1 % less than the last scale.
        let centres = line(6, 0.1);
        let first_gps: Vec<_> = line(6, 2.0).into_iter().map(Some).collect();
        let mut s = est
            .next(&Isometry3::identity(), &centres, &first_gps, None, 0, 1.0)
            .expect("first")
            .0;
        let mut chain_x = 0.0;
        for b in 1..60 {
            // The batch starts 3 frames (0.3 units) along the previous one, at its scale.
            chain_x += 0.3 * s;
            let x0 = 6.0 * f64::from(b);
            let gps: Vec<_> = (0..6)
                .map(|i| Some(Vector3::new(x0 + 2.0 * f64::from(i), 0.0, 0.0)))
                .collect();
            let chain = Isometry3::translation(chain_x, 0.0, 0.0);
            s = est
                .next(&chain, &centres, &gps, Some(s * 0.99), 3, 1.0)
                .expect("next")
                .0;
        }
        // Overlap alone would give 20 * 0.99^59 = 11.1.
        assert!(s > 17.0 && s < 21.0, "{s}");
    }

    #[test]
    fn median_ratio_ignores_invalid_pixels() {
        let reference: Vec<f32> = (0..100).map(|i| 2.0 * (i as f32 + 1.0)).collect();
        let mut depth: Vec<f32> = (0..100).map(|i| i as f32 + 1.0).collect();
        depth[3] = f32::NAN;
        depth[5] = -1.0;
        let r = median_depth_ratio(&reference, &depth, 1).expect("enough");
        assert!((r - 2.0).abs() < 1e-6);
        assert!(median_depth_ratio(&reference[..4], &depth[..4], 1).is_none());
        // Over two frames: ten pairs at ratio 3 and eleven at 2 (the second with a NaN).
        let (a, b) = (vec![3.0f32; 10], vec![1.0f32; 10]);
        let (mut c, d) = (vec![4.0f32; 12], vec![2.0f32; 12]);
        c[0] = f32::NAN;
        let r = median_depth_ratio_over(&[(&a, &b), (&c, &d)], 1).expect("21 pairs");
        assert_eq!(r, 2.0);
        assert_eq!(median_depth(&d, 1), None, "12 depths are too few");
        assert_eq!(median_depth(&depth, 1), Some(52.0));
        let mut est = ScaleEstimator::new(0.1, 1.0, true, 30);
        assert!(
            est.next(&Isometry3::identity(), &line(3, 1.0), &[None], None, 0, 1.0)
                .is_err()
        );
    }
}
