//! The experiment's files: PLY point clouds and a top-down PNG of reconstruction vs truth.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use image::{Rgb, RgbImage};
use nalgebra::Point3;

use crate::SimError;

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Binary little-endian PLY with float xyz and uchar rgb per vertex.
pub fn write_ply(path: &Path, points: &[Point3<f64>], colors: &[[u8; 3]]) -> Result<(), SimError> {
    let err = io_err(path);
    let mut out = BufWriter::new(File::create(path).map_err(&err)?);
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\ncomment halo recon\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        points.len()
    )
    .map_err(&err)?;
    for (i, p) in points.iter().enumerate() {
        for v in [p.x, p.y, p.z] {
            out.write_all(&(v as f32).to_le_bytes()).map_err(&err)?;
        }
        out.write_all(colors.get(i).unwrap_or(&[200, 200, 200]))
            .map_err(&err)?;
    }
    out.flush().map_err(&err)
}

/// What the top-down figure draws.
#[derive(Debug, Clone, Copy)]
pub struct TopDownClouds<'a> {
    pub truth: &'a [Point3<f64>],
    pub truth_colors: &'a [[u8; 3]],
    pub estimate: &'a [Point3<f64>],
    pub estimate_colors: &'a [[u8; 3]],
    /// Each estimated point's distance to the truth, metres.
    pub estimate_error_m: &'a [f64],
}

/// Three panels side by side, seen from above at `metres_per_px`: the truth's colours, the
/// reconstruction's colours, and each reconstructed point's distance to the truth (black 0 m
/// to red at `max_error_m` and beyond).
pub fn write_topdown(
    path: &Path,
    clouds: &TopDownClouds<'_>,
    metres_per_px: f64,
    max_error_m: f64,
) -> Result<(), SimError> {
    let TopDownClouds {
        truth,
        truth_colors,
        estimate,
        estimate_colors,
        estimate_error_m,
    } = *clouds;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in truth {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    if !(lo[0].is_finite() && hi[0] > lo[0] && hi[1] > lo[1]) {
        return Err(SimError::Recon("no truth points to draw".to_owned()));
    }
    let w = ((hi[0] - lo[0]) / metres_per_px).ceil() as u32 + 1;
    let h = ((hi[1] - lo[1]) / metres_per_px).ceil() as u32 + 1;
    let mut img = RgbImage::from_pixel(3 * w, h, Rgb([255, 255, 255]));
    let pixel = |p: &Point3<f64>| {
        let x = ((p.x - lo[0]) / metres_per_px).round();
        let y = ((hi[1] - p.y) / metres_per_px).round();
        (x >= 0.0 && y >= 0.0 && x < f64::from(w) && y < f64::from(h))
            .then_some((x as u32, y as u32))
    };
    for (p, c) in truth.iter().zip(truth_colors) {
        if let Some((x, y)) = pixel(p) {
            img.put_pixel(x, y, Rgb(*c));
        }
    }
    for ((p, c), e) in estimate.iter().zip(estimate_colors).zip(estimate_error_m) {
        if let Some((x, y)) = pixel(p) {
            img.put_pixel(w + x, y, Rgb(*c));
            let t = (e / max_error_m).clamp(0.0, 1.0);
            img.put_pixel(2 * w + x, y, Rgb([(255.0 * t) as u8, 0, 0]));
        }
    }
    img.save(path).map_err(|source| SimError::Image {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ply_header_counts_the_vertices_and_the_body_is_15_bytes_each() {
        let dir = std::env::temp_dir().join(format!("halo-ply-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("c.ply");
        let points = [Point3::new(1.0, 2.0, 3.0), Point3::new(-1.0, 0.5, 0.0)];
        write_ply(&path, &points, &[[1, 2, 3], [4, 5, 6]]).expect("written");
        let bytes = std::fs::read(&path).expect("read");
        let header_end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .expect("header")
            + 11;
        assert!(String::from_utf8_lossy(&bytes[..header_end]).contains("element vertex 2"));
        assert_eq!(bytes.len() - header_end, 2 * 15);
        assert_eq!(&bytes[header_end..header_end + 4], &1.0f32.to_le_bytes());
        std::fs::remove_dir_all(&dir).ok();
    }
}
