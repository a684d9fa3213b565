//! The flight platform's body and endpoints for the mission graph.

use std::sync::{Arc, Mutex};

use halo_tasks::config::TerminationKind;
use halo_tasks::geometry::GeometryReport;
use halo_tasks::link::{FlightLink, Geodetic, LocalFrame};
use halo_tasks::mission::{MapCore, RelevancyTermination, Termination};
use halo_tasks::perception::PatchFeatures;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::replay::{ImageSource, SourceFrame};
use crate::OnboardError;
use crate::frames::{Captured, FixRecord};
use crate::platform::{Camera, GeometrySource, Platform, Reconstructed, Vehicle};
use crate::reconstruction::{ImageFrame, Reconstruction};
use crate::state::{Hold, MissionState, nadir_world_from_camera};

/// A route waypoint counts as reached this close (GPS error, the autopilot's acceptance
/// radius).
const REACHED_M: f32 = 5.0;

/// In flight nothing knows where the goal is: the oracle becomes relevancy.
#[derive(Debug)]
pub struct FlightBody {
    termination: TerminationKind,
    relevancy_threshold: f32,
    relevancy_frames: u32,
}

impl FlightBody {
    pub fn new(mission: &halo_tasks::config::MissionConfig) -> Self {
        Self {
            termination: mission.termination,
            relevancy_threshold: mission.relevancy_threshold as f32,
            relevancy_frames: mission.relevancy_frames,
        }
    }
}

impl Platform for FlightBody {
    type Frame = SourceFrame;
    type Error = OnboardError;

    fn begin_task(
        &mut self,
        _index: usize,
        _text: &str,
        _now_ns: u64,
    ) -> Result<Option<Box<dyn Termination>>, OnboardError> {
        Ok(match self.termination {
            TerminationKind::Operator => None,
            TerminationKind::Oracle | TerminationKind::Relevancy => Some(Box::new(
                RelevancyTermination::new(self.relevancy_threshold, self.relevancy_frames),
            )),
        })
    }

    fn end_task(&mut self, _: usize, _: bool, _: &str, _: u64, _: &MapCore) {}
}

impl ImageFrame for SourceFrame {
    fn rgb(&self) -> Arc<Vec<u8>> {
        Arc::clone(&self.rgb)
    }
}

/// ENU metres of a fix, in the plan's frame.
fn enu(frame: &LocalFrame, at: &Geodetic) -> Vector3<f64> {
    let p = frame.to_enu(at);
    Vector3::new(p.e, p.n, p.u)
}

/// The source's newest frame through the motion gate, with its fix in the plan's frame and
/// a nadir pose at the fix as the reconstructor's hint. Frames without a fix are kept: the
/// reconstructor bridges dropouts.
pub(super) struct FlightCamera {
    pub source: Box<dyn ImageSource>,
    pub frame: LocalFrame,
    /// Without an autopilot the frames' fixes are the vehicle's position.
    pub positions_from_fixes: bool,
    pub altitude_m: f64,
    /// The autopilot: the vehicle's position and attitude at each frame's time.
    pub link: Option<Arc<Mutex<FlightLink>>>,
}

impl FlightCamera {
    /// A live source silent for `link.camera_lost_s` holds the hops until it speaks again.
    fn watch_silence(&self, s: &mut MissionState<FlightBody>, now_ns: u64) {
        let Some(silent_ns) = self.source.silent_for_ns(now_ns) else {
            return;
        };
        let lost_ns = (s.config.link.camera_lost_s * 1e9) as u64;
        match (&s.hold, silent_ns >= lost_ns) {
            (None, true) => {
                let reason = format!("camera lost: no frame for {:.1} s", silent_ns as f64 * 1e-9);
                tracing::warn!("{reason}; holding the hops");
                s.hold = Some(Hold {
                    reason,
                    since_ns: now_ns,
                    failsafe_sent: false,
                });
            }
            (Some(_), false) => {
                tracing::info!("camera back: hops resume");
                s.hold = None;
            }
            _ => {}
        }
    }
}

