//! The Troupe editor and its headless command line.
//!
//! The binary `troupe` runs the command line in [`cli`]; the editor's state and commands live in
//! [`state`], apart from drawing, as a client of `motion-core` like any game tool.

pub mod cli;
pub mod headless;
pub mod render3d;
pub mod state;
pub mod view;
