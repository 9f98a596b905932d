//! The status bar: progress of the current epoch and the last message.

use crate::app::View;
use crate::state::UiState;

/// Draws the status bar.
pub fn bar(ui: &mut egui::Ui, state: &UiState, view: &View<'_>) {
    ui.horizontal_wrapped(|ui| {
        match view.frame {
            Some(f) => {
                let secs = f.elapsed.as_secs_f64().max(1e-9);
                let kind = if f.preview { " (coarse preview)" } else { "" };
                ui.label(format!("{} spp{kind}", f.spp));
                ui.separator();
                ui.label(format!("{:.2} M samples/s", f.stats.samples as f64 / secs / 1e6));
                ui.separator();
                ui.label(format!("{:.2} M rays/s", f.stats.rays() as f64 / secs / 1e6));
                ui.separator();
                ui.label(format!("{:.1} s", f.elapsed.as_secs_f64()));
                ui.separator();
                // One sample per pixel has no variance estimate (the core reports 0).
                if f.spp >= 2 && f.rel_error.is_finite() {
                    let how = if view.adaptive { " (adaptive rounds)" } else { "" };
                    ui.label(format!("noise {:.2} %{how}", f.rel_error * 100.0));
                } else {
                    ui.label("noise -");
                }
            }
            None => {
                ui.label("0 spp (restarting)");
            }
        }
        if let Some(t) = view.rebuilding {
            ui.separator();
            ui.spinner();
            // Scene::build reports no fraction done: the time so far tells a slow build from
            // a stuck one, and the last frame stays on screen meanwhile.
            ui.label(format!("building the scene… {t:.1} s"));
        }
        ui.separator();
        ui.label(format!("{}x{} · epoch {}", view.settings.width, view.settings.height, view.epoch));
        if state.paused {
            ui.separator();
            ui.strong("paused");
        } else if view.finished {
            ui.separator();
            ui.strong("done");
        }
        if let Some((m, is_error)) = &state.message {
            ui.separator();
            if *is_error {
                ui.colored_label(ui.visuals().error_fg_color, m);
            } else {
                ui.label(m);
            }
        }
    });
}
