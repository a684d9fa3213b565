//! `halo fly --camera PIPELINE`: a live camera through GStreamer (feature `gstreamer`).
//!
//! The user's pipeline description is a source chain (an RTP/H.264 stream, `v4l2src`,
//! `nvarguscamerasrc`); halo appends `videoconvert ! video/x-raw,format=RGB ! appsink`, so
//! every frame reaches it as RGB8 whatever the camera sends. The appsink's streaming thread
//! keeps only the newest frame (the ones it replaces are counted stale); the camera task
//! takes it. A frame's time is its capture on the pipeline clock (base time + PTS), mapped
//! onto halo's clock by how long ago that was when the sample arrived.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;
use gstreamer_video as gst_video;
use halo_runtime::{Clock, RealClock};
use halo_tasks::{Error, ReplayError};

use super::replay::{ImageSource, SourceFrame};

/// What halo appends to the user's pipeline.
const TAIL: &str = "videoconvert ! video/x-raw,format=RGB ! appsink name=halo_camera \
                    max-buffers=1 drop=true sync=false";

/// The newest frame and what happened to the stream, shared with the streaming thread.
#[derive(Debug, Default)]
struct Latest {
    frame: Option<SourceFrame>,
    /// When the newest sample arrived, on the camera's own clock.
    arrived_ns: Option<u64>,
    frames: u64,
    stale: u64,
    bad_format: u64,
    /// End of stream or an error from an element: no frame will come again.
    ended: Option<String>,
}

fn lock(latest: &Mutex<Latest>) -> MutexGuard<'_, Latest> {
    latest.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A running GStreamer pipeline as an [`ImageSource`].
pub struct LiveCamera {
    pipeline: gst::Pipeline,
    latest: Arc<Mutex<Latest>>,
    clock: RealClock,
    description: String,
}

impl std::fmt::Debug for LiveCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveCamera")
            .field("pipeline", &self.description)
            .finish_non_exhaustive()
    }
}

fn camera_error(description: &str, reason: String) -> Error {
    ReplayError::Frame {
        label: format!("camera pipeline `{description}`"),
        reason,
    }
    .into()
}

impl LiveCamera {
    /// Parses and starts `description`: a pipeline that does not parse, or does not start
    /// within `start_timeout_s`, is refused here, before the flight, naming the element.
    pub fn open(description: &str, start_timeout_s: f64) -> Result<Self, Error> {
        gst::init().map_err(|e| camera_error(description, format!("GStreamer: {e}")))?;
        let full = format!("{description} ! {TAIL}");
        let element = gst::parse::launch(&full)
            .map_err(|e| camera_error(description, format!("does not parse: {e}")))?;
        let pipeline = element
            .downcast::<gst::Pipeline>()
            .map_err(|_| camera_error(description, "is not a pipeline".to_owned()))?;
        let sink = pipeline
            .by_name("halo_camera")
            .and_then(|e| e.downcast::<gst_app::AppSink>().ok())
            .ok_or_else(|| camera_error(description, "halo's appsink is missing".to_owned()))?;
        let latest = Arc::new(Mutex::new(Latest::default()));
        let clock = RealClock::new();
        sink.set_callbacks(
            gst_app::AppSinkCallbacks::builder()
                .new_sample({
                    let latest = Arc::clone(&latest);
                    move |sink| {
                        on_sample(sink, &latest, &clock);
                        Ok(gst::FlowSuccess::Ok)
                    }
                })
                .eos({
                    let latest = Arc::clone(&latest);
                    move |_| {
                        lock(&latest)
                            .ended
                            .get_or_insert_with(|| "end of stream".to_owned());
                    }
                })
                .build(),
        );
        let camera = Self {
            pipeline,
            latest,
            clock,
            description: description.to_owned(),
        };
        camera.start(start_timeout_s)?;
        Ok(camera)
    }

    fn start(&self, timeout_s: f64) -> Result<(), Error> {
        let bus = self
            .pipeline
            .bus()
            .ok_or_else(|| camera_error(&self.description, "has no bus".to_owned()))?;
        let refused = self.pipeline.set_state(gst::State::Playing).is_err();
        // An element that fails says so on the bus; a live source may take a while to play.
        let timeout = gst::ClockTime::from_mseconds((timeout_s.max(0.0) * 1e3) as u64);
        let wanted = [gst::MessageType::Error, gst::MessageType::AsyncDone];
        match bus.timed_pop_filtered(timeout, &wanted) {
            Some(msg) => match msg.view() {
                gst::MessageView::Error(e) => Err(camera_error(
                    &self.description,
                    format!("does not start: {}", element_error(e)),
                )),
                _ => Ok(()),
            },
            None if refused => Err(camera_error(
                &self.description,
                "does not start (no element said why)".to_owned(),
            )),
            // Live sources report no preroll: playing without an error is started.
            None => Ok(()),
        }?;
        Ok(())
    }

    /// Errors and end of stream from the bus since the last look.
    fn watch_bus(&self) {
        let Some(bus) = self.pipeline.bus() else {
            return;
        };
        while let Some(msg) = bus.pop_filtered(&[gst::MessageType::Error, gst::MessageType::Eos]) {
            let why = match msg.view() {
                gst::MessageView::Error(e) => element_error(e),
                _ => "end of stream".to_owned(),
            };
            let mut latest = lock(&self.latest);
            if latest.ended.is_none() {
                tracing::warn!("camera: the stream ended: {why}");
                latest.ended = Some(why);
            }
        }
    }

