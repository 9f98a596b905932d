//! The controls panel: scene sliders, display, refinement and files.

use crate::app::View;
use crate::edit::{self, ColorParam, Param};
use crate::state::{Command, MAX_SCALE, MIN_SCALE, UiState};
use penumbra_core::photon::PhotonSetup;
use penumbra_core::{IntegratorKind, ToneMap};

fn slider(ui: &mut egui::Ui, view: &View<'_>, state: &UiState, p: Param, out: &mut Vec<Command>) {
    let Some(mut v) = edit::get(view.scene, &state.selection, p) else {
        ui.add_enabled(false, egui::Slider::new(&mut 0.0f32, p.range()).text(p.label()))
            .on_disabled_hover_text("does not apply to the selected material or light");
        return;
    };
    let mut s = egui::Slider::new(&mut v, p.range()).text(p.label()).clamping(egui::SliderClamping::Always);
    if p.logarithmic() {
        let smallest = if matches!(p, Param::GlossN | Param::TranslucencyN | Param::LightPower) { 0.1 } else { 0.01 };
        s = s.logarithmic(true).smallest_positive(smallest);
    }
    if p.integer() {
        s = s.step_by(1.0);
    }
    if ui.add(s).changed() {
        out.push(Command::Set(p, v));
    }
}

/// A colour picker of the selected light or material.
fn color(ui: &mut egui::Ui, view: &View<'_>, state: &UiState, c: ColorParam, out: &mut Vec<Command>) {
    let Some(mut rgb) = edit::get_color(&view.scene.desc, &state.selection, c) else {
        return;
    };
    ui.horizontal(|ui| {
        if ui.color_edit_button_rgb(&mut rgb).changed() {
            out.push(Command::SetColor(c, rgb));
        }
        ui.label(c.label());
    });
}

/// Camera bookmarks: save the view under a name, recall or delete it (saved with the scene).
fn bookmarks(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>, out: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        let l = ui.label("Bookmark");
        ui.add(egui::TextEdit::singleline(&mut state.bookmark_name).desired_width(100.0)).labelled_by(l.id);
        let name = state.bookmark_name.trim();
        if ui.add_enabled(!name.is_empty(), egui::Button::new("Save view")).clicked() {
            out.push(Command::AddBookmark(name.to_string()));
        }
    });
    for (i, b) in view.bookmarks.iter().enumerate() {
        ui.horizontal(|ui| {
            if ui.button(format!("View {}", b.name)).clicked() {
                out.push(Command::RecallBookmark(i));
            }
            if ui.small_button(format!("Delete {}", b.name)).clicked() {
                out.push(Command::DeleteBookmark(i));
            }
        });
    }
}

/// The integrator choice and, for photon mapping, the photon count and initial radius (shown
/// resolved: the defaults derive from the image and scene size).
fn integrator(ui: &mut egui::Ui, view: &View<'_>, out: &mut Vec<Command>) {
    let current = view.settings.integrator;
    egui::ComboBox::from_label("Integrator").selected_text(current.name()).show_ui(ui, |ui| {
        for k in IntegratorKind::ALL {
            if ui.selectable_label(k == current, k.name()).clicked() && k != current {
                out.push(Command::SetIntegrator(k));
            }
        }
    });
    if view.scene.features.area_lights {
        // Shadow-ray splitting: more shadow rays per camera ray, less noise in penumbrae.
        let mut k = view.settings.light_samples;
        let s = egui::Slider::new(&mut k, 1..=16).text("Light samples per hit");
        if ui.add(s).changed() {
            out.push(Command::SetLightSamples(Some(k)));
        }
        if view.render.light_samples.is_some() && ui.button("Automatic light samples").clicked() {
            out.push(Command::SetLightSamples(None));
        }
    }
    if current != IntegratorKind::Photon {
        return;
    }
    let Some(setup) = PhotonSetup::new(view.scene, view.settings) else {
        ui.weak("No photon maps needed: nothing reaches a diffuse surface through glass or a mirror, and indirect light is off.");
        return;
    };
    let mut photons = setup.count;
    let s = egui::Slider::new(&mut photons, 1000..=1_000_000).logarithmic(true).text("Photons per sample");
    if ui.add(s).changed() {
        out.push(Command::SetPhotons(Some(photons)));
    }
    let mut radius = setup.radius;
    let size = penumbra_core::photon::scene_extent(view.scene);
    let s = egui::Slider::new(&mut radius, (size * 1e-4)..=(size * 0.05)).logarithmic(true).text("Photon radius");
    if ui.add(s).changed() {
        out.push(Command::SetPhotonRadius(Some(radius)));
    }
    if (view.render.photons.is_some() || view.render.photon_radius.is_some())
        && ui.button("Default photon settings").clicked()
    {
        out.push(Command::SetPhotons(None));
        out.push(Command::SetPhotonRadius(None));
    }
    ui.weak("Photon maps per sample; the radius shrinks as samples accumulate (progressive photon mapping).");
}

