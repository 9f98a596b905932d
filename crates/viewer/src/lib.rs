//! Penumbra's command-line interface and interactive viewer.
#![forbid(unsafe_code)]

pub mod bench;
pub mod cli;
pub mod plot;
