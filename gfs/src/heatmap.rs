//! Heat maps of a scalar grid with a colour bar, drawn into an RGB image.
//!
//! Colours follow the thickness classes so an operator reads both class and magnitude:
//! blues below the lower threshold (darker = more missing), greens between the thresholds,
//! reds above the upper one (darker = more excess); unobserved cells are mid grey and cells
//! off the design dark grey. The colour bar on the right is labelled in millimetres with a
//! built-in 3 x 5 pixel font, so no system fonts are needed.

use crate::image::Image;

/// Colour of unobserved cells.
pub const UNOBSERVED: [u8; 3] = [150, 150, 150];
/// Colour of cells off the design.
pub const OFF_DESIGN: [u8; 3] = [40, 40, 40];

/// What to draw: one value per grid cell, row-major, `cols x rows`.
#[derive(Debug, Clone, Copy)]
pub struct HeatmapInput<'a> {
    /// Columns of the grid.
    pub cols: usize,
    /// Rows of the grid (row 0 is drawn at the bottom, like a map seen from above).
    pub rows: usize,
    /// Values, metres; NaN is unobserved.
    pub values_m: &'a [f32],
    /// Whether each cell lies on the design.
    pub on_design: &'a [bool],
    /// Lower class threshold, metres.
    pub low_m: f64,
    /// Upper class threshold, metres.
    pub high_m: f64,
}

/// Renders the heat map with a colour bar. The map is scaled by an integer factor so that
/// it is at least 400 pixels and at most about 2000 pixels on its longer side.
pub fn render(input: &HeatmapInput<'_>) -> Image<[u8; 3]> {
    let span = (input.high_m - input.low_m).abs().max(1e-4);
    let (vmin, vmax) = (input.low_m - span, input.high_m + span);
    let bar_w = 90;
    let (mut image, map_w) = draw_cells(input.cols, input.rows, bar_w, |i| {
        if !input.on_design[i] {
            OFF_DESIGN
        } else if input.values_m[i].is_nan() {
            UNOBSERVED
        } else {
            colour(f64::from(input.values_m[i]), input.low_m, input.high_m, vmin, vmax)
        }
    });
    let (margin, height) = (MARGIN, image.height);
    // Colour bar: vmax at the top.
    let bar_x = margin + map_w + 12;
    let bar_h = height - 2 * margin - 10;
    for y in 0..bar_h {
        let v = vmax - (vmax - vmin) * y as f64 / (bar_h - 1) as f64;
        let c = colour(v, input.low_m, input.high_m, vmin, vmax);
        for x in 0..18 {
            *image.get_mut(bar_x + x, margin + 5 + y) = c;
        }
    }
    for v in [vmin, input.low_m, input.high_m, vmax] {
        let y = margin + 5 + ((vmax - v) / (vmax - vmin) * (bar_h - 1) as f64).round() as usize;
        for x in 0..24 {
            *image.get_mut(bar_x + x, y) = [0, 0, 0];
        }
        let label = format!("{:.1}mm", v * 1e3);
        draw_text(&mut image, bar_x + 26, y.saturating_sub(5).min(height - 11), &label, 2);
    }
    image
}

/// A map of categories, one colour per cell from `colour_of(cell)` (e.g. the surface
/// check's labels), scaled as [`render`] scales, without a colour bar.
pub fn render_categories(cols: usize, rows: usize, colour_of: impl Fn(usize) -> [u8; 3]) -> Image<[u8; 3]> {
    draw_cells(cols, rows, 0, colour_of).0
}

/// White space around the map, pixels.
const MARGIN: usize = 10;

