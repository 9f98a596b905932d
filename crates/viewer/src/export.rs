//! Screenshot export: the displayed frame as a tonemapped PNG and a linear EXR, both with the
//! scene name, spp, seed and every slider value as metadata, both written atomically.

use crate::edit::{self, Param, Selection};
use anyhow::{Context, Result, bail};
use penumbra_core::image_io::{write_exr, write_png};
use penumbra_core::{Display, Frame, RenderSettings, Scene, ToneMap};
use std::path::{Path, PathBuf};

/// Metadata of an exported frame: the keys `penumbra render` writes
/// ([`RenderSettings::image_metadata`]) plus every slider and display value.
#[must_use]
pub fn metadata(
    scene: &Scene,
    settings: &RenderSettings,
    frame: &Frame,
    display: Display,
    sel: &Selection,
) -> Vec<(String, String)> {
    let mut m = settings.image_metadata(&scene.name(), frame.spp, None);
    m.push(("penumbra.epoch".into(), frame.epoch.to_string()));
    m.push(("penumbra.resolution".into(), format!("{}x{}", frame.width, frame.height)));
    if frame.spp >= 2 && frame.rel_error.is_finite() {
        m.push(("penumbra.rel_error".into(), format!("{:.6}", frame.rel_error)));
    }
    for p in Param::ALL {
        if let Some(v) = edit::get(scene, sel, p) {
            m.push((format!("penumbra.{}", p.key()), v.to_string()));
        }
    }
    if let Some(mat) = &sel.material {
        m.push(("penumbra.material".into(), mat.clone()));
    }
    m.push(("penumbra.light".into(), sel.light.to_string()));
    for (name, mat) in &scene.desc.materials {
        if let Some(n) = mat.gloss_n {
            m.push((format!("penumbra.materials.{name}.gloss_n"), n.to_string()));
        }
        if let Some(n) = mat.translucency_n {
            m.push((format!("penumbra.materials.{name}.translucency_n"), n.to_string()));
        }
    }
    let c = &scene.desc.camera;
    m.push(("penumbra.camera.position".into(), format!("{:?}", c.position)));
    m.push(("penumbra.camera.look_at".into(), format!("{:?}", c.look_at)));
    m.push(("penumbra.exposure".into(), display.exposure.to_string()));
    let tm = match display.tonemap {
        ToneMap::Clamp => "clamp",
        ToneMap::Reinhard => "reinhard",
    };
    m.push(("penumbra.tonemap".into(), tm.into()));
    // PNG tEXt is Latin-1: keep values printable ASCII so every reader shows them.
    for (_, v) in &mut m {
        *v = v.chars().map(|c| if c.is_ascii() && !c.is_ascii_control() { c } else { '?' }).collect();
    }
    m
}

/// File stem for exports of `stem`'s frame: `scene1-e3-64spp`.
#[must_use]
pub fn file_stem(stem: &str, frame: &Frame) -> String {
    let safe: String = stem.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    format!("{safe}-e{}-{}spp", frame.epoch, frame.spp)
}

/// Writes `frame` as `dir/stem.png` (tonemapped with `display`) and `dir/stem.exr` (linear).
pub fn export(
    dir: &Path,
    stem: &str,
    frame: &Frame,
    display: Display,
    meta: &[(String, String)],
) -> Result<(PathBuf, PathBuf)> {
    if frame.preview {
        bail!("the first full pass is not done yet: nothing to export");
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let name = file_stem(stem, frame);
    let png = dir.join(format!("{name}.png"));
    let exr = dir.join(format!("{name}.exr"));
    write_png(&png, frame.width, frame.height, &display.apply(&frame.rgb), meta)?;
    write_exr(&exr, frame.width, frame.height, &frame.rgb, meta)?;
    Ok((png, exr))
}
