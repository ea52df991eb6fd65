//! `motion-core`: the data and maths of Troupe, with no UI or GPU dependency.
//!
//! Start at [`Ensemble`], the embedding API: characters from clips in memory or files, constraints as
//! handles, drags, poses at a time, refined clips and BVH out (`examples/handshake.rs` is the whole
//! loop on real capture). Underneath, four layers:
//!
//! - [`io`]: BVH and glTF/GLB readers and writers, atomic file writes, scene export;
//! - [`body`]: skeletons and clips with forward kinematics, the root path a clip decomposes into
//!   (Section 3.1), contacts and full-body refinement (Section 4), splicing;
//! - [`solver`]: the constraints of Sections 3.1–3.2, Laplacian path editing and time warping with their
//!   sparse factorisations, the interactive editor that keeps them between drags;
//! - [`scene`]: the versioned scene file (characters, props, constraints, discrete-editing settings), its
//!   conversion to the solver's problem and back to motion ([`scene::reconstruct`]), clip annotations
//!   and props over time.
//!
//! [`error::MotionError`] is the one error type; [`clock`] is the only place that reads a clock (none on
//! wasm32).
//!
//! Units are metres and seconds, Y is up and the ground is the XZ plane (a path point is `(x, z)`).

pub mod body;
pub mod clock;
pub mod ensemble;
pub mod error;
pub mod io;
pub mod scene;
pub mod solver;

pub use body::clip::Clip;
pub use body::skeleton::Skeleton;
pub use ensemble::{Ensemble, Handle};
pub use error::MotionError;
