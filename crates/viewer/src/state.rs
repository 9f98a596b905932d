//! UI state: what the user chose, apart from runtime handles (renderer, textures, files).

use crate::compare::{Mode, Pair, Slot, Snapshot};
use crate::edit::{ColorParam, Param, Selection};
use crate::equal_time::Variant;
use crate::inspect::ViewMode;
use crate::look::Look;
use penumbra_core::{Display, Target};
use std::path::PathBuf;

/// How the render resolution is chosen.
pub const MIN_SCALE: f32 = 0.05;
/// Largest resolution scale (of the scene's `[render]` size).
pub const MAX_SCALE: f32 = 4.0;
/// Largest render width or height in pixels, whatever the scale.
pub const MAX_SIDE: u32 = 4096;

/// Everything the controls edit that is not part of the scene description.
#[derive(Clone, Debug)]
pub struct UiState {
    /// Exposure and tone curve: display only, never restarts the render.
    pub display: Display,
    /// Image or inspect view: display only.
    pub view: ViewMode,
    /// Pixel under the cursor (or last clicked), read by the pixel inspector.
    pub probe: Option<(u32, u32)>,
    /// Snapshot slots A and B.
    pub slots: [Option<Snapshot>; 2],
    /// How A and B are shown.
    pub compare: Mode,
    /// Difference at the top of the difference view's scale.
    pub diff_scale: f32,
    /// A drag on the image is moving the split line (it started on the line).
    pub dragging_split: bool,
    /// A drag on the image draws the render region (instead of orbiting).
    pub drawing_region: bool,
    /// The pixel where the region drag started.
    pub region_start: Option<(u32, u32)>,
    /// Stop refining at this many samples per pixel (0 = never).
    pub target_spp: u32,
    /// Stop refining when the relative noise falls below this (0 = never).
    pub target_noise: f32,
    /// Workers paused.
    pub paused: bool,
    /// Material and light the sliders edit.
    pub selection: Selection,
    /// Render resolution as a fraction of the scene's `[render]` width and height.
    pub resolution_scale: f32,
    /// Path typed in File > Open.
    pub open_path: String,
    /// Name typed for a new camera bookmark.
    pub bookmark_name: String,
    /// Path typed in "Save scene as".
    pub save_path: String,
    /// Folder exports are written to.
    pub export_dir: String,
    /// Whether the "Open file" window is shown.
    pub show_open: bool,
    /// Path typed in File > Load reference.
    pub reference_path: String,
    /// Whether the "Load reference" window is shown.
    pub show_reference: bool,
    /// The two sides of an equal-time comparison.
    pub equal_time: [Variant; 2],
    /// Render time each side of an equal-time comparison gets, seconds.
    pub equal_seconds: f32,
    /// Open the Equal time section on the next frame (a comparison just started).
    pub reveal_equal_time: bool,
    /// Last message for the user: (text, is_error).
    pub message: Option<(String, bool)>,
    /// Error of the last reload or edit that failed (the last good scene stays on screen).
    pub scene_error: Option<String>,
}

impl Default for UiState {
    fn default() -> Self {
        Self {
            display: Display::default(),
            view: ViewMode::default(),
            probe: None,
            slots: [None, None],
            compare: Mode::Off,
            diff_scale: 0.05,
            dragging_split: false,
            drawing_region: false,
            region_start: None,
            target_spp: 1024,
            target_noise: 0.0,
            paused: false,
            selection: Selection::default(),
            resolution_scale: 1.0,
            open_path: String::new(),
            bookmark_name: String::new(),
            save_path: "scene-edited.toml".into(),
            export_dir: ".".into(),
            show_open: false,
            reference_path: String::new(),
            show_reference: false,
            // B differs by adaptive rounds: the trade most scenes gain from.
            equal_time: [Variant::default(), Variant { adaptive: true, ..Variant::default() }],
            equal_seconds: 10.0,
            reveal_equal_time: false,
            message: None,
            scene_error: None,
        }
    }
}

