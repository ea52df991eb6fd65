//! Tests of the editor state: commands, undo, workers, files.

use super::*;

fn demo() -> EditorState {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/demo.json");
    EditorState::open(&path).unwrap()
}

#[test]
fn dragging_a_pin_moves_the_path_and_undo_restores_the_file() {
    let mut s = demo();
    let original = s.scene_text().unwrap();
    let before = s.edited_points(0).to_vec();
    let last = before.len() - 1;
    s.apply(Command::BeginDrag {
        character: 0,
        frame: last,
    })
    .unwrap();
    for k in 1..=10 {
        let t = before[last] + DVec2::new(0.05 * f64::from(k), 0.0);
        s.apply(Command::DragTo { target: [t.x, t.y] }).unwrap();
    }
    s.apply(Command::EndDrag).unwrap();
    let after = s.edited_points(0).to_vec();
    assert!((after[last] - (before[last] + DVec2::new(0.5, 0.0))).length() < 1e-6);
    assert!(s.is_modified());
    // One drag is one undo step; undo gives the file back byte for byte.
    s.apply(Command::Undo).unwrap();
    assert!(!s.is_modified());
    assert_eq!(s.scene_text().unwrap(), original);
    assert!((s.edited_points(0)[last] - before[last]).length() < 1e-9);
    s.apply(Command::Redo).unwrap();
    assert!((s.edited_points(0)[last] - after[last]).length() < 1e-9);
}

#[test]
fn a_constraint_changes_kind_and_back_keeping_the_result() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/high-five.json");
    let mut s = EditorState::open(&path).unwrap();
    let original = s.scene_text().unwrap();
    let before: Vec<DVec2> = s.edited_points(1).to_vec();
    // B's relative position to A at the slap (both walking); as a relative direction it keeps the
    // angle the paths make now, and back as a relative position the place B stands now.
    let i = s
        .scene
        .scene
        .constraints
        .iter()
        .position(|c| matches!(c, scene::Constraint::RelativePosition { character, .. } if character == "B"))
        .unwrap();
    s.apply(Command::ToggleType { index: i }).unwrap();
    assert!(matches!(
        s.scene.scene.constraints[i],
        scene::Constraint::RelativeDirection { angle: Some(_), .. }
    ));
    s.apply(Command::ToggleType { index: i }).unwrap();
    let scene::Constraint::RelativePosition {
        offset: Some(o), ..
    } = s.scene.scene.constraints[i]
    else {
        panic!("{:?}", s.scene.scene.constraints[i]);
    };
    // The annotated pass: B 0.6 m ahead of A and 0.6 m to its right, in A's path frame.
    assert!(
        (o[0] - 0.6).abs() < 0.05 && (o[1] + 0.6).abs() < 0.05,
        "{o:?}"
    );
    let moved = before
        .iter()
        .zip(s.edited_points(1))
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f64::max);
    // The relation is read off the edited paths' tangents, which the solver's partner frame
    // (its tangent stencil) matches to a few millimetres.
    assert!(moved < 0.01, "B moved {moved} m");
    // A sync becomes an absolute time at the frame's current time, and the timing stays.
    let j = s
        .scene
        .scene
        .constraints
        .iter()
        .position(|c| matches!(c, scene::Constraint::Sync { character, .. } if character == "B"))
        .unwrap();
    let scene::Constraint::Sync { frame, .. } = s.scene.scene.constraints[j].clone() else {
        unreachable!()
    };
    let t = s.times(1)[frame];
    s.apply(Command::ToggleType { index: j }).unwrap();
    let scene::Constraint::AbsoluteTime { time, .. } = s.scene.scene.constraints[j] else {
        panic!("{:?}", s.scene.scene.constraints[j]);
    };
    assert!((time - t).abs() < 1e-9 && (s.times(1)[frame] - t).abs() < 1e-6);
    // End effectors have no counterpart: an error, nothing changed.
    let e = s
        .scene
        .scene
        .constraints
        .iter()
        .position(|c| matches!(c, scene::Constraint::EndEffector { .. }))
        .unwrap();
    let text = s.scene_text().unwrap();
    assert!(s.apply(Command::ToggleType { index: e }).is_err());
    assert_eq!(s.scene_text().unwrap(), text);
    for _ in 0..3 {
        s.apply(Command::Undo).unwrap();
    }
    assert_eq!(s.scene_text().unwrap(), original);
}

