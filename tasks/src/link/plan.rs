//! QGroundControl `.plan` files: mission items become waypoints, the planned home position
//! (or the takeoff item) the origin, geofence polygons and circles the fences.

use std::path::Path;

use serde::Deserialize;

use super::fence::Polygon;
use super::geodesy::{Geodetic, LocalFrame};
use crate::{Error, LinkError};

const MAV_CMD_NAV_WAYPOINT: u32 = 16;
const MAV_CMD_NAV_TAKEOFF: u32 = 22;
/// Circles become polygons with this many sides (inscribed for inclusion, circumscribed for
/// exclusion, so the polygon is never more permissive than the circle).
const CIRCLE_SIDES: usize = 32;

#[derive(Debug, Deserialize)]
struct PlanFile {
    mission: MissionSection,
    #[serde(rename = "geoFence", default)]
    geofence: Option<GeoFenceSection>,
}

#[derive(Debug, Deserialize)]
struct MissionSection {
    #[serde(default)]
    items: Vec<serde_json::Value>,
    #[serde(rename = "plannedHomePosition", default)]
    planned_home: Option<Vec<Option<f64>>>,
}

#[derive(Debug, Default, Deserialize)]
struct GeoFenceSection {
    #[serde(default)]
    polygons: Vec<FencePolygon>,
    #[serde(default)]
    circles: Vec<FenceCircle>,
}

#[derive(Debug, Deserialize)]
struct FencePolygon {
    inclusion: bool,
    polygon: Vec<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
struct FenceCircle {
    inclusion: bool,
    circle: CircleShape,
}

#[derive(Debug, Deserialize)]
struct CircleShape {
    center: [f64; 2],
    radius: f64,
}

#[derive(Debug, Deserialize)]
struct SimpleItem {
    command: u32,
    #[serde(default)]
    params: Vec<Option<f64>>,
}

/// A waypoint of the plan, with where it came from (for error messages).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanWaypoint {
    /// Index into the plan's mission items.
    pub item: usize,
    pub position: Geodetic,
}

/// What a `.plan` holds, in the local frame of its origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub frame: LocalFrame,
    pub waypoints: Vec<PlanWaypoint>,
    pub inclusion: Polygon,
    pub exclusions: Vec<Polygon>,
}

fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    LinkError::Plan {
        path: path.to_owned(),
        reason: what.to_string(),
    }
    .into()
}

