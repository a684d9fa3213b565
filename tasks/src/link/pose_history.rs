//! The autopilot's recent positions and attitudes, each stamped with when it arrived, so a
//! camera frame takes the vehicle's pose at the frame's own time rather than the newest
//! report's. The autopilot's `time_boot_ms` is on a clock halo cannot map onto its own, so
//! the arrival time stands in: a few milliseconds of transport late, against reports 5-50 Hz
//! apart.

use heapless::HistoryBuf;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use super::autopilot::ReportedPosition;

/// Up to two seconds of reports at their usual rates (positions 5-10 Hz, attitude 10-50 Hz).
const POSITIONS: usize = 32;
const ATTITUDES: usize = 128;
/// A frame newer than the newest report takes it only this much past it.
const MAX_EXTRAPOLATION_NS: u64 = 500_000_000;

/// The vehicle's attitude as MAVLink's ATTITUDE gives it: radians, body FRD in NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    pub roll: f32,
    pub pitch: f32,
    pub yaw: f32,
}

impl Attitude {
    /// The body (FLU, REP 103) in ENU, from the body's FRD in NED.
    pub fn enu_from_flu(&self) -> UnitQuaternion<f64> {
        let ned_from_frd = UnitQuaternion::from_euler_angles(
            f64::from(self.roll),
            f64::from(self.pitch),
            f64::from(self.yaw),
        );
        let swap = |m: [[f64; 3]; 3]| {
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                nalgebra::Matrix3::from_row_slice(&m.concat()),
            ))
        };
        let enu_from_ned = swap([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]);
        let frd_from_flu = swap([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]);
        enu_from_ned * ned_from_frd * frd_from_flu
    }

    /// The heading as a rotation about ENU's up axis (0 facing east... as REP 103 counts it).
    pub fn enu_heading(&self) -> UnitQuaternion<f64> {
        // NED yaw runs clockwise from north; ENU's about z anticlockwise from east.
        let yaw_enu = std::f64::consts::FRAC_PI_2 - f64::from(self.yaw);
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_enu)
    }
}

/// Where the vehicle was at one time, from the reports around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseAt {
    pub position: ReportedPosition,
    /// `None` until the autopilot has sent ATTITUDE.
    pub attitude: Option<UnitQuaternion<f64>>,
    /// NED yaw, radians (the heading), interpolated like the attitude.
    pub yaw: Option<f32>,
}

#[derive(Debug, Default)]
pub struct PoseHistory {
    positions: HistoryBuf<(u64, ReportedPosition), POSITIONS>,
    attitudes: HistoryBuf<(u64, Attitude), ATTITUDES>,
}

/// The two samples around `t_ns` and how far between them it lies, or the newest when
/// `t_ns` is past it by no more than the extrapolation limit.
fn bracket<T: Copy>(samples: impl Iterator<Item = (u64, T)>, t_ns: u64) -> Option<(T, T, f64)> {
    let mut before: Option<(u64, T)> = None;
    for (at, value) in samples {
        if at >= t_ns {
            return Some(match before {
                Some((b_at, b)) => (b, value, (t_ns - b_at) as f64 / (at - b_at).max(1) as f64),
                // Before the oldest sample kept: nothing says where it was.
                None if at == t_ns => (value, value, 0.0),
                None => return None,
            });
        }
        before = Some((at, value));
    }
    let (at, value) = before?;
    (t_ns - at <= MAX_EXTRAPOLATION_NS).then_some((value, value, 0.0))
}

impl PoseHistory {
    pub fn push_position(&mut self, at_ns: u64, position: ReportedPosition) {
        self.positions.write((at_ns, position));
    }

    pub fn push_attitude(&mut self, at_ns: u64, attitude: Attitude) {
        self.attitudes.write((at_ns, attitude));
    }

    /// The vehicle at `t_ns` (the link's clock): positions interpolated linearly, attitude
    /// by slerp; `None` outside what the history covers.
    pub fn at(&self, t_ns: u64) -> Option<PoseAt> {
        let (a, b, f) = bracket(self.positions.oldest_ordered().copied(), t_ns)?;
        let lerp = |x: f64, y: f64| x + (y - x) * f;
        let position = ReportedPosition {
            time_boot_ms: if f < 0.5 {
                a.time_boot_ms
            } else {
                b.time_boot_ms
            },
            lat_deg: lerp(a.lat_deg, b.lat_deg),
            lon_deg: lerp(a.lon_deg, b.lon_deg),
            relative_alt_m: lerp(a.relative_alt_m, b.relative_alt_m),
        };
        let turn = bracket(self.attitudes.oldest_ordered().copied(), t_ns);
        let attitude = turn.map(|(a, b, f)| a.enu_from_flu().slerp(&b.enu_from_flu(), f));
        let yaw = turn.map(|(a, b, f)| {
            // The short way round through ±pi.
            let d = (b.yaw - a.yaw + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            a.yaw + d * f as f32
        });
        Some(PoseAt {
            position,
            attitude,
            yaw,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn at(lat_deg: f64) -> ReportedPosition {
        ReportedPosition {
            time_boot_ms: 0,
            lat_deg,
            lon_deg: -75.0,
            relative_alt_m: 40.0,
        }
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn a_frame_between_two_reports_is_where_the_vehicle_was_then() {
        let mut h = PoseHistory::default();
        h.push_position(100 * MS, at(39.0));
        h.push_position(200 * MS, at(40.0));
        let p = h.at(125 * MS).unwrap();
        assert!((p.position.lat_deg - 39.25).abs() < 1e-12);
        assert!(p.attitude.is_none(), "no ATTITUDE yet");
        // Past the newest report by less than the limit: the newest; older than all: none.
        assert_eq!(h.at(600 * MS).unwrap().position.lat_deg, 40.0);
        assert!(h.at(800 * MS).is_none());
        assert!(h.at(50 * MS).is_none());
    }

    #[test]
    fn the_heading_turns_the_short_way_through_north() {
        let mut h = PoseHistory::default();
        h.push_position(0, at(39.0));
        h.push_position(1000 * MS, at(39.0));
        let turn = |yaw| Attitude {
            roll: 0.0,
            pitch: 0.0,
            yaw,
        };
        h.push_attitude(0, turn(3.0));
        h.push_attitude(100 * MS, turn(-3.0));
        let p = h.at(50 * MS).unwrap();
        let yaw = p.yaw.unwrap();
        assert!(
            (yaw.abs() - std::f32::consts::PI).abs() < 0.01,
            "through pi, not 0: {yaw}"
        );
        // Level, facing north (NED yaw 0): FLU's x is ENU's north.
        let north = turn(0.0).enu_from_flu() * Vector3::x();
        assert!((north - Vector3::y()).norm() < 1e-9, "{north}");
        let up = turn(0.0).enu_from_flu() * Vector3::z();
        assert!((up - Vector3::z()).norm() < 1e-9, "{up}");
        let heading = turn(0.0).enu_heading() * Vector3::x();
        assert!((heading - Vector3::y()).norm() < 1e-9, "{heading}");
    }
}
