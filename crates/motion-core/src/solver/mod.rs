//! The solver: the constraint types of Sections 3.1–3.2 over root paths in solver form (characters
//! by index), Laplacian path editing ([`laplacian`], Eqs. (2)–(7)), time warping with its active set
//! ([`timewarp`], Eqs. (8)–(9)), the sparse KKT factorisations both use ([`sparse`]), the interactive
//! editor that keeps them between drags ([`edit`]) and the `troupe solve` file format ([`solve_format`]).

pub mod constraints;
pub mod edit;
mod envelope;
pub mod laplacian;
pub mod solve_format;
pub mod sparse;
pub mod timewarp;
