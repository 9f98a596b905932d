//! Inspect views of a frame: per-pixel estimated error, samples per pixel, false-colour
//! luminance; the pixel probe under the cursor; the luminance histogram.
//!
//! Pure functions of a [`Frame`], so the tests check them against the film's own numbers.

use penumbra_core::{Display, Frame};

/// What the image panel shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ViewMode {
    /// The tonemapped image.
    #[default]
    Image,
    /// Each pixel's estimated relative error, false colour on [`ERROR_DECADES`].
    Error,
    /// Samples per pixel, false colour from the frame's fewest to its most (log scale).
    Samples,
    /// Luminance in false colour, [`LUMINANCE_STOPS`] around the exposure.
    Luminance,
}

impl ViewMode {
    /// Every mode, in the order of the view selector.
    pub const ALL: [Self; 4] = [Self::Image, Self::Error, Self::Samples, Self::Luminance];

    /// Label of the selector button.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Image => "Image",
            Self::Error => "Error",
            Self::Samples => "Samples",
            Self::Luminance => "Luminance",
        }
    }
}

/// Decades of relative error the error view spans: 0.1 % (dark) to 100 % (bright).
pub const ERROR_DECADES: (f32, f32) = (-3.0, 0.0);
/// Stops around the exposure the luminance view spans (display white is 0).
pub const LUMINANCE_STOPS: (f32, f32) = (-8.0, 4.0);

/// Rec. 709 luminance of linear RGB.
#[must_use]
pub fn luminance(rgb: &[f32]) -> f32 {
    0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
}

/// Viridis (5 stops, linearly interpolated) of `t` in [0, 1]: perceptually ordered, never black,
/// so a zero drawn black stays distinct from the smallest non-zero value.
#[must_use]
pub fn false_colour(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] =
        [[68.0, 1.0, 84.0], [59.0, 82.0, 139.0], [33.0, 145.0, 140.0], [94.0, 201.0, 98.0], [253.0, 231.0, 37.0]];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 } * 4.0;
    let k = (t as usize).min(3);
    let f = t - k as f32;
    let c = |i: usize| (STOPS[k][i] + (STOPS[k + 1][i] - STOPS[k][i]) * f + 0.5) as u8;
    [c(0), c(1), c(2)]
}

/// Mean over pixels and channels: the floor of a dark pixel's relative error (as in
/// `penumbra_core::adaptive`, every pixel counts in absolute terms, relative to the image).
pub fn image_mean(frame: &Frame) -> f32 {
    let n = frame.rgb.len().max(1) as f64;
    (frame.rgb.iter().map(|&x| f64::from(x)).sum::<f64>() / n) as f32
}

/// Estimated relative error of pixel `i`: its standard error over max(its mean, the image
/// mean). `None` in the preview or below 2 samples (no variance yet).
fn pixel_error(frame: &Frame, i: usize, floor: f32) -> Option<f32> {
    let n = *frame.count.get(i)?;
    if n < 2 {
        return None;
    }
    let m = frame.rgb[3 * i..3 * i + 3].iter().sum::<f32>() / 3.0;
    let d = m.max(floor);
    Some(if d > 0.0 { frame.var[i].max(0.0).sqrt() / d } else { 0.0 })
}

/// The frame as RGBA8 in `mode` (the image itself tonemapped with `display`).
#[must_use]
pub fn view_rgba(frame: &Frame, mode: ViewMode, display: Display) -> Vec<u8> {
    let px = (frame.width * frame.height) as usize;
    let mut out = Vec::with_capacity(px * 4);
    let mut push = |c: [u8; 3]| out.extend_from_slice(&[c[0], c[1], c[2], 255]);
    match mode {
        ViewMode::Image => return display.apply(&frame.rgb),
        ViewMode::Error => {
            let floor = image_mean(frame);
            let (lo, hi) = ERROR_DECADES;
            for i in 0..px {
                match pixel_error(frame, i, floor) {
                    Some(e) => push(false_colour((e.max(1e-9).log10() - lo) / (hi - lo))),
                    None => push([0, 0, 0]),
                }
            }
        }
        ViewMode::Samples => {
            let (lo, hi) = sample_range(frame);
            let (a, b) = ((lo.max(1) as f32).log2(), (hi.max(1) as f32).log2());
            for i in 0..px {
                match frame.count.get(i) {
                    Some(&n) if n > 0 => {
                        push(false_colour(if b > a { ((n as f32).log2() - a) / (b - a) } else { 0.5 }))
                    }
                    _ => push([0, 0, 0]),
                }
            }
        }
        ViewMode::Luminance => {
            let (lo, hi) = LUMINANCE_STOPS;
            for p in frame.rgb.chunks_exact(3) {
                let l = luminance(p);
                if l > 0.0 {
                    push(false_colour((l.log2() + display.exposure - lo) / (hi - lo)));
                } else {
                    push([0, 0, 0]);
                }
            }
        }
    }
    out
}

