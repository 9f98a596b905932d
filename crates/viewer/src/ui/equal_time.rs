//! The equal-time section (the two sides' settings, the time each gets, their error curves on
//! one plot) and, while a comparison is open, its two images side by side.

use super::convergence::{Curve, ESTIMATED, TRUE, plot};
use super::image::fit;
use crate::app::{EqualTimeView, View};
use crate::equal_time::Variant;
use crate::state::{Command, UiState};
use egui::{Color32, Rect, pos2, vec2};
use penumbra_core::{IntegratorKind, SamplerKind};

/// Accessibility label of the two sides' plot.
pub const PLOT_LABEL: &str = "Equal-time plot";
/// Accessibility labels of the two images.
pub const IMAGE_LABELS: [&str; 2] = ["Equal-time image A", "Equal-time image B"];
/// Colours of side B's estimated and true error (A's are the convergence panel's).
const B_ESTIMATED: Color32 = Color32::from_rgb(240, 90, 90);
const B_TRUE: Color32 = Color32::from_rgb(230, 120, 230);

fn variant(ui: &mut egui::Ui, i: usize, v: &mut Variant, view: &View<'_>) {
    let name = ["A", "B"][i];
    ui.horizontal_wrapped(|ui| {
        ui.strong(name);
        let scene = view.render;
        let text = v.sampler.map_or_else(|| format!("{} (scene)", scene.sampler.name()), |s| s.name().to_string());
        egui::ComboBox::from_id_salt(("et-sampler", i)).selected_text(text).show_ui(ui, |ui| {
            ui.selectable_value(&mut v.sampler, None, "as the scene");
            for s in SamplerKind::ALL {
                ui.selectable_value(&mut v.sampler, Some(s), s.name());
            }
        });
        let text =
            v.integrator.map_or_else(|| format!("{} (scene)", scene.integrator.name()), |k| k.name().to_string());
        egui::ComboBox::from_id_salt(("et-integrator", i)).selected_text(text).show_ui(ui, |ui| {
            ui.selectable_value(&mut v.integrator, None, "as the scene");
            for k in IntegratorKind::ALL {
                ui.selectable_value(&mut v.integrator, Some(k), k.name());
            }
        });
    });
    ui.horizontal_wrapped(|ui| {
        let mut own = v.light_samples.is_some();
        if ui.checkbox(&mut own, format!("{name}: light samples")).changed() {
            v.light_samples = own.then_some(view.settings.light_samples.max(1));
        }
        if let Some(k) = &mut v.light_samples {
            ui.add(egui::DragValue::new(k).range(1..=16));
        }
        ui.checkbox(&mut v.adaptive, format!("{name}: adaptive"));
    });
}

/// Draws the section.
pub fn section(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>, out: &mut Vec<Command>) {
    ui.weak("Two settings of this scene, rendered in turns for the same time each.");
    for i in 0..2 {
        variant(ui, i, &mut state.equal_time[i], view);
    }
    ui.add(
        egui::Slider::new(&mut state.equal_seconds, 0.5..=600.0)
            .logarithmic(true)
            .text("Seconds each")
            .clamping(egui::SliderClamping::Always),
    );
    if state.equal_time.iter().any(|v| v.adaptive) {
        let noise = if state.target_noise > 0.0 { state.target_noise } else { 0.01 };
        ui.weak(format!("adaptive: rounds to {:.2} % noise (Target noise)", noise * 100.0));
    }
    let running = view.equal_time.as_ref().is_some_and(|e| e.progress.running);
    ui.horizontal(|ui| {
        if ui.button("Start equal time").clicked() {
            out.push(Command::StartEqualTime);
        }
        if running && ui.button("Stop").clicked() {
            out.push(Command::StopEqualTime);
        }
        if view.equal_time.is_some() && ui.button("Back to the live render").clicked() {
            out.push(Command::CloseEqualTime);
        }
    });
    let Some(e) = &view.equal_time else { return };
    let s = &e.progress.schedule;
    for i in 0..2 {
        let f = e.progress.frames[i].as_ref();
        let noise =
            f.filter(|f| f.rel_error.is_finite()).map_or("-".into(), |f| format!("{:.2} %", f.rel_error * 100.0));
        ui.label(format!(
            "{}: {:.2} s in {} turns, {} spp, noise {noise}",
            ["A", "B"][i],
            s.time[i].as_secs_f64(),
            s.turns[i],
            f.map_or(0, |f| f.spp)
        ));
    }
    let how = if running { "running" } else { "done" };
    ui.weak(format!(
        "{how}: |tA - tB| = {:.3} s, at most the longest turn ({:.3} s)",
        s.time[0].abs_diff(s.time[1]).as_secs_f64(),
        s.bound().as_secs_f64()
    ));
}

/// The two images side by side, each fitted to half the panel with its settings and progress
/// under it, and below them both error curves on one plot.
pub fn images(ui: &mut egui::Ui, e: &EqualTimeView<'_>, with_reference: bool) {
    let avail = ui.available_rect_before_wrap();
    let (caption, plot_h) = (44.0, 175.0);
    let img_h = (avail.height() - caption - plot_h).max(avail.height() * 0.4);
    let mut bottom = avail.min.y;
    for i in 0..2 {
        let half = Rect::from_min_size(
            pos2(avail.min.x + i as f32 * avail.width() / 2.0, avail.min.y),
            vec2(avail.width() / 2.0 - 4.0, img_h.max(1.0)),
        );
        let (w, h) = (e.sides[i].settings.width, e.sides[i].settings.height);
        let rect = fit(half, w, h);
        let response = ui.allocate_rect(rect, egui::Sense::hover());
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, IMAGE_LABELS[i]));
        match e.textures[i] {
            Some(t) => {
                let uv = Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0));
                ui.painter().image(t.id(), rect, uv, Color32::WHITE);
            }
            None => {
                ui.painter().rect_filled(rect, 0.0, Color32::from_gray(24));
            }
        }
        let s = &e.progress.schedule;
        let f = e.progress.frames[i].as_ref();
        let text = format!(
            "{}: {}\n{:.2} s · {} spp · noise {}",
            ["A", "B"][i],
            e.sides[i].label,
            s.time[i].as_secs_f64(),
            f.map_or(0, |f| f.spp),
            f.filter(|f| f.rel_error.is_finite()).map_or("-".into(), |f| format!("{:.2} %", f.rel_error * 100.0)),
        );
        let colour = [ESTIMATED, B_ESTIMATED][i];
        let galley = ui.painter().layout(text, egui::FontId::proportional(12.0), colour, half.width());
        let at = pos2(half.min.x, rect.max.y + 4.0);
        bottom = bottom.max(at.y + galley.size().y);
        ui.painter().galley(at, galley, colour);
    }
    let below = Rect::from_min_max(pos2(avail.min.x, bottom + 8.0), avail.max);
    ui.scope_builder(egui::UiBuilder::new().max_rect(below), |ui| {
        let curves = [
            Curve { history: &e.progress.history[0], estimated: ESTIMATED, true_error: TRUE },
            Curve { history: &e.progress.history[1], estimated: B_ESTIMATED, true_error: B_TRUE },
        ];
        plot(ui, &curves, None, PLOT_LABEL);
        ui.horizontal_wrapped(|ui| {
            ui.colored_label(ESTIMATED, "A");
            ui.colored_label(B_ESTIMATED, "B");
            ui.weak("estimated error against each side's own render time");
            if with_reference {
                ui.colored_label(TRUE, "A true");
                ui.colored_label(B_TRUE, "B true");
            }
        });
    });
}
