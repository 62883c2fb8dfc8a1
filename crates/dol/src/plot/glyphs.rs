//! Text in PNG figures, drawn right. plotters 0.3.7 rasterises each glyph from the left edge of
//! its outline's bounding box placed at the pen position, dropping the glyph's left side
//! bearing: letters with a wide bearing (`i`, `Y`) sit too far left and the ones before them
//! look detached ("PF YL", "land ing"). [`Glyphs`] wraps a backend and draws text itself with
//! the same font, the same kerning, anchors, rotations and vertical metrics as plotters, but each
//! glyph at its true position (sub-pixel, bearing included). Everything else goes to the wrapped
//! backend unchanged, and text is measured as plotters measures it (advances and kerning, which
//! were right), so layouts do not move.

use ab_glyph::{Font as _, FontRef, ScaleFont as _, point};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

/// A backend whose text is drawn by [`draw_text`](Glyphs::draw_text) below.
pub struct Glyphs<B>(pub B);

/// The embedded font, as ab_glyph reads it.
fn font() -> Option<FontRef<'static>> {
    FontRef::try_from_slice(dejavu::sans::regular()).ok()
}

/// Each covered pixel of `text` at `size` px, laid out from the pen at (0, 0) as plotters lays it
/// out (kerning between glyphs, each glyph's top at `size / 2 + its outline's top`), but with
/// each glyph at its own sub-pixel position, side bearing included.
pub fn rasterise(text: &str, size: f64, mut pixel: impl FnMut(i32, i32, f32)) {
    each_glyph(text, size, |_, _, x, y, c| pixel(x, y, c));
}

/// [`rasterise`], glyph by glyph: `pixel(index, pen, x, y, coverage)` with the glyph's index in
/// `text` and the pen position (px) it was placed at.
fn each_glyph(text: &str, size: f64, mut pixel: impl FnMut(usize, f32, i32, i32, f32)) {
    let Some(font) = font() else { return };
    let font = font.as_scaled(size as f32);
    let mut pen = 0f32;
    let mut prev = None;
    for (i, c) in text.chars().enumerate() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            pen += font.kern(p, id);
        }
        prev = Some(id);
        let mut glyph = font.scaled_glyph(c);
        glyph.position = point(pen, 0.0);
        if let Some(outline) = font.outline_glyph(glyph) {
            let bounds = outline.px_bounds();
            let (x0, y0) = (
                bounds.min.x as i32,
                ((size as f32) / 2.0 + bounds.min.y) as i32,
            );
            outline.draw(|x, y, coverage| pixel(i, pen, x0 + x as i32, y0 + y as i32, coverage));
        }
        pen += font.h_advance(id);
    }
}

impl<B: DrawingBackend> DrawingBackend for Glyphs<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        (iw, ih): (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, (iw, ih), src)
    }

    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        self.0.estimate_text_size(text, style)
    }

    /// plotters' own `draw_text` (anchor, rotation, clipping), with the glyphs of
    /// [`rasterise`].
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (width, height) = (max_x - min_x, max_y - min_y);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let trans = style.transform();
        let (w, h) = self.0.get_size();
        let mut result = Ok(());
        rasterise(text, style.size(), |x, y, coverage| {
            if result.is_err() {
                return;
            }
            let (x, y) = trans.transform(x + dx - min_x, y + dy - min_y);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                let c = BackendColor {
                    alpha: color.alpha * f64::from(coverage.clamp(0.0, 1.0)),
                    rgb: color.rgb,
                };
                result = self.0.draw_pixel((x, y), c);
            }
        });
        result
    }
}

#[cfg(test)]
mod tests {
    #![expect(clippy::unwrap_used, reason = "a test fails loudly")]
    use super::*;

    /// Per glyph of `text` at `size` px, how far its ink starts from where the font puts it (the
    /// pen plus the glyph's left side bearing), in pixels; `placed(pen, lsb)` says where a
    /// renderer put the glyph's outline box.
    fn left_edge_errors(text: &str, size: f64, plotters: bool) -> Vec<(char, f32)> {
        let font = font().unwrap();
        let scaled = font.as_scaled(size as f32);
        let chars: Vec<char> = text.chars().collect();
        let mut first: Vec<Option<(i32, f32)>> = vec![None; chars.len()];
        if plotters {
            // plotters 0.3.7: the outline's box at the integer pen, its bearing dropped.
            let (mut pen, mut prev) = (0f32, None);
            for (i, &c) in chars.iter().enumerate() {
                let id = scaled.glyph_id(c);
                if let Some(p) = prev {
                    pen += scaled.kern(p, id);
                }
                prev = Some(id);
                if let Some(q) = scaled.outline_glyph(scaled.scaled_glyph(c)) {
                    q.draw(|x, _, cov| {
                        let x = x as i32 + pen as i32;
                        if cov > 0.5 && first[i].is_none_or(|(f, _)| x < f) {
                            first[i] = Some((x, pen));
                        }
                    });
                }
                pen += scaled.h_advance(id);
            }
        } else {
            each_glyph(text, size, |i, pen, x, _, cov| {
                if cov > 0.5 && first[i].is_none_or(|(f, _)| x < f) {
                    first[i] = Some((x, pen));
                }
            });
        }
        chars
            .iter()
            .zip(first)
            .filter_map(|(&c, f)| {
                let (x, pen) = f?;
                let lsb = scaled.h_side_bearing(scaled.glyph_id(c));
                Some((c, (x as f32 - (pen + lsb)).abs()))
            })
            .collect()
    }

    #[test]
    fn each_glyph_starts_where_the_font_puts_it() {
        // The words the old rendering broke apart ("PF YL", "land ing"), at the figures' sizes
        // and larger: every glyph's ink begins within a pixel of its pen plus its bearing.
        for size in [11.0, 13.0, 16.0, 24.0, 40.0] {
            for word in ["PFYL", "landing", "candidate", "training", "Tours"] {
                for (c, e) in left_edge_errors(word, size, false) {
                    assert!(
                        e <= 1.0,
                        "{c:?} of {word} at {size} px: {e} px from its place"
                    );
                }
            }
        }
    }

    #[test]
    fn the_control_shows_the_misplacement_this_backend_removes() {
        // The test above can fail: placed as plotters places them, glyphs with a wide bearing
        // start more than a pixel from their place at the larger sizes.
        let worst = ["PFYL", "landing", "candidate", "training"]
            .iter()
            .flat_map(|w| left_edge_errors(w, 40.0, true))
            .map(|(_, e)| e)
            .fold(0.0f32, f32::max);
        assert!(
            worst > 2.0,
            "plotters' placement no longer differs ({worst} px)"
        );
    }
}
