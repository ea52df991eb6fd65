//! The `troupe` binary: the headless command line, and (feature `editor`) the editor window.

fn main() -> std::process::ExitCode {
    troupe_cli::main()
}
