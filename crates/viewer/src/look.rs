//! What the image panel shows of a frame besides its pixels: the display settings, the
//! inspect view and an A/B comparison. The texture is a pure function of (frame, look), so a
//! change of look re-draws the frame on screen without restarting the render.

use crate::compare::{self, Pair};
use crate::inspect::{self, ViewMode};
use egui::ColorImage;
use penumbra_core::{Display, Frame};

/// Everything besides the frame that decides the displayed pixels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Look {
    /// Exposure and tone curve.
    pub display: Display,
    /// Image or an inspect view.
    pub view: ViewMode,
    /// Snapshot A against B (or the live frame), when comparing.
    pub pair: Option<Pair>,
}

/// The displayed image of `frame` (the live render) under `look`. A comparison whose frames
/// differ in size shows the live frame alone (the A/B section says why).
#[must_use]
pub fn compose(frame: &Frame, look: &Look) -> ColorImage {
    let draw = |f: &Frame| inspect::view_rgba(f, look.view, look.display);
    let pair = look
        .pair
        .as_ref()
        .and_then(|p| compare::compose_rgba(&p.a, p.b.as_deref().unwrap_or(frame), p.mode, p.diff_scale, draw));
    let rgba = pair.unwrap_or_else(|| draw(frame));
    ColorImage::from_rgba_unmultiplied([frame.width as usize, frame.height as usize], &rgba)
}
