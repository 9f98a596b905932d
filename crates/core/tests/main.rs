//! The core's integration tests in one binary: one link of the core and its dependencies
//! instead of one per file. Each module is the file of that name beside this one.

mod common;

mod adaptive;
mod alpha;
mod analytic;
mod assets;
mod blender_exports;
mod bokeh;
mod bsdf;
mod bvh;
mod chi2;
mod convergence;
mod determinism;
mod environment;
mod extremes;
mod fuzz;
mod gltf_instances;
mod lens_light;
mod lens_outline;
mod light_silhouette;
mod light_tracer;
mod many_lights;
mod mesh_light;
mod pbr_textures;
mod photon;
mod pilot;
mod punctual;
mod renderer;
mod scene_errors;