    /// `t_ns` on the camera's own clock as the caller's clock reads it, the caller's clock
    /// reading `now_ns` at this instant.
    fn on_callers_clock(&self, t_ns: u64, now_ns: u64) -> u64 {
        let offset = i128::from(now_ns) - i128::from(self.clock.now_ns());
        u64::try_from((i128::from(t_ns) + offset).max(0)).unwrap_or(u64::MAX)
    }

    /// Frames that arrived, frames of an unexpected format, and why the stream ended.
    pub fn counts(&self) -> (u64, u64, Option<String>) {
        let latest = lock(&self.latest);
        (latest.frames, latest.bad_format, latest.ended.clone())
    }
}

impl Drop for LiveCamera {
    fn drop(&mut self) {
        // Stopping cannot fail in a way worth more than a log line at shutdown.
        if let Err(e) = self.pipeline.set_state(gst::State::Null) {
            tracing::debug!("camera: stopping the pipeline: {e}");
        }
    }
}

/// The streaming thread's part: the newest sample, as RGB8 rows without padding.
fn on_sample(sink: &gst_app::AppSink, latest: &Mutex<Latest>, clock: &RealClock) {
    let Ok(sample) = sink.pull_sample() else {
        return;
    };
    let arrived_ns = clock.now_ns();
    let frame = sample_to_rgb(&sample);
    let mut l = lock(latest);
    match frame {
        Ok((width, height, rgb)) => {
            // How long before its arrival the frame was captured, on the pipeline clock.
            let age_ns = capture_age_ns(sink, &sample).unwrap_or(0);
            l.frames += 1;
            if l.frame.is_some() {
                l.stale += 1;
            }
            l.frame = Some(SourceFrame {
                t_ns: arrived_ns.saturating_sub(age_ns),
                width,
                height,
                rgb: Arc::new(rgb),
                fix: None,
                label: format!("camera frame {}", l.frames),
            });
            l.arrived_ns = Some(arrived_ns);
        }
        Err(why) => {
            l.bad_format += 1;
            if l.bad_format == 1 {
                tracing::warn!("camera: a frame of an unexpected format, dropped: {why}");
            }
        }
    }
}

/// "ELEMENT says ERROR", for an error message on the bus.
fn element_error(e: &gst::message::Error) -> String {
    let element = e
        .src()
        .map_or_else(|| "an element".to_owned(), |s| s.name().to_string());
    format!("{element} says {}", e.error())
}

fn sample_to_rgb(sample: &gst::Sample) -> Result<(u32, u32, Vec<u8>), String> {
    let caps = sample.caps().ok_or("a sample without caps")?;
    let info = gst_video::VideoInfo::from_caps(caps).map_err(|e| format!("caps {caps}: {e}"))?;
    if info.format() != gst_video::VideoFormat::Rgb {
        return Err(format!("format {:?}, expected RGB", info.format()));
    }
    let buffer = sample.buffer().ok_or("a sample without a buffer")?;
    let map = buffer.map_readable().map_err(|e| e.to_string())?;
    let (width, height) = (info.width(), info.height());
    let row = 3 * width as usize;
    let stride = info.stride().first().copied().unwrap_or(0).max(0) as usize;
    if stride < row || map.len() < stride * (height as usize - 1) + row {
        return Err(format!(
            "{} bytes for {width}x{height} RGB with stride {stride}",
            map.len()
        ));
    }
    let mut rgb = Vec::with_capacity(row * height as usize);
    for y in 0..height as usize {
        rgb.extend_from_slice(&map[y * stride..y * stride + row]);
    }
    Ok((width, height, rgb))
}

fn capture_age_ns(sink: &gst_app::AppSink, sample: &gst::Sample) -> Option<u64> {
    let pts = sample.buffer()?.pts()?;
    let segment = sample.segment()?.downcast_ref::<gst::ClockTime>()?;
    let running = segment.to_running_time(pts)?;
    let captured = sink.base_time()? + running;
    let now = sink.clock()?.time()?;
    Some(now.saturating_sub(captured).nseconds())
}

impl ImageSource for LiveCamera {
    fn next_frame(&mut self, now_ns: u64) -> Result<Option<SourceFrame>, Error> {
        self.watch_bus();
        let mut latest = lock(&self.latest);
        let Some(mut frame) = latest.frame.take() else {
            return Ok(None);
        };
        frame.t_ns = self.on_callers_clock(frame.t_ns, now_ns);
        Ok(Some(frame))
    }

    fn exhausted(&self) -> bool {
        // A live stream that ends is a lost camera (see `silent_for_ns`), not a replay
        // that is done: the run goes on, holding, until the failsafe acts.
        false
    }

    fn skipped(&self) -> u64 {
        lock(&self.latest).stale
    }

    fn silent_for_ns(&self, now_ns: u64) -> Option<u64> {
        let arrived_ns = lock(&self.latest).arrived_ns;
        let last = arrived_ns.map_or(0, |t| self.on_callers_clock(t, now_ns));
        Some(now_ns.saturating_sub(last))
    }
}
