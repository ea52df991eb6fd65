//! `motion-core`: the data and maths of Troupe, with no UI or GPU dependency.
//!
//! - [`skeleton`] and [`clip`]: joint hierarchies and their motion, forward kinematics, resampling;
//! - [`io`]: BVH and glTF/GLB readers and writers, atomic file writes;
//! - [`path`]: the decomposition of a clip into a ground-plane motion path and the rest (Section 3.1);
//! - [`scene`]: the versioned scene file (characters, props, constraints, discrete-editing settings).
//!
//! Units are metres and seconds, Y is up and the ground is the XZ plane (a path point is `(x, z)`).

pub mod annotation;
pub mod clip;
pub mod clock;
pub mod constraints;
pub mod contact;
pub mod displacement;
pub mod edit;
pub mod ensemble;
pub mod error;
pub mod export;
pub mod ik;
pub mod io;
pub mod laplacian;
pub mod path;
pub mod props;
pub mod range;
pub mod reconstruct;
pub mod refine;
pub mod scene;
pub mod skeleton;
pub mod solve_format;
pub mod sparse;
pub mod splice;
pub mod timewarp;

pub use clip::Clip;
pub use ensemble::{Ensemble, Handle};
pub use error::MotionError;
pub use skeleton::Skeleton;
