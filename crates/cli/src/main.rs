//! The `troupe` binary: the headless command line, and (feature `editor`) the editor window.

/// mimalloc rather than the system allocator: a discrete-editing update builds and drops thousands of
/// small solver systems (dozens of short vectors each), where glibc's malloc and free took about 13 % of
/// the process (`perf` on the spiral relay's `troupe bench table1`).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    troupe_cli::main()
}
