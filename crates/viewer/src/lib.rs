//! Penumbra's command-line interface and interactive viewer.
#![forbid(unsafe_code)]

pub mod app;
pub mod bench;
pub mod cli;
pub mod edit;
pub mod export;
pub mod orbit;
pub mod plot;
pub mod scenes;
pub mod state;
pub mod ui;
