//! The dense image encoder trait and its reusable output buffer.

use crate::Error;

/// A borrowed RGB8 image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, Copy)]
pub struct RgbImage<'a> {
    pub width: u32,
    pub height: u32,
    pub data: &'a [u8],
}

/// A patch feature map: `rows x cols` patches of `dim` features, row-major, each a unit vector.
/// Patch `(r, c)` covers image pixels `[c * patch_w_px, (c + 1) * patch_w_px)` x
/// `[r * patch_h_px, (r + 1) * patch_h_px)`: square as the encoder made them, or not, once
/// mapped back onto a camera image of another aspect (a 16:9 camera through a 4:3 encoder).
/// Reused between frames: [`PatchFeatures::resize`] only allocates when the shape grows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PatchFeatures {
    pub rows: usize,
    pub cols: usize,
    pub dim: usize,
    pub patch_w_px: u32,
    pub patch_h_px: u32,
    pub data: Vec<f32>,
}

impl PatchFeatures {
    pub fn new(rows: usize, cols: usize, dim: usize, patch_px: u32) -> Self {
        Self {
            rows,
            cols,
            dim,
            patch_w_px: patch_px,
            patch_h_px: patch_px,
            data: vec![0.0; rows * cols * dim],
        }
    }

    /// Reshapes in place (contents unspecified afterwards), with square patches.
    pub fn resize(&mut self, rows: usize, cols: usize, dim: usize, patch_px: u32) {
        (self.rows, self.cols, self.dim) = (rows, cols, dim);
        (self.patch_w_px, self.patch_h_px) = (patch_px, patch_px);
        self.data.resize(rows * cols * dim, 0.0);
    }

    pub fn feature(&self, row: usize, col: usize) -> &[f32] {
        let k = (row * self.cols + col) * self.dim;
        &self.data[k..k + self.dim]
    }

    pub fn feature_mut(&mut self, row: usize, col: usize) -> &mut [f32] {
        let k = (row * self.cols + col) * self.dim;
        &mut self.data[k..k + self.dim]
    }

    /// The patch containing pixel `(u, v)`.
    pub fn patch_of_pixel(&self, u: u32, v: u32) -> (usize, usize) {
        (
            (v / self.patch_h_px.max(1)) as usize,
            (u / self.patch_w_px.max(1)) as usize,
        )
    }
}

/// An image to a patch feature map in the text encoder's space.
pub trait ImageEncoder: Send {
    /// Square patch edge in pixels.
    fn patch_px(&self) -> u32;
    fn dim(&self) -> usize;
    /// Encodes `image` into `out`, reshaping it as needed.
    fn encode(&mut self, image: &RgbImage<'_>, out: &mut PatchFeatures) -> Result<(), Error>;
}
