use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// How hops are commanded to the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandMode {
    /// Upload the waypoint graph once, then switch the current mission item per hop.
    Mission,
    /// MAV_CMD_DO_REPOSITION per hop.
    Reposition,
}

/// What to do when the autopilot's heartbeat is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailsafeAction {
    Hold,
    ReturnToLaunch,
}

/// The MAVLink 2 link to PX4/ArduPilot and the geofence guard in front of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkConfig {
    /// e.g. `udpout:127.0.0.1:14550` or `serial:/dev/ttyTHS1:921600`; empty = no link.
    pub url: String,
    pub mode: CommandMode,
    pub system_id: u8,
    pub component_id: u8,
    pub heartbeat_hz: f64,
    /// The autopilot counts as lost after this long without its heartbeat.
    pub heartbeat_timeout_s: f64,
    pub failsafe: FailsafeAction,
    pub retry_timeout_ms: f64,
    pub retries: u32,
    pub min_altitude_m: f64,
    pub max_altitude_m: f64,
    /// Without waypoints in a plan (and in `halo sim --mavlink`), the waypoint graph is a
    /// square grid of this spacing inside the fence.
    pub grid_spacing_m: f64,
    /// A vehicle reported farther than this from the inclusion fence is another home, plan
    /// or vehicle: halo holds and says so (any vehicle outside the fence holds the hops).
    pub max_vehicle_distance_m: f64,
    /// A live camera silent this long is lost: no hop goes out until it is back.
    pub camera_lost_s: f64,
    /// A camera lost this long (from its last frame) sends `failsafe` to the autopilot, once.
    pub camera_failsafe_s: f64,
    pub signing: SigningConfig,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            url: String::new(),
            mode: CommandMode::Mission,
            system_id: 1,
            component_id: 191,
            heartbeat_hz: 1.0,
            heartbeat_timeout_s: 5.0,
            failsafe: FailsafeAction::Hold,
            retry_timeout_ms: 1500.0,
            retries: 5,
            min_altitude_m: 10.0,
            max_altitude_m: 120.0,
            grid_spacing_m: 25.0,
            max_vehicle_distance_m: 1000.0,
            camera_lost_s: 2.0,
            camera_failsafe_s: 10.0,
            signing: SigningConfig::default(),
        }
    }
}

impl Validate for LinkConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("heartbeat_hz", self.heartbeat_hz, "Hz");
        check.positive("heartbeat_timeout_s", self.heartbeat_timeout_s, "seconds");
        check.positive("retry_timeout_ms", self.retry_timeout_ms, "milliseconds");
        check.non_negative("min_altitude_m", self.min_altitude_m, "metres");
        check.positive(
            "max_vehicle_distance_m",
            self.max_vehicle_distance_m,
            "metres",
        );
        if !(self.grid_spacing_m.is_finite()
            && self.grid_spacing_m > 0.0
            && self.grid_spacing_m <= 100.0)
        {
            check.fail(
                "grid_spacing_m",
                format!(
                    "expected metres in (0, 100] (Air-router's longest edge), got {}",
                    self.grid_spacing_m
                ),
            );
        }
        if !(self.max_altitude_m.is_finite() && self.max_altitude_m > self.min_altitude_m) {
            check.fail(
                "max_altitude_m",
                format!(
                    "expected metres > min_altitude_m ({}), got {}",
                    self.min_altitude_m, self.max_altitude_m
                ),
            );
        }
        check.positive("camera_lost_s", self.camera_lost_s, "seconds");
        if !(self.camera_failsafe_s.is_finite() && self.camera_failsafe_s >= self.camera_lost_s) {
            check.fail(
                "camera_failsafe_s",
                format!(
                    "expected seconds >= camera_lost_s ({}), got {}",
                    self.camera_lost_s, self.camera_failsafe_s
                ),
            );
        }
        check.section("signing", &self.signing);
    }
}

/// MAVLink 2 message signing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SigningConfig {
    pub enabled: bool,
    /// 32-byte secret key; the file must not be readable by others.
    pub key_file: Option<PathBuf>,
    /// Reject unsigned or wrongly signed inbound frames.
    pub require: bool,
    pub link_id: u8,
}

impl Default for SigningConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            key_file: None,
            require: false,
            link_id: 0,
        }
    }
}

impl Validate for SigningConfig {
    fn validate(&self, check: &mut Checker) {
        if self.require && !self.enabled {
            check.fail("require", "signing.require needs signing.enabled = true");
        }
    }
}
