//! Scenes: the file description ([`SceneDesc`]), and the render-ready [`Scene`] built from it
//! by one fallible step that validates physics and builds the BVH (STYLE.md habit 1).

mod build;
pub mod desc;
mod error;
pub mod peers;
mod spans;

pub use build::{
    LoadedMesh, MAX_FOCUS_DISTANCE, MAX_RADIUS, MAX_SPECULAR_SPHERES, MIN_LIGHT_RADIUS, MeshCache, Scene,
    SceneFeatures, parse_toml,
};
pub use desc::{CameraDesc, IntegratorKind, LightDesc, MaterialDesc, ObjectDesc, RenderDesc, SceneDesc, Weight};
pub use error::{Location, SceneError};
pub use spans::{Step, path_string};
