//! The continuous core is exact and says "conflict" only when there is one: every shipped scene's
//! scripted end state edits from scratch (discrete editing on and off), a drag equals a fresh solve of
//! the state it reaches, moving every target of a component rigidly moves the result rigidly, weights
//! and `scale_smoothing` across their range cause no false conflict, and true contradictions are named.
//! The real-capture cases need `../shared` (they fail under `CI=true` without it).

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want
#![allow(clippy::print_stdout)] // the tests print the measurements they assert on

use glam::{DMat2, DVec2};
use motion_core::io::bvh::{self, BvhOptions};
use motion_core::scene::reconstruct::SceneEdit;
use motion_core::scene::{self, LoadedScene, Scene};
use motion_core::solver::constraints::{Constraint, Frames, Strength, Target};
use motion_core::solver::edit::PathEditor;
use motion_core::solver::laplacian::{EditError, Options, PathSpec};

const H: f64 = 1.0 / 30.0;

fn scenes_dir() -> std::path::PathBuf {
    troupe::workspace_root().join("assets").join("scenes")
}

/// Every shipped scene with a scripted drag.
fn scripted_scenes() -> Vec<std::path::PathBuf> {
    let mut out: Vec<_> = std::fs::read_dir(scenes_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .filter(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            v.get("script")
                .and_then(serde_json::Value::as_array)
                .is_some_and(|s| !s.is_empty())
        })
        .collect();
    out.sort();
    out
}

/// Sets the scripted pin's target.
fn set_pin(loaded: &mut LoadedScene, index: usize, t: [f64; 2]) {
    let scene::Constraint::PinPosition { target, .. } = &mut loaded.scene.constraints[index] else {
        panic!("the script moves a pin");
    };
    *target = t.into();
}

fn largest_difference(
    a: &motion_core::solver::edit::EditResult,
    b: &motion_core::solver::edit::EditResult,
) -> (f64, f64) {
    let mut space = 0.0f64;
    let mut time = 0.0f64;
    for (p, q) in a.paths.iter().zip(&b.paths) {
        assert_eq!(p.points.len(), q.points.len());
        for (x, y) in p.points.iter().zip(&q.points) {
            space = space.max(x.distance(*y));
        }
        for (x, y) in p.times.iter().zip(&q.times) {
            time = time.max((x - y).abs());
        }
    }
    (space, time)
}

#[test]
fn every_scripted_end_state_edits_from_scratch() {
    let scenes = scripted_scenes();
    assert!(scenes.len() >= 8, "{scenes:?}");
    for path in scenes {
        let file = path.display().to_string();
        let mut loaded = Scene::load(&path).unwrap();
        let script = loaded.scene.script[0].clone();
        set_pin(
            &mut loaded,
            script.constraint,
            *script.targets.last().unwrap(),
        );
        // Continuous editing alone.
        let edit = SceneEdit::new(&loaded, Options::default(), &file)
            .unwrap_or_else(|e| panic!("{file}: the scripted end state does not edit: {e}"));
        let r = edit.editor.result();
        println!(
            "{file}: end state solved from scratch, hard residual {:.1e} m, condition {:.1e}",
            r.spatial.hard_max, r.spatial.condition
        );
        assert!(r.spatial.hard_max < 1e-9 && r.time_hard_max < 1e-9);
        // With discrete editing, as `troupe edit` runs it (the spiral relay's 78 characters take too
        // long in a debug build; the CLI test of the release binary covers the same path).
        if loaded.scene.discrete.enabled && loaded.characters.len() <= 10 {
            let outcome = motion_graph::scene_edit::edit_scene(&loaded, &file, 50)
                .unwrap_or_else(|e| panic!("{file}: discrete editing of the end state: {e}"));
            let text = serde_json::to_string(&outcome.scene).unwrap();
            let reloaded = Scene::from_json(&text, &file)
                .unwrap()
                .resolve(&scenes_dir(), &file)
                .unwrap();
            let edit = SceneEdit::new(&reloaded, Options::default(), &file)
                .unwrap_or_else(|e| panic!("{file}: the discretely edited end state: {e}"));
            assert!(edit.editor.result().spatial.hard_max < 1e-9);
            println!("  with discrete editing: {} changes", outcome.changes.len());
        }
    }
}

