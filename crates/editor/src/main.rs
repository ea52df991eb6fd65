//! The `troupe` binary: the editor, or with a subcommand the headless command line.

fn main() -> std::process::ExitCode {
    troupe_editor::cli::main()
}
