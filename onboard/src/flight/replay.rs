//! Image sources for `halo fly`, and the replay format: a directory with the frames as image
//! files, `images.csv` (`t_s,file`: when each was taken, seconds from the sequence's start)
//! and `gps.csv` (`t_s,lat_deg,lon_deg,alt_m`: the fixes, at their own rate). `halo sim
//! --save-replay DIR` writes one from a simulated mission.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use halo_tasks::link::Geodetic;
use halo_tasks::{Error, ReplayError};

pub const IMAGES_CSV: &str = "images.csv";
pub const GPS_CSV: &str = "gps.csv";
/// Fixes further apart than this are a dropout: a frame between them gets no fix.
const MAX_FIX_GAP_NS: u64 = 1_000_000_000;

/// A camera frame and the GPS fix taken with it.
#[derive(Debug, Clone)]
pub struct SourceFrame {
    /// Since the source started.
    pub t_ns: u64,
    pub width: u32,
    pub height: u32,
    /// RGB8, row-major.
    pub rgb: Arc<Vec<u8>>,
    pub fix: Option<Geodetic>,
    /// Where it came from, for errors and logs.
    pub label: String,
}

/// Where frames come from: a replayed sequence now, a live camera later.
pub trait ImageSource: Send + std::fmt::Debug {
    /// The newest frame taken by `now_ns` that was not returned yet; older ones not returned
    /// are skipped (a late camera task drops frames rather than falling behind).
    fn next_frame(&mut self, now_ns: u64) -> Result<Option<SourceFrame>, Error>;
    /// No frame will come again.
    fn exhausted(&self) -> bool;
    /// Frames skipped because a newer one was due.
    fn skipped(&self) -> u64;
    /// How long no frame has come, for a live source (`None`: a source that cannot be
    /// lost, such as a replay).
    fn silent_for_ns(&self, _now_ns: u64) -> Option<u64> {
        None
    }
}

#[derive(Debug, Deserialize, Serialize)]
struct ImageRow {
    t_s: f64,
    file: String,
}

#[derive(Debug, Deserialize, Serialize)]
struct GpsRow {
    t_s: f64,
    lat_deg: f64,
    lon_deg: f64,
    alt_m: f64,
}

fn seconds_to_ns(t_s: f64, path: &Path, line: usize) -> Result<u64, Error> {
    if !(t_s.is_finite() && t_s >= 0.0) {
        return Err(bad_row(
            path,
            line,
            format!("t_s must be a non-negative number of seconds, got {t_s}"),
        ));
    }
    Ok((t_s * 1e9).round() as u64)
}

fn read_rows<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<(usize, T)>, Error> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad_file(path, e))?;
    let mut rows = Vec::new();
    for (i, row) in reader.deserialize().enumerate() {
        // Line 1 is the header.
        let line = i + 2;
        let row: T = row.map_err(|e| bad_row(path, line, e.to_string()))?;
        rows.push((line, row));
    }
    Ok(rows)
}

/// A recorded sequence played back at the pace it was recorded.
#[derive(Debug)]
pub struct ReplaySource {
    dir: PathBuf,
    /// (taken at, image file), in time order.
    images: Vec<(u64, PathBuf)>,
    fixes: Vec<(u64, Geodetic)>,
    next: usize,
    skipped: u64,
}

impl ReplaySource {
    /// Reads and checks both tables; every listed image must exist.
    pub fn open(dir: &Path) -> Result<Self, Error> {
        let images_csv = dir.join(IMAGES_CSV);
        let mut images = Vec::new();
        for (line, row) in read_rows::<ImageRow>(&images_csv)? {
            let t = seconds_to_ns(row.t_s, &images_csv, line)?;
            let file = dir.join(&row.file);
            if !file.is_file() {
                return Err(bad_row(
                    &images_csv,
                    line,
                    format!("no image {}", file.display()),
                ));
            }
            if images.last().is_some_and(|(last, _)| *last > t) {
                return Err(bad_row(&images_csv, line, "t_s goes backwards".to_owned()));
            }
            images.push((t, file));
        }
        if images.is_empty() {
            return Err(bad_file(&images_csv, "no frames listed"));
        }
        let gps_csv = dir.join(GPS_CSV);
        let mut fixes: Vec<(u64, Geodetic)> = Vec::new();
        for (line, row) in read_rows::<GpsRow>(&gps_csv)? {
            let t = seconds_to_ns(row.t_s, &gps_csv, line)?;
            let valid = row.lat_deg.abs() <= 90.0
                && row.lon_deg.abs() <= 180.0
                && row.alt_m.is_finite()
                && row.alt_m.abs() < 1e5;
            if !valid {
                return Err(bad_row(
                    &gps_csv,
                    line,
                    format!(
                        "not a position on Earth: {}, {}, {} m",
                        row.lat_deg, row.lon_deg, row.alt_m
                    ),
                ));
            }
            if fixes.last().is_some_and(|(last, _)| *last > t) {
                return Err(bad_row(&gps_csv, line, "t_s goes backwards".to_owned()));
            }
            fixes.push((
                t,
                Geodetic {
                    lat_deg: row.lat_deg,
                    lon_deg: row.lon_deg,
                    alt_m: row.alt_m,
                },
            ));
        }
        Ok(Self {
            dir: dir.to_owned(),
            images,
            fixes,
            next: 0,
            skipped: 0,
        })
    }

