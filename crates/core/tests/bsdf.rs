//! The BSDF lobes as integrators see them: each sampled direction reports the density its lobe
//! gives it, weights are eval/pdf, delta lobes draw nothing, and world-space samples of the
//! gloss and translucency lobes pass chi-square about their axes (the frames are right).

use crate::common;

use common::{chi2_symmetric_lobe, uniforms};
use glam::{Vec2, Vec3A};
use penumbra_core::bsdf::{Diffuse, LobeKind, Reflection, Transmission};
use penumbra_core::math::{Frame, reflect, refract};
use std::f64::consts::PI;

/// A few incoming directions and shading normals, not aligned with any axis.
fn configurations() -> Vec<(Vec3A, Vec3A)> {
    let n = Vec3A::new(0.3, 0.9, -0.2).normalize();
    [Vec3A::new(0.2, -1.0, 0.1), Vec3A::new(-0.9, -0.3, 0.4), Vec3A::new(0.05, -0.02, -1.0)]
        .into_iter()
        .map(|d| {
            let d = d.normalize();
            (if d.dot(n) < 0.0 { d } else { reflect(d, n) }, n)
        })
        .collect()
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-3 * a.abs().max(b.abs()) + 1e-6
}

#[test]
fn sampled_directions_report_the_density_of_their_lobe() {
    for (d, n) in configurations() {
        for e in [0.0f32, 1.0, 30.0, 5000.0] {
            let gloss = Reflection::Gloss(e);
            let translucent = Transmission::Translucent(e);
            for u in uniforms(7, 2000) {
                let (w, pdf) = gloss.sample(d, n, u);
                let pdf = pdf.expect("the gloss lobe has a density");
                assert!(close(pdf, gloss.pdf(d, n, w)), "gloss N={e}: {pdf} vs {}", gloss.pdf(d, n, w));
                assert!((w.length() - 1.0).abs() < 1e-4);
                let (w, through) = translucent.sample(d, n, 1.0 / 1.4, u);
                assert!(through, "no total internal reflection entering a denser medium");
                let p = translucent.pdf(d, n, 1.0 / 1.4, w);
                let local = Frame::from_z(refract(d, n, 1.0 / 1.4).unwrap()).to_local(w);
                let q = penumbra_core::sampling::warp::cosine_power_lobe_pdf(e, local);
                assert!(close(p, q), "translucency N={e}: {p} vs {q} at {local}");
            }
        }
        let diffuse = Diffuse { kd: Vec3A::new(0.5, 0.25, 0.125) };
        let up = -d.dot(n).signum() * n;
        for u in uniforms(8, 2000) {
            let Some(b) = diffuse.sample(up, up, u) else { continue };
            assert_eq!(b.kind, LobeKind::Diffuse);
            let pdf = b.pdf.expect("the Lambertian lobe has a density");
            assert!(close(pdf, diffuse.pdf(up, b.wi)));
            // The weight is f·cos/pdf = k_d.
            let ratio = diffuse.eval(up, b.wi) / pdf;
            assert!((ratio - diffuse.kd).abs().max_element() < 1e-4, "{ratio} vs {}", diffuse.kd);
        }
    }
}

#[test]
fn delta_lobes_draw_no_numbers_and_have_no_density() {
    for (d, n) in configurations() {
        let a = Reflection::Mirror.sample(d, n, Vec2::ZERO);
        let b = Reflection::Mirror.sample(d, n, Vec2::new(0.7, 0.2));
        assert_eq!(a, b, "the mirror ignores u");
        assert_eq!(a, (reflect(d, n), None));
        assert_eq!(Reflection::Mirror.pdf(d, n, a.0), 0.0);
        assert!(Reflection::Mirror.is_delta() && !Reflection::Gloss(10.0).is_delta());
        let (t, through) = Transmission::Clear.sample(d, n, 1.0 / 1.5, Vec2::new(0.3, 0.9));
        assert!(through);
        assert_eq!(t, refract(d, n, 1.0 / 1.5).unwrap());
        assert_eq!(Transmission::Clear.pdf(d, n, 1.0 / 1.5, t), 0.0);
    }
    // Total internal reflection: the transmitted share follows the mirror direction.
    let n = Vec3A::Y;
    let d = Vec3A::new(0.9, -0.1, 0.0).normalize();
    let (w, through) = Transmission::Clear.sample(d, n, 1.5, Vec2::ZERO);
    assert!(!through);
    assert_eq!(w, reflect(d, n));
    assert_eq!(Transmission::Translucent(20.0).pdf(d, n, 1.5, w), 0.0, "no density about a missing refraction");
}

#[test]
fn world_space_lobes_pass_chi_square_about_their_axes() {
    let (d, n) = configurations()[1];
    for e in [2.0f32, 200.0] {
        let ef = f64::from(e);
        let axis = Frame::from_z(reflect(d, n));
        let gloss = move |t: f64| (ef + 2.0) / (8.0 * PI) * (ef * (t / 2.0).cos().ln()).exp();
        let theta_max = (7.0 * (8.0 / (ef + 2.0)).sqrt()).min(PI);
        chi2_symmetric_lobe(
            &format!("world gloss N={e}"),
            |u| axis.to_local(Reflection::Gloss(e).sample(d, n, u).0),
            gloss,
            theta_max,
            200_000,
        );
        let eta = 1.0 / 1.3;
        let axis = Frame::from_z(refract(d, n, eta).unwrap());
        let transl =
            move |t: f64| if t >= PI / 2.0 { 0.0 } else { (ef + 1.0) / (2.0 * PI) * (ef * t.cos().ln()).exp() };
        let theta_max = (7.0 * (2.0 / (ef + 1.0)).sqrt()).min(PI / 2.0);
        chi2_symmetric_lobe(
            &format!("world translucency N={e}"),
            |u| axis.to_local(Transmission::Translucent(e).sample(d, n, eta, u).0),
            transl,
            theta_max,
            200_000,
        );
    }
}