#[test]
fn discrete_editing_on_the_worker_arrives_after_the_release_and_undoes() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/stretch.json");
    let mut s = EditorState::open(&path).unwrap();
    s.set_background(true);
    let original = s.scene_text().unwrap();
    let n = s.edited_points(0).len();
    let end = s.edited_points(0)[n - 1];
    s.apply(Command::BeginDrag {
        character: 0,
        frame: n - 1,
    })
    .unwrap();
    for k in 1..=10 {
        let t = end + DVec2::new(0.0, 0.1 * f64::from(k));
        s.apply(Command::DragTo { target: [t.x, t.y] }).unwrap();
    }
    s.apply(Command::EndDrag).unwrap();
    // The release returns at once with the continuous result; the steps come from the worker.
    assert_eq!(s.edited_points(0).len(), n);
    assert!(s.refining());
    let start = Instant::now();
    while s.refining() && start.elapsed().as_secs() < 120 {
        s.poll();
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(!s.refining(), "the workers did not report");
    let m = s.edited_points(0).len();
    assert!(m > n, "no steps inserted: {n} -> {m} frames");
    assert!((s.edited_points(0)[m - 1] - (end + DVec2::new(0.0, 1.0))).length() < 1e-6);
    s.apply(Command::Undo).unwrap();
    assert_eq!(s.scene_text().unwrap(), original);
}

#[test]
fn a_drag_that_stretches_a_walk_inserts_steps_and_undo_takes_them_out() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/stretch.json");
    let mut s = EditorState::open(&path).unwrap();
    assert!(s.discrete, "the scene enables discrete editing");
    let original = s.scene_text().unwrap();
    let n = s.edited_points(0).len();
    let end = s.edited_points(0)[n - 1];
    s.apply(Command::BeginDrag {
        character: 0,
        frame: n - 1,
    })
    .unwrap();
    for k in 1..=10 {
        let t = end + DVec2::new(0.0, 0.1 * f64::from(k));
        s.apply(Command::DragTo { target: [t.x, t.y] }).unwrap();
    }
    s.apply(Command::EndDrag).unwrap();
    let m = s.edited_points(0).len();
    assert!(m > n, "no steps inserted: {n} -> {m} frames");
    // The pin moved with the last frame and still holds.
    assert!((s.edited_points(0)[m - 1] - (end + DVec2::new(0.0, 1.0))).length() < 1e-6);
    s.apply(Command::Undo).unwrap();
    assert_eq!(s.edited_points(0).len(), n);
    assert_eq!(s.scene_text().unwrap(), original);
}

#[test]
fn unsaved_work_is_autosaved_and_restored() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/stretch.json");
    let text = std::fs::read_to_string(&src).unwrap().replace(
        "../clips/walk.bvh",
        &src.with_file_name("../clips/walk.bvh")
            .display()
            .to_string(),
    );
    let scene = dir.path().join("s.json");
    std::fs::write(&scene, &text).unwrap();
    let mut s = EditorState::open(&scene).unwrap();
    assert_eq!(
        s.autosave().unwrap(),
        None,
        "nothing to keep before a change"
    );
    s.apply(Command::SetPin {
        character: 0,
        frame: 60,
        target: [0.3, 3.0],
    })
    .unwrap();
    let rec = s.autosave().unwrap().unwrap();
    assert_ne!(
        rec.parent(),
        scene.parent(),
        "the recovery file is not beside the scene"
    );
    assert_eq!(EditorState::recovery_for(&scene), Some(rec.clone()));
    // A crash later: the next session restores the work, and saving removes the recovery file.
    let mut r = EditorState::restore_recovery(&scene).unwrap();
    assert_eq!(r.scene.scene.constraints, s.scene.scene.constraints);
    assert!(r.is_modified());
    r.save(None).unwrap();
    assert!(!rec.exists());
    assert_eq!(EditorState::recovery_for(&scene), None);
}

