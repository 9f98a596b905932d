//! The panels. Each takes the UI state and a read-only [`View`] of the runtime and returns
//! [`Command`]s, which the app applies after everything is drawn.

mod compare;
mod controls;
pub mod convergence;
pub mod equal_time;
mod image;
pub mod inspect;
mod menu;
mod status;

use crate::app::View;
use crate::state::{Command, UiState};

/// Accessibility label of the image widget (tests click it).
pub const IMAGE_LABEL: &str = "Rendered image";

/// Draws the whole window.
pub fn draw(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    egui::Panel::top("menu").show(ui, |ui| menu::bar(ui, state, view, &mut out));
    egui::Panel::bottom("status").show(ui, |ui| status::bar(ui, state, view));
    egui::Panel::left("controls").default_size(290.0).resizable(true).show(ui, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| controls::panel(ui, state, view, &mut out));
    });
    egui::Panel::right("look-dev").default_size(300.0).resizable(true).show(ui, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| {
            egui::CollapsingHeader::new("Convergence")
                .default_open(true)
                .show(ui, |ui| convergence::section(ui, state, view));
            egui::CollapsingHeader::new("A/B")
                .default_open(true)
                .show(ui, |ui| compare::section(ui, state, view, &mut out));
            let reveal = std::mem::take(&mut state.reveal_equal_time);
            egui::CollapsingHeader::new("Equal time")
                .default_open(false)
                .open(reveal.then_some(true))
                .show(ui, |ui| equal_time::section(ui, state, view, &mut out));
            egui::CollapsingHeader::new("Inspect").default_open(true).show(ui, |ui| inspect::section(ui, state, view));
        });
    });
    egui::CentralPanel::default().show(ui, |ui| {
        if let Some(e) = &state.scene_error {
            ui.colored_label(ui.visuals().error_fg_color, e);
        }
        match &view.equal_time {
            Some(e) => equal_time::images(ui, e, view.reference.is_some()),
            None => image::panel(ui, state, view, &mut out),
        }
    });
    menu::open_window(ui, state, view, &mut out);
    menu::reference_window(ui, state, view, &mut out);
    out
}
