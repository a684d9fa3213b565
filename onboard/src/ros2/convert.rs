//! The mission state as ROS messages (REP 103 / 105: the map frame is the map's own ENU
//! frame, z up; the vehicle flies at `vehicle.altitude_m` above it). Pure functions, so the
//! layouts are tested without a DDS participant.

use halo_tasks::mapping::{FrontierCluster, RelevancyGrid, SemanticMap};
use halo_tasks::planning::{Region, RegionKind};
use nalgebra::Isometry3;

use super::msgs::{
    ColorRgba, Header, MapMetaData, Marker, MarkerArray, OccupancyGrid, Path, Point, Pose,
    PoseStamped, Quaternion, Time, Transform, TransformStamped, UNKNOWN_CELL, Vector3, marker,
};

/// A header for `frame_id` at `stamp`.
pub fn header(stamp: Time, frame_id: &str) -> Header {
    Header {
        stamp,
        frame_id: frame_id.to_owned(),
    }
}

fn grid_info(stamp: Time, map: &SemanticMap) -> MapMetaData {
    let g = map.geometry();
    MapMetaData {
        map_load_time: stamp,
        resolution: g.cell_size,
        width: g.width,
        height: g.height,
        // The grid's cell (0, 0) corner; rows run north (+y), as OccupancyGrid's do.
        origin: Pose {
            position: Point {
                x: f64::from(g.origin_x),
                y: f64::from(g.origin_y),
                z: 0.0,
            },
            orientation: Quaternion::default(),
        },
    }
}

/// Known cells 0 (free: nothing stands in a high-altitude flight's way), the rest unknown.
pub fn known_grid(stamp: Time, frame_id: &str, map: &SemanticMap) -> OccupancyGrid {
    let g = *map.geometry();
    let mut data = Vec::with_capacity(g.cell_count());
    for iy in 0..g.height {
        for ix in 0..g.width {
            data.push(if map.is_known(ix, iy) {
                0
            } else {
                UNKNOWN_CELL
            });
        }
    }
    OccupancyGrid {
        header: header(stamp, frame_id),
        info: grid_info(stamp, map),
        data,
    }
}

/// The task's relevancy as 0..=100 per known cell (the softmax score x 100), unknown cells
/// unknown: RViz's "costmap" colour scheme shows it as a heat map.
pub fn relevancy_grid(
    stamp: Time,
    frame_id: &str,
    map: &SemanticMap,
    relevancy: &RelevancyGrid,
) -> OccupancyGrid {
    let g = *map.geometry();
    let values = relevancy.values();
    let mut data = Vec::with_capacity(g.cell_count());
    for iy in 0..g.height {
        for ix in 0..g.width {
            let v = values[(iy * g.width + ix) as usize];
            data.push(if !map.is_known(ix, iy) {
                UNKNOWN_CELL
            } else if v.is_finite() {
                (v * 100.0).round().clamp(0.0, 100.0) as u8
            } else {
                0
            });
        }
    }
    OccupancyGrid {
        header: header(stamp, frame_id),
        info: grid_info(stamp, map),
        data,
    }
}

fn pose_of(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.coords;
    Pose {
        position: Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: Quaternion {
            x: q.x,
            y: q.y,
            z: q.z,
            w: q.w,
        },
    }
}

/// The estimated pose of the body in the map frame.
pub fn pose(stamp: Time, frame_id: &str, map_from_body: &Isometry3<f64>) -> PoseStamped {
    PoseStamped {
        header: header(stamp, frame_id),
        pose: pose_of(map_from_body),
    }
}

/// The same pose as TF's `map -> base_link`.
pub fn transform(
    stamp: Time,
    frame_id: &str,
    child_frame_id: &str,
    map_from_body: &Isometry3<f64>,
) -> TransformStamped {
    let p = pose_of(map_from_body);
    TransformStamped {
        header: header(stamp, frame_id),
        child_frame_id: child_frame_id.to_owned(),
        transform: Transform {
            translation: p.position,
            rotation: p.orientation,
        },
    }
}

/// Points in the map's plane at `altitude_m`, as a path.
pub fn path(stamp: Time, frame_id: &str, points: &[[f32; 2]], altitude_m: f64) -> Path {
    let poses = points
        .iter()
        .map(|p| PoseStamped {
            header: header(stamp, frame_id),
            pose: Pose {
                position: Point {
                    x: f64::from(p[0]),
                    y: f64::from(p[1]),
                    z: altitude_m,
                },
                orientation: Quaternion::default(),
            },
        })
        .collect();
    Path {
        header: header(stamp, frame_id),
        poses,
    }
}