/// Fewest and most samples of any pixel (0, 0 in the preview).
#[must_use]
pub fn sample_range(frame: &Frame) -> (u32, u32) {
    let lo = frame.count.iter().copied().min().unwrap_or(0);
    let hi = frame.count.iter().copied().max().unwrap_or(0);
    (lo, hi)
}

/// What the film holds at one pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe {
    /// Pixel column.
    pub x: u32,
    /// Pixel row (0 on top).
    pub y: u32,
    /// Linear RGB mean.
    pub rgb: [f32; 3],
    /// Its luminance.
    pub luminance: f32,
    /// Samples (0 in the preview).
    pub spp: u32,
    /// Standard error of the mean (averaged over channels), if known.
    pub std_error: Option<f32>,
    /// Relative error as the error view shows it, if known.
    pub rel_error: Option<f32>,
}

/// The probe of pixel (x, y) of `frame`, whose [`image_mean`] is `mean`, `None` outside it.
#[must_use]
pub fn probe(frame: &Frame, mean: f32, x: u32, y: u32) -> Option<Probe> {
    if x >= frame.width || y >= frame.height {
        return None;
    }
    let i = (y * frame.width + x) as usize;
    let rgb = [frame.rgb[3 * i], frame.rgb[3 * i + 1], frame.rgb[3 * i + 2]];
    let spp = frame.count.get(i).copied().unwrap_or(0);
    let rel_error = pixel_error(frame, i, mean);
    let std_error = rel_error.map(|_| frame.var[i].max(0.0).sqrt());
    Some(Probe { x, y, rgb, luminance: luminance(&rgb), spp, std_error, rel_error })
}

impl Probe {
    /// One line for the inspector.
    #[must_use]
    pub fn text(&self) -> String {
        let err = match (self.std_error, self.rel_error) {
            (Some(s), Some(r)) => format!("est. error ±{s:.4} ({:.2} %)", r * 100.0),
            _ => "est. error -".into(),
        };
        format!(
            "pixel ({}, {}): RGB {:.4} {:.4} {:.4} · luminance {:.4} · {} spp · {err}",
            self.x, self.y, self.rgb[0], self.rgb[1], self.rgb[2], self.luminance, self.spp
        )
    }
}

/// Bins of [`histogram`], over log2 luminance in [`HISTOGRAM_STOPS`].
pub const HISTOGRAM_BINS: usize = 72;
/// Range of log2 luminance the histogram covers (values outside go to the end bins).
pub const HISTOGRAM_STOPS: (f32, f32) = (-14.0, 4.0);

/// What the Inspect section shows of a frame that is O(pixels) to find: computed once per
/// new frame, not per UI frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// [`histogram`].
    pub bins: [u32; HISTOGRAM_BINS],
    /// Black pixels.
    pub black: u32,
    /// [`image_mean`].
    pub mean: f32,
    /// [`sample_range`].
    pub samples: (u32, u32),
}

impl Summary {
    /// Of `frame`.
    #[must_use]
    pub fn of(frame: &Frame) -> Self {
        let (bins, black) = histogram(frame);
        Self { bins, black, mean: image_mean(frame), samples: sample_range(frame) }
    }
}

