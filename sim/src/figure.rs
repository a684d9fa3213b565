//! Text and charts for the simulator's figures, through plotters with an embedded font
//! (DejaVu Sans, from the `dejavu` crate; rasterised by ab_glyph), so the binary needs no
//! font files or system libraries at run time.

use std::path::Path;
use std::sync::Once;

use image::RgbImage;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::SimError;

/// The family every figure's text is set in.
pub const FONT: &str = "sans-serif";

/// Registers the embedded font once, before the first text is drawn.
pub fn ensure_font() {
    static REGISTERED: Once = Once::new();
    REGISTERED.call_once(|| {
        // The bytes are a TrueType file compiled into the binary: a failure is a build defect.
        if register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_err() {
            tracing::error!("the embedded DejaVu Sans did not parse: figures have no text");
        }
    });
}

/// A figure failed to draw: plotters' error, named with the file it was for.
pub fn figure_error(path: &Path, e: impl std::fmt::Display) -> SimError {
    SimError::Figure {
        path: path.to_owned(),
        reason: e.to_string(),
    }
}

/// Draws `text` onto `img` with its top-left corner at (`x`, `y`), `size_px` high.
pub fn draw_text(img: &mut RgbImage, x: i32, y: i32, text: &str, size_px: u32, rgb: [u8; 3]) {
    ensure_font();
    let (w, h) = img.dimensions();
    let root = BitMapBackend::with_buffer(img, (w, h)).into_drawing_area();
    let style = (FONT, size_px)
        .into_font()
        .color(&RGBColor(rgb[0], rgb[1], rgb[2]));
    // Text is decoration on a figure already drawn: a glyph that fails to draw is skipped.
    let _ = root.draw_text(text, &style, (x, y));
    let _ = root.present();
}

/// Writes an SVG document drawn into a string.
pub fn write_svg(path: &Path, svg: &str) -> Result<(), SimError> {
    std::fs::write(path, svg).map_err(|source| SimError::Io {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_drawn_in_the_embedded_font() {
        let mut img = RgbImage::from_pixel(120, 30, image::Rgb([255, 255, 255]));
        draw_text(&mut img, 4, 4, "CR 0.42", 18, [0, 0, 0]);
        let dark = img.pixels().filter(|p| p.0[0] < 128).count();
        assert!(dark > 40, "{dark} dark pixels: no glyphs drawn");
        // Nothing is drawn outside the text's box.
        assert!(img.get_pixel(110, 28).0 == [255, 255, 255]);
    }
}
