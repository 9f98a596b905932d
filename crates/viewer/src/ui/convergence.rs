//! The convergence panel: estimated (and, with a reference, true) relative error against render
//! time on log-log axes, the fitted slope, the target line and the time left to it.

use crate::app::View;
use crate::convergence::History;
use crate::state::UiState;
use egui::{Color32, Pos2, Rect, Sense, Stroke, pos2, vec2};

/// Accessibility label of the plot.
pub const PLOT_LABEL: &str = "Convergence plot";
/// Colour of the estimated error.
pub(crate) const ESTIMATED: Color32 = Color32::from_rgb(90, 170, 255);
/// Colour of the true error.
pub(crate) const TRUE: Color32 = Color32::from_rgb(255, 150, 40);

/// Draws the section.
pub fn section(ui: &mut egui::Ui, state: &UiState, view: &View<'_>) {
    let h = view.history;
    let target = (state.target_noise > 0.0).then_some(f64::from(state.target_noise));
    ui.horizontal_wrapped(|ui| {
        match h.slope() {
            Some(b) => ui.label(format!("slope {b:.2} (Monte Carlo: -0.50)")),
            None => ui.weak("slope: needs two frames of 4+ spp"),
        };
        ui.separator();
        match (target, target.and_then(|t| h.time_left(t))) {
            (None, _) => ui.weak("set a target noise for the time left"),
            (Some(t), Some(s)) => ui.label(format!("{:.2} % in {}", t * 100.0, seconds(s))),
            (Some(t), None) => ui.weak(format!("{:.2} %: time left unknown yet", t * 100.0)),
        };
    });
    plot(ui, &[Curve { history: h, estimated: ESTIMATED, true_error: TRUE }], target, PLOT_LABEL);
    ui.horizontal_wrapped(|ui| {
        ui.colored_label(ESTIMATED, "blue: estimated");
        match view.reference {
            Some((r, size)) if size != (view.settings.width, view.settings.height) => ui.colored_label(
                ui.visuals().error_fg_color,
                format!("reference {r} is {}x{}, not the render's size", size.0, size.1),
            ),
            Some((r, _)) => ui.colored_label(TRUE, format!("orange: true, against {r}")),
            None => ui.weak("File > Load reference for the true error"),
        };
    });
}