    pub fn frame_count(&self) -> usize {
        self.images.len()
    }

    /// When the last frame was taken.
    pub fn duration_ns(&self) -> u64 {
        self.images.last().map_or(0, |(t, _)| *t)
    }

    /// The fix at `t_ns`, interpolated between the fixes around it; `None` in a dropout.
    pub fn fix_at(&self, t_ns: u64) -> Option<Geodetic> {
        let after = self.fixes.partition_point(|(t, _)| *t < t_ns);
        let next = self.fixes.get(after);
        if let Some((t, g)) = next
            && *t == t_ns
        {
            return Some(*g);
        }
        let (t0, a) = self.fixes.get(after.checked_sub(1)?)?;
        let (t1, b) = next?;
        if t1 - t0 > MAX_FIX_GAP_NS {
            return None;
        }
        let k = (t_ns - t0) as f64 / (t1 - t0) as f64;
        let lerp = |x: f64, y: f64| x + (y - x) * k;
        Some(Geodetic {
            lat_deg: lerp(a.lat_deg, b.lat_deg),
            lon_deg: lerp(a.lon_deg, b.lon_deg),
            alt_m: lerp(a.alt_m, b.alt_m),
        })
    }

    fn load(&self, index: usize) -> Result<SourceFrame, Error> {
        let (t_ns, path) = &self.images[index];
        let image = image::open(path)
            .map_err(|e| bad_file(path, e))?
            .into_rgb8();
        let label = path
            .strip_prefix(&self.dir)
            .unwrap_or(path)
            .display()
            .to_string();
        Ok(SourceFrame {
            t_ns: *t_ns,
            width: image.width(),
            height: image.height(),
            rgb: Arc::new(image.into_raw()),
            fix: self.fix_at(*t_ns),
            label,
        })
    }
}

impl ImageSource for ReplaySource {
    fn next_frame(&mut self, now_ns: u64) -> Result<Option<SourceFrame>, Error> {
        let due = self.images[self.next..].partition_point(|(t, _)| *t <= now_ns);
        if due == 0 {
            return Ok(None);
        }
        let index = self.next + due - 1;
        self.skipped += (due - 1) as u64;
        self.next = index + 1;
        self.load(index).map(Some)
    }

    fn exhausted(&self) -> bool {
        self.next >= self.images.len()
    }

    fn skipped(&self) -> u64 {
        self.skipped
    }
}

/// Writes a sequence in the replay format.
#[derive(Debug)]
pub struct ReplayWriter {
    dir: PathBuf,
    images: csv::Writer<std::fs::File>,
    gps: csv::Writer<std::fs::File>,
    frames: u64,
}

impl ReplayWriter {
    pub fn create(dir: &Path) -> Result<Self, Error> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |e: std::io::Error| Error::Io { path, source: e }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let table = |name: &str| {
            let path = dir.join(name);
            csv::Writer::from_path(&path).map_err(|e| bad_file(&path, e))
        };
        Ok(Self {
            dir: dir.to_owned(),
            images: table(IMAGES_CSV)?,
            gps: table(GPS_CSV)?,
            frames: 0,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// One frame (RGB8) taken at `t_ns`, as a PNG.
    pub fn frame(&mut self, t_ns: u64, width: u32, height: u32, rgb: &[u8]) -> Result<(), Error> {
        let file = format!("frame_{:05}.png", self.frames);
        let path = self.dir.join(&file);
        image::save_buffer(&path, rgb, width, height, image::ExtendedColorType::Rgb8)
            .map_err(|e| bad_file(&path, e))?;
        self.frames += 1;
        let row = ImageRow {
            t_s: t_ns as f64 * 1e-9,
            file,
        };
        self.images
            .serialize(row)
            .map_err(|e| bad_file(&self.dir.join(IMAGES_CSV), e))
    }

    pub fn fix(&mut self, t_ns: u64, at: &Geodetic) -> Result<(), Error> {
        let row = GpsRow {
            t_s: t_ns as f64 * 1e-9,
            lat_deg: at.lat_deg,
            lon_deg: at.lon_deg,
            alt_m: at.alt_m,
        };
        self.gps
            .serialize(row)
            .map_err(|e| bad_file(&self.dir.join(GPS_CSV), e))
    }

    /// Flushes both tables; what was written is complete once this returns.
    pub fn finish(&mut self) -> Result<(), Error> {
        for (name, table) in [(IMAGES_CSV, &mut self.images), (GPS_CSV, &mut self.gps)] {
            table.flush().map_err(|source| Error::Io {
                path: self.dir.join(name),
                source,
            })?;
        }
        Ok(())
    }
}

fn bad_row(path: &Path, line: usize, reason: String) -> Error {
    ReplayError::Row {
        path: path.to_owned(),
        line,
        reason,
    }
    .into()
}

fn bad_file(path: &Path, reason: impl std::fmt::Display) -> Error {
    ReplayError::File {
        path: path.to_owned(),
        reason: reason.to_string(),
    }
    .into()
}

#[cfg(test)]
#[path = "replay_tests.rs"]
mod tests;