#[test]
fn save_as_into_another_folder_rewrites_clip_paths_and_goes_on_with_the_new_file() {
    // Issue 17: saved as `other/demo-saved.json`, the scene named its clips relative to the old
    // folder (`../clips/walk_start_stop.bvh`: no such file), and the window kept the old file, so
    // the next save or autosave went there.
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/demo.json");
    let mut s = EditorState::open(&src).unwrap();
    s.apply(Command::SetPin {
        character: 0,
        frame: 60,
        target: [0.3, 3.0],
    })
    .unwrap();
    assert!(s.is_modified());
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("other")).unwrap();
    let target = dir.path().join("other").join("demo-saved.json");
    assert_eq!(s.save(Some(&target)).unwrap(), target);
    let reopened = Scene::load(&target).unwrap_or_else(|e| panic!("the saved scene: {e}"));
    assert_eq!(reopened.scene.constraints, s.scene.scene.constraints);
    assert_eq!(s.path.as_deref(), Some(target.as_path()));
    assert!(!s.is_modified(), "saved: nothing unsaved");
    // The next change and save go to the new file; the original is untouched.
    let before = std::fs::read_to_string(&src).unwrap();
    s.apply(Command::SetPin {
        character: 0,
        frame: 60,
        target: [0.4, 3.0],
    })
    .unwrap();
    let rec = s.autosave().unwrap().unwrap();
    assert_ne!(
        rec.parent(),
        src.parent(),
        "no recovery file beside the scene"
    );
    assert_eq!(s.save(None).unwrap(), target);
    assert!(!rec.exists());
    assert_eq!(std::fs::read_to_string(&src).unwrap(), before);
    assert!(Scene::load(&target).is_ok());
}

#[test]
fn moving_a_character_turns_and_moves_its_path_pins_and_crate_and_undoes() {
    let mut s = demo();
    let original = s.scene_text().unwrap();
    let (p0, pin) = (s.edited_points(2)[0], s.edited_points(2)[120]);
    let crate_at = s.scene.scene.props[0].placement.position;
    s.apply(Command::Move {
        characters: vec![2],
        offset: [1.0, -2.0],
        turn_deg: 90.0,
        about: [p0.x, p0.y],
    })
    .unwrap();
    // Frame 0 moves by the offset; a quarter turn takes +X to -Z about it.
    let q0 = s.edited_points(2)[0];
    assert!(
        (q0 - p0 - DVec2::new(1.0, -2.0)).length() < 1e-6,
        "{p0} -> {q0}"
    );
    let d = pin - p0;
    let expected = p0 + DVec2::new(d.y, -d.x) + DVec2::new(1.0, -2.0);
    let q = s.edited_points(2)[120];
    assert!((q - expected).length() < 0.05, "{q} against {expected}");
    let c = s.scene.scene.props[0].placement.position;
    let dc = DVec2::from(crate_at) - p0;
    let ec = p0 + DVec2::new(dc.y, -dc.x) + DVec2::new(1.0, -2.0);
    assert!(
        (DVec2::from(c) - ec).length() < 1e-9,
        "the crate moves with C"
    );
    // A and B stay.
    assert!(
        s.scene.scene.characters[0]
            .placement
            .as_ref()
            .unwrap()
            .position
            == [0.0, 0.0]
    );
    s.apply(Command::Undo).unwrap();
    assert_eq!(s.scene_text().unwrap(), original);
    assert!(s.edited_points(2)[0].distance(p0) < 1e-9);
}

