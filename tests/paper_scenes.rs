//! The paper's scenes as shipped demos (`assets/scenes`, built by `motion_core::demo_scenes`): they are
//! the committed output of the builder, every one loads, solves, replays its scripted drag and keeps its
//! interactions (hands on props and partners, synchronised moments) — without `../shared`. The variants
//! built from captured data run when `../shared` is there.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want
#![allow(clippy::print_stdout)] // the tests print the measurements they assert on

use motion_core::constraints::Target;
use motion_core::demo_scenes;
use motion_core::laplacian::Options;
use motion_core::reconstruct::SceneEdit;
use motion_core::scene::{Constraint, LoadedScene, Scene};

fn scenes_dir() -> std::path::PathBuf {
    troupe::workspace_root().join("assets").join("scenes")
}

#[test]
fn committed_scenes_equal_a_fresh_build() {
    let clips = troupe::workspace_root().join("assets").join("clips");
    let built = demo_scenes::build_all(&clips).unwrap();
    assert_eq!(built.len(), 6);
    for (name, scene) in built {
        let path = scenes_dir().join(format!("{name}.json"));
        let committed = std::fs::read_to_string(&path).unwrap();
        let fresh = format!("{}\n", scene.to_json().unwrap());
        assert!(
            committed == fresh,
            "{name}: the committed scene differs from a fresh build; run `troupe scenes assets/scenes`"
        );
    }
}

/// Loads `path`, solves it, drags its script to the end; returns the scene, the edit and the number of
/// drag steps.
fn replay(path: &std::path::Path) -> (LoadedScene, SceneEdit, usize) {
    let file = path.display().to_string();
    let loaded = Scene::load(path).unwrap();
    let mut edit = SceneEdit::new(&loaded, Options::default(), &file).unwrap();
    let script = loaded.scene.script[0].clone();
    let index = edit.paths.solver_index(script.constraint).unwrap();
    edit.editor.begin_drag(index).unwrap();
    for t in &script.targets {
        edit.editor
            .drag_to(Target::Point(glam::DVec2::new(t[0], t[1])))
            .unwrap();
    }
    edit.editor.end_drag();
    let n = script.targets.len();
    (loaded, edit, n)
}

/// Checks the dragged result: the handle reached its last target, every hard path and time constraint
/// holds, synchronised frames play together, and every end effector is met (hands on props and
/// partners) within `tolerance` metres.
fn check(name: &str, loaded: &LoadedScene, edit: &SceneEdit, tolerance: f64) {
    let scene = &loaded.scene;
    let script = &scene.script[0];
    let result = edit.editor.result();
    let Constraint::PinPosition {
        character, frames, ..
    } = &scene.constraints[script.constraint]
    else {
        panic!("{name}: the script moves a pin");
    };
    let k = loaded.character_index(character).unwrap();
    let end = script.targets[script.targets.len() - 1];
    let start = result.paths[k].points[frames.bounds().0];
    assert!(
        (start - glam::DVec2::new(end[0], end[1])).length() < 1e-6,
        "{name}: the handle is at {start}, not at its last target {end:?}"
    );
    let mut syncs = 0;
    for c in &scene.constraints {
        if let Constraint::Sync {
            character,
            frame,
            other,
            other_frame,
            offset,
            ..
        } = c
        {
            let (a, b) = (
                loaded.character_index(character).unwrap(),
                loaded.character_index(other).unwrap(),
            );
            let dt = result.paths[a].times[*frame] - result.paths[b].times[*other_frame] - offset;
            assert!(dt.abs() < 1e-6, "{name}: {character}@{frame} off by {dt} s");
            syncs += 1;
        }
    }
    let (_, _, effectors) = edit.full_clips(loaded);
    let mut worst = 0.0f64;
    let mut count = 0;
    for (k, list) in effectors.iter().enumerate() {
        for e in list {
            if e.max_distance_m > 0.01 {
                println!(
                    "{name}: {} constraints[{}]: {:.3} m ({} unreachable frames)",
                    loaded.characters[k].name, e.constraint, e.max_distance_m, e.unreachable_frames
                );
            }
            worst = worst.max(e.max_distance_m);
            count += 1;
            assert!(
                e.max_distance_m < tolerance,
                "{name}: {} constraints[{}] stays {:.3} m from its target",
                loaded.characters[k].name,
                e.constraint,
                e.max_distance_m
            );
        }
    }
    println!(
        "{name}: {} characters, {syncs} synchronisations held, {count} end effectors within {worst:.4} m after the drag",
        loaded.characters.len()
    );
}

