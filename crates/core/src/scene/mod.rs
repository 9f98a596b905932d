//! Scenes: the file description ([`SceneDesc`]), and the render-ready [`Scene`] built from it
//! by one fallible step that validates physics and builds the BVH (STYLE.md habit 1).

mod asset;
mod build;
pub mod desc;
mod error;
mod gltf;
pub mod peers;
mod spans;
pub mod transform;

pub use crate::material::gloss_n_of_roughness;
pub use asset::{
    FileAlpha, FileCamera, FileLight, FileLightKind, FileMaterial, LoadedMesh, MeshCache, SharedMesh, is_gltf, is_model,
};
pub use build::{
    MAX_CAUSTIC_TARGETS, MAX_FOCUS_DISTANCE, MAX_RADIUS, MIN_LIGHT_RADIUS, Scene, SceneFeatures, parse_toml,
};
pub use desc::{
    BookmarkDesc, CameraDesc, FileLightEdit, IntegratorKind, LightDesc, MAX_APERTURE_BLADES, MaterialDesc, ObjectDesc,
    RenderDesc, Rotate, Scale, SceneDesc, Weight,
};
pub use error::{Location, SceneError};
pub use spans::{Step, path_string};
