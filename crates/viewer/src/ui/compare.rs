//! The A/B section: keep frames in slots, choose how to show them, the difference scale, and
//! the settings in which A and B differ.

use crate::app::View;
use crate::compare::{self, Mode, Slot};
use crate::state::{Command, UiState};

/// Draws the section.
pub fn section(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>, out: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        for slot in [Slot::A, Slot::B] {
            if ui.button(format!("Keep as {}", slot.name())).clicked() {
                out.push(Command::Snapshot(slot));
            }
        }
        if state.slots.iter().any(Option::is_some) && ui.button("Clear A/B").clicked() {
            out.push(Command::ClearSnapshot(Slot::A));
            out.push(Command::ClearSnapshot(Slot::B));
        }
    });
    for slot in [Slot::A, Slot::B] {
        match &state.slots[slot.index()] {
            Some(s) => ui.weak(format!("{}: {} spp, {}x{}", slot.name(), s.frame.spp, s.frame.width, s.frame.height)),
            None if slot == Slot::B => ui.weak("B: the live render"),
            None => ui.weak("A: empty"),
        };
    }
    let Some(a) = &state.slots[0] else {
        return;
    };
    ui.horizontal_wrapped(|ui| {
        let split = if let Mode::Split(at) = state.compare { at } else { 0.5 };
        let flip = if let Mode::Flip(s) = state.compare { s } else { Slot::A };
        for m in [Mode::Off, Mode::Flip(flip), Mode::Split(split), Mode::Difference] {
            if ui.selectable_label(state.compare.label() == m.label(), m.label()).clicked() {
                state.compare = m;
            }
        }
    });
    match state.compare {
        Mode::Flip(s) => {
            let other = if s == Slot::A { Slot::B } else { Slot::A };
            if ui.button(format!("Show {} (space)", other.name())).clicked() {
                state.compare = Mode::Flip(other);
            }
            ui.label(format!("showing {}", s.name()));
        }
        Mode::Split(_) => {
            ui.weak("A left, B right: drag the line on the image.");
        }
        Mode::Difference => {
            ui.add(
                egui::Slider::new(&mut state.diff_scale, 1e-4..=10.0)
                    .logarithmic(true)
                    .text("Difference scale")
                    .clamping(egui::SliderClamping::Always),
            );
            super::inspect::scale_bar(ui, "0", &format!("{} |A-B|", state.diff_scale));
            ui.weak("Black: exactly equal.");
        }
        Mode::Off => {}
    }
    let b_size = state.slots[1]
        .as_ref()
        .map_or((view.settings.width, view.settings.height), |b| (b.frame.width, b.frame.height));
    if (a.frame.width, a.frame.height) != b_size && state.compare != Mode::Off {
        ui.colored_label(
            ui.visuals().error_fg_color,
            format!("A is {}x{}, B {}x{}: showing the live render", a.frame.width, a.frame.height, b_size.0, b_size.1),
        );
    }
    if let Some(b) = &state.slots[1] {
        let diff = compare::differing_settings(&a.meta, &b.meta);
        egui::CollapsingHeader::new(format!("Settings that differ ({})", diff.len())).show(ui, |ui| {
            egui::Grid::new("ab-diff").striped(true).show(ui, |ui| {
                for (k, va, vb) in diff {
                    ui.label(k.trim_start_matches("penumbra."));
                    ui.label(va);
                    ui.label(vb);
                    ui.end_row();
                }
            });
        });
    }
}
