//! Foxglove messages as JSON values (the JSON encoding: bytes as base64).

use base64::Engine;
use serde_json::{Value, json};

use crate::link::Geodetic;

/// `{sec, nsec}` of a time in nanoseconds.
pub fn timestamp(t_ns: u64) -> Value {
    json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000})
}

/// A pose: position in metres, orientation as a unit quaternion `[x, y, z, w]`.
pub fn pose(position: [f64; 3], orientation_xyzw: [f64; 4]) -> Value {
    let [x, y, z] = position;
    let [qx, qy, qz, qw] = orientation_xyzw;
    json!({
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
    })
}

pub fn pose_in_frame(t_ns: u64, frame_id: &str, pose: Value) -> Value {
    json!({"timestamp": timestamp(t_ns), "frame_id": frame_id, "pose": pose})
}

pub fn poses_in_frame(t_ns: u64, frame_id: &str, poses: Vec<Value>) -> Value {
    json!({"timestamp": timestamp(t_ns), "frame_id": frame_id, "poses": poses})
}

/// A GPS fix with the receiver's claimed sigmas as a diagonal covariance.
pub fn location_fix(
    t_ns: u64,
    frame_id: &str,
    at: &Geodetic,
    horizontal_sigma_m: f64,
    vertical_sigma_m: f64,
) -> Value {
    let h = horizontal_sigma_m * horizontal_sigma_m;
    let v = vertical_sigma_m * vertical_sigma_m;
    json!({
        "timestamp": timestamp(t_ns),
        "frame_id": frame_id,
        "latitude": at.lat_deg,
        "longitude": at.lon_deg,
        "altitude": at.alt_m,
        "position_covariance": [h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, v],
        "position_covariance_type": 2,
    })
}

/// The cell type of a grid layer (Foxglove's NumericType values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellType {
    Uint8 = 1,
    Float32 = 7,
}

impl CellType {
    fn bytes(self) -> usize {
        match self {
            Self::Uint8 => 1,
            Self::Float32 => 4,
        }
    }
}

/// A row-major grid of one field whose cell (0, 0) has its corner at `origin_m`, rows along
/// +y: the layout of halo's map grids.
#[derive(Debug, Clone, Copy)]
pub struct GridLayout<'a> {
    pub frame_id: &'a str,
    pub origin_m: [f64; 2],
    pub cell_size_m: f64,
    pub columns: usize,
    pub field: &'a str,
    pub cell_type: CellType,
}

pub fn grid(t_ns: u64, layout: &GridLayout<'_>, data: &[u8]) -> Value {
    let cell_stride = layout.cell_type.bytes();
    let [x, y] = layout.origin_m;
    json!({
        "timestamp": timestamp(t_ns),
        "frame_id": layout.frame_id,
        "pose": pose([x, y, 0.0], [0.0, 0.0, 0.0, 1.0]),
        "column_count": layout.columns,
        "cell_size": {"x": layout.cell_size_m, "y": layout.cell_size_m},
        "row_stride": layout.columns * cell_stride,
        "cell_stride": cell_stride,
        "fields": [{"name": layout.field, "offset": 0, "type": layout.cell_type as u8}],
        "data": base64::engine::general_purpose::STANDARD.encode(data),
    })
}

pub fn geojson(document: &Value) -> Value {
    json!({"geojson": document.to_string()})
}

/// Foxglove's log levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info = 2,
    Warning = 3,
    Error = 4,
}

pub fn log(t_ns: u64, level: Level, name: &str, message: &str) -> Value {
    json!({
        "timestamp": timestamp(t_ns),
        "level": level as u8,
        "message": message,
        "name": name,
        "file": "",
        "line": 0,
    })
}
