//! What the image panel shows of a frame besides its pixels: the display settings and the
//! inspect view. The texture is a pure function of (frame, look), so a change of look re-draws
//! the frame on screen without restarting the render.

use crate::inspect::{self, ViewMode};
use egui::ColorImage;
use penumbra_core::{Display, Frame};

/// Everything besides the frame that decides the displayed pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Look {
    /// Exposure and tone curve.
    pub display: Display,
    /// Image or an inspect view.
    pub view: ViewMode,
}

/// The displayed image of `frame` under `look`.
#[must_use]
pub fn compose(frame: &Frame, look: &Look) -> ColorImage {
    let rgba = inspect::view_rgba(frame, look.view, look.display);
    ColorImage::from_rgba_unmultiplied([frame.width as usize, frame.height as usize], &rgba)
}
