//! The Inspect section: view selector with its colour scale, the pixel inspector, and the
//! luminance histogram with the exposure marked.

use crate::app::View;
use crate::inspect::{self, ERROR_DECADES, HISTOGRAM_BINS, LUMINANCE_STOPS, ViewMode};
use crate::state::UiState;
use egui::{Color32, Sense, Stroke, pos2, vec2};

/// Accessibility label of the histogram.
pub const HISTOGRAM_LABEL: &str = "Luminance histogram";
/// Accessibility label prefix of the pixel inspector line.
pub const PROBE_PREFIX: &str = "pixel (";

/// A horizontal colour bar of the false-colour map with its end labels.
pub fn scale_bar(ui: &mut egui::Ui, lo: &str, hi: &str) {
    ui.horizontal(|ui| {
        ui.label(lo);
        let (rect, _) = ui.allocate_exact_size(vec2(120.0, 12.0), Sense::hover());
        let n = 32;
        for k in 0..n {
            let c = inspect::false_colour(k as f32 / (n - 1) as f32);
            let x0 = rect.min.x + rect.width() * k as f32 / n as f32;
            let x1 = rect.min.x + rect.width() * (k + 1) as f32 / n as f32;
            let r = egui::Rect::from_min_max(pos2(x0, rect.min.y), pos2(x1, rect.max.y));
            ui.painter().rect_filled(r, 0.0, Color32::from_rgb(c[0], c[1], c[2]));
        }
        ui.label(hi);
    });
}

/// Draws the section.
pub fn section(ui: &mut egui::Ui, state: &mut UiState, view: &View<'_>) {
    ui.horizontal_wrapped(|ui| {
        for m in ViewMode::ALL {
            ui.selectable_value(&mut state.view, m, m.label());
        }
    });
    match state.view {
        ViewMode::Image => {}
        ViewMode::Error => {
            let (lo, hi) = ERROR_DECADES;
            scale_bar(ui, &format!("{} %", 10f32.powf(lo + 2.0)), &format!("{} % rel. error", 10f32.powf(hi + 2.0)));
            ui.weak("Standard error over max(pixel, image mean); black: under 2 samples.");
        }
        ViewMode::Samples => {
            let (lo, hi) = view.summary.map_or((0, 0), |s| s.samples);
            scale_bar(ui, &format!("{lo}"), &format!("{hi} spp"));
        }
        ViewMode::Luminance => {
            let (lo, hi) = LUMINANCE_STOPS;
            scale_bar(ui, &format!("{lo:+} stops"), &format!("{hi:+} from white"));
        }
    }
    let probe =
        view.frame.zip(view.summary).zip(state.probe).and_then(|((f, s), (x, y))| inspect::probe(f, s.mean, x, y));
    match probe {
        Some(p) => ui.label(p.text()),
        None => ui.weak("Hover over the image to inspect a pixel."),
    };
    if let Some(s) = view.summary {
        histogram(ui, s, state);
    }
}

fn histogram(ui: &mut egui::Ui, summary: &inspect::Summary, state: &UiState) {
    let (bins, black) = (summary.bins, summary.black);
    let width = ui.available_width().clamp(120.0, 280.0);
    let (rect, response) = ui.allocate_exact_size(vec2(width, 56.0), Sense::hover());
    response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, HISTOGRAM_LABEL));
    let p = ui.painter_at(rect);
    p.rect_filled(rect, 2.0, Color32::from_gray(20));
    // Square-root heights: a few very common values should not flatten the rest.
    let top = bins.iter().copied().max().unwrap_or(0).max(1) as f32;
    let bw = rect.width() / HISTOGRAM_BINS as f32;
    for (k, &n) in bins.iter().enumerate() {
        let h = (n as f32 / top).sqrt() * rect.height();
        let x = rect.min.x + k as f32 * bw;
        p.rect_filled(
            egui::Rect::from_min_max(pos2(x, rect.max.y - h), pos2(x + bw, rect.max.y)),
            0.0,
            Color32::from_gray(170),
        );
    }
    let mx = rect.min.x + inspect::exposure_mark(state.display) * rect.width();
    p.line_segment([pos2(mx, rect.min.y), pos2(mx, rect.max.y)], Stroke::new(1.5, Color32::from_rgb(255, 140, 0)));
    let (lo, hi) = inspect::HISTOGRAM_STOPS;
    ui.weak(format!("log2 luminance {lo} to {hi}; orange: display white at this exposure; {black} black pixels"));
}
