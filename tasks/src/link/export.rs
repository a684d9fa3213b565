//! The planned path and the fences as files other tools open: a QGroundControl `.plan`
//! (so the route can be inspected or flown from QGC) and GeoJSON (maps, Foxglove).

use serde_json::{Value, json};

use super::fence::{Fence, Polygon};
use super::geodesy::{Enu, Geodetic};

fn lat_lon(fence: &Fence, xy: [f64; 2]) -> Geodetic {
    fence.frame.to_geodetic(&Enu {
        e: xy[0],
        n: xy[1],
        u: 0.0,
    })
}

fn ring_lat_lon(fence: &Fence, polygon: &Polygon) -> Vec<[f64; 2]> {
    polygon
        .vertices
        .iter()
        .map(|v| {
            let g = lat_lon(fence, *v);
            [g.lat_deg, g.lon_deg]
        })
        .collect()
}

/// A `.plan` with `path` (ENU metres) as waypoints at `altitude_m` above home, and the fences.
pub fn plan_json(fence: &Fence, path: &[[f64; 2]], altitude_m: f64) -> Value {
    let home = fence.frame.origin();
    let items: Vec<Value> = path
        .iter()
        .enumerate()
        .map(|(k, xy)| {
            let g = lat_lon(fence, *xy);
            json!({
                "type": "SimpleItem",
                "command": 16,
                // MAV_FRAME_GLOBAL_RELATIVE_ALT: altitude above home.
                "frame": 3,
                "doJumpId": k + 1,
                "autoContinue": true,
                "params": [0, 0, 0, null, g.lat_deg, g.lon_deg, altitude_m],
            })
        })
        .collect();
    let mut polygons = vec![json!({
        "inclusion": true, "version": 1, "polygon": ring_lat_lon(fence, &fence.inclusion)
    })];
    polygons.extend(
        fence.exclusions.iter().map(
            |x| json!({ "inclusion": false, "version": 1, "polygon": ring_lat_lon(fence, x) }),
        ),
    );
    json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "halo",
        "mission": {
            "version": 2,
            "firmwareType": 0,
            "vehicleType": 2,
            "cruiseSpeed": 2,
            "hoverSpeed": 2,
            "items": items,
            "plannedHomePosition": [home.lat_deg, home.lon_deg, home.alt_m],
        },
        "geoFence": { "version": 2, "circles": [], "polygons": polygons },
        "rallyPoints": { "version": 2, "points": [] },
    })
}

/// GeoJSON (RFC 7946: longitude first, closed rings): the path as a LineString, the fences
/// as Polygons, each feature tagged with its `kind`.
pub fn geojson(fence: &Fence, path: &[[f64; 2]]) -> Value {
    let lon_lat = |xy: [f64; 2]| {
        let g = lat_lon(fence, xy);
        [g.lon_deg, g.lat_deg]
    };
    let closed = |p: &Polygon| {
        let mut ring: Vec<[f64; 2]> = p.vertices.iter().map(|v| lon_lat(*v)).collect();
        if let Some(first) = ring.first().copied() {
            ring.push(first);
        }
        ring
    };
    let mut features = vec![json!({
        "type": "Feature",
        "properties": { "kind": "inclusion" },
        "geometry": { "type": "Polygon", "coordinates": [closed(&fence.inclusion)] },
    })];
    features.extend(fence.exclusions.iter().map(|x| {
        json!({
            "type": "Feature",
            "properties": { "kind": "exclusion" },
            "geometry": { "type": "Polygon", "coordinates": [closed(x)] },
        })
    }));
    if !path.is_empty() {
        let line: Vec<[f64; 2]> = path.iter().map(|p| lon_lat(*p)).collect();
        features.push(json!({
            "type": "Feature",
            "properties": { "kind": "path" },
            "geometry": { "type": "LineString", "coordinates": line },
        }));
    }
    json!({ "type": "FeatureCollection", "features": features })
}