impl UiState {
    /// The renderer's stopping rule.
    #[must_use]
    pub fn target(&self) -> Target {
        Target {
            spp: (self.target_spp > 0).then_some(self.target_spp),
            rel_error: (self.target_noise > 0.0).then_some(f64::from(self.target_noise)),
        }
    }

    /// What the image panel shows besides the frame.
    #[must_use]
    pub fn look(&self) -> Look {
        let pair = match (&self.slots, self.compare) {
            (_, Mode::Off) | ([None, _], _) => None,
            ([Some(a), b], mode) => Some(Pair {
                a: a.frame.clone(),
                b: b.as_ref().map(|b| b.frame.clone()),
                mode,
                diff_scale: self.diff_scale,
            }),
        };
        Look { display: self.display, view: self.view, pair }
    }

    /// Sets an informational message.
    pub fn info(&mut self, text: impl Into<String>) {
        self.message = Some((text.into(), false));
    }

    /// Sets an error message.
    pub fn error(&mut self, text: impl Into<String>) {
        self.message = Some((text.into(), true));
    }
}

/// What the UI asks the app to do; applied after all panels are drawn.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Set a scene parameter (rebuild and restart).
    Set(Param, f32),
    /// Select the material the gloss and translucency sliders edit.
    SelectMaterial(String),
    /// Select the light the light sliders edit.
    SelectLight(usize),
    /// Orbit by (yaw, pitch) radians.
    Orbit(f32, f32),
    /// Pan by fractions of the image height.
    Pan(f32, f32),
    /// Multiply the camera distance.
    Zoom(f32),
    /// Restore the camera of the loaded file.
    ResetCamera,
    /// Focus on the surface under image point (u, v) in [0, 1]² (v down).
    FocusAt(f32, f32),
    /// Pause or resume.
    SetPaused(bool),
    /// Apply [`UiState::target`].
    UpdateTarget,
    /// Apply [`UiState::resolution_scale`] (restart).
    UpdateResolution,
    /// Load an embedded scene.
    LoadBuiltin(usize),
    /// Load a scene file (and watch it).
    Open(PathBuf),
    /// Write the current description as TOML.
    SaveSceneAs(PathBuf),
    /// Set a colour of the selected light or material (rebuild and restart).
    SetColor(ColorParam, [f32; 3]),
    /// Undo the last edit of the scene description, `[render]` or bookmarks.
    Undo,
    /// Redo the last undone edit.
    Redo,
    /// Save the current camera as a named bookmark.
    AddBookmark(String),
    /// Set the camera to a bookmark's.
    RecallBookmark(usize),
    /// Forget a bookmark.
    DeleteBookmark(usize),
    /// Refine only this rectangle of pixels (`None`: the whole frame again).
    SetRegion(Option<penumbra_core::render::Block>),
    /// Keep the frame on screen, with its settings, in a slot.
    Snapshot(Slot),
    /// Empty a slot.
    ClearSnapshot(Slot),
    /// Load a linear EXR as the reference of the true error.
    LoadReference(PathBuf),
    /// Forget the reference.
    ClearReference,
    /// Export the displayed frame as PNG + EXR into [`UiState::export_dir`].
    Export,
    /// Set the scene's integrator (`[render] integrator`; rebuild and restart).
    SetIntegrator(penumbra_core::IntegratorKind),
    /// Set the photons per photon map (`[render] photons`; `None` = the default).
    SetPhotons(Option<u32>),
    /// Set the samples per sphere light at the first diffuse hit (`[render] light_samples`;
    /// `None` = chosen from the scene).
    SetLightSamples(Option<u32>),
    /// Open a native file dialog (on its own thread) for this purpose.
    Browse(crate::dialog::Purpose),
    /// Start an equal-time comparison of [`UiState::equal_time`] (the scene as it is now).
    StartEqualTime,
    /// Stop giving the comparison turns (its images stay).
    StopEqualTime,
    /// Close the comparison and go back to the live render.
    CloseEqualTime,
    /// Set the initial photon radius (`[render] photon_radius`; `None` = the default).
    SetPhotonRadius(Option<f32>),
}