fn point_at(p: [f32; 2], z: f64) -> Point {
    Point {
        x: f64::from(p[0]),
        y: f64::from(p[1]),
        z,
    }
}

const FRONTIER_COLOUR: ColorRgba = ColorRgba {
    r: 1.0,
    g: 0.8,
    b: 0.1,
    a: 0.9,
};

/// A fresh array each time: DELETEALL, then the frontier clusters' centroids as one sphere
/// list, then the planner's target region (exploring blue, exploiting red) if it has one.
pub fn markers(
    stamp: Time,
    frame_id: &str,
    clusters: &[FrontierCluster],
    target: Option<&Region>,
    region_size_m: f64,
) -> MarkerArray {
    let mut markers = vec![Marker {
        header: header(stamp, frame_id),
        action: marker::DELETEALL,
        ..Marker::default()
    }];
    if !clusters.is_empty() {
        markers.push(Marker {
            header: header(stamp, frame_id),
            ns: "frontiers".to_owned(),
            id: 0,
            kind: marker::SPHERE_LIST,
            action: marker::ADD,
            scale: Vector3 {
                x: 4.0,
                y: 4.0,
                z: 4.0,
            },
            color: FRONTIER_COLOUR,
            points: clusters
                .iter()
                .map(|c| point_at(c.centroid_m, 0.0))
                .collect(),
            ..Marker::default()
        });
    }
    if let Some(region) = target {
        let (r, b) = match region.kind {
            RegionKind::Explore => (0.2, 1.0),
            RegionKind::Exploit => (1.0, 0.2),
        };
        markers.push(Marker {
            header: header(stamp, frame_id),
            ns: "target_region".to_owned(),
            id: 0,
            kind: marker::CYLINDER,
            action: marker::ADD,
            pose: Pose {
                position: point_at(region.centre_m, 0.5),
                orientation: Quaternion::default(),
            },
            scale: Vector3 {
                x: region_size_m,
                y: region_size_m,
                z: 1.0,
            },
            color: ColorRgba {
                r,
                g: 0.3,
                b,
                a: 0.4,
            },
            ..Marker::default()
        });
    }
    MarkerArray { markers }
}

#[cfg(test)]
mod tests {
    use halo_kernels::GridGeometry;
    use halo_tasks::config::FeatureStorage;
    use halo_tasks::mapping::SemanticMap;

    use super::*;

    fn small_map() -> SemanticMap {
        let g = GridGeometry {
            origin_x: -10.0,
            origin_y: 20.0,
            cell_size: 2.0,
            width: 3,
            height: 2,
        };
        SemanticMap::new(g, 8, 4, FeatureStorage::F32, 0.5, 0)
    }

    #[test]
    fn a_grid_is_row_major_from_its_south_west_corner() {
        let map = small_map();
        let grid = known_grid(Time::from_ns(1_500_000_000), "map", &map);
        assert_eq!(
            grid.header.stamp,
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
        assert_eq!((grid.info.width, grid.info.height), (3, 2));
        assert_eq!(grid.info.resolution, 2.0);
        assert_eq!(
            grid.info.origin.position,
            Point {
                x: -10.0,
                y: 20.0,
                z: 0.0
            }
        );
        assert_eq!(grid.data, vec![UNKNOWN_CELL; 6], "nothing observed yet");
    }

    #[test]
    fn the_target_region_follows_the_deleteall_and_the_frontiers() {
        let region = Region {
            index: (0, 0),
            kind: RegionKind::Exploit,
            centre_m: [12.5, 12.5],
            utility: 0.5,
            max_relevancy: 0.9,
            frontiers: Vec::new(),
        };
        let m = markers(Time::default(), "map", &[], Some(&region), 25.0);
        let kinds: Vec<(i32, i32)> = m.markers.iter().map(|m| (m.kind, m.action)).collect();
        assert_eq!(
            kinds,
            [(0, marker::DELETEALL), (marker::CYLINDER, marker::ADD)]
        );
        assert_eq!(m.markers[1].scale.x, 25.0);
    }
}
