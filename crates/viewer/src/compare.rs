//! A/B comparison: snapshot slots holding a frame with the settings it was rendered with, and
//! the ways of showing two frames: flipping, a split line, or their difference in false colour.

use crate::inspect::false_colour;
use penumbra_core::Frame;
use std::sync::Arc;

/// A kept frame and its settings (the metadata set an export writes).
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// The frame as it was on screen.
    pub frame: Arc<Frame>,
    /// Its settings as (key, value), as in an exported PNG.
    pub meta: Vec<(String, String)>,
}

/// Which slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// The first.
    A,
    /// The second; when empty, B is the live render.
    B,
}

impl Slot {
    /// Index into the slots.
    #[must_use]
    pub fn index(self) -> usize {
        match self {
            Self::A => 0,
            Self::B => 1,
        }
    }

    /// Its name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::A => "A",
            Self::B => "B",
        }
    }
}

/// How A and B are shown.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Mode {
    /// Only the live render.
    #[default]
    Off,
    /// One of them, switched with a button or the space bar.
    Flip(Slot),
    /// A left of the line at this fraction of the width, B right of it.
    Split(f32),
    /// |A − B| averaged over channels, false colour from 0 to the scale; exactly equal pixels
    /// black.
    Difference,
}

impl Mode {
    /// Label of the selector.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Off => "Off",
            Self::Flip(_) => "Flip",
            Self::Split(_) => "Split",
            Self::Difference => "Difference",
        }
    }
}

/// Two frames to show together, and how.
#[derive(Clone, Debug)]
pub struct Pair {
    /// Frame A.
    pub a: Arc<Frame>,
    /// Frame B, `None` for the live render.
    pub b: Option<Arc<Frame>>,
    /// How.
    pub mode: Mode,
    /// Difference that maps to the top of the scale.
    pub diff_scale: f32,
}

impl PartialEq for Pair {
    fn eq(&self, o: &Self) -> bool {
        let same_b = match (&self.b, &o.b) {
            (Some(x), Some(y)) => Arc::ptr_eq(x, y),
            (None, None) => true,
            _ => false,
        };
        Arc::ptr_eq(&self.a, &o.a) && same_b && self.mode == o.mode && self.diff_scale == o.diff_scale
    }
}

/// The RGBA8 of the pair, each side drawn with `draw` (the view and display of the look), or
/// `None` when A and B differ in size.
#[must_use]
pub fn compose_rgba(
    a: &Frame,
    b: &Frame,
    mode: Mode,
    diff_scale: f32,
    draw: impl Fn(&Frame) -> Vec<u8>,
) -> Option<Vec<u8>> {
    if (a.width, a.height) != (b.width, b.height) {
        return None;
    }
    Some(match mode {
        Mode::Off => draw(b),
        Mode::Flip(Slot::A) => draw(a),
        Mode::Flip(Slot::B) => draw(b),
        Mode::Split(at) => {
            let (da, mut out) = (draw(a), draw(b));
            let w = a.width as usize;
            let cut = ((at.clamp(0.0, 1.0) * w as f32).round() as usize).min(w);
            for (ra, rb) in da.chunks_exact(4 * w).zip(out.chunks_exact_mut(4 * w)) {
                rb[..4 * cut].copy_from_slice(&ra[..4 * cut]);
            }
            out
        }
        Mode::Difference => difference_rgba(a, b, diff_scale),
    })
}

/// |A − B| per pixel (mean over channels) in false colour on [0, `scale`]; pixels whose values
/// are exactly equal are black, every other one is not (the colour map has no black).
#[must_use]
pub fn difference_rgba(a: &Frame, b: &Frame, scale: f32) -> Vec<u8> {
    let scale = if scale.is_finite() && scale > 0.0 { scale } else { 1.0 };
    let mut out = Vec::with_capacity(a.rgb.len() / 3 * 4);
    for (pa, pb) in a.rgb.chunks_exact(3).zip(b.rgb.chunks_exact(3)) {
        if pa == pb {
            out.extend_from_slice(&[0, 0, 0, 255]);
        } else {
            let d = pa.iter().zip(pb).map(|(x, y)| (x - y).abs()).sum::<f32>() / 3.0;
            let c = false_colour(d / scale);
            out.extend_from_slice(&[c[0], c[1], c[2], 255]);
        }
    }
    out
}