#[test]
fn a_drag_equals_a_fresh_solve_of_the_state_it_reaches() {
    for path in scripted_scenes() {
        let file = path.display().to_string();
        let mut loaded = Scene::load(&path).unwrap();
        let script = loaded.scene.script[0].clone();
        let big = loaded.characters.len() > 20;
        let mut edit = SceneEdit::new(&loaded, Options::default(), &file).unwrap();
        let index = edit.paths.solver_index(script.constraint).unwrap();
        edit.editor.begin_drag(index).unwrap();
        let n = script.targets.len();
        let mut worst = (0.0f64, 0.0f64);
        let mut compared = 0;
        for (step, t) in script.targets.iter().enumerate() {
            edit.editor
                .drag_to(Target::Point(DVec2::new(t[0], t[1])))
                .unwrap();
            // Every step of every scene but the 78-character spiral (two of its steps: a fresh debug
            // solve of it takes seconds).
            let check = !big || step == n / 2 || step + 1 == n;
            if !check {
                continue;
            }
            set_pin(&mut loaded, script.constraint, *t);
            let fresh = SceneEdit::new(&loaded, Options::default(), &file).unwrap();
            let (ds, dt) = largest_difference(edit.editor.result(), fresh.editor.result());
            // Measured: 0 m and 0 s on every scene — a drag step solves phase 1 in full, with the
            // same fixed refinement as a fresh solve, so both compute the same map bit for bit.
            assert!(
                ds < 1e-6 && dt < 1e-6,
                "{file} step {step}: the drag is {ds:.2e} m / {dt:.2e} s from a fresh solve"
            );
            worst = (worst.0.max(ds), worst.1.max(dt));
            compared += 1;
        }
        edit.editor.end_drag();
        println!(
            "{file}: {compared} drag steps equal fresh solves to {:.1e} m and {:.1e} s",
            worst.0, worst.1
        );
    }
}

fn load(name: &str) -> Option<PathSpec> {
    let dir = troupe::shared_dir()?;
    let imp = bvh::read_file(&dir.join("mocap").join(name), &BvhOptions::default()).unwrap();
    let clip = imp.clip.resampled(H).unwrap();
    Some(troupe::path_spec(&imp.skeleton, &clip).0)
}

fn pin(path: usize, frame: usize, target: DVec2, strength: Strength) -> Constraint {
    Constraint::PinPosition {
        character: path,
        frames: Frames::Instant { frame },
        target,
        strength,
    }
}

/// Largest distance of `out` from `orig` moved by the rigid motion `p ↦ R p + t`.
fn rigid_departure(out: &[DVec2], orig: &[DVec2], r: DMat2, t: DVec2) -> f64 {
    out.iter()
        .zip(orig)
        .map(|(a, b)| a.distance(r * *b + t))
        .fold(0.0, f64::max)
}

#[test]
fn a_single_pin_translates_a_clip_with_stops_exactly() {
    // 131_01 starts, walks and stops: its stationary stretches are rigid runs, and one pin leaves the
    // shape phase a free turn and scale, which the least-deformation gauge resolves to no turn at all.
    let Some(p) = load("cmu_131_01_start_walk_stop.bvh") else {
        return;
    };
    let p0 = p.points.clone();
    for frame in [0, 150, 205, p0.len() - 2] {
        let target = DVec2::new(-2.0, 1.0);
        let ed = PathEditor::new(
            vec![p.clone()],
            vec![pin(0, frame, target, Strength::hard())],
            Options::default(),
        )
        .unwrap();
        let out = &ed.result().paths[0].points;
        let worst = rigid_departure(out, &p0, DMat2::IDENTITY, target - p0[frame]);
        println!("pin at {frame}: largest departure from a translation {worst:.2e} m");
        assert!(worst < 1e-9, "pin at {frame}: {worst} m from a translation");
    }
}

