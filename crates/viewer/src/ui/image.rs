//! The image panel: the render fitted to the panel (aspect kept), and the mouse controls on it.

use super::IMAGE_LABEL;
use crate::app::View;
use crate::orbit::ORBIT_RAD_PER_POINT;
use crate::state::{Command, UiState};
use egui::{Color32, PointerButton, Rect, Sense, pos2, vec2};

/// Largest image rectangle of aspect `w / h` centred in `avail`, at least one point a side.
#[must_use]
pub fn fit(avail: Rect, w: u32, h: u32) -> Rect {
    let aspect = w.max(1) as f32 / h.max(1) as f32;
    let (aw, ah) = (avail.width().max(1.0), avail.height().max(1.0));
    let size = if aw / ah > aspect { vec2(ah * aspect, ah) } else { vec2(aw, aw / aspect) };
    Rect::from_center_size(avail.center(), size.max(vec2(1.0, 1.0)))
}

/// The pixel of a `w × h` image drawn in `rect` under point `p`, if inside.
#[must_use]
pub fn pixel_at(rect: Rect, p: egui::Pos2, w: u32, h: u32) -> Option<(u32, u32)> {
    if !rect.contains(p) {
        return None;
    }
    let x = ((p.x - rect.min.x) / rect.width() * w as f32) as u32;
    let y = ((p.y - rect.min.y) / rect.height() * h as f32) as u32;
    Some((x.min(w.saturating_sub(1)), y.min(h.saturating_sub(1))))
}

/// Draws the image and turns clicks, drags and scrolling on it into commands.
pub fn panel(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>, out: &mut Vec<Command>) {
    let rect = fit(ui.available_rect_before_wrap(), view.settings.width, view.settings.height);
    let response = ui.allocate_rect(rect, Sense::click_and_drag());
    response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, IMAGE_LABEL));
    match view.texture {
        Some(t) => {
            let uv = Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0));
            ui.painter().image(t.id(), rect, uv, Color32::WHITE);
        }
        None => {
            ui.painter().rect_filled(rect, 0.0, Color32::from_gray(24));
        }
    }
    // The pixel inspector follows the cursor and stays on the last pixel it was over.
    if let Some(px) = response
        .hover_pos()
        .or_else(|| response.interact_pointer_pos())
        .and_then(|p| pixel_at(rect, p, view.settings.width, view.settings.height))
    {
        state.probe = Some(px);
    }
    if response.clicked() {
        if let Some(p) = response.interact_pointer_pos() {
            let u = ((p.x - rect.min.x) / rect.width()).clamp(0.0, 1.0);
            let v = ((p.y - rect.min.y) / rect.height()).clamp(0.0, 1.0);
            out.push(Command::FocusAt(u, v));
        }
    }
    let delta = response.drag_delta();
    if delta != egui::Vec2::ZERO {
        let shift = ui.input(|i| i.modifiers.shift);
        if response.dragged_by(PointerButton::Middle) || (response.dragged_by(PointerButton::Primary) && shift) {
            out.push(Command::Pan(delta.x / rect.height(), delta.y / rect.height()));
        } else if response.dragged_by(PointerButton::Primary) {
            out.push(Command::Orbit(delta.x * ORBIT_RAD_PER_POINT, -delta.y * ORBIT_RAD_PER_POINT));
        }
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            out.push(Command::Zoom((-scroll * 0.003).exp()));
        }
    }
}
