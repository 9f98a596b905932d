//! The menu bar (File, Scene) and the File > Open window.

use crate::app::{Source, View};
use crate::dialog::Purpose;
use crate::scenes::BUILTIN;
use crate::state::{Command, UiState};

/// Draws the menu bar.
pub fn bar(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>, out: &mut Vec<Command>) {
    egui::MenuBar::new().ui(ui, |ui| {
        ui.menu_button("File", |ui| {
            if ui.button("Open…").clicked() {
                state.show_open = true;
                browse(view, Purpose::Open, out);
            }
            if ui.button("Load reference…").clicked() {
                state.show_reference = true;
                browse(view, Purpose::Reference, out);
            }
            if view.reference.is_some() && ui.button("Clear reference").clicked() {
                out.push(Command::ClearReference);
            }
            if ui.button("Save scene as").clicked() {
                save_scene_as(state, view, out);
            }
            if ui.button("Export PNG + EXR (Ctrl+S)").clicked() {
                out.push(Command::Export);
            }
            if ui.button("Quit").clicked() {
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            }
        });
        ui.menu_button("Scene", |ui| {
            for (i, b) in BUILTIN.iter().enumerate() {
                let current = *view.source == Source::Builtin(i);
                if ui.selectable_label(current, b.file).clicked() {
                    out.push(Command::LoadBuiltin(i));
                }
            }
        });
        ui.separator();
        ui.label(view.scene.name());
        if let Source::File(p) = view.source {
            ui.weak(format!("({}, reloads on change)", p.display()));
        }
    });
}

/// Opens the native dialog for `purpose` where the desktop has one (and none is open).
fn browse(view: &View<'_>, purpose: Purpose, out: &mut Vec<Command>) {
    if view.dialogs_unavailable.is_none() && view.dialog_running.is_none() {
        out.push(Command::Browse(purpose));
    }
}

/// Save scene as: the native save dialog where there is one, else the path in the Files section.
pub fn save_scene_as(state: &UiState, view: &View<'_>, out: &mut Vec<Command>) {
    if view.dialogs_unavailable.is_none() {
        browse(view, Purpose::SaveScene, out);
    } else if !state.save_path.trim().is_empty() {
        out.push(Command::SaveSceneAs(state.save_path.trim().into()));
    }
}

/// Under a path field: the native dialog's state, a button to open it again, or why there is none.
pub fn dialog_note(ui: &mut egui::Ui, view: &View<'_>, purpose: Purpose, out: &mut Vec<Command>) {
    match (view.dialogs_unavailable, view.dialog_running) {
        (Some(why), _) => {
            ui.weak(format!("{why}: type the path."));
        }
        (None, Some(p)) if p == purpose => {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.weak("the desktop file dialog is open");
            });
        }
        (None, _) => {
            if ui.button("Browse…").clicked() {
                browse(view, purpose, out);
            }
        }
    }
}

/// The File > Open window: a path field, with the native dialog beside it where the desktop
/// has one. Dropping a .toml file on the window opens it too.
pub fn open_window(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>, out: &mut Vec<Command>) {
    if !state.show_open {
        return;
    }
    let mut open = true;
    egui::Window::new("Open scene").open(&mut open).collapsible(false).show(ui.ctx(), |ui| {
        let l = ui.label("Scene file (TOML), or drop one on the window:");
        let edit = ui.add(egui::TextEdit::singleline(&mut state.open_path).desired_width(320.0)).labelled_by(l.id);
        let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if (ui.button("Open").clicked() || enter) && !state.open_path.trim().is_empty() {
            out.push(Command::Open(state.open_path.trim().into()));
            state.show_open = false;
        }
        dialog_note(ui, view, Purpose::Open, out);
    });
    state.show_open &= open;
}

/// The File > Load reference window: the path of a linear EXR of the same size as the render
/// (a converged `penumbra render --exr`, or another renderer's).
pub fn reference_window(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>, out: &mut Vec<Command>) {
    if !state.show_reference {
        return;
    }
    let mut open = true;
    egui::Window::new("Load reference").open(&mut open).collapsible(false).show(ui.ctx(), |ui| {
        let l = ui.label("Reference image (linear EXR, the render's size):");
        let edit = ui.add(egui::TextEdit::singleline(&mut state.reference_path).desired_width(320.0)).labelled_by(l.id);
        let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if (ui.button("Load").clicked() || enter) && !state.reference_path.trim().is_empty() {
            out.push(Command::LoadReference(state.reference_path.trim().into()));
            state.show_reference = false;
        }
        dialog_note(ui, view, Purpose::Reference, out);
    });
    state.show_reference &= open;
}
