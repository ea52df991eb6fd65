//! The Troupe editor and its headless command line.
//!
//! The binary `troupe` opens the editor window ([`app`]) or, with a subcommand, runs the headless command
//! line ([`cli`]). The editor's state and commands live in [`state`], apart from drawing; the 3D view is
//! [`render3d`] (wgpu) fed by [`view`], and [`headless`] renders it offscreen. Everything is a client of
//! `motion-core` and `motion-graph`, like any game tool.

pub mod app;
pub mod cli;
pub mod export;
pub mod figure;
pub mod headless;
pub mod render3d;
pub mod state;
pub mod table1;
pub mod view;