impl Camera<FlightBody> for FlightCamera {
    fn capture(
        &mut self,
        state: &Mutex<MissionState<FlightBody>>,
        now_ns: u64,
    ) -> Result<Option<Captured<SourceFrame>>, OnboardError> {
        // Decoding happens outside the state's lock.
        let next = self.source.next_frame(now_ns);
        let mut s = state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        self.watch_silence(&mut s, now_ns);
        s.counts.skipped = self.source.skipped();
        let Some(frame) = next? else {
            return Ok(None);
        };
        s.counts.taken += 1;
        // The state before the link, as everywhere.
        let reported = self.link.as_ref().and_then(|link| {
            let link = link
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            link.pose_at(frame.t_ns, now_ns)
        });
        let mut gps_in_world = frame.fix.as_ref().map(|g| enu(&self.frame, g));
        let hint_position = match (frame.fix, gps_in_world) {
            (Some(fix), Some(p)) => {
                s.last_fix = Some(FixRecord {
                    t_ns: frame.t_ns,
                    at: fix,
                    horizontal_sigma_m: 0.0,
                    vertical_sigma_m: 0.0,
                });
                let here = [p.x as f32, p.y as f32];
                if self.positions_from_fixes || s.here_m.is_none() {
                    s.set_position(here);
                }
                if !s.gate(here) {
                    return Ok(None);
                }
                p
            }
            // A live camera's frames carry no fix: the autopilot's position (its EKF,
            // GPS-fused) at the frame's time is the frame's.
            _ if !self.positions_from_fixes && (reported.is_some() || s.here_m.is_some()) => {
                let p = match &reported {
                    Some(r) => enu(
                        &self.frame,
                        &Geodetic {
                            lat_deg: r.position.lat_deg,
                            lon_deg: r.position.lon_deg,
                            alt_m: self.frame.origin().alt_m + r.position.relative_alt_m,
                        },
                    ),
                    None => {
                        let [x, y] = s.here_m.unwrap_or_default();
                        Vector3::new(f64::from(x), f64::from(y), self.altitude_m)
                    }
                };
                if !s.gate([p.x as f32, p.y as f32]) {
                    return Ok(None);
                }
                gps_in_world = Some(p);
                p
            }
            _ => {
                s.counts.without_fix += 1;
                // Only the first submap's placement uses the hint: the last kept position
                // is the best guess.
                let [x, y] = s.last_frame_at().unwrap_or_default();
                Vector3::new(f64::from(x), f64::from(y), self.altitude_m)
            }
        };
        // The camera looks down and turns with the vehicle's heading (image top towards
        // the nose); without ATTITUDE (a replay, an autopilot that does not send it) the
        // pose is level and north-up.
        let attitude = reported.as_ref().and_then(|r| r.attitude);
        let heading = reported
            .as_ref()
            .and_then(|r| r.yaw)
            .map(|yaw| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -f64::from(yaw)));
        let mut world_from_camera_estimate = nadir_world_from_camera(hint_position);
        if let Some(turn) = heading {
            world_from_camera_estimate.rotation = turn * world_from_camera_estimate.rotation;
        }
        s.estimated_world_from_body = Some(Isometry3::from_parts(
            Translation3::from(hint_position),
            attitude.unwrap_or_else(UnitQuaternion::identity),
        ));
        Ok(Some(Captured {
            stamp_ns: frame.t_ns,
            width: frame.width,
            height: frame.height,
            frame,
            gps_in_world,
            world_from_camera_estimate,
        }))
    }

    fn exhausted(&self) -> bool {
        self.source.exhausted()
    }
}

/// The learned geometry: the tract F3DR network, scale, ICP and the pose graph.
pub(super) struct FlightGeometry(pub Reconstruction);

impl GeometrySource<FlightBody> for FlightGeometry {
    fn push(
        &mut self,
        frame: Captured<SourceFrame>,
        features: PatchFeatures,
    ) -> Result<Reconstructed, OnboardError> {
        Ok(self.0.push(&frame, features)?)
    }

    fn report(&self) -> Option<GeometryReport> {
        Some(self.0.report())
    }

    fn needs_motion_to_start(&self) -> bool {
        true
    }
}

/// The vehicle is where the autopilot reports it (without one, where the last fix put it);
/// the waypoints it reached leave the route.
pub(super) struct FlightVehicle {
    pub link: Option<Arc<Mutex<FlightLink>>>,
    pub frame: LocalFrame,
}

impl Vehicle<FlightBody> for FlightVehicle {
    fn step(
        &mut self,
        s: &mut MissionState<FlightBody>,
        _period_ns: u64,
        _now_ns: u64,
    ) -> Result<(), OnboardError> {
        if let Some(link) = &self.link {
            let link = link
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            if let Some(p) = link.last_position() {
                let at = Geodetic {
                    lat_deg: p.lat_deg,
                    lon_deg: p.lon_deg,
                    alt_m: self.frame.origin().alt_m + p.relative_alt_m,
                };
                let e = enu(&self.frame, &at);
                s.set_position([e.x as f32, e.y as f32]);
            }
        }
        s.drop_reached(REACHED_M);
        Ok(())
    }
}
