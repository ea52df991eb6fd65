//! The Troupe editor: the window, its state and the 3D renderer.
//!
//! The `troupe` binary (crate `troupe-cli`, built with its default feature `editor`) opens the window
//! ([`app`]) with `troupe editor` or no subcommand; `troupe render` draws offscreen ([`headless`]). The editor's state and commands live in [`state`], apart from drawing; the 3D view is
//! [`render3d`] (wgpu) fed by [`view`], and [`headless`] renders it offscreen. Everything is a client of
//! `motion-core` and `motion-graph`, like any game tool.

pub mod app;
pub mod figure;
pub mod headless;
pub mod render3d;
pub mod state;
pub mod view;
