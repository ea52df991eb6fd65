//! The Troupe editor and its headless command line.
//!
//! The binary `troupe` runs the command line in [`cli`]; later the editor window lives here too, as a
//! client of `motion-core` like any game tool.

pub mod cli;
