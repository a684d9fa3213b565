//! A tiny ONNX model with the VGGT export's inputs and outputs, written by the tests so the
//! tract backend's tensor plumbing and decoding run on a real model file.
//!
//! For frame `s` with per-pixel channel mean `g` (RGB in [0, 1]) and frame mean `m`:
//! - `depth[0, s, y, x, 0] = 1 + g(y, x)`, `depth_conf = 3 * depth`;
//! - `pose_enc[0, s] = [2m, 0, 5, 0, 0, m, 1, FOV_H, FOV_W]`: the camera-from-first
//!   translation `(2m, 0, 5)` and a rotation about z of `2 atan(m)`;
//! - an unused `world_points` output (the backend must prune it).

use prost::Message;
use tract_onnx::pb::{
    AttributeProto, GraphProto, ModelProto, NodeProto, OperatorSetIdProto, TensorProto,
    TensorShapeProto, TypeProto, ValueInfoProto, attribute_proto::AttributeType,
    tensor_proto::DataType, tensor_shape_proto::Dimension, tensor_shape_proto::dimension,
    type_proto,
};

pub const FOV_H: f32 = 0.9;
pub const FOV_W: f32 = 1.1;

pub(super) fn floats(name: &str, dims: &[i64], values: &[f32]) -> TensorProto {
    TensorProto {
        name: name.to_owned(),
        dims: dims.to_vec(),
        data_type: DataType::Float as i32,
        float_data: values.to_vec(),
        ..TensorProto::default()
    }
}

pub(super) fn ints(name: &str, values: &[i64]) -> TensorProto {
    TensorProto {
        name: name.to_owned(),
        dims: vec![values.len() as i64],
        data_type: DataType::Int64 as i32,
        int64_data: values.to_vec(),
        ..TensorProto::default()
    }
}

pub(super) fn ints_attribute(name: &str, values: &[i64]) -> AttributeProto {
    AttributeProto {
        name: name.to_owned(),
        r#type: AttributeType::Ints as i32,
        ints: values.to_vec(),
        ..AttributeProto::default()
    }
}

pub(super) fn int_attribute(name: &str, value: i64) -> AttributeProto {
    AttributeProto {
        name: name.to_owned(),
        r#type: AttributeType::Int as i32,
        i: value,
        ..AttributeProto::default()
    }
}

pub(super) fn node(
    op: &str,
    inputs: &[&str],
    output: &str,
    attribute: Vec<AttributeProto>,
) -> NodeProto {
    NodeProto {
        op_type: op.to_owned(),
        name: format!("{op}_{output}"),
        input: inputs.iter().map(|s| (*s).to_owned()).collect(),
        output: vec![output.to_owned()],
        attribute,
        ..NodeProto::default()
    }
}

pub(super) fn value_info(name: &str, dims: &[Option<i64>]) -> ValueInfoProto {
    let dim = dims
        .iter()
        .map(|d| Dimension {
            value: Some(match d {
                Some(v) => dimension::Value::DimValue(*v),
                None => dimension::Value::DimParam("S".to_owned()),
            }),
            ..Dimension::default()
        })
        .collect();
    ValueInfoProto {
        name: name.to_owned(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: DataType::Float as i32,
                shape: Some(TensorShapeProto { dim }),
            })),
            ..TypeProto::default()
        }),
        ..ValueInfoProto::default()
    }
}

/// The model's bytes, for `width` x `height` inputs; `batch_axis` adds VGGT's leading batch
/// dimension to the input (`[1, S, 3, H, W]`).
pub fn tiny_vggt_onnx(width: u32, height: u32, batch_axis: bool) -> Vec<u8> {
    let (w, h) = (i64::from(width), i64::from(height));
    let mut nodes = Vec::new();
    let images = if batch_axis {
        nodes.push(node("Squeeze", &["input", "axes0"], "images", vec![]));
        "images"
    } else {
        "input"
    };
    nodes.extend([
        node(
            "ReduceMean",
            &[images],
            "gray",
            vec![ints_attribute("axes", &[1])],
        ),
        node("Add", &["gray", "one"], "depth4", vec![]),
        node("Unsqueeze", &["depth4", "axes0"], "depth5", vec![]),
        node(
            "Transpose",
            &["depth5"],
            "depth",
            vec![ints_attribute("perm", &[0, 1, 3, 4, 2])],
        ),
        node("Mul", &["depth", "three"], "conf5", vec![]),
        node("Squeeze", &["conf5", "axes4"], "depth_conf", vec![]),
        node(
            "ReduceMean",
            &[images],
            "mean",
            vec![
                ints_attribute("axes", &[1, 2, 3]),
                int_attribute("keepdims", 0),
            ],
        ),
        node("Unsqueeze", &["mean", "axes1"], "mean2", vec![]),
        node("Mul", &["mean2", "slope"], "pose_a", vec![]),
        node("Add", &["pose_a", "offset"], "pose_b", vec![]),
        node("Unsqueeze", &["pose_b", "axes0"], "pose_enc", vec![]),
        node("Identity", &[images], "world_points", vec![]),
    ]);
    let input_dims: Vec<Option<i64>> = if batch_axis {
        vec![Some(1), None, Some(3), Some(h), Some(w)]
    } else {
        vec![None, Some(3), Some(h), Some(w)]
    };
    let graph = GraphProto {
        name: "tiny_vggt".to_owned(),
        node: nodes,
        initializer: vec![
            floats("one", &[], &[1.0]),
            floats("three", &[], &[3.0]),
            floats("slope", &[9], &[2., 0., 0., 0., 0., 1., 0., 0., 0.]),
            floats("offset", &[9], &[0., 0., 5., 0., 0., 0., 1., FOV_H, FOV_W]),
            ints("axes0", &[0]),
            ints("axes1", &[1]),
            ints("axes4", &[4]),
        ],
        input: vec![value_info("input", &input_dims)],
        output: vec![
            value_info("pose_enc", &[Some(1), None, Some(9)]),
            value_info("depth", &[Some(1), None, Some(h), Some(w), Some(1)]),
            value_info("depth_conf", &[Some(1), None, Some(h), Some(w)]),
            value_info("world_points", &[None, Some(3), Some(h), Some(w)]),
        ],
        ..GraphProto::default()
    };
    model_bytes(graph)
}

/// `graph` as an ONNX file's bytes (opset 13).
pub(super) fn model_bytes(graph: GraphProto) -> Vec<u8> {
    ModelProto {
        ir_version: 8,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
        producer_name: "halo tests".to_owned(),
        graph: Some(graph),
        ..ModelProto::default()
    }
    .encode_to_vec()
}
