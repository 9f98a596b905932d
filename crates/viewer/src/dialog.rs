//! Native open and save dialogs (`rfd` through the XDG desktop portal, or zenity), each on a
//! thread of its own so the UI never waits for one. Where the desktop has neither (no D-Bus
//! session bus, as under Xvfb) the path fields are the way, and the windows say so.

use std::path::PathBuf;
use std::sync::mpsc;

/// What a dialog is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// File > Open: a scene file or a model.
    Open,
    /// File > Load reference: a linear EXR.
    Reference,
    /// Save scene as: where to write the TOML.
    SaveScene,
    /// The export folder.
    ExportFolder,
}

impl Purpose {
    fn dialog(self) -> rfd::FileDialog {
        let d = rfd::FileDialog::new();
        match self {
            Self::Open => d
                .set_title("Open scene")
                .add_filter("Scenes and models", &["toml", "obj", "gltf", "glb"])
                .add_filter("All files", &["*"]),
            Self::Reference => d.set_title("Load reference (linear EXR)").add_filter("OpenEXR", &["exr"]),
            Self::SaveScene => d.set_title("Save scene as").add_filter("Scene", &["toml"]),
            Self::ExportFolder => d.set_title("Export folder"),
        }
    }
}

/// Why no native dialog can open here, `None` if one can: the portal needs a D-Bus session
/// bus, and rfd's fallback is the `zenity` program.
#[must_use]
pub fn unavailable() -> Option<&'static str> {
    let bus = std::env::var_os("DBUS_SESSION_BUS_ADDRESS").is_some_and(|a| !a.is_empty())
        || std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| PathBuf::from(d).join("bus").exists());
    let zenity =
        std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("zenity").is_file()));
    (!bus && !zenity).then_some("no desktop file dialog here (no XDG portal: no D-Bus session bus, no zenity)")
}

/// The dialog helper: at most one dialog at a time.
pub struct Dialogs {
    /// `None` if dialogs can open, else why not (shown beside the path fields).
    pub unavailable: Option<String>,
    running: Option<Purpose>,
    tx: mpsc::Sender<(Purpose, Option<PathBuf>)>,
    rx: mpsc::Receiver<(Purpose, Option<PathBuf>)>,
}

impl Dialogs {
    /// Native dialogs if `enabled` and the desktop has them.
    #[must_use]
    pub fn new(enabled: bool) -> Self {
        let unavailable = if enabled { unavailable().map(String::from) } else { Some("native dialogs are off".into()) };
        let (tx, rx) = mpsc::channel();
        Self { unavailable, running: None, tx, rx }
    }

    /// The dialog open now, if any.
    #[must_use]
    pub fn running(&self) -> Option<Purpose> {
        self.running
    }

    /// Opens a dialog on its own thread (the UI goes on drawing); `repaint` wakes the UI when
    /// it closes. Errors when dialogs are unavailable or one is open already.
    pub fn start(&mut self, purpose: Purpose, repaint: Option<egui::Context>) -> Result<(), String> {
        if let Some(why) = &self.unavailable {
            return Err(why.clone());
        }
        if self.running.is_some() {
            return Err("a file dialog is open already".into());
        }
        let tx = self.tx.clone();
        std::thread::Builder::new()
            .name("penumbra-dialog".into())
            .spawn(move || {
                let d = purpose.dialog();
                let path = match purpose {
                    Purpose::Open | Purpose::Reference => d.pick_file(),
                    Purpose::SaveScene => d.save_file(),
                    Purpose::ExportFolder => d.pick_folder(),
                };
                let _ = tx.send((purpose, path));
                if let Some(c) = repaint {
                    c.request_repaint();
                }
            })
            .map_err(|e| format!("cannot start the file dialog: {e}"))?;
        self.running = Some(purpose);
        Ok(())
    }

    /// The dialog that closed, with the path chosen (`None`: cancelled, or no portal answered).
    pub fn poll(&mut self) -> Option<(Purpose, Option<PathBuf>)> {
        let r = self.rx.try_recv().ok()?;
        self.running = None;
        Some(r)
    }
}