#[test]
fn linking_two_frames_holds_them_together_and_export_writes_every_file() {
    let mut s = demo();
    let n = s.scene.scene.constraints.len();
    s.apply(Command::Link {
        character: 2,
        frame: 150,
        other: 0,
        other_frame: 150,
    })
    .unwrap();
    assert_eq!(s.scene.scene.constraints.len(), n + 2);
    // Moving A's end moves C's linked frame with A's (it keeps its place in A's frame: same distance,
    // turned with A's path) and at the same moment.
    let (c0, a0) = (s.edited_points(2)[150], s.edited_points(0)[150]);
    let last = s.edited_points(0).len() - 1;
    let end = s.edited_points(0)[last];
    s.apply(Command::SetPin {
        character: 0,
        frame: last,
        target: [end.x + 1.0, end.y],
    })
    .unwrap();
    let (c1, a1) = (s.edited_points(2)[150], s.edited_points(0)[150]);
    assert!((a1 - a0).length() > 0.01, "A's frame 150 did not move");
    assert!(
        ((c1 - a1).length() - (c0 - a0).length()).abs() < 1e-6,
        "C drifted from A: {c0} {a0} -> {c1} {a1}"
    );
    assert!((s.times(2)[150] - s.times(0)[150]).abs() < 1e-6);
    assert!(
        s.apply(Command::Link {
            character: 1,
            frame: 0,
            other: 1,
            other_frame: 5
        })
        .is_err()
    );
    let dir = tempfile::tempdir().unwrap();
    let files = s.export(dir.path()).unwrap();
    assert_eq!(files.len(), 4);
    for f in &files {
        assert!(
            std::fs::metadata(f).unwrap().len() > 1000,
            "{}",
            f.display()
        );
    }
}

#[test]
fn importing_a_clip_adds_a_character_and_undo_removes_it() {
    let mut s = demo();
    let n = s.scene.characters.len();
    let clip = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/jog.bvh");
    s.apply(Command::Import {
        path: clip.clone(),
        position: [4.0, 0.0],
    })
    .unwrap();
    assert_eq!(s.scene.characters.len(), n + 1);
    assert_eq!(s.scene.characters[n].name, "jog");
    assert!((s.edited_points(n)[0] - DVec2::new(4.0, 0.0)).length() < 1e-9);
    assert_eq!(s.clips.len(), n + 1);
    s.apply(Command::Undo).unwrap();
    assert_eq!(s.scene.characters.len(), n);
    assert!(!s.is_modified());
    let missing = s.apply(Command::Import {
        path: clip.with_file_name("no-such.bvh"),
        position: [0.0, 0.0],
    });
    assert!(missing.unwrap_err().to_string().contains("no-such.bvh"));
}

#[test]
fn dragging_a_time_handle_retimes_the_character() {
    let mut s = demo();
    let f = 120;
    let t0 = s.times(2)[f];
    s.apply(Command::BeginTimeDrag {
        character: 2,
        frame: f,
    })
    .unwrap();
    for k in 1..=5 {
        s.apply(Command::TimeTo {
            time: t0 + 0.1 * f64::from(k),
        })
        .unwrap();
    }
    s.apply(Command::EndDrag).unwrap();
    assert!(
        (s.times(2)[f] - (t0 + 0.5)).abs() < 1e-6,
        "{} vs {}",
        s.times(2)[f],
        t0 + 0.5
    );
    s.apply(Command::Undo).unwrap();
    assert!((s.times(2)[f] - t0).abs() < 1e-9);
    assert!(!s.is_modified());
}