#[test]
fn every_demo_scene_replays_its_drag_and_keeps_its_interactions() {
    for name in ["high-five", "chair", "adventure", "stacking", "relay"] {
        let (loaded, edit, steps) = replay(&scenes_dir().join(format!("{name}.json")));
        assert_eq!(steps, 24);
        // Hands reach their props and partners to 6 cm (the push's hands on a stumbling chest are the
        // loosest; boxes and slaps are within a centimetre or two).
        check(name, &loaded, &edit, 0.06);
    }
}

#[test]
fn the_spiral_relay_has_78_characters_and_replays_its_drag() {
    let path = scenes_dir().join("spiral-relay.json");
    let (loaded, edit, _) = replay(&path);
    assert_eq!(loaded.characters.len(), 78);
    assert_eq!(loaded.scene.props.len(), 19);
    // Every relay group's box passes through four pairs of hands.
    for p in &loaded.scene.props {
        assert_eq!(p.attachments.len(), 4, "{}", p.name);
    }
    check("spiral-relay", &loaded, &edit, 0.06);
}

#[test]
fn the_high_five_slaps_stay_together_after_the_drag() {
    let (loaded, edit, _) = replay(&scenes_dir().join("high-five.json"));
    let (clips, _, _) = edit.full_clips(&loaded);
    let times = &edit.editor.result().paths;
    let slap = motion_core::procedural::annotate("high_five")
        .unwrap()
        .event("slap")
        .unwrap()
        .frame;
    let hand = |k: usize| {
        let sk = &loaded.characters[k].skeleton;
        let mut w = Vec::new();
        clips[k].world_positions(sk, slap, &mut w);
        w[sk.find("RightHand").unwrap()]
    };
    for (a, b) in [(0, 1), (2, 3)] {
        let d = hand(a).distance(hand(b));
        println!("pair {a}-{b}: right hands {d:.4} m apart at the slap");
        assert!(d < 0.02, "pair {a}-{b}: hands {d} m apart");
    }
    // All four slap at the same moment.
    let t0 = times[0].times[slap];
    for path in &times[1..4] {
        assert!((path.times[slap] - t0).abs() < 1e-6);
    }
    // The drag moved the pair: A's path is no longer the original one.
    let original = &edit.paths.specs[0].points;
    let moved = original
        .iter()
        .zip(&times[0].points)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f64::max);
    assert!(moved > 0.5, "A moved only {moved} m");
}

fn built_variant(scene: &Scene, name: &str) -> (LoadedScene, SceneEdit, usize) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("{name}.json"));
    scene.save(&path).unwrap();
    replay(&path)
}

#[test]
fn variants_from_captured_data_keep_their_interactions() {
    let Some(shared) = troupe::shared_dir() else {
        return;
    };
    let mocap = shared.join("mocap");
    let high = demo_scenes::high_five_from_mocap(&mocap).unwrap();
    let (loaded, edit, _) = built_variant(&high, "high-five-mocap");
    assert_eq!(loaded.characters.len(), 4);
    check("high-five from mocap", &loaded, &edit, 0.02);
    let relay = demo_scenes::relay_from_mocap(&mocap).unwrap();
    let (loaded, edit, _) = built_variant(&relay, "relay-mocap");
    assert_eq!(loaded.characters.len(), 6);
    assert_eq!(loaded.scene.props[0].attachments.len(), 4);
    // The far hand reaches across the body to a box at the right front: about 5 cm short on captured
    // walking arms.
    check("relay from mocap", &loaded, &edit, 0.06);
}

/// The real-capture scenes the project ships (`assets/scenes/mocap-*.json`, on the CMU clips of
/// `assets/mocap`) replay their drags with the handshake and the hand-overs kept, without `../shared`.
#[test]
fn the_shipped_real_capture_scenes_replay_their_drags() {
    for (name, characters, tolerance) in [("mocap-high-five", 4, 0.02), ("mocap-relay", 6, 0.06)] {
        let (loaded, edit, steps) = replay(&scenes_dir().join(format!("{name}.json")));
        assert_eq!(steps, 24, "{name}");
        assert_eq!(loaded.characters.len(), characters, "{name}");
        assert!(
            loaded.characters.iter().all(|c| c.files.iter().all(|f| f
                .parent()
                .and_then(std::path::Path::file_name)
                .is_some_and(|d| d == "mocap"))),
            "{name}: plays the shipped captures"
        );
        check(name, &loaded, &edit, tolerance);
    }
}
