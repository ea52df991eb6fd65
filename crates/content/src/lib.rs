//! `troupe-content`: the content Troupe's tests, benchmarks, demos and CLI build on, kept out of the
//! core so that an embedder of `motion-core` does not carry it.
//!
//! - [`procedural`]: a standard biped skeleton and a deterministic library of procedural clips (gaits and
//!   annotated actions: pick up, carry, hand over, high five, jump, …), which `assets/clips` is written from;
//! - [`demo_scenes`]: the builder of the paper's scenes (high five, chair, adventure, stacking, relay,
//!   spiral relay) with their constraints and scripted drags, which `troupe scenes` writes;
//! - [`bench`](mod@bench): benchmark scenes shaped like the paper's Table 1, for the continuous core and (in
//!   [`bench::discrete`]) for discrete editing over a motion graph;
//! - [`crowd`]: generated crowds of chained walkers for the editor's benchmarks.

pub mod bench;
pub mod crowd;
pub mod demo_scenes;
pub mod procedural;
