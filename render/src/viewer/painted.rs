//! What egui painted in a frame, for tests that read the screen as a user does: every text
//! shape with its rectangle on screen, the part of it its clip leaves visible, and its text.

use eframe::egui::{self, epaint::ClippedShape, epaint::Shape};

/// One text egui painted.
#[derive(Debug, Clone)]
pub struct PaintedText {
    /// Where the whole text lies on screen [points].
    pub rect: egui::Rect,
    /// The part of it its clip rectangle leaves visible [points] (empty when clipped away).
    pub visible: egui::Rect,
    /// The text.
    pub text: String,
}

impl PaintedText {
    /// The whole text is visible: not cut by its panel, a menu's frame, a field or a scroll area.
    pub fn whole(&self) -> bool {
        self.visible.is_positive() && self.visible.area() >= self.rect.area() * 0.999
    }
}

/// Every text of the last frame, in paint order.
pub fn painted(out: &egui::FullOutput) -> Vec<PaintedText> {
    fn walk(
        shape: &Shape,
        clip: egui::Rect,
        tr: egui::emath::TSTransform,
        out: &mut Vec<PaintedText>,
    ) {
        match shape {
            Shape::Vec(v) => v.iter().for_each(|s| walk(s, clip, tr, out)),
            Shape::Text(t) if t.galley.size().y > 0.0 && !t.galley.text().trim().is_empty() => {
                let rect = tr * egui::Rect::from_min_size(t.pos, t.galley.size());
                let clip = tr * clip;
                out.push(PaintedText {
                    rect,
                    visible: rect.intersect(clip),
                    text: t.galley.text().to_string(),
                });
            }
            _ => {}
        }
    }
    let mut v = Vec::new();
    for ClippedShape {
        clip_rect,
        shape,
        transform_after_tessellation,
    } in &out.shapes
    {
        walk(shape, *clip_rect, *transform_after_tessellation, &mut v);
    }
    v
}

/// The texts painted inside `area` (their centre in it) that their clip cuts at the left or the
/// right ("15." for "15.5"). A text half scrolled away at the top or bottom of a scroll area is
/// not counted: the area scrolls to it.
pub fn cut_texts_in(out: &egui::FullOutput, area: egui::Rect) -> Vec<PaintedText> {
    painted(out)
        .into_iter()
        .filter(|t| {
            area.contains(t.rect.center())
                && t.visible.is_positive()
                && t.visible.width() < t.rect.width() - 0.5
        })
        .collect()
}
