//! `halo fly --ros2-camera`: frames from a sensor_msgs/Image (or CompressedImage) topic and
//! fixes from a sensor_msgs/NavSatFix topic, as an [`ImageSource`]. The newest frame wins
//! (older ones are counted stale); each takes the newest fix no older than
//! `ros2.camera.max_fix_age_s` before it. Bad input costs the message, never the flight:
//! an unsupported encoding, a buffer of the wrong size, an image that does not decode, a
//! fix without a fix, each is counted and named in the log once.

use std::collections::BTreeMap;
use std::sync::Arc;

use halo_tasks::Error;
use halo_tasks::config::Ros2Config;
use halo_tasks::link::Geodetic;
use ros2_client::qos::{Durability, History};
use ros2_client::{Context, Node, QosProfile, Subscription};
use serde::Serialize;

use super::msgs::{CompressedImage, Header, Image, NavSatFix};
use super::node::{join, subscription};
use crate::OnboardError;
use crate::flight::{ImageSource, SourceFrame};

/// What the source dropped, by reason, and what it took.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CameraCounts {
    pub frames: u64,
    pub stale: u64,
    pub fixes: u64,
    /// Dropped messages by reason ("encoding yuv422", "no fix", ...).
    pub dropped: BTreeMap<String, u64>,
}

/// A frame taken off the topic: its header, size and RGB8 pixels, or why it was dropped.
type Decoded = Result<(Header, u32, u32, Vec<u8>), String>;

enum Frames {
    Raw(Subscription<Image>),
    Compressed(Subscription<CompressedImage>),
}

pub struct RosCamera {
    frames: Frames,
    fixes: Option<Subscription<NavSatFix>>,
    /// Fixes by their stamp (Unix ns), the last few seconds.
    recent_fixes: Vec<(u64, Geodetic)>,
    max_fix_age_ns: u64,
    latest: Option<SourceFrame>,
    last_arrival_ns: Option<u64>,
    counts: CameraCounts,
    _node: Node,
    _context: Context,
}

impl std::fmt::Debug for RosCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosCamera")
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

fn sensor_qos() -> QosProfile {
    // Best effort matches camera drivers' SensorDataQoS and reliable publishers alike.
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

fn stamp_ns(header: &Header) -> u64 {
    u64::try_from(header.stamp.sec).unwrap_or(0) * 1_000_000_000 + u64::from(header.stamp.nanosec)
}

/// RGB8 rows without padding from a raw image, or why not.
pub fn raw_to_rgb(image: &Image) -> Result<Vec<u8>, String> {
    let channels = match image.encoding.as_str() {
        "rgb8" | "bgr8" => 3,
        "rgba8" | "bgra8" => 4,
        "mono8" => 1,
        other => return Err(format!("encoding {other}")),
    };
    let (w, h) = (image.width as usize, image.height as usize);
    let row = w * channels;
    let step = image.step as usize;
    if w == 0 || h == 0 || step < row || image.data.len() < step * (h - 1) + row {
        return Err("size".to_owned());
    }
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let line = &image.data[y * step..y * step + row];
        for px in line.chunks_exact(channels) {
            match image.encoding.as_str() {
                "rgb8" | "rgba8" => rgb.extend_from_slice(&px[..3]),
                "bgr8" | "bgra8" => rgb.extend_from_slice(&[px[2], px[1], px[0]]),
                _ => rgb.extend_from_slice(&[px[0], px[0], px[0]]),
            }
        }
    }
    Ok(rgb)
}

fn compressed_to_rgb(image: &CompressedImage) -> Result<(u32, u32, Vec<u8>), String> {
    let decoded = image::load_from_memory(&image.data).map_err(|_| {
        let format = image.format.split(';').next().unwrap_or("").trim();
        format!("undecodable {format}")
    })?;
    let rgb = decoded.to_rgb8();
    Ok((rgb.width(), rgb.height(), rgb.into_raw()))
}

impl RosCamera {
    pub fn open(config: &Ros2Config) -> Result<Self, OnboardError> {
        let name = format!("{}_camera", config.node_name);
        let (context, mut node, _) = join(config, &name)?;
        let c = &config.camera;
        let ns = config.namespace.as_str();
        let frames = if c.compressed {
            Frames::Compressed(subscription(
                &mut node,
                ns,
                ("camera.image", &c.image),
                &sensor_qos(),
            )?)
        } else {
            Frames::Raw(subscription(
                &mut node,
                ns,
                ("camera.image", &c.image),
                &sensor_qos(),
            )?)
        };
        let fixes = if c.fix.is_empty() {
            None
        } else {
            Some(subscription(
                &mut node,
                ns,
                ("camera.fix", &c.fix),
                &sensor_qos(),
            )?)
        };
        Ok(Self {
            frames,
            fixes,
            recent_fixes: Vec::new(),
            max_fix_age_ns: (c.max_fix_age_s * 1e9) as u64,
            latest: None,
            last_arrival_ns: None,
            counts: CameraCounts::default(),
            _node: node,
            _context: context,
        })
    }

    pub fn counts(&self) -> &CameraCounts {
        &self.counts
    }

    /// A message dropped for `reason`: counted, and logged the first time for each reason.
    fn drop_message(&mut self, what: &str, reason: String) {
        let count = self.counts.dropped.entry(reason.clone()).or_insert(0);
        *count += 1;
        if *count == 1 {
            tracing::warn!("ROS 2 camera: a {what} dropped ({reason}); further ones are counted");
        }
    }

