//! What `halo sim`'s and `halo fly`'s logs write alike: the map's known and relevancy
//! layers as Foxglove grids, and the end of a run.

use halo_runtime::DeadlineReport;
use serde_json::{Value, json};

use super::foxglove::{self, CellType, GridLayout, Level};
use super::{FlightRecorder, Schema};
use crate::Error;
use crate::link::{Fence, export};
use crate::mapping::{RelevancyGrid, SemanticMap};

/// Topics both runs write, so the tests and the docs name the same ones.
pub mod topics {
    pub const GPS: &str = "/gps";
    pub const POSE_TRUTH: &str = "/pose/truth";
    pub const POSE_ESTIMATE: &str = "/pose/estimate";
    pub const TRAJECTORY: &str = "/trajectory";
    pub const KNOWN: &str = "/map/known";
    pub const RELEVANCY: &str = "/map/relevancy";
    pub const ROUTE: &str = "/plan/route";
    pub const FENCE: &str = "/fence";
    pub const EVENTS: &str = "/events";
    pub const DEADLINES: &str = "/deadlines";
}

/// (known as 0/1 bytes, relevancy as f32) at log time `t_ns`, in `frame_id`.
pub fn map_grids(
    t_ns: u64,
    frame_id: &str,
    map: &SemanticMap,
    relevancy: &RelevancyGrid,
) -> (Value, Value) {
    let g = *map.geometry();
    let layout = |field, cell_type| GridLayout {
        frame_id,
        origin_m: [f64::from(g.origin_x), f64::from(g.origin_y)],
        cell_size_m: f64::from(g.cell_size),
        columns: g.width as usize,
        field,
        cell_type,
    };
    let mut known = Vec::with_capacity(g.cell_count());
    for iy in 0..g.height {
        for ix in 0..g.width {
            known.push(u8::from(map.is_known(ix, iy)));
        }
    }
    let known = foxglove::grid(t_ns, &layout("known", CellType::Uint8), &known);
    let values: Vec<u8> = relevancy
        .values()
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let relevancy = foxglove::grid(t_ns, &layout("relevancy", CellType::Float32), &values);
    (known, relevancy)
}

/// The end of a run at log time `t_ns`: the flown path with the fences, "run ends: REASON",
/// the deadline report; then the log's summary.
pub fn finish_run(
    log: &mut FlightRecorder,
    t_ns: u64,
    fence: &Fence,
    flown_m: &[[f64; 2]],
    deadlines: &DeadlineReport,
    stop_reason: &str,
) -> Result<(), Error> {
    let flown = foxglove::geojson(&export::geojson(fence, flown_m));
    log.write(topics::ROUTE, Schema::GeoJson, t_ns, &flown)?;
    let line = format!("run ends: {stop_reason}");
    let message = foxglove::log(t_ns, Level::Info, "mission", &line);
    log.write(topics::EVENTS, Schema::Log, t_ns, &message)?;
    let report = json!({
        "timestamp": foxglove::timestamp(t_ns),
        "report": deadlines,
    });
    log.write(topics::DEADLINES, Schema::DeadlineReport, t_ns, &report)?;
    log.finish()
}
