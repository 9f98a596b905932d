//! The image panel: the render fitted to the panel (aspect kept), and the mouse controls on it.

use super::IMAGE_LABEL;
use crate::app::View;
use crate::compare::Mode;
use crate::orbit::ORBIT_RAD_PER_POINT;
use crate::state::{Command, UiState};
use egui::{Color32, PointerButton, Rect, Sense, pos2, vec2};
use penumbra_core::render::Block;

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

/// Draws the render region's outline and, with the region tool on, turns a drag into a new
/// region (the pixels between the press and the release, both included).
fn region(
    ui: &egui::Ui,
    response: &egui::Response,
    rect: Rect,
    state: &mut UiState,
    view: &View<'_>,
    out: &mut Vec<Command>,
) {
    let (w, h) = (view.settings.width, view.settings.height);
    let to_screen = |x: u32, y: u32| {
        pos2(rect.min.x + x as f32 / w as f32 * rect.width(), rect.min.y + y as f32 / h as f32 * rect.height())
    };
    let stroke = egui::Stroke::new(1.5, Color32::from_rgb(255, 80, 200));
    if let Some(r) = view.region {
        let screen = Rect::from_min_max(to_screen(r.x0, r.y0), to_screen(r.x0 + r.w, r.y0 + r.h));
        ui.painter().rect_stroke(screen, 0.0, stroke, egui::StrokeKind::Outside);
    }
    if !state.drawing_region {
        return;
    }
    if response.drag_started() {
        let origin = ui.input(|i| i.pointer.press_origin());
        state.region_start = origin.and_then(|p| pixel_at(rect, p, w, h));
    }
    let Some((x0, y0)) = state.region_start else { return };
    // The latest position, not the interaction's: it is there on the frame of the release too.
    let Some((x1, y1)) = ui.input(|i| i.pointer.latest_pos()).and_then(|p| pixel_at(rect, rect.clamp(p), w, h)) else {
        return;
    };
    let block = Block { x0: x0.min(x1), y0: y0.min(y1), w: x0.abs_diff(x1) + 1, h: y0.abs_diff(y1) + 1 };
    let screen = Rect::from_min_max(to_screen(block.x0, block.y0), to_screen(block.x0 + block.w, block.y0 + block.h));
    ui.painter().rect_stroke(screen, 0.0, egui::Stroke::new(1.0, Color32::WHITE), egui::StrokeKind::Outside);
    if response.drag_stopped() {
        state.region_start = None;
        out.push(Command::SetRegion(Some(block)));
    }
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
    if state.dragging_split
        && let Some(p) = response.interact_pointer_pos()
    {
        let f = ((p.x - rect.min.x) / rect.width()).clamp(0.0, 1.0);
        state.compare = Mode::Split(f);
        x = rect.min.x + f * rect.width();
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
    if let Mode::Split(at) = state.compare
        && state.slots[0].is_some()
    {
        split_line(ui, &response, rect, at, state);
    }
    // The pixel inspector follows the cursor and stays on the last pixel it was over.
    if let Some(px) = response
        .hover_pos()
        .or_else(|| response.interact_pointer_pos())
        .and_then(|p| pixel_at(rect, p, view.settings.width, view.settings.height))
    {
        state.probe = Some(px);
    }
    if response.clicked()
        && let Some(p) = response.interact_pointer_pos()
    {
        let u = ((p.x - rect.min.x) / rect.width()).clamp(0.0, 1.0);
        let v = ((p.y - rect.min.y) / rect.height()).clamp(0.0, 1.0);
        out.push(Command::FocusAt(u, v));
    }
    region(ui, &response, rect, state, view, out);
    let delta = response.drag_delta();
    if delta != egui::Vec2::ZERO && !state.dragging_split && !state.drawing_region {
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
