//! The JSON schemas of the Foxglove message types the recorder writes (field names and
//! enums as Foxglove's published schemas define them, so Foxglove's panels read the log),
//! and halo's own deadline report.

use serde_json::{Value, json};

/// A message type: its schema name in the log and its JSON schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Schema {
    LocationFix,
    PoseInFrame,
    PosesInFrame,
    Grid,
    GeoJson,
    Log,
    DeadlineReport,
}

impl Schema {
    pub fn name(self) -> &'static str {
        match self {
            Self::LocationFix => "foxglove.LocationFix",
            Self::PoseInFrame => "foxglove.PoseInFrame",
            Self::PosesInFrame => "foxglove.PosesInFrame",
            Self::Grid => "foxglove.Grid",
            Self::GeoJson => "foxglove.GeoJSON",
            Self::Log => "foxglove.Log",
            Self::DeadlineReport => "halo.DeadlineReport",
        }
    }

    pub fn json_schema(self) -> Value {
        let body = match self {
            Self::LocationFix => json!({
                "timestamp": time(),
                "frame_id": string(),
                "latitude": number(),
                "longitude": number(),
                "altitude": number(),
                "position_covariance": {"type": "array", "items": number(), "minItems": 9, "maxItems": 9},
                "position_covariance_type": {"type": "integer", "enum": [0, 1, 2, 3],
                    "description": "0 unknown, 1 approximated, 2 diagonal known, 3 known"},
            }),
            Self::PoseInFrame => json!({
                "timestamp": time(),
                "frame_id": string(),
                "pose": pose(),
            }),
            Self::PosesInFrame => json!({
                "timestamp": time(),
                "frame_id": string(),
                "poses": {"type": "array", "items": pose()},
            }),
            Self::Grid => json!({
                "timestamp": time(),
                "frame_id": string(),
                "pose": pose(),
                "column_count": {"type": "integer", "minimum": 0},
                "cell_size": object(json!({"x": number(), "y": number()})),
                "row_stride": {"type": "integer", "minimum": 0},
                "cell_stride": {"type": "integer", "minimum": 0},
                "fields": {"type": "array", "items": object(json!({
                    "name": string(),
                    "offset": {"type": "integer", "minimum": 0},
                    "type": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5, 6, 7, 8],
                        "description": "1 uint8, 7 float32 (Foxglove NumericType)"},
                }))},
                "data": {"type": "string", "contentEncoding": "base64"},
            }),
            Self::GeoJson => json!({"geojson": string()}),
            Self::Log => json!({
                "timestamp": time(),
                "level": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5],
                    "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
                "message": string(),
                "name": string(),
                "file": string(),
                "line": {"type": "integer", "minimum": 0},
            }),
            Self::DeadlineReport => json!({
                "timestamp": time(),
                "report": {"type": "object",
                    "description": "halo_runtime::DeadlineReport: per task releases, misses, latency"},
            }),
        };
        let mut schema = object(body);
        schema["title"] = json!(self.name());
        schema["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
        schema
    }
}

fn object(properties: Value) -> Value {
    json!({"type": "object", "properties": properties})
}

fn string() -> Value {
    json!({"type": "string"})
}

fn number() -> Value {
    json!({"type": "number"})
}

fn time() -> Value {
    object(json!({
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    }))
}

fn pose() -> Value {
    object(json!({
        "position": object(json!({"x": number(), "y": number(), "z": number()})),
        "orientation": object(json!({"x": number(), "y": number(), "z": number(), "w": number()})),
    }))
}
