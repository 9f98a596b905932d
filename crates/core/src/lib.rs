//! # Penumbra core
//!
//! A CPU ray tracer for the "fuzzy" effects of Cook's distributed ray tracing (depth of field,
//! gloss, translucency, soft shadows, motion blur), estimated by Monte Carlo integration.
//!
//! ```no_run
//! use penumbra_core::{Scene, RenderSettings, render_range};
//! let scene = Scene::load(std::path::Path::new("assets/scene1.toml")).unwrap();
//! let settings = RenderSettings::from_scene(&scene);
//! let (film, stats) = render_range(&scene, &settings, 0..16, 2, None);
//! println!("{} rays, mean of pixel 0: {}", stats.rays(), film.mean(0));
//! ```
// Unsafe code is allowed in two modules only, `sampling::lanes` and `bvh::slab` (SIMD behind
// run-time CPU feature detection).
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod accel;
pub mod adaptive;
pub mod bsdf;
pub mod bvh;
pub mod camera;
pub mod film;
pub mod fsio;
pub mod image_io;
pub mod integrator;
pub mod interaction;
pub mod lens_light;
pub mod lens_outline;
pub mod light;
pub mod light_silhouette;
pub mod material;
pub mod math;
pub mod metrics;
pub mod partial;
pub mod photon;
pub mod pilot;
pub mod render;
pub mod rounds;
pub mod sampling;
pub mod scene;
pub mod settings;
pub mod shape;
pub mod stats;
pub mod texture;
pub mod tonemap;

pub use film::Film;
pub use render::{Frame, NoiseRender, Renderer, Target, default_threads, render_range, render_to_noise};
pub use sampling::SamplerKind;
pub use scene::{IntegratorKind, MeshCache, Scene, SceneDesc, SceneError};
pub use settings::{PhotonSettings, RenderSettings, SettingError};
pub use stats::Stats;
pub use tonemap::{Display, ToneMap};
