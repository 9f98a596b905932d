//! The image panel: the render fitted to the panel (aspect kept), and the mouse controls on it.

use super::IMAGE_LABEL;
use crate::app::View;
use crate::compare::Mode;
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

/// Points either side of the split line where a drag grabs it.
const SPLIT_GRAB: f32 = 8.0;

/// Draws the A/B split line at fraction `at` of `rect` and moves it with a drag that starts on it.
fn split_line(ui: &egui::Ui, response: &egui::Response, rect: Rect, at: f32, state: &mut UiState) {
    let x = rect.min.x + at * rect.width();
    if response.drag_started() {
        let origin = ui.input(|i| i.pointer.press_origin());
        state.dragging_split = origin.is_some_and(|p| (p.x - x).abs() <= SPLIT_GRAB);
    }
    if !response.dragged() {
        state.dragging_split = false;
    }
    let mut x = x;
    if state.dragging_split {
        if let Some(p) = response.interact_pointer_pos() {
            let f = ((p.x - rect.min.x) / rect.width()).clamp(0.0, 1.0);
            state.compare = Mode::Split(f);
            x = rect.min.x + f * rect.width();
        }
    }
    let stroke = egui::Stroke::new(2.0, Color32::from_rgb(255, 200, 0));
    ui.painter().line_segment([pos2(x, rect.min.y), pos2(x, rect.max.y)], stroke);
    let font = egui::FontId::proportional(14.0);
    ui.painter().text(pos2(x - 6.0, rect.min.y + 4.0), egui::Align2::RIGHT_TOP, "A", font.clone(), Color32::WHITE);
    ui.painter().text(pos2(x + 6.0, rect.min.y + 4.0), egui::Align2::LEFT_TOP, "B", font, Color32::WHITE);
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
    if let Mode::Split(at) = state.compare {
        if state.slots[0].is_some() {
            split_line(ui, &response, rect, at, state);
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
    if delta != egui::Vec2::ZERO && !state.dragging_split {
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
