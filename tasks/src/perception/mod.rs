//! Perception model traits and their backends.
//!
//! - [`TextEncoder`]: text to a unit vector; [`MiniLmEncoder`] runs all-MiniLM-L6-v2 through
//!   tract and `tokenizers` (fetch it with `scripts/fetch-models.sh`), with an on-disk cache.
//! - [`ImageEncoder`]: an image to a patch feature map ([`PatchFeatures`]);
//!   [`TractImageEncoder`] runs a dense-feature ONNX model.
//! - [`DepthPoseModel`]: the 3-D reconstruction network (F3DR): a batch of images to per-frame
//!   depth, confidence, intrinsics and pose relative to the batch's first frame, up to scale;
//!   [`TractF3dr`] runs an ONNX export with VGGT's I/O.

mod cache;
mod depth_pose;
mod descriptor;
mod image;
mod minilm;
mod model_file;
mod resample;
mod runtime;
mod text;
#[cfg(any(test, feature = "fixtures"))]
mod tiny_encoder;
#[cfg(any(test, feature = "fixtures"))]
mod tiny_vggt;
mod tract_f3dr;
mod tract_image;
mod vggt_pose;

pub use cache::EmbeddingCache;
pub use depth_pose::{BatchImage, DepthPoseModel, FrameReconstruction, PinholeIntrinsics};
pub use descriptor::{descriptor_distance, place_descriptor};
pub use image::{ImageEncoder, PatchFeatures, RgbImage};
pub use minilm::MiniLmEncoder;
pub use model_file::{FETCH_HINT, check_model_file, sha256_file};
pub use text::{TextEncoder, cosine, l2_normalize};
pub use tract_f3dr::TractF3dr;
pub use tract_image::{TractImageEncoder, TractImageEncoderOptions};
/// Tiny ONNX models with the real models' inputs and outputs, for tests of whole pipelines.
#[cfg(any(test, feature = "fixtures"))]
pub mod fixtures {
    pub use super::tiny_encoder::tiny_image_encoder_onnx;
    pub use super::tiny_vggt::tiny_vggt_onnx;
}
pub use vggt_pose::{POSE_ENCODING_LEN, decode_pose_encoding};