/// A white image with the `cols x rows` grid drawn in its top left, inside the margin, with
/// `extra_width` pixels to its right for a colour bar: each cell in its colour, row 0 at the
/// bottom, scaled by an integer factor to at least 400 and at most about 2000 pixels on the
/// longer side. Returns the image and the drawn map's width.
fn draw_cells(cols: usize, rows: usize, extra_width: usize, colour_of: impl Fn(usize) -> [u8; 3]) -> (Image<[u8; 3]>, usize) {
    let longest = cols.max(rows).max(1);
    let (up, down) = if longest < 400 { (400_usize.div_ceil(longest), 1) } else { (1, longest.div_ceil(2000)) };
    let map_w = cols.div_ceil(down) * up;
    let map_h = rows.div_ceil(down) * up;
    let width = map_w + extra_width + 2 * MARGIN;
    let height = if extra_width > 0 { map_h.max(220) } else { map_h } + 2 * MARGIN;
    let mut image = Image::filled(width, height, [255u8; 3]);
    for y in 0..map_h {
        // Row 0 of the grid at the bottom.
        let r = (rows.div_ceil(down) - 1 - y / up) * down;
        for x in 0..map_w {
            let c = (x / up) * down;
            *image.get_mut(MARGIN + x, MARGIN + y) = colour_of(r * cols + c);
        }
    }
    (image, map_w)
}

/// The class-aware colour of `v`.
fn colour(v: f64, low: f64, high: f64, vmin: f64, vmax: f64) -> [u8; 3] {
    let lerp = |a: [u8; 3], b: [u8; 3], t: f64| {
        let t = t.clamp(0.0, 1.0);
        [0, 1, 2].map(|k| (f64::from(a[k]) + (f64::from(b[k]) - f64::from(a[k])) * t).round() as u8)
    };
    if v < low {
        lerp([170, 200, 255], [10, 30, 140], (low - v) / (low - vmin))
    } else if v > high {
        lerp([255, 180, 160], [150, 0, 0], (v - high) / (vmax - high))
    } else {
        lerp([120, 200, 110], [20, 120, 40], (v - low) / (high - low).max(1e-12))
    }
}

/// 3 x 5 glyphs, one row per byte (bit 2 = left column).
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 3, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '.' => [0, 0, 0, 0, 2],
        'm' => [0, 0, 7, 7, 5],
        _ => return None,
    })
}

/// Draws `text` in black with the built-in font at `scale` pixels per font pixel.
fn draw_text(image: &mut Image<[u8; 3]>, x0: usize, y0: usize, text: &str, scale: usize) {
    for (k, c) in text.chars().enumerate() {
        let Some(rows) = glyph(c) else { continue };
        for (gy, bits) in rows.iter().enumerate() {
            for gx in 0..3 {
                if bits & (4 >> gx) == 0 {
                    continue;
                }
                for sy in 0..scale {
                    for sx in 0..scale {
                        let (x, y) = (x0 + (k * 4 + gx) * scale + sx, y0 + gy * scale + sy);
                        if x < image.width && y < image.height {
                            *image.get_mut(x, y) = [0, 0, 0];
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_map_colours_follow_the_classes() {
        let values = [-0.004f32, 0.0, 0.004, f32::NAN];
        let on = [true, true, true, true];
        let image = render(&HeatmapInput { cols: 4, rows: 1, values_m: &values, on_design: &on, low_m: -0.001, high_m: 0.002 });
        assert_eq!(image.width, 400 + 90 + 20);
        // Sample the centre of each cell (100 px wide, map starts at x = 10).
        let at = |c: usize| *image.get(10 + 100 * c + 50, 10 + 50);
        let [blue, green, red, grey] = [at(0), at(1), at(2), at(3)];
        assert!(blue[2] > blue[0] && blue[2] > blue[1], "{blue:?}");
        assert!(green[1] > green[0] && green[1] > green[2], "{green:?}");
        assert!(red[0] > red[1] && red[0] > red[2], "{red:?}");
        assert_eq!(grey, UNOBSERVED);
        // The colour bar has labels (black pixels right of the bar).
        let black = (0..image.height).filter(|&y| *image.get(10 + 400 + 12 + 30, y) == [0, 0, 0]).count();
        assert!(black > 0);
    }
}
