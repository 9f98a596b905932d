//! `penumbra`: the interactive viewer (no arguments, or `penumbra view`) and the headless CLI.

fn main() -> std::process::ExitCode {
    penumbra_viewer::cli::main()
}
