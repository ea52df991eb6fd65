//! Discrete motion editing for Troupe (Section 5 of Kim et al. 2009, "Synchronized Multi-Character
//! Motion Editing"): a motion graph over the scene's clips ([`graph`]), the discrete transformations on a
//! character's sequence of clip segments ([`timeline`]), and the greedy optimiser of Algorithm 1 with
//! pruning and the deformation energy of Eq. (10) ([`discrete`]).

pub mod discrete;
pub mod features;
pub mod graph;
pub mod scene_edit;
pub mod timeline;

pub use graph::{FrameRef, GraphOptions, MotionGraph, Source};