    fn take_fixes(&mut self) {
        let Some(fixes) = &self.fixes else {
            return;
        };
        let mut taken = Vec::new();
        for _ in 0..64 {
            match fixes.take() {
                Ok(Some((fix, _))) => taken.push(Ok(fix)),
                Ok(None) => break,
                Err(e) => taken.push(Err(format!("{e:?}"))),
            }
        }
        for fix in taken {
            match fix {
                Ok(fix) if fix.status.status < 0 => self.drop_message("fix", "no fix".to_owned()),
                Ok(fix)
                    if !(fix.latitude.is_finite()
                        && fix.longitude.is_finite()
                        && fix.altitude.is_finite()
                        && fix.latitude.abs() <= 90.0
                        && fix.longitude.abs() <= 180.0) =>
                {
                    self.drop_message("fix", "coordinates out of range".to_owned());
                }
                Ok(fix) => {
                    self.counts.fixes += 1;
                    let at = Geodetic {
                        lat_deg: fix.latitude,
                        lon_deg: fix.longitude,
                        alt_m: fix.altitude,
                    };
                    self.recent_fixes.push((stamp_ns(&fix.header), at));
                }
                Err(_) => self.drop_message("fix", "does not decode".to_owned()),
            }
        }
        // A few seconds of fixes are enough to match any frame still due.
        if self.recent_fixes.len() > 100 {
            let excess = self.recent_fixes.len() - 100;
            self.recent_fixes.drain(..excess);
        }
    }

    /// The newest fix stamped at or before `t_ns` and at most the configured age older.
    fn fix_for(&self, t_ns: u64) -> Option<Geodetic> {
        self.recent_fixes
            .iter()
            .filter(|(at, _)| *at <= t_ns && t_ns - *at <= self.max_fix_age_ns)
            .max_by_key(|(at, _)| *at)
            .map(|(_, fix)| *fix)
    }

    fn take_frames(&mut self, now_ns: u64) {
        let mut taken: Vec<Decoded> = Vec::new();
        for _ in 0..16 {
            let next = match &self.frames {
                Frames::Raw(s) => s.take().map(|m| {
                    m.map(|(image, _)| {
                        raw_to_rgb(&image).map(|rgb| (image.header, image.width, image.height, rgb))
                    })
                }),
                Frames::Compressed(s) => s.take().map(|m| {
                    m.map(|(image, _)| {
                        compressed_to_rgb(&image).map(|(w, h, rgb)| (image.header, w, h, rgb))
                    })
                }),
            };
            match next {
                Ok(Some(frame)) => taken.push(frame),
                Ok(None) => break,
                Err(e) => taken.push(Err(format!("does not decode: {e:?}"))),
            }
        }
        for frame in taken {
            match frame {
                Ok((header, width, height, rgb)) => {
                    self.counts.frames += 1;
                    if self.latest.is_some() {
                        self.counts.stale += 1;
                    }
                    let stamp = stamp_ns(&header);
                    // Taken this long before now by its stamp (Unix time, the publisher's
                    // clock): at most a second, so a camera with a wrong clock still flies.
                    let unix_now_ns = halo_runtime::unix_time_us() * 1000;
                    let age_ns = unix_now_ns.saturating_sub(stamp).min(1_000_000_000);
                    self.last_arrival_ns = Some(now_ns);
                    self.latest = Some(SourceFrame {
                        t_ns: now_ns.saturating_sub(age_ns),
                        width,
                        height,
                        rgb: Arc::new(rgb),
                        fix: self.fix_for(stamp),
                        label: format!("ROS 2 frame {} (stamp {stamp} ns)", self.counts.frames),
                    });
                }
                Err(reason) => self.drop_message("frame", reason),
            }
        }
    }
}

impl ImageSource for RosCamera {
    fn next_frame(&mut self, now_ns: u64) -> Result<Option<SourceFrame>, Error> {
        self.take_fixes();
        self.take_frames(now_ns);
        Ok(self.latest.take())
    }

    fn exhausted(&self) -> bool {
        false
    }

    fn skipped(&self) -> u64 {
        self.counts.stale
    }

    fn silent_for_ns(&self, now_ns: u64) -> Option<u64> {
        Some(now_ns.saturating_sub(self.last_arrival_ns.unwrap_or(0)))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn image(encoding: &str, width: u32, height: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            encoding: encoding.to_owned(),
            width,
            height,
            step,
            data,
            ..Image::default()
        }
    }

    #[test]
    fn bgr_rows_with_padding_become_packed_rgb() {
        // 2 x 2 bgr8 with 2 bytes of padding a row.
        let data = vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0];
        let rgb = raw_to_rgb(&image("bgr8", 2, 2, 8, data)).unwrap();
        assert_eq!(rgb, [3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
    }

    #[test]
    fn an_unsupported_encoding_or_a_short_buffer_is_named() {
        assert_eq!(
            raw_to_rgb(&image("yuv422", 2, 2, 4, vec![0; 8])),
            Err("encoding yuv422".to_owned())
        );
        assert_eq!(
            raw_to_rgb(&image("rgb8", 2, 2, 6, vec![0; 11])),
            Err("size".to_owned())
        );
        assert_eq!(
            raw_to_rgb(&image("mono8", 0, 2, 0, Vec::new())),
            Err("size".to_owned())
        );
    }
}
