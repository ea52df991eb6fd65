//! The 78-character spiral relay's scripted drag with faer on one thread, as `troupe bench table1`
//! runs it: every discrete update solves (its own process, so the global thread setting touches no
//! other test).
//!
//! Regression: on one thread the discrete editor's continuous solve at step 6 missed its hard rows by
//! 2.8e-9 m against the 1e-9 tolerance (condition 1.8e11), so `troupe bench table1` — a README
//! command — failed on the spiral. A solve that would fail now takes `sparse::EXTRA_REFINE_STEPS`
//! more refinement steps.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::DVec2;
use motion_core::scene::Scene;
use motion_core::scene::reconstruct::SceneEdit;
use motion_core::solver::constraints::Target;
use motion_core::solver::laplacian::Options;

#[test]
fn the_spiral_relay_drags_through_its_script_on_one_thread() {
    motion_core::solver::sparse::use_one_thread();
    let path = troupe::workspace_root().join("assets/scenes/spiral-relay.json");
    let file = path.display().to_string();
    let loaded = Scene::load(&path).unwrap();
    assert_eq!(loaded.characters.len(), 78);
    let script = loaded.scene.script[0].clone();
    let edit = SceneEdit::new(&loaded, Options::default(), &file).unwrap();
    let index = edit.paths.solver_index(script.constraint).unwrap();
    // The discrete editor's updates over the drag's first eight targets (its continuous solves
    // included; step 6 is the one that failed on the polygonal spiral of before issue 19). The whole
    // script's Laplacian drag is `solver_core.rs`'s. An unoptimised build takes the first two only:
    // on the denser spiral each debug update takes over a minute (616 s for eight, measured), and
    // `cargo test --release` and `troupe bench table1` run all of them.
    let steps = if cfg!(debug_assertions) { 2 } else { 8 };
    let (mut ed, _, _) = motion_graph::scene_edit::scene_editor(&loaded, &file).unwrap();
    for (step, t) in script.targets.iter().enumerate().take(steps) {
        ed.set_target(index, Target::Point(DVec2::new(t[0], t[1])))
            .unwrap_or_else(|e| panic!("discrete step {step}: {e}"));
        ed.update()
            .unwrap_or_else(|e| panic!("discrete step {step}: {e}"));
    }
}