/// Pixel counts per bin of log2 luminance, and the number of black pixels (luminance 0).
#[must_use]
pub fn histogram(frame: &Frame) -> ([u32; HISTOGRAM_BINS], u32) {
    let mut bins = [0u32; HISTOGRAM_BINS];
    let mut black = 0;
    let (lo, hi) = HISTOGRAM_STOPS;
    for p in frame.rgb.chunks_exact(3) {
        let l = luminance(p);
        if l > 0.0 && l.is_finite() {
            let t = (l.log2() - lo) / (hi - lo) * HISTOGRAM_BINS as f32;
            bins[(t.max(0.0) as usize).min(HISTOGRAM_BINS - 1)] += 1;
        } else {
            black += 1;
        }
    }
    (bins, black)
}

/// Where display white falls on the histogram's axis, as a fraction of its width: luminance
/// 2^-exposure maps to 1.0 on screen.
#[must_use]
pub fn exposure_mark(display: Display) -> f32 {
    let (lo, hi) = HISTOGRAM_STOPS;
    ((-display.exposure - lo) / (hi - lo)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use penumbra_core::Stats;
    use std::time::Duration;

    fn frame(rgb: Vec<f32>, var: Vec<f32>, count: Vec<u32>, width: u32) -> Frame {
        let height = (count.len() as u32).div_ceil(width);
        Frame {
            epoch: 1,
            spp: count.iter().copied().min().unwrap_or(0),
            width,
            height,
            rgb,
            var,
            count,
            preview: false,
            rel_error: 0.0,
            stats: Stats::default(),
            elapsed: Duration::ZERO,
        }
    }

    #[test]
    fn probe_reads_the_film() {
        let f = frame(vec![1.0, 2.0, 3.0, 0.5, 0.5, 0.5], vec![0.04, 0.0], vec![8, 16], 2);
        let p = probe(&f, image_mean(&f), 0, 0).unwrap();
        assert_eq!(p.rgb, [1.0, 2.0, 3.0]);
        assert_eq!(p.spp, 8);
        assert!((p.std_error.unwrap() - 0.2).abs() < 1e-6);
        // Mean 2 is above the image mean (1.25): relative to the pixel.
        assert!((p.rel_error.unwrap() - 0.1).abs() < 1e-6);
        assert!(probe(&f, 1.25, 2, 0).is_none() && probe(&f, 1.25, 0, 1).is_none());
        assert!(p.text().contains("8 spp"), "{}", p.text());
    }

    #[test]
    fn views_draw_unknown_and_zero_black_and_order_the_rest() {
        let f = frame(vec![0.0; 9], vec![0.0, 1.0, 4.0], vec![1, 2, 8], 3);
        let e = view_rgba(&f, ViewMode::Error, Display::default());
        assert_eq!(&e[0..3], &[0, 0, 0], "one sample: no estimate");
        let s = view_rgba(&f, ViewMode::Samples, Display::default());
        assert_eq!(&s[0..3], &false_colour(0.0));
        assert_eq!(&s[8..11], &false_colour(1.0));
        let l = view_rgba(&f, ViewMode::Luminance, Display::default());
        assert!(l.chunks(4).all(|c| c[..3] == [0, 0, 0]), "black pixels");
        assert!(false_colour(0.0) != [0, 0, 0]);
        assert!(false_colour(f32::NAN) == false_colour(0.0));
    }

    #[test]
    fn histogram_counts_every_pixel_and_marks_the_exposure() {
        let f = frame(vec![1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1e9, 1e9, 1e9], vec![0.0; 3], vec![4; 3], 3);
        let (bins, black) = histogram(&f);
        assert_eq!(black, 1);
        assert_eq!(bins.iter().sum::<u32>(), 2);
        assert_eq!(bins[HISTOGRAM_BINS - 1], 1, "overflow goes to the last bin");
        let (lo, hi) = HISTOGRAM_STOPS;
        let one = ((0.0 - lo) / (hi - lo) * HISTOGRAM_BINS as f32) as usize;
        assert_eq!(bins[one], 1);
        let mark = exposure_mark(Display { exposure: 0.0, ..Display::default() });
        assert_eq!((mark * HISTOGRAM_BINS as f32) as usize, one, "white at exposure 0 is luminance 1");
    }
}
