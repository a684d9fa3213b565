//! The simulated world on the globe: its origin from `sim.origin_wgs84`, its bounds as the
//! fence that the flight recorder draws and `--mavlink` hops must stay inside.

use halo_tasks::link::{Fence, Geodetic, LocalFrame, Polygon};

use crate::config::SimSetup;
use crate::world::World;

/// Hops keep this far inside the world's edge (GPS error, the vehicle's turn).
const EDGE_MARGIN_M: f64 = 5.0;

pub fn world_fence(setup: &SimSetup, world: &World) -> Fence {
    let [lat_deg, lon_deg, alt_m] = setup.sim.origin_wgs84;
    let frame = LocalFrame::new(Geodetic {
        lat_deg,
        lon_deg,
        alt_m,
    });
    let b = world.bounds();
    let (lo, hi) = (b.min.as_dvec2(), b.max.as_dvec2());
    Fence {
        frame,
        inclusion: Polygon {
            vertices: vec![[lo.x, lo.y], [hi.x, lo.y], [hi.x, hi.y], [lo.x, hi.y]],
        },
        exclusions: Vec::new(),
        min_altitude_m: setup.halo.link.min_altitude_m,
        max_altitude_m: setup.halo.link.max_altitude_m,
        margin_m: EDGE_MARGIN_M,
    }
}