/// Draws the controls, each section collapsible (the panel scrolls: at 1280x720 every control
/// is a scroll or a click away).
pub fn panel(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>, out: &mut Vec<Command>) {
    let desc = &view.scene.desc;
    egui::CollapsingHeader::new("Camera").default_open(true).show(ui, |ui| {
        slider(ui, view, state, Param::Aperture, out);
        slider(ui, view, state, Param::FNumber, out);
        slider(ui, view, state, Param::ApertureBlades, out);
        if desc.camera.aperture_blades.is_some() {
            slider(ui, view, state, Param::ApertureRotation, out);
        }
        slider(ui, view, state, Param::FocusDistance, out);
        if edit::has_motion(desc) {
            slider(ui, view, state, Param::Shutter, out);
        }
        if ui.button("Reset camera").clicked() {
            out.push(Command::ResetCamera);
        }
        ui.weak("On the image: click to focus, drag to orbit, shift- or middle-drag to pan, wheel to zoom.");
        bookmarks(ui, state, view, out);
    });
    egui::CollapsingHeader::new("Material").default_open(true).show(ui, |ui| {
        let names: Vec<&String> = desc.materials.keys().collect();
        let current = state.selection.material.clone().unwrap_or_else(|| "none".into());
        egui::ComboBox::from_label("Material").selected_text(&current).show_ui(ui, |ui| {
            for n in &names {
                if ui.selectable_label(**n == current, n.as_str()).clicked() {
                    out.push(Command::SelectMaterial((*n).clone()));
                }
            }
        });
        for c in [ColorParam::Diffuse, ColorParam::Reflected, ColorParam::Transmitted] {
            color(ui, view, state, c, out);
        }
        slider(ui, view, state, Param::GlossN, out);
        slider(ui, view, state, Param::TranslucencyN, out);
        slider(ui, view, state, Param::Ior, out);
        ui.weak("N = 1e6 is the sharp limit (mirror, clear glass); 0 spreads over the hemisphere.");
    });
    egui::CollapsingHeader::new("Light").default_open(true).show(ui, |ui| {
        if desc.lights.len() > 1 {
            let light = state.selection.light;
            egui::ComboBox::from_label("Light").selected_text(format!("light {light}")).show_ui(ui, |ui| {
                for i in 0..desc.lights.len() {
                    if ui.selectable_label(i == light, format!("light {i}")).clicked() {
                        out.push(Command::SelectLight(i));
                    }
                }
            });
        }
        for p in [Param::LightX, Param::LightY, Param::LightZ, Param::LightRadius, Param::LightPower] {
            slider(ui, view, state, p, out);
        }
        color(ui, view, state, ColorParam::Light, out);
    });
    egui::CollapsingHeader::new("Integrator").default_open(true).show(ui, |ui| {
        integrator(ui, view, out);
    });
    egui::CollapsingHeader::new("Display (no restart)").default_open(true).show(ui, |ui| {
        ui.add(egui::Slider::new(&mut state.display.exposure, -10.0..=10.0).text("Exposure").suffix(" stops"));
        let mut reinhard = state.display.tonemap == ToneMap::Reinhard;
        if ui.checkbox(&mut reinhard, "Reinhard tonemap").changed() {
            state.display.tonemap = if reinhard { ToneMap::Reinhard } else { ToneMap::Clamp };
        }
    });
    egui::CollapsingHeader::new("Refinement").default_open(true).show(ui, |ui| {
        ui.horizontal(|ui| {
            let label = if state.paused { "Resume" } else { "Pause" };
            if ui.button(label).clicked() {
                out.push(Command::SetPaused(!state.paused));
            }
            if view.finished {
                ui.label("target reached");
            }
        });
        ui.horizontal(|ui| {
            ui.toggle_value(&mut state.drawing_region, "Draw region");
            if view.region.is_some() && ui.button("Clear region").clicked() {
                out.push(Command::SetRegion(None));
            }
        });
        match view.region {
            Some(r) => ui.weak(format!("refining {}x{} pixels at ({}, {}) only", r.w, r.h, r.x0, r.y0)),
            None if state.drawing_region => ui.weak("drag a rectangle on the image"),
            None => ui.weak("whole frame"),
        };
        let spp = ui.add(egui::Slider::new(&mut state.target_spp, 0..=65536).logarithmic(true).text("Target spp"));
        let noise = ui.add(
            egui::Slider::new(&mut state.target_noise, 0.0..=0.5)
                .logarithmic(true)
                .smallest_positive(1e-4)
                .text("Target noise"),
        );
        if spp.changed() || noise.changed() {
            out.push(Command::UpdateTarget);
        }
        ui.weak("0 = no limit. A noise target refines by per-pixel adaptive rounds (as render --noise), capped by the spp target.");
        let res = ui.add(
            egui::Slider::new(&mut state.resolution_scale, MIN_SCALE..=MAX_SCALE)
                .logarithmic(true)
                .text("Resolution")
                .clamping(egui::SliderClamping::Always),
        );
        ui.weak(format!(
            "render {}x{} (of the scene's {}x{})",
            view.settings.width, view.settings.height, desc.render.width, desc.render.height
        ));
        if res.changed() {
            out.push(Command::UpdateResolution);
        }
    });
    egui::CollapsingHeader::new("Files").default_open(true).show(ui, |ui| {
        ui.horizontal(|ui| {
            let l = ui.label("Export folder");
            ui.add(egui::TextEdit::singleline(&mut state.export_dir).desired_width(120.0)).labelled_by(l.id);
            if view.dialogs_unavailable.is_none() && ui.button("Browse…").clicked() && view.dialog_running.is_none() {
                out.push(Command::Browse(crate::dialog::Purpose::ExportFolder));
            }
        });
        if ui.button("Export PNG + EXR (Ctrl+S)").clicked() {
            out.push(Command::Export);
        }
        ui.horizontal(|ui| {
            let l = ui.label("Scene file");
            ui.add(egui::TextEdit::singleline(&mut state.save_path).desired_width(120.0)).labelled_by(l.id);
        });
        if ui.button("Save scene as").clicked() {
            super::menu::save_scene_as(state, view, out);
        }
        if let Some(why) = view.dialogs_unavailable {
            ui.weak(format!("{why}: the fields above are the paths."));
        }
    });
}