#[test]
fn moving_every_target_rigidly_moves_the_result_rigidly() {
    // The handshake pair: A's start and end pinned, B held to A at the handshake by a hard relative
    // position and direction, a soft pin on B's end. Rotating and translating every target moves both
    // paths by the same rigid motion; two copies of the pair far apart move identically.
    let (Some(a), Some(b)) = (
        load("cmu_18_01_walk_shake_hands_subjA.bvh"),
        load("cmu_19_01_walk_shake_hands_subjB.bvh"),
    ) else {
        return;
    };
    let (na, nb) = (a.points.len(), b.points.len());
    let shake_a = na / 2;
    let shake_b = nb / 2;
    let constraints = |base: usize, pa: &[DVec2], pb: &[DVec2], r: DMat2, t: DVec2| {
        vec![
            pin(base, 0, r * pa[0] + t, Strength::hard()),
            pin(
                base,
                na - 1,
                r * (pa[na - 1] + DVec2::new(0.6, -0.4)) + t,
                Strength::hard(),
            ),
            Constraint::RelativePosition {
                character: base + 1,
                frames: Frames::Instant { frame: shake_b },
                other: base,
                other_frame: shake_a,
                offset: None,
                strength: Strength::hard(),
            },
            Constraint::RelativeDirection {
                character: base + 1,
                frames: Frames::Instant { frame: shake_b },
                other: base,
                other_frame: shake_a,
                angle: None,
                strength: Strength::hard(),
            },
            pin(base + 1, nb - 1, r * pb[nb - 1] + t, Strength::soft(30.0)),
        ]
    };
    let solve = |paths: Vec<PathSpec>, cs: Vec<Constraint>| {
        PathEditor::new(paths, cs, Options::default())
            .unwrap()
            .result()
            .paths
            .iter()
            .map(|p| p.points.clone())
            .collect::<Vec<_>>()
    };
    let base = solve(
        vec![a.clone(), b.clone()],
        constraints(0, &a.points, &b.points, DMat2::IDENTITY, DVec2::ZERO),
    );
    // The same problem with its data and targets rotated by 35° and moved by (3, −2).
    let r = DMat2::from_angle(35f64.to_radians());
    let t = DVec2::new(3.0, -2.0);
    let moved_spec = |s: &PathSpec| {
        let mut s = s.clone();
        for p in &mut s.points {
            *p = r * *p + t;
        }
        // Headings turn with the data (heading convention: 0 along +z, π/2 along +x, so a
        // counter-clockwise turn of the ground plane lowers the heading).
        if let Some(f) = &mut s.facings {
            for h in f {
                *h -= 35f64.to_radians();
            }
        }
        s
    };
    let (ma, mb) = (moved_spec(&a), moved_spec(&b));
    let moved = solve(
        vec![ma.clone(), mb.clone()],
        constraints(0, &a.points, &b.points, r, t),
    );
    // Measured: 7e-15 m for A, 1.4e-14 m for B. (B's walk-in once hung on its standing run by one
    // point, free to turn about it: the gauge chose its turn, and rounding in that choice left
    // 1.8e-8 m. A shape row on each end of a run now carries the run's turn into its neighbours.)
    for k in 0..2 {
        let d = rigid_departure(&moved[k], &base[k], r, t);
        println!("path {k}: rotated problem departs {d:.2e} m from the rotated answer");
        assert!(d < 1e-9, "path {k}: {d} m");
    }
    // Two identical, independent groups.
    let far = DVec2::new(40.0, 25.0);
    let shifted = |s: &PathSpec| {
        let mut s = s.clone();
        for p in &mut s.points {
            *p += far;
        }
        s
    };
    let mut cs = constraints(0, &a.points, &b.points, DMat2::IDENTITY, DVec2::ZERO);
    cs.extend(constraints(2, &a.points, &b.points, DMat2::IDENTITY, far));
    let both = solve(vec![a.clone(), b.clone(), shifted(&a), shifted(&b)], cs);
    // Measured: 1.8e-13 m for A, 2.0e-13 m for B (coordinates 47 m from the origin).
    for k in 0..2 {
        let d = rigid_departure(&both[k + 2], &both[k], DMat2::IDENTITY, far);
        println!("group copy, path {k}: {d:.2e} m from the original group");
        assert!(d < 1e-9, "copy of path {k}: {d} m");
        let d0 = rigid_departure(&both[k], &base[k], DMat2::IDENTITY, DVec2::ZERO);
        assert!(d0 < 1e-9, "path {k} with a second group beside it: {d0} m");
    }
}

