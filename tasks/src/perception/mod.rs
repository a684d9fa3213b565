//! Perception model traits and their backends.
//!
//! - [`TextEncoder`]: text to a unit vector; [`MiniLmEncoder`] runs all-MiniLM-L6-v2 through
//!   tract and `tokenizers` (fetch it with `scripts/fetch-models.sh`), with an on-disk cache.
//! - [`ImageEncoder`]: an image to a patch feature map ([`PatchFeatures`]);
//!   [`TractImageEncoder`] runs a dense-feature ONNX model.
//! - [`DepthPoseModel`]: the 3-D reconstruction network (F3DR): a batch of images to per-frame
//!   depth, confidence, intrinsics and pose relative to the batch's first frame, up to scale;
//!   [`TractF3dr`] runs an ONNX export with VGGT's I/O.

#[cfg(feature = "tract")]
mod cache;
pub mod catalogue;
mod compounds;
mod depth_pose;
mod descriptor;
#[cfg(any(test, feature = "fixtures"))]
mod flat_text;
mod image;
#[cfg(feature = "tract")]
mod minilm;
#[cfg(feature = "tract")]
mod model_file;
#[cfg(feature = "tract")]
mod resample;
#[cfg(feature = "tract")]
mod runtime;
mod task_query;
mod text;
#[cfg(all(feature = "tract", any(test, feature = "fixtures")))]
mod tiny_encoder;
#[cfg(all(feature = "tract", any(test, feature = "fixtures")))]
mod tiny_vggt;
#[cfg(feature = "tract")]
mod tract_f3dr;
#[cfg(feature = "tract")]
mod tract_image;
mod vggt_pose;

#[cfg(feature = "tract")]
pub use cache::EmbeddingCache;
pub use compounds::split_compounds;
pub use depth_pose::{BatchImage, DepthPoseModel, FrameReconstruction, PinholeIntrinsics};
pub use descriptor::{descriptor_distance, place_descriptor};
pub use image::{ImageEncoder, PatchFeatures, RgbImage};
#[cfg(feature = "tract")]
pub use minilm::MiniLmEncoder;
#[cfg(feature = "tract")]
pub use model_file::{
    FETCH_HINT, ModelFile, candidates, check_model_file, data_dir, locate, sha256_file, sha256_hex,
};
pub use task_query::{TaskForm, task_query};
pub use text::{TextEncoder, cosine, l2_normalize};
#[cfg(feature = "tract")]
pub use tract_f3dr::TractF3dr;
#[cfg(feature = "tract")]
pub use tract_image::{TractImageEncoder, TractImageEncoderOptions};
/// Tiny ONNX models with the real models' inputs and outputs, and a flat text encoder, for
/// tests of whole pipelines.
#[cfg(any(test, feature = "fixtures"))]
pub mod fixtures {
    pub use super::flat_text::FlatText;
    #[cfg(feature = "tract")]
    pub use super::tiny_encoder::tiny_image_encoder_onnx;
    #[cfg(feature = "tract")]
    pub use super::tiny_vggt::tiny_vggt_onnx;
}
pub use vggt_pose::{POSE_ENCODING_LEN, decode_pose_encoding};
