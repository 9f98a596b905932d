//! The assets scenes, embedded in the binary so the viewer works from any folder.

/// One embedded scene file.
#[derive(Clone, Copy, Debug)]
pub struct Builtin {
    /// File name in `assets/`.
    pub file: &'static str,
    /// The TOML text.
    pub toml: &'static str,
}

/// Every scene in `assets/` (none of them loads external files, so embedding them is enough).
pub const BUILTIN: &[Builtin] = &[
    Builtin { file: "scene1.toml", toml: include_str!("../../../assets/scene1.toml") },
    Builtin { file: "scene2.toml", toml: include_str!("../../../assets/scene2.toml") },
    Builtin { file: "scene3-y2.toml", toml: include_str!("../../../assets/scene3-y2.toml") },
    Builtin { file: "scene3.toml", toml: include_str!("../../../assets/scene3.toml") },
    Builtin { file: "scene3-y15.toml", toml: include_str!("../../../assets/scene3-y15.toml") },
    Builtin { file: "scene4.toml", toml: include_str!("../../../assets/scene4.toml") },
    Builtin { file: "caustic.toml", toml: include_str!("../../../assets/caustic.toml") },
];

/// Index of the default scene (scene1: depth of field and gloss).
pub const DEFAULT: usize = 0;

#[cfg(test)]
mod tests {
    use super::*;
    use penumbra_core::{MeshCache, Scene};
    use std::path::Path;

    #[test]
    fn every_builtin_scene_builds() {
        for b in BUILTIN {
            Scene::from_toml(b.toml, Path::new(b.file), &MeshCache::default()).unwrap();
        }
    }

    #[test]
    fn every_assets_scene_is_embedded() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
        for e in std::fs::read_dir(dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            if name.ends_with(".toml") {
                assert!(BUILTIN.iter().any(|b| b.file == name), "{name} is not in scenes::BUILTIN");
            }
        }
    }
}