pub(crate) fn seconds(s: f64) -> String {
    if s <= 0.0 {
        "reached".into()
    } else if s < 120.0 {
        format!("{s:.1} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// One history on a plot, with the colours of its estimated and true error.
pub(crate) struct Curve<'a> {
    pub history: &'a History,
    pub estimated: Color32,
    pub true_error: Color32,
}

/// Log-log axes fitted to the data (and the target), a decade grid, the points and the fit of
/// each curve; the time left to the target along the first curve's fit.
pub(crate) fn plot(ui: &mut egui::Ui, curves: &[Curve<'_>], target: Option<f64>, label: &str) {
    let width = ui.available_width().clamp(160.0, 600.0);
    let (rect, response) = ui.allocate_exact_size(vec2(width, 130.0), Sense::hover());
    response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, label));
    let p = ui.painter_at(rect);
    p.rect_filled(rect, 2.0, Color32::from_gray(20));
    let points = || curves.iter().flat_map(|c| &c.history.points);
    let ys = points().flat_map(|q| [Some(q.estimated), q.true_error]).flatten().chain(target);
    let (mut y0, mut y1) =
        ys.fold((f64::INFINITY, 0f64), |(a, b), y| if y > 0.0 { (a.min(y), b.max(y)) } else { (a, b) });
    let xs = points().map(|q| q.seconds).filter(|&x| x > 0.0);
    let (mut x0, mut x1) = xs.fold((f64::INFINITY, 0f64), |(a, b), x| (a.min(x), b.max(x)));
    if !(x0.is_finite() && y0.is_finite()) {
        p.text(
            rect.center(),
            egui::Align2::CENTER_CENTER,
            "no frames of 2+ spp yet",
            egui::FontId::proportional(12.0),
            Color32::GRAY,
        );
        return;
    }
    if let Some(h) = curves.first().map(|c| c.history)
        && let Some(t) = target.and_then(|t| h.time_left(t))
    {
        x1 = x1.max(h.points.last().map_or(0.0, |q| q.seconds) + t);
    }
    // At least a decade a side, so a single point or a flat line still has axes.
    let widen = |a: &mut f64, b: &mut f64| {
        let (la, lb) = (a.log10(), b.log10());
        let mid = (la + lb) / 2.0;
        let half = ((lb - la) / 2.0).max(0.5) * 1.05;
        (*a, *b) = (10f64.powf(mid - half), 10f64.powf(mid + half));
    };
    widen(&mut x0, &mut x1);
    widen(&mut y0, &mut y1);
    let inner = rect.shrink(6.0);
    let to_screen = |x: f64, y: f64| -> Pos2 {
        let u = (x.log10() - x0.log10()) / (x1.log10() - x0.log10());
        let v = (y.log10() - y0.log10()) / (y1.log10() - y0.log10());
        pos2(inner.min.x + u as f32 * inner.width(), inner.max.y - v as f32 * inner.height())
    };
    grid(&p, inner, (x0, x1), (y0, y1), &to_screen);
    if let Some(t) = target {
        let (a, b) = (to_screen(x0, t), to_screen(x1, t));
        p.line_segment([a, b], Stroke::new(1.0, Color32::from_rgb(120, 200, 120)));
    }
    for c in curves {
        let h = c.history;
        if let (Some(b), Some(last)) = (h.slope(), h.points.last()) {
            // The fitted power law through the last point, over the whole axis.
            let at = |x: f64| last.estimated * (x / last.seconds).powf(b);
            let stroke = Stroke::new(1.0, c.estimated.gamma_multiply(0.5));
            p.line_segment([to_screen(x0, at(x0)), to_screen(x1, at(x1))], stroke);
        }
        for q in &h.points {
            if q.seconds > 0.0 {
                p.circle_filled(to_screen(q.seconds, q.estimated), 2.5, c.estimated);
                if let Some(e) = q.true_error.filter(|e| *e > 0.0) {
                    p.circle_filled(to_screen(q.seconds, e), 2.5, c.true_error);
                }
            }
        }
    }
    let font = egui::FontId::proportional(10.0);
    p.text(
        rect.left_top() + vec2(4.0, 2.0),
        egui::Align2::LEFT_TOP,
        format!("{:.2} %", y1 * 100.0),
        font.clone(),
        Color32::GRAY,
    );
    p.text(
        rect.left_bottom() + vec2(4.0, -2.0),
        egui::Align2::LEFT_BOTTOM,
        format!("{:.3} %  {}", y0 * 100.0, seconds(x0)),
        font.clone(),
        Color32::GRAY,
    );
    p.text(rect.right_bottom() + vec2(-4.0, -2.0), egui::Align2::RIGHT_BOTTOM, seconds(x1), font, Color32::GRAY);
}

fn grid(
    p: &egui::Painter,
    inner: Rect,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    to_screen: &dyn Fn(f64, f64) -> Pos2,
) {
    let stroke = Stroke::new(0.5, Color32::from_gray(55));
    for d in (x0.log10().ceil() as i32)..=(x1.log10().floor() as i32) {
        let x = to_screen(10f64.powi(d), y0).x;
        p.line_segment([pos2(x, inner.min.y), pos2(x, inner.max.y)], stroke);
    }
    for d in (y0.log10().ceil() as i32)..=(y1.log10().floor() as i32) {
        let y = to_screen(x0, 10f64.powi(d)).y;
        p.line_segment([pos2(inner.min.x, y), pos2(inner.max.x, y)], stroke);
    }
}
