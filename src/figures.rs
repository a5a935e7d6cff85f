//! Drawing figures with `plotters`, each as SVG and PNG from one drawing function.
//!
//! Text needs no system font: DejaVu Sans (the `dejavu` crate) is embedded in the binary and
//! registered with plotters' `ab_glyph` font backend as "sans-serif" before anything is drawn.

use crate::load::{UserError, write_atomic};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// The font family every figure uses.
pub const FONT: &str = "sans-serif";

static FONTS: Once = Once::new();

/// Registers the embedded font (once per process).
pub fn register_fonts() {
    FONTS.call_once(|| {
        let regular = dejavu::sans::regular();
        let bold = dejavu::sans::bold();
        // The embedded files are valid TrueType fonts: failure here is a build defect.
        plotters::style::register_font(FONT, FontStyle::Normal, regular)
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans font is not a valid font"));
        plotters::style::register_font(FONT, FontStyle::Bold, bold)
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans Bold font is not a valid font"));
    });
}

/// A drawing error as text.
pub fn pe<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// A figure that can draw itself on any plotters backend.
pub trait Figure {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Draws a figure into an RGB buffer.
pub fn draw_rgb(fig: &impl Figure) -> Result<Vec<u8>, String> {
    register_fonts();
    let (w, h) = fig.size();
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        fig.draw(&root)?;
        root.present().map_err(pe)?;
    }
    Ok(buf)
}

/// Draws a figure as SVG text.
pub fn draw_svg(fig: &impl Figure) -> Result<String, String> {
    register_fonts();
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, fig.size()).into_drawing_area();
        fig.draw(&root)?;
        root.present().map_err(pe)?;
    }
    Ok(s)
}

/// Encodes an RGB buffer as PNG.
pub fn encode_png(w: u32, h: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(pe)?;
        wr.write_image_data(rgb).map_err(pe)?;
        wr.finish().map_err(pe)?;
    }
    Ok(out)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), UserError> {
    if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| UserError::in_file(dir, format!("cannot create the folder: {e}")))?;
    }
    write_atomic(path, bytes).map_err(|e| UserError::in_file(path, format!("cannot write: {e}")))
}

/// Writes a figure as PNG.
pub fn write_png(fig: &impl Figure, path: &Path) -> Result<(), UserError> {
    let (w, h) = fig.size();
    let rgb = draw_rgb(fig).map_err(|e| UserError::in_file(path, format!("cannot draw: {e}")))?;
    let png = encode_png(w, h, &rgb).map_err(|e| UserError::in_file(path, e))?;
    write_file(path, &png)
}

/// Writes a figure as SVG.
pub fn write_svg(fig: &impl Figure, path: &Path) -> Result<(), UserError> {
    let svg = draw_svg(fig).map_err(|e| UserError::in_file(path, format!("cannot draw: {e}")))?;
    write_file(path, svg.as_bytes())
}

/// Writes `<dir>/<name>.svg` and `<dir>/<name>.png`.
pub fn write_both(fig: &impl Figure, dir: &Path, name: &str) -> Result<(), UserError> {
    write_svg(fig, &dir.join(format!("{name}.svg")))?;
    write_png(fig, &dir.join(format!("{name}.png")))
}

/// Distinguishable colours for conditions or agents (Okabe-Ito, then a few more).
pub const COLOURS: [RGBColor; 10] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(170, 30, 30),
    RGBColor(80, 60, 160),
    RGBColor(140, 110, 40),
];

/// The colour of series `i`.
pub fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

/// Splits an area into a grid of `n` panels with `cols` columns (the last row may be short).
pub fn panels<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    n: usize,
    cols: usize,
) -> Vec<DrawingArea<DB, Shift>> {
    let cols = cols.clamp(1, n.max(1));
    let rows = n.div_ceil(cols).max(1);
    let mut v = area.split_evenly((rows, cols));
    v.truncate(n);
    v
}