/// The settings in which two snapshots differ: (key, value in A, value in B); a key one of
/// them lacks shows as "-".
#[must_use]
pub fn differing_settings(a: &[(String, String)], b: &[(String, String)]) -> Vec<(String, String, String)> {
    let get = |m: &[(String, String)], k: &str| m.iter().find(|(x, _)| x == k).map(|(_, v)| v.clone());
    let mut keys: Vec<&String> = a.iter().chain(b).map(|(k, _)| k).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        // The epoch differs between any two snapshots and says nothing about the look.
        .filter(|k| k.as_str() != "penumbra.epoch")
        .filter_map(|k| {
            let (va, vb) = (get(a, k), get(b, k));
            (va != vb).then(|| (k.clone(), va.unwrap_or_else(|| "-".into()), vb.unwrap_or_else(|| "-".into())))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use penumbra_core::Stats;
    use std::time::Duration;

    fn frame(rgb: Vec<f32>, width: u32) -> Frame {
        let n = rgb.len() / 3;
        Frame {
            epoch: 1,
            spp: 1,
            width,
            height: n as u32 / width,
            rgb,
            var: vec![0.0; n],
            count: vec![1; n],
            preview: false,
            rel_error: 0.0,
            stats: Stats::default(),
            elapsed: Duration::ZERO,
        }
    }

    fn grey(f: &Frame) -> Vec<u8> {
        f.rgb.chunks(3).flat_map(|p| [(p[0] * 100.0) as u8, 0, 0, 255]).collect()
    }

    #[test]
    fn split_takes_a_left_of_the_line() {
        let a = frame(vec![1.0; 12], 4);
        let b = frame(vec![2.0; 12], 4);
        let out = compose_rgba(&a, &b, Mode::Split(0.5), 1.0, grey).unwrap();
        let reds: Vec<u8> = out.chunks(4).map(|p| p[0]).collect();
        assert_eq!(reds, vec![100, 100, 200, 200]);
        assert_eq!(compose_rgba(&a, &b, Mode::Flip(Slot::A), 1.0, grey).unwrap(), grey(&a));
        assert_eq!(compose_rgba(&a, &b, Mode::Off, 1.0, grey).unwrap(), grey(&b));
        assert!(compose_rgba(&a, &frame(vec![1.0; 6], 2), Mode::Off, 1.0, grey).is_none());
    }

    #[test]
    fn difference_is_black_exactly_where_equal() {
        let a = frame(vec![0.5, 0.5, 0.5, 0.25, 0.25, 0.25], 2);
        let b = frame(vec![0.5, 0.5, 0.5, 0.25, 0.25, 0.250_001], 2);
        let d = difference_rgba(&a, &b, 1e-9);
        assert_eq!(&d[..3], &[0, 0, 0]);
        assert_ne!(&d[4..7], &[0, 0, 0], "a tiny difference is visible");
    }

    #[test]
    fn differing_settings_lists_changed_and_missing_keys() {
        let m = |v: &[(&str, &str)]| v.iter().map(|(a, b)| ((*a).to_string(), (*b).to_string())).collect::<Vec<_>>();
        let a = m(&[("penumbra.aperture_radius", "0.1"), ("penumbra.epoch", "2"), ("penumbra.spp", "8")]);
        let b = m(&[("penumbra.aperture_radius", "0.2"), ("penumbra.epoch", "3"), ("penumbra.spp", "8"), ("x", "1")]);
        let d = differing_settings(&a, &b);
        assert_eq!(
            d,
            vec![("penumbra.aperture_radius".into(), "0.1".into(), "0.2".into()), ("x".into(), "-".into(), "1".into())]
        );
    }
}
