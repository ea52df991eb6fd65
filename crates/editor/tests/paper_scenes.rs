//! Every shipped paper scene opens in the editor's state, plays, takes a live drag of its scripted
//! handle (with discrete editing where the scene enables it), and undoes back to the file it opened.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want
#![allow(clippy::print_stdout)] // the tests print the measurements they assert on

use std::path::Path;

use glam::DVec2;
use motion_core::scene::Constraint;
use troupe_editor::state::{Command, EditorState};

/// Drags the scene's scripted pin through `targets` as one drag; returns its character and frame.
fn drag_script(s: &mut EditorState, targets: &[[f64; 2]]) -> (usize, usize) {
    let script = &s.scene.scene.script[0];
    let Constraint::PinPosition {
        character, frames, ..
    } = s.scene.scene.constraints[script.constraint].clone()
    else {
        panic!("{}: the script moves a pin", s.scene.scene.name);
    };
    let k = s.scene.character_index(&character).unwrap();
    let frame = frames.bounds().0;
    s.apply(Command::BeginDrag {
        character: k,
        frame,
    })
    .unwrap();
    for t in targets {
        s.apply(Command::DragTo { target: *t }).unwrap();
    }
    s.apply(Command::EndDrag).unwrap();
    (k, frame)
}

#[test]
fn every_paper_scene_opens_plays_edits_and_undoes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes");
    for name in troupe_content::demo_scenes::SCENES
        .iter()
        .chain(&troupe_content::demo_scenes::MOCAP_SCENES)
    {
        let mut s = EditorState::open(&dir.join(format!("{name}.json"))).unwrap();
        let original = s.scene_text().unwrap();
        // Plays.
        s.apply(Command::Play(true)).unwrap();
        s.tick(0.5);
        assert!(s.playhead > 0.49, "{name}: playhead {}", s.playhead);
        s.apply(Command::Play(false)).unwrap();
        // Drags the scripted handle through the first third of its script.
        let script = s.scene.scene.script[0].clone();
        let steps = &script.targets[..script.targets.len() / 3];
        let (k, _) = drag_script(&mut s, steps);
        let last = steps[steps.len() - 1];
        // The handle's frame as the scene has it now: a discrete change earlier on the character's
        // timeline renumbers it.
        let Constraint::PinPosition { frames, .. } = &s.scene.scene.constraints[script.constraint]
        else {
            panic!("{name}: the script moves a pin");
        };
        let at = s.edited_points(k)[frames.bounds().0];
        assert!(
            (at - DVec2::new(last[0], last[1])).length() < 1e-6,
            "{name}: the handle is at {at}, not {last:?}"
        );
        assert!(s.is_modified());
        s.apply(Command::Undo).unwrap();
        assert_eq!(s.scene_text().unwrap(), original, "{name}: undo");
        println!(
            "{name}: {} characters, dragged {} steps and undone",
            s.scene.characters.len(),
            steps.len()
        );
    }
}

#[test]
fn a_scene_dragged_to_the_end_of_its_script_saves_and_reopens_as_it_was() {
    // The state a drag reaches is saved by the editor, opened again from the file and solved from
    // scratch: the paths are the ones the editor showed (the shipped scenes with their discrete editing
    // where enabled; the 78-character spiral relay is left to the release-build tests).
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes");
    for name in troupe_content::demo_scenes::SCENES
        .iter()
        .chain(&troupe_content::demo_scenes::MOCAP_SCENES)
        .filter(|n| **n != "spiral-relay")
    {
        let mut s = EditorState::open(&dir.join(format!("{name}.json"))).unwrap();
        let script = s.scene.scene.script[0].clone();
        drag_script(&mut s, &script.targets);
        // Saved beside the original, so that its relative clip paths stay valid.
        let saved = tempfile::Builder::new()
            .prefix(".saved-")
            .suffix(".json")
            .tempfile_in(&dir)
            .unwrap();
        s.save(Some(saved.path())).unwrap();
        let reopened = motion_core::scene::Scene::load(saved.path())
            .unwrap_or_else(|e| panic!("{name}: the saved scene does not open: {e}"));
        let fresh = motion_core::scene::reconstruct::SceneEdit::new(
            &reopened,
            motion_core::solver::laplacian::Options::default(),
            &saved.path().display().to_string(),
        )
        .unwrap_or_else(|e| panic!("{name}: the saved scene does not solve: {e}"));
        let mut worst = 0.0f64;
        for (j, p) in fresh.editor.result().paths.iter().enumerate() {
            let shown = s.edited_points(j);
            assert_eq!(
                shown.len(),
                p.points.len(),
                "{name}: character {j}'s frames"
            );
            for (a, b) in shown.iter().zip(&p.points) {
                worst = worst.max(a.distance(*b));
            }
        }
        println!(
            "{name}: saved, reopened and solved from scratch within {worst:.1e} m of the editor"
        );
        // See tests/solver_core.rs for the relay's weakly held stretch.
        let tolerance = if *name == "relay" { 2e-4 } else { 1e-6 };
        assert!(
            worst < tolerance,
            "{name}: {worst} m from what the editor showed"
        );
    }
}