#[test]
fn annotating_a_slap_and_using_it_puts_the_partners_where_the_clip_says() {
    let dir = tempfile::tempdir().unwrap();
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    std::fs::create_dir_all(dir.path().join("scenes")).unwrap();
    std::fs::create_dir_all(dir.path().join("clips")).unwrap();
    std::fs::copy(
        assets.join("clips/high_five.bvh"),
        dir.path().join("clips/high_five.bvh"),
    )
    .unwrap();
    let scene = dir.path().join("scenes/high-five.json");
    std::fs::copy(assets.join("scenes/high-five.json"), &scene).unwrap();
    let mut s = EditorState::open(&scene).unwrap();
    // Mark A's slap (frame 75 of its clip) with B as the partner.
    s.apply(Command::Annotate {
        character: 0,
        frame: 75,
        name: "slap".into(),
        kind: motion_core::scene::annotation::EventKind::Slap,
        joints: vec!["RightHand".into()],
        prop: None,
        partner: Some(1),
    })
    .unwrap();
    let notes = motion_core::scene::annotation::ClipAnnotations::load(
        &dir.path().join("clips/high_five.events.json"),
    )
    .unwrap();
    let e = notes.event("slap").unwrap();
    assert_eq!(e.frame, 75);
    let p = e.partner.unwrap();
    // The scene placed B where the generated clip's own annotation says: 0.6 m ahead, 0.6 m right.
    assert!(
        (p.offset[0] - 0.6).abs() < 0.03 && (p.offset[1] + 0.6).abs() < 0.03,
        "{p:?}"
    );
    assert!((p.heading_deg.abs() - 180.0).abs() < 3.0, "{p:?}");
    // Drop the scene's own constraints between B and A, then rebuild them from the annotation.
    let before = s.scene.scene.constraints.len();
    let ours: Vec<usize> = (0..before)
        .rev()
        .filter(|&i| s.scene.scene.constraints[i].character() == "B")
        .collect();
    for i in ours {
        s.apply(Command::Delete { index: i }).unwrap();
    }
    let n = s.scene.scene.constraints.len();
    s.apply(Command::UseAnnotation {
        character: 1,
        event: "slap".into(),
        partner: Some((0, "slap".into())),
        prop: None,
    })
    .unwrap();
    let added = &s.scene.scene.constraints[n..];
    assert_eq!(added.len(), 4, "{added:?}");
    let scene::Constraint::RelativePosition {
        offset: Some(o), ..
    } = &added[0]
    else {
        panic!("{:?}", added[0]);
    };
    assert!(
        (o[0] - 0.6).abs() < 0.05 && (o[1] + 0.6).abs() < 0.05,
        "{o:?}"
    );
    // After refinement the two right hands meet at the slap.
    let t = s.times(0)[75];
    let (a, b) = (s.pose_at(0, t), s.pose_at(1, t));
    let hand = s.scene.characters[0].skeleton.find("RightHand").unwrap();
    let d = a[hand].translation.distance(b[hand].translation);
    assert!(d < 0.03, "hands {d} m apart");
    // A bad joint name is an error, nothing written.
    assert!(
        s.apply(Command::Annotate {
            character: 0,
            frame: 10,
            name: "x".into(),
            kind: motion_core::scene::annotation::EventKind::Contact,
            joints: vec!["Tail".into()],
            prop: None,
            partner: None,
        })
        .is_err()
    );
}

