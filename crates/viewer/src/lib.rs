//! Penumbra's command-line interface and interactive viewer.
#![forbid(unsafe_code)]

pub mod cli;