#[test]
fn weights_and_scale_smoothing_across_their_range_raise_no_false_conflict() {
    // A 140-frame stretch of a captured dance path, three hard pins along it moved apart, and a soft
    // pin of every weight from 1e-3 to 1e8; then `scale_smoothing` from 0 to 1e6.
    let Some(full) = load("cmu_salsa_t10_dancer1.bvh") else {
        return;
    };
    let mut p = full.clone();
    p.points = full.points[100..240].to_vec();
    p.facings = full.facings.as_ref().map(|f| f[100..240].to_vec());
    p.planted = full.planted.as_ref().map(|f| f[100..240].to_vec());
    let pts = p.points.clone();
    let hard = vec![
        pin(0, 0, pts[0], Strength::hard()),
        pin(0, 70, pts[70] + DVec2::new(0.3, 0.2), Strength::hard()),
        pin(0, 139, pts[139] + DVec2::new(0.5, -0.3), Strength::hard()),
    ];
    for weight in [1e-3, 1e-1, 1.0, 30.0, 1e3, 1e5, 1e8] {
        let mut cs = hard.clone();
        cs.push(pin(
            0,
            100,
            pts[100] + DVec2::new(0.1, 0.1),
            Strength::soft(weight),
        ));
        let ed = PathEditor::new(vec![p.clone()], cs, Options::default())
            .unwrap_or_else(|e| panic!("weight {weight}: {e}"));
        let out = &ed.result().paths[0].points;
        let miss = out[100].distance(pts[100] + DVec2::new(0.1, 0.1));
        println!("soft pin of weight {weight:e}: misses its target by {miss:.2e} m");
        assert!(ed.result().spatial.hard_max < 1e-9);
        if weight >= 1e8 {
            assert!(miss < 1e-6, "a weight of 1e8 holds its pin: {miss} m");
        }
    }
    let mut last: Option<Vec<DVec2>> = None;
    let mut steps = Vec::new();
    for s in [0.0, 4.0, 1e2, 1e3, 1e4, 1e5, 1e6] {
        let options = Options::default().with_scale_smoothing(s);
        let ed = PathEditor::new(vec![p.clone()], hard.clone(), options)
            .unwrap_or_else(|e| panic!("scale_smoothing {s}: {e}"));
        assert!(ed.result().spatial.hard_max < 1e-9, "scale_smoothing {s}");
        let out = ed.result().paths[0].points.clone();
        if let Some(prev) = &last {
            let d = out
                .iter()
                .zip(prev)
                .map(|(a, b)| a.distance(*b))
                .fold(0.0, f64::max);
            println!("scale_smoothing {s:e}: {d:.2e} m from the previous value's result");
            steps.push(d);
        }
        last = Some(out);
    }
    // Convergence to the literal Eq. (7): the changes between decades fall off.
    let n = steps.len();
    assert!(
        steps[n - 1] < 1e-3 && steps[n - 1] < 0.2 * steps[n - 3],
        "{steps:?}"
    );
}

fn conflict_of(paths: Vec<PathSpec>, cs: Vec<Constraint>) -> EditError {
    PathEditor::new(paths, cs, Options::default()).unwrap_err()
}