impl Plan {
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// `path` only names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, Error> {
        let file: PlanFile =
            serde_json::from_str(text).map_err(|e| bad(path, format!("not a .plan: {e}")))?;
        let mut waypoints = Vec::new();
        let mut takeoff = None;
        for (k, item) in file.mission.items.iter().enumerate() {
            let kind = item.get("type").and_then(|t| t.as_str()).unwrap_or("");
            if kind != "SimpleItem" {
                return Err(bad(
                    path,
                    format!(
                        "mission.items[{k}] is a {kind:?}: only SimpleItem waypoints can be graph nodes"
                    ),
                ));
            }
            let simple: SimpleItem = serde_json::from_value(item.clone())
                .map_err(|e| bad(path, format!("mission.items[{k}]: {e}")))?;
            let param = |i: usize| simple.params.get(i).copied().flatten();
            let position = match (param(4), param(5), param(6)) {
                (Some(lat), Some(lon), Some(alt)) => Geodetic {
                    lat_deg: lat,
                    lon_deg: lon,
                    alt_m: alt,
                },
                _ => continue,
            };
            check_geodetic(path, &format!("mission.items[{k}]"), &position)?;
            match simple.command {
                MAV_CMD_NAV_WAYPOINT => waypoints.push(PlanWaypoint { item: k, position }),
                MAV_CMD_NAV_TAKEOFF => takeoff = takeoff.or(Some(position)),
                other => tracing::warn!(
                    item = k,
                    command = other,
                    "ignoring a non-waypoint mission item"
                ),
            }
        }
        let home = file.mission.planned_home.as_deref().and_then(|h| match h {
            [Some(lat), Some(lon), alt, ..] => Some(Geodetic {
                lat_deg: *lat,
                lon_deg: *lon,
                alt_m: alt.unwrap_or(0.0),
            }),
            _ => None,
        });
        let origin = home.or(takeoff).ok_or_else(|| {
            bad(
                path,
                "no mission.plannedHomePosition and no takeoff item: no origin",
            )
        })?;
        check_geodetic(path, "mission.plannedHomePosition", &origin)?;
        let frame = LocalFrame::new(origin);
        let fence = file.geofence.unwrap_or_default();
        let to_local = |ring: &[[f64; 2]]| Polygon {
            vertices: ring
                .iter()
                .map(|[lat, lon]| {
                    let p = frame.to_enu(&Geodetic {
                        lat_deg: *lat,
                        lon_deg: *lon,
                        alt_m: origin.alt_m,
                    });
                    [p.e, p.n]
                })
                .collect(),
        };
        let mut inclusions = Vec::new();
        let mut exclusions = Vec::new();
        for (k, p) in fence.polygons.iter().enumerate() {
            if p.polygon.len() < 3 || p.polygon.iter().flatten().any(|v| !v.is_finite()) {
                return Err(bad(
                    path,
                    format!("geoFence.polygons[{k}]: needs 3 or more finite vertices"),
                ));
            }
            let local = to_local(&p.polygon);
            if p.inclusion {
                inclusions.push(local)
            } else {
                exclusions.push(local)
            }
        }
        for (k, c) in fence.circles.iter().enumerate() {
            let [lat, lon] = c.circle.center;
            if !(c.circle.radius.is_finite()
                && c.circle.radius > 0.0
                && lat.is_finite()
                && lon.is_finite())
            {
                return Err(bad(
                    path,
                    format!("geoFence.circles[{k}]: needs a finite centre and radius > 0"),
                ));
            }
            let centre = frame.to_enu(&Geodetic {
                lat_deg: lat,
                lon_deg: lon,
                alt_m: origin.alt_m,
            });
            let half = std::f64::consts::PI / CIRCLE_SIDES as f64;
            let r = if c.inclusion {
                c.circle.radius
            } else {
                c.circle.radius / half.cos()
            };
            let polygon = Polygon {
                vertices: (0..CIRCLE_SIDES)
                    .map(|i| {
                        let a = 2.0 * half * i as f64;
                        [centre.e + r * a.cos(), centre.n + r * a.sin()]
                    })
                    .collect(),
            };
            if c.inclusion {
                inclusions.push(polygon)
            } else {
                exclusions.push(polygon)
            }
        }
        if inclusions.len() != 1 {
            return Err(bad(
                path,
                format!(
                    "expected exactly one inclusion fence, found {}",
                    inclusions.len()
                ),
            ));
        }
        let inclusion = inclusions.remove(0);
        Ok(Self {
            frame,
            waypoints,
            inclusion,
            exclusions,
        })
    }
}

impl Plan {
    /// East and north of `g` on the surface at the origin's altitude (altitude ignored).
    pub fn horizontal_enu(&self, g: &Geodetic) -> super::geodesy::Enu {
        self.frame.to_enu(&Geodetic {
            alt_m: self.frame.origin().alt_m,
            ..*g
        })
    }
}

fn check_geodetic(path: &Path, what: &str, g: &Geodetic) -> Result<(), Error> {
    let ok = g.lat_deg.is_finite()
        && g.lon_deg.is_finite()
        && g.alt_m.is_finite()
        && g.lat_deg.abs() <= 90.0
        && g.lon_deg.abs() <= 180.0;
    if ok {
        Ok(())
    } else {
        Err(bad(path, format!("{what}: not a position: {g:?}")))
    }
}