#[test]
fn duplicating_a_relay_group_copies_its_box_and_the_hands_on_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/relay.json");
    let mut s = EditorState::open(&path).unwrap();
    let original = s.scene_text().unwrap();
    let (n, props) = (s.scene.characters.len(), s.scene.scene.props.len());
    let effectors = |s: &EditorState, prop: &str| {
        s.scene
            .scene
            .constraints
            .iter()
            .filter(|c| {
                matches!(c, scene::Constraint::EndEffector { target: scene::EffectorTarget::Prop { prop: p, .. }, .. } if p == prop)
            })
            .count()
    };
    let on_box = effectors(&s, "box");
    // The six carriers (A to F) pass the box; the four who get in the way stay behind.
    s.apply(Command::Duplicate {
        characters: vec![0, 1, 2, 3, 4, 5],
        offset: [6.0, 0.0],
    })
    .unwrap();
    assert_eq!(s.scene.characters.len(), n + 6);
    assert_eq!(s.scene.scene.props.len(), props + 1);
    let copy = &s.scene.scene.props[props];
    assert_eq!(copy.name, "box 2");
    let original_box = &s.scene.scene.props[0];
    assert!((copy.placement.position[0] - original_box.placement.position[0] - 6.0).abs() < 1e-12);
    // Its carriers are the copies, in the same hand-overs.
    let carriers: Vec<&str> = copy
        .attachments
        .iter()
        .flat_map(|a| a.characters.iter().map(String::as_str))
        .collect();
    assert_eq!(carriers, ["A 2", "B 2", "C 2", "D 2", "E 2", "F 2"]);
    assert_eq!(effectors(&s, "box 2"), on_box);
    // The copied box rides in the copied hands, 6 m over.
    let t = s.scene.scene.props[0].attachments[1].pick_up + 1.0;
    let hands = |k: usize| s.hands_at(k, t).unwrap();
    let (a, b) = (hands(1), hands(n + 1));
    assert!(
        (b[0] - a[0] - glam::DVec3::new(6.0, 0.0, 0.0)).length() < 0.02,
        "{a:?} {b:?}"
    );
    // One undo takes it all back.
    s.apply(Command::Undo).unwrap();
    assert_eq!(s.scene_text().unwrap(), original);
}

#[test]
fn duplicating_the_walkers_copies_their_constraints_and_frames_can_be_moved() {
    let mut s = demo();
    let (n, m) = (s.scene.characters.len(), s.scene.scene.constraints.len());
    s.apply(Command::Duplicate {
        characters: vec![0, 1],
        offset: [0.0, -6.0],
    })
    .unwrap();
    assert_eq!(s.scene.characters.len(), n + 2);
    assert_eq!(s.scene.characters[n].name, "A 2");
    // A's and B's path constraints come along (C's and the end effectors do not).
    let copied = s.scene.scene.constraints.len() - m;
    assert_eq!(copied, 8, "{copied}");
    for (a, b) in [(0, n), (1, n + 1)] {
        let (pa, pb) = (s.edited_points(a), s.edited_points(b));
        let d = pb[pa.len() / 2] - pa[pa.len() / 2];
        // The copy moves like the original (to a millimetre: the solver regularises a larger system).
        assert!((d - DVec2::new(0.0, -6.0)).length() < 1e-2, "{d}");
    }
    // Move pin 0 (A, frame 0) to frame 5.
    s.apply(Command::SetFrame { index: 0, frame: 5 }).unwrap();
    assert!(matches!(
        s.scene.scene.constraints[0],
        scene::Constraint::PinPosition {
            frames: Frames::Instant { frame: 5 },
            ..
        }
    ));
    assert!(
        s.apply(Command::SetFrame {
            index: 0,
            frame: 99_999
        })
        .is_err()
    );
    s.apply(Command::Undo).unwrap();
    s.apply(Command::Undo).unwrap();
    assert!(!s.is_modified());
}

#[test]
fn a_range_link_and_hands_on_a_prop_add_their_constraints() {
    let mut s = demo();
    let m = s.scene.scene.constraints.len();
    s.apply(Command::LinkRange {
        character: 2,
        frames: [100, 160],
        other: 0,
        other_frame: 100,
        weight: 5.0,
    })
    .unwrap();
    assert_eq!(s.scene.scene.constraints.len(), m + 2);
    assert!(
        s.apply(Command::LinkRange {
            character: 2,
            frames: [160, 100],
            other: 0,
            other_frame: 100,
            weight: 5.0
        })
        .is_err()
    );
    let prop = s.scene.scene.props[0].name.clone();
    s.apply(Command::HandsOn {
        character: 2,
        frames: [0, 60],
        prop: prop.clone(),
    })
    .unwrap();
    assert_eq!(s.scene.scene.constraints.len(), m + 4);
    assert!(
        s.apply(Command::HandsOn {
            character: 2,
            frames: [0, 60],
            prop: "no such prop".into()
        })
        .unwrap_err()
        .to_string()
        .contains("no such prop")
    );
    s.apply(Command::Undo).unwrap();
    s.apply(Command::Undo).unwrap();
    assert!(!s.is_modified());
}