#[test]
fn true_contradictions_are_named_and_consistent_redundancy_is_met() {
    let line: Vec<DVec2> = (0..120)
        .map(|i| DVec2::new(0.0, 0.04 * f64::from(i)))
        .collect();
    let walk = PathSpec::new(line.clone(), H);
    // Two pins at one frame with different targets.
    let e = conflict_of(
        vec![walk.clone()],
        vec![
            pin(0, 40, DVec2::new(1.0, 1.6), Strength::hard()),
            pin(0, 60, DVec2::new(0.0, 2.4), Strength::hard()),
            pin(0, 40, DVec2::new(1.0, 2.0), Strength::hard()),
        ],
    );
    println!("two pins at one frame: {e}");
    assert!(
        matches!(&e, EditError::Conflict { constraints, .. } if constraints == &vec![0, 2]),
        "{e:?}"
    );
    // The same two pins agreeing are met exactly.
    let ed = PathEditor::new(
        vec![walk.clone()],
        vec![
            pin(0, 40, DVec2::new(1.0, 1.6), Strength::hard()),
            pin(0, 40, DVec2::new(1.0, 1.6), Strength::hard()),
        ],
        Options::default(),
    )
    .unwrap();
    assert!(ed.result().paths[0].points[40].distance(DVec2::new(1.0, 1.6)) < 1e-12);
    // A duration that no step within [h_min, h_max] can give.
    let e = conflict_of(
        vec![walk.clone()],
        vec![Constraint::Duration {
            character: 0,
            from: 10,
            to: 40,
            duration: 0.2,
            strength: Strength::hard(),
        }],
    );
    println!("impossible duration: {e}");
    assert!(
        matches!(&e, EditError::TimeBounds { constraints, .. } if constraints == &vec![0]),
        "{e:?}"
    );
    // A relative cycle that cannot close: B one metre left of A, and A one metre left of B, at the
    // same frames, facing the same way.
    let other: Vec<DVec2> = line.iter().map(|p| *p + DVec2::new(2.0, 0.0)).collect();
    let rel = |path: usize, other: usize| Constraint::RelativePosition {
        character: path,
        frames: Frames::Instant { frame: 50 },
        other,
        other_frame: 50,
        offset: Some(DVec2::new(0.0, 1.0)),
        strength: Strength::hard(),
    };
    let e = conflict_of(
        vec![walk.clone(), PathSpec::new(other, H)],
        vec![pin(0, 0, line[0], Strength::hard()), rel(1, 0), rel(0, 1)],
    );
    println!("relative cycle: {e}");
    assert!(
        matches!(&e, EditError::Conflict { constraints, .. } if constraints.contains(&1) && constraints.contains(&2) && !constraints.contains(&0)),
        "{e:?}"
    );
    // Two syncs that disagree.
    let sync = |offset: f64| Constraint::Sync {
        character: 0,
        frame: 30,
        other: 1,
        other_frame: 30,
        offset,
        strength: Strength::hard(),
    };
    let e = conflict_of(
        vec![walk.clone(), PathSpec::new(line.clone(), H)],
        vec![sync(0.0), sync(0.5)],
    );
    println!("two syncs: {e}");
    assert!(
        matches!(&e, EditError::Conflict { constraints, .. } if constraints == &vec![0, 1]),
        "{e:?}"
    );
}

#[test]
fn the_editor_types_can_live_in_shared_state() {
    // An embedding engine keeps the editor in a resource shared across threads (a Bevy resource, an
    // `Arc<Mutex<_>>` in a tool server): the factorisations' scratch is behind a mutex, not a `RefCell`.
    fn shareable<T: Send + Sync>() {}
    shareable::<PathEditor>();
    shareable::<SceneEdit>();
}

/// A prop-relative constraint on the frame a prop is picked up from the ground holds the picker's root
/// by the resting prop, even when the pick-up time, as solver output, falls a few 1e-8 s before that
/// frame (seen on the relay after discrete changes elsewhere: `troupe edit` refused the scene); a
/// constraint on a frame well inside the carry is still refused, naming it.
#[test]
fn a_prop_relative_constraint_on_the_pick_up_frame_is_not_inside_the_carry() {
    let clips = troupe::workspace_root().join("assets").join("clips");
    let grasp = troupe_content::procedural::annotate("pick_up")
        .unwrap()
        .event("grasp")
        .unwrap()
        .frame;
    let scene = |frame: usize, pick_up: f64| {
        let text = serde_json::json!({
            "version": 1,
            "characters": [{"name": "A", "segments": [{"clip": "pick_up.bvh"}]}],
            "props": [{"name": "box", "kind": "box", "size": [0.36, 0.44, 0.32],
                "placement": {"position": [0.0, 0.5]},
                "attachments": [{"characters": ["A"], "pick_up": pick_up, "put_down": 4.4}]}],
            "constraints": [
                {"type": "prop_relative", "character": "A", "frame": frame, "prop": "box", "hard": true}
            ]
        })
        .to_string();
        let loaded = Scene::from_json(&text, "s.json")
            .unwrap()
            .resolve(&clips, "s.json")
            .unwrap();
        SceneEdit::new(&loaded, Options::default(), "s.json").map(|_| ())
    };
    // The clip's frame time is the BVH's rounded 0.033333333 s, so the frame plays a few 1e-9 s
    // before grasp / 30; the pick-up at the frame, and 3e-8 s before it.
    let at = grasp as f64 / 30.0;
    scene(grasp, at).unwrap();
    scene(grasp, at - 3e-8).unwrap();
    let err = scene(grasp + 10, at).unwrap_err().to_string();
    println!("{err}");
    assert!(
        err.contains("constraints[0]") && err.contains("carried from"),
        "{err}"
    );
}
