use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// halo as a node of a ROS 2 graph (`halo sim --ros2`, `halo fly --ros2`; the binary's
/// `ros2` feature). Topic names are relative to `namespace` unless they start with `/`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Config {
    /// The DDS domain; unset, `ROS_DOMAIN_ID` from the environment, else 0.
    pub domain_id: Option<u16>,
    pub node_name: String,
    pub namespace: String,
    /// The map frame (REP 105: ENU, fixed to the ground) and the vehicle's body frame.
    pub map_frame: String,
    pub body_frame: String,
    /// The two occupancy grids are published this often (and once at the end): at 1 m a
    /// square kilometre is a megabyte per grid.
    pub map_period_s: f64,
    /// After the mission ends the node stays this long, so a late subscriber still gets
    /// the latched final maps.
    pub linger_s: f64,
    /// When the mission's own tasks are done, hover and wait for one on the task topic
    /// (until the time limit) instead of ending the run.
    pub await_tasks: bool,
    pub topics: Ros2Topics,
    /// `halo fly --ros2-camera`: frames and fixes from the graph instead of GStreamer.
    pub camera: Ros2CameraConfig,
}

/// The camera and GPS topics `halo fly --ros2-camera` subscribes to (SensorDataQoS-like:
/// best effort, the newest few).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2CameraConfig {
    /// sensor_msgs/Image, or sensor_msgs/CompressedImage (JPEG or PNG) with `compressed`.
    pub image: String,
    pub compressed: bool,
    /// sensor_msgs/NavSatFix; empty: frames carry no fix (the autopilot's position is used).
    pub fix: String,
    /// A frame takes the newest fix at most this much older than itself.
    pub max_fix_age_s: f64,
}

impl Default for Ros2CameraConfig {
    fn default() -> Self {
        Self {
            image: "/camera/image_raw".to_owned(),
            compressed: false,
            fix: "/fix".to_owned(),
            max_fix_age_s: 1.0,
        }
    }
}

/// Where each message goes (ARCHITECTURE.md lists the types and QoS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Topics {
    pub known_map: String,
    pub relevancy_map: String,
    pub pose: String,
    pub route: String,
    pub trajectory: String,
    pub markers: String,
    pub events: String,
    pub task: String,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            domain_id: None,
            node_name: "halo".to_owned(),
            namespace: "/halo".to_owned(),
            map_frame: "map".to_owned(),
            body_frame: "base_link".to_owned(),
            map_period_s: 1.0,
            linger_s: 2.0,
            await_tasks: false,
            topics: Ros2Topics::default(),
            camera: Ros2CameraConfig::default(),
        }
    }
}

impl Default for Ros2Topics {
    fn default() -> Self {
        Self {
            known_map: "map/known".to_owned(),
            relevancy_map: "map/relevancy".to_owned(),
            pose: "pose".to_owned(),
            route: "route".to_owned(),
            trajectory: "trajectory".to_owned(),
            markers: "markers".to_owned(),
            events: "events".to_owned(),
            task: "task".to_owned(),
        }
    }
}

impl Ros2Topics {
    /// Every topic with its config key.
    pub fn all(&self) -> [(&'static str, &str); 8] {
        [
            ("known_map", &self.known_map),
            ("relevancy_map", &self.relevancy_map),
            ("pose", &self.pose),
            ("route", &self.route),
            ("trajectory", &self.trajectory),
            ("markers", &self.markers),
            ("events", &self.events),
            ("task", &self.task),
        ]
    }
}

/// Why `name` is not a ROS 2 name (tokens of letters, digits and underscores, none
/// starting with a digit, separated by single slashes), if it is not one.
fn ros_name_problem(name: &str, absolute_allowed: bool) -> Option<String> {
    let body = match name.strip_prefix('/') {
        Some(rest) if absolute_allowed => rest,
        Some(_) => return Some("expected a relative name (no leading /)".to_owned()),
        None => name,
    };
    if body.is_empty() {
        return (name != "/").then(|| "expected a name, got an empty string".to_owned());
    }
    for token in body.split('/') {
        let Some(first) = token.chars().next() else {
            return Some(format!("{name:?}: an empty token (a double or trailing /)"));
        };
        if first.is_ascii_digit() {
            return Some(format!("{name:?}: token {token:?} starts with a digit"));
        }
        if let Some(c) = token
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
        {
            return Some(format!(
                "{name:?}: {c:?} is not a letter, digit or underscore"
            ));
        }
    }
    None
}

impl Validate for Ros2Config {
    fn validate(&self, check: &mut Checker) {
        // RTPS's port mapping (7400 + 250 x domain) leaves no room past 232.
        if self.domain_id.is_some_and(|d| d > 232) {
            check.fail(
                "domain_id",
                format!(
                    "expected 0..=232, got {}",
                    self.domain_id.unwrap_or_default()
                ),
            );
        }
        if !self.namespace.starts_with('/') {
            check.fail("namespace", "expected an absolute name, starting with /");
        } else if let Some(problem) = ros_name_problem(&self.namespace, true) {
            check.fail("namespace", problem);
        }
        for (key, name) in [
            ("node_name", &self.node_name),
            ("map_frame", &self.map_frame),
            ("body_frame", &self.body_frame),
        ] {
            if name.contains('/') {
                check.fail(key, format!("expected a single token, got {name:?}"));
            } else if let Some(problem) = ros_name_problem(name, false) {
                check.fail(key, problem);
            }
        }
        check.positive("map_period_s", self.map_period_s, "seconds");
        check.non_negative("linger_s", self.linger_s, "seconds");
        for (key, name) in self.topics.all() {
            if let Some(problem) = ros_name_problem(name, true) {
                check.fail(&format!("topics.{key}"), problem);
            }
        }
        let c = &self.camera;
        for (key, name) in [("camera.image", &c.image), ("camera.fix", &c.fix)] {
            if (key == "camera.image" || !name.is_empty())
                && let Some(problem) = ros_name_problem(name, true)
            {
                check.fail(key, problem);
            }
        }
        check.positive("camera.max_fix_age_s", c.max_fix_age_s, "seconds");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problems(config: &Ros2Config) -> Vec<(String, String)> {
        let mut check = Checker::default();
        config.validate(&mut check);
        check.into_problems()
    }

    #[test]
    fn the_defaults_are_valid_ros_names() {
        assert!(problems(&Ros2Config::default()).is_empty());
    }

    #[test]
    fn a_bad_name_is_refused_naming_its_key() {
        let mut config = Ros2Config {
            domain_id: Some(300),
            namespace: "halo".to_owned(),
            ..Ros2Config::default()
        };
        config.topics.pose = "pose//estimate".to_owned();
        config.topics.task = "2task".to_owned();
        config.map_frame = "map-frame".to_owned();
        let keys: Vec<String> = problems(&config).into_iter().map(|(k, _)| k).collect();
        assert_eq!(
            keys,
            [
                "domain_id",
                "namespace",
                "map_frame",
                "topics.pose",
                "topics.task"
            ]
        );
    }
}