#[test]
fn background_refinement_arrives_and_the_latest_request_wins() {
    let mut s = demo();
    s.set_background(true);
    let last = s.edited_points(0).len() - 1;
    let end = s.edited_points(0)[last];
    for k in 1..=3 {
        s.apply(Command::SetPin {
            character: 0,
            frame: last,
            target: [end.x + 0.2 * f64::from(k), end.y],
        })
        .unwrap();
    }
    assert!(s.refining());
    let start = Instant::now();
    while s.refining() && start.elapsed().as_secs() < 60 {
        s.poll();
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(!s.refining());
    // The same clips as refining in place.
    let shown = s.clips.clone();
    s.set_background(false);
    s.refine();
    assert_eq!(shown, s.clips);
}

#[test]
fn turning_a_direction_pin_turns_the_path_and_hands_meet() {
    let mut s = demo();
    let f = 150;
    let p = s.edited_points(0).to_vec();
    s.apply(Command::BeginDirectionDrag {
        character: 0,
        frame: f,
    })
    .unwrap();
    let t = p[f + 1] - p[f - 1];
    let turned = DVec2::new(t.x * 0.8 - t.y * 0.6, t.x * 0.6 + t.y * 0.8);
    s.apply(Command::DirectionTo {
        direction: [turned.x, turned.y],
    })
    .unwrap();
    s.apply(Command::EndDrag).unwrap();
    let q = s.edited_points(0);
    let now = q[f + 1] - q[f - 1];
    let angle = now.angle_to(turned).abs();
    assert!(angle < 1e-6, "tangent off by {angle} rad");
    assert!(
        s.apply(Command::DirectionTo {
            direction: [0.0, 0.0]
        })
        .is_err()
    );
    let m = s.scene.scene.constraints.len();
    s.apply(Command::HandToHand {
        character: 1,
        frames: [200, 230],
        other: 0,
        right: true,
    })
    .unwrap();
    assert_eq!(s.scene.scene.constraints.len(), m + 1);
}

#[test]
fn the_root_alone_matches_the_root_of_the_full_pose() {
    let mut s = demo();
    for t in [0.0, 1.37, 4.5, 8.9] {
        for k in 0..s.scene.characters.len() {
            let (a, b) = (s.root_at(k, t), s.pose_at(k, t)[0]);
            assert!(
                (a.translation - b.translation).length() < 1e-9,
                "{k} at {t}"
            );
        }
    }
    // Mid-drag the roots ride the edited path in both.
    let last = s.edited_points(0).len() - 1;
    let end = s.edited_points(0)[last];
    s.apply(Command::BeginDrag {
        character: 0,
        frame: last,
    })
    .unwrap();
    s.apply(Command::DragTo {
        target: [end.x + 0.5, end.y],
    })
    .unwrap();
    let t = s.times(0)[last];
    assert!((s.root_at(0, t).translation - s.pose_at(0, t)[0].translation).length() < 1e-9);
}

#[test]
fn bad_commands_are_errors_and_change_nothing() {
    let mut s = demo();
    let text = s.scene_text().unwrap();
    assert!(s.apply(Command::Delete { index: 999 }).is_err());
    assert!(
        s.apply(Command::SetPin {
            character: 0,
            frame: 100_000,
            target: [0.0, 0.0]
        })
        .is_err()
    );
    assert!(
        s.apply(Command::SetWeight {
            index: 0,
            weight: f64::NAN
        })
        .is_err()
    );
    assert!(s.apply(Command::DragTo { target: [1.0, 1.0] }).is_err());
    assert!(s.status.message.is_some());
    assert_eq!(s.scene_text().unwrap(), text);
}
