//! The body: skeletons and clips with forward kinematics, the root path a clip decomposes into
//! (Section 3.1), and what the paper's Section 4 does to the rest of the body — contacts, full-body
//! refinement with displacement maps and limb IK — with clip splicing and the motion's own range.

pub mod clip;
pub mod contact;
pub mod displacement;
pub mod ik;
pub mod path;
pub mod range;
pub mod refine;
pub mod skeleton;
pub mod splice;
