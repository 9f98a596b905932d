//! Penumbra's interactive viewer (eframe/egui): the image refining live, scene and render
//! controls, mouse camera, screenshot export. `penumbra view` (the `penumbra` binary) runs it.
#![forbid(unsafe_code)]

pub mod app;
pub mod compare;
pub mod convergence;
pub mod dialog;
pub mod edit;
pub mod equal_time;
pub mod export;
pub mod inspect;
pub mod look;
pub mod orbit;
pub mod rebuild;
pub mod scenes;
pub mod state;
pub mod ui;
pub mod undo;
