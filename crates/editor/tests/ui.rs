//! The editor driven through its real UI (`egui_kittest`, AccessKit, a wgpu device: lavapipe or llvmpipe
//! on machines without a GPU): open the demo, play, drag a path handle, see the partner follow, undo.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use troupe_editor::app::TroupeApp;
use troupe_editor::state::EditorState;

fn demo() -> TroupeApp {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/demo.json");
    TroupeApp::new(EditorState::open(&path).unwrap())
}

fn harness() -> Harness<'static, TroupeApp> {
    harness_on(demo())
}

/// A 1280×800 window on the software wgpu device, showing `app`.
fn harness_on(app: TroupeApp) -> Harness<'static, TroupeApp> {
    Harness::builder()
        .with_size((1280.0, 800.0))
        .wgpu()
        .build_eframe(move |_cc| app)
}

/// Renders the window and keeps the picture as `target/tmp/ui/NAME` (to look at).
fn screenshot(h: &mut Harness<'static, TroupeApp>, name: &str) -> image::RgbaImage {
    let image = h.render().unwrap();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("ui");
    std::fs::create_dir_all(&dir).unwrap();
    image.save(dir.join(name)).unwrap();
    image
}

/// Steps the UI until the background refinement has reported (at most a minute), then lets it settle.
fn settle(h: &mut Harness<'static, TroupeApp>) {
    let start = std::time::Instant::now();
    while (h.state().state.refining() || start.elapsed().as_millis() < 20)
        && start.elapsed().as_secs() < 60
    {
        h.step();
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    h.run();
}

/// Mean absolute difference of a rectangle of two images (0–255).
fn region_difference(a: &image::RgbaImage, b: &image::RgbaImage) -> f64 {
    let mut sum = 0u64;
    let mut n = 0u64;
    for (pa, pb) in a.pixels().zip(b.pixels()) {
        for c in 0..3 {
            sum += u64::from(pa[c].abs_diff(pb[c]));
        }
        n += 3;
    }
    sum as f64 / n.max(1) as f64
}

#[test]
fn dragging_a_path_handle_moves_the_partner_and_undo_restores_it() {
    let mut h = harness();
    settle(&mut h);
    let before = screenshot(&mut h, "editor_demo.png");
    // The viewport shows something: not one flat colour.
    let first = before.get_pixel(0, 0).0;
    assert!(before.pixels().any(|p| p.0 != first));

    // A's last frame; B is held relative to A at its own last frame (constraint 2 of the demo).
    let a_end = h.state().state.edited_points(0).len() - 1;
    let b_end = h.state().state.edited_points(1).len() - 1;
    let a0 = h.state().state.edited_points(0)[a_end];
    let b0 = h.state().state.edited_points(1)[b_end];
    let start = h.state().screen_of(0, a_end).unwrap();
    h.hover_at(start);
    settle(&mut h);
    h.drag_at(start);
    settle(&mut h);
    for k in 1..=8 {
        h.hover_at(start + egui::vec2(10.0 * k as f32, 0.0));
        settle(&mut h);
    }
    h.drop_at(start + egui::vec2(80.0, 0.0));
    settle(&mut h);
    let a1 = h.state().state.edited_points(0)[a_end];
    let b1 = h.state().state.edited_points(1)[b_end];
    assert!(
        (a1 - a0).length() > 0.2,
        "A's end did not follow the drag: {a0} -> {a1}"
    );
    assert!((b1 - b0).length() > 0.2, "B did not follow A: {b0} -> {b1}");
    assert!(h.state().state.is_modified());
    let after = screenshot(&mut h, "editor_dragged.png");
    assert!(
        region_difference(&before, &after) > 0.05,
        "the picture did not change"
    );

    // Undo through the button: both paths come back, the scene is as opened.
    h.get_by_label("Undo").click();
    settle(&mut h);
    assert!((h.state().state.edited_points(0)[a_end] - a0).length() < 1e-9);
    assert!((h.state().state.edited_points(1)[b_end] - b0).length() < 1e-9);
    assert!(!h.state().state.is_modified());
}

#[test]
fn play_advances_the_playhead_and_pause_stops_it() {
    let mut h = harness();
    settle(&mut h);
    h.get_by_label("Play").click();
    for _ in 0..10 {
        h.step();
    }
    let t = h.state().state.playhead;
    assert!(h.state().state.playing);
    assert!(t > 0.0, "playhead {t}");
    h.get_by_label("Pause").click();
    settle(&mut h);
    let t1 = h.state().state.playhead;
    for _ in 0..5 {
        h.step();
    }
    assert!((h.state().state.playhead - t1).abs() < 1e-12);
}

/// Issue 17: playback ran slower than real time (5 s of wall clock played 1.6 s of the demo) because it
/// advanced a fixed step per frame. It must follow the input clock: the same stretch of wall time plays
/// the same stretch of scene time however many frames it is drawn in.
#[test]
fn playback_advances_by_wall_time_whatever_the_frame_rate() {
    let mut played = Vec::new();
    for (fps, frames) in [(4.0, 6), (20.0, 30)] {
        let mut h = harness();
        settle(&mut h);
        let mut now = 100.0;
        h.input_mut().time = Some(now);
        h.step();
        h.get_by_label("Play").click();
        h.step(); // the click starts playback
        h.step(); // the first frame playing reads the clock
        let t0 = h.state().state.playhead;
        assert!(h.state().state.playing);
        for _ in 0..frames {
            now += 1.0 / fps;
            h.input_mut().time = Some(now);
            h.step();
        }
        let t1 = h.state().state.playhead;
        played.push(t1 - t0);
    }
    // 6 frames at 4 fps and 30 at 20 fps are both 1.5 s of wall time: 1.5 s of the scene at speed 1.
    for p in &played {
        assert!(
            (p - 1.5).abs() < 1e-6,
            "played {played:?} s in 1.5 s of wall time"
        );
    }
}

#[test]
fn stretching_a_walk_in_the_viewport_inserts_steps_shown_on_its_timeline() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/stretch.json");
    let mut h = harness_on(TroupeApp::new(EditorState::open(&path).unwrap()));
    settle(&mut h);
    let n = h.state().state.edited_points(0).len();
    let start = h.state().screen_of(0, n - 1).unwrap();
    // Pull the end further along the walk: 2 m further on the ground.
    let p = h.state().state.edited_points(0)[n - 1];
    let far = {
        let app = h.state();
        let rect = app.viewport_rect.unwrap();
        let size = [rect.width(), rect.height()];
        let vp = app.camera.view_proj(size[0] / size[1]);
        let s = troupe_editor::view::project(
            &vp,
            glam::Vec3::new(p.x as f32, 0.02, p.y as f32 + 2.0),
            size,
        )
        .unwrap();
        egui::pos2(rect.left() + s[0], rect.top() + s[1])
    };
    h.hover_at(start);
    settle(&mut h);
    h.drag_at(start);
    settle(&mut h);
    for k in 1..=10 {
        h.hover_at(start + (far - start) * (k as f32 / 10.0));
        settle(&mut h);
    }
    h.drop_at(far);
    settle(&mut h);
    let m = h.state().state.edited_points(0).len();
    assert!(m > n, "no steps inserted ({n} -> {m} frames)");
    assert!(h.state().state.scene.scene.characters[0].segments.len() > 1);
    screenshot(&mut h, "editor_stretch.png");
}

#[test]
fn shift_dragging_on_a_timeline_adds_a_time_zone_for_discrete_editing() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/stretch.json");
    let mut h = harness_on(TroupeApp::new(EditorState::open(&path).unwrap()));
    settle(&mut h);
    let rect = h.state().timeline_rect.unwrap();
    let end = h.state().state.end_time();
    let (p0, p1) = (
        egui::pos2(rect.left() + rect.width() * 0.25, rect.center().y),
        egui::pos2(rect.left() + rect.width() * 0.5, rect.center().y),
    );
    let shift = egui::Modifiers::SHIFT;
    h.event(egui::Event::ModifiersChanged(shift));
    h.hover_at(p0);
    settle(&mut h);
    h.event(egui::Event::PointerButton {
        pos: p0,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: shift,
    });
    settle(&mut h);
    for k in 1..=5 {
        h.hover_at(p0 + (p1 - p0) * (k as f32 / 5.0));
        settle(&mut h);
    }
    h.event(egui::Event::PointerButton {
        pos: p1,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: shift,
    });
    settle(&mut h);
    h.event(egui::Event::ModifiersChanged(egui::Modifiers::NONE));
    settle(&mut h);
    let zones = h.state().state.scene.scene.discrete.time_zones.clone();
    assert_eq!(zones.len(), 1, "{zones:?}");
    assert!((zones[0][0] - 0.25 * end).abs() < 0.1 * end, "{zones:?}");
    assert!((zones[0][1] - 0.5 * end).abs() < 0.1 * end, "{zones:?}");
    assert!(
        h.state().state.is_modified(),
        "a new zone is a change to save"
    );
}

#[test]
fn an_edit_beyond_the_source_shows_a_warning_in_the_status_bar() {
    // Issue 13: a walk pulled to twice its length in the same time runs at 2.6 m/s (the clip walks at
    // 1.3): the status bar says so once the bodies are refined.
    let dir = tempfile::tempdir().unwrap();
    let clip = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/walk.bvh");
    let scene = serde_json::json!({
        "version": 1,
        "characters": [{"name": "walker", "segments": [{"clip": clip.to_string_lossy()}]}],
        "constraints": [
            {"type": "pin_position", "character": "walker", "frame": 0, "target": [0.0, 0.0], "hard": true},
            {"type": "pin_position", "character": "walker", "frame": 120, "target": [0.0, 10.4], "hard": true}
        ]
    });
    let path = dir.path().join("far.json");
    std::fs::write(&path, serde_json::to_string(&scene).unwrap()).unwrap();
    let state = EditorState::open(&path).unwrap();
    let mut h = harness_on(TroupeApp::new(state));
    settle(&mut h);
    let warnings = h.state().state.status.warnings.clone();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("walker") && w.contains("m/s")),
        "{warnings:?}"
    );
    // In the status bar and in the problems panel.
    assert_eq!(
        h.query_all_by_label_contains("beyond the source's").count(),
        2
    );
    h.get_by_label_contains("Beyond the source's range");
    screenshot(&mut h, "editor_warning.png");
}

#[test]
fn quick_ctrl_z_presses_within_one_frame_each_undo_and_ctrl_y_redoes() {
    // Issue 17: at a low frame rate a quick Ctrl+Z is pressed and released between two frames, and
    // the modifiers read at the frame's end said Ctrl was up: the press was lost. Ctrl+Y was unbound.
    let mut h = harness();
    settle(&mut h);
    let start = h.state().state.edited_points(0)[60];
    for k in 1..=2 {
        h.state_mut()
            .state
            .apply(troupe_editor::state::Command::SetPin {
                character: 0,
                frame: 60,
                target: [start.x + 0.2 * f64::from(k), start.y],
            })
            .unwrap();
    }
    settle(&mut h);
    assert!((h.state().state.edited_points(0)[60] - start).length() > 0.3);
    // Two presses, each down and up again, before the next frame.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    settle(&mut h);
    assert!(
        (h.state().state.edited_points(0)[60] - start).length() < 1e-9,
        "both presses undone"
    );
    assert!(!h.state().state.is_modified());
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Y);
    settle(&mut h);
    assert!(h.state().state.is_modified(), "Ctrl+Y redoes");
}

#[test]
fn closing_with_unsaved_changes_asks_first() {
    // Issue 17: the window closed with unsaved work and no question.
    let mut h = harness();
    settle(&mut h);
    let close = |h: &mut Harness<'static, TroupeApp>| {
        h.input_mut()
            .viewports
            .entry(egui::ViewportId::ROOT)
            .or_default()
            .events
            .push(egui::ViewportEvent::Close);
        h.step();
        h.run();
    };
    // Nothing unsaved: no question.
    close(&mut h);
    assert!(!h.state().closing);
    let start = h.state().state.edited_points(0)[60];
    h.state_mut()
        .state
        .apply(troupe_editor::state::Command::SetPin {
            character: 0,
            frame: 60,
            target: [start.x + 0.3, start.y],
        })
        .unwrap();
    settle(&mut h);
    close(&mut h);
    assert!(h.state().closing, "closing with unsaved changes asks");
    h.get_by_label("Close without saving");
    h.get_by_label("Cancel").click();
    h.run();
    assert!(!h.state().closing, "cancel keeps the window and the work");
    assert!(h.state().state.is_modified());
}

#[test]
fn a_timeline_of_many_characters_scrolls_and_keeps_its_controls() {
    // Issue 17: with 78 characters the timeline's tracks overflowed its panel, and the play / loop /
    // speed row and the first tracks could not be reached. Sixty walkers here (1 080 px of tracks).
    let dir = tempfile::tempdir().unwrap();
    let clip = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/walk.bvh");
    let characters: Vec<serde_json::Value> = (0..60)
        .map(|k| {
            serde_json::json!({
                "name": format!("w{k:02}"),
                "segments": [{"clip": clip.to_string_lossy()}],
                "placement": {"position": [f64::from(k % 10) * 0.8, f64::from(k / 10) * 1.5], "heading_deg": 0}
            })
        })
        .collect();
    let scene = serde_json::json!({"version": 1, "characters": characters, "constraints": []});
    let path = dir.path().join("crowd.json");
    std::fs::write(&path, serde_json::to_string(&scene).unwrap()).unwrap();
    let state = EditorState::open(&path).unwrap();
    let mut h = harness_on(TroupeApp::new(state));
    settle(&mut h);
    let screen = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(1280.0, 800.0));
    let play = h.get_by_label("Play").rect();
    assert!(screen.contains_rect(play), "the Play button at {play:?}");
    let timeline = h.state().timeline_rect.unwrap();
    println!("play {play:?}, tracks {timeline:?}");
    assert!(
        timeline.height() > 60.0 * 18.0,
        "every track is laid out: {timeline:?}"
    );
    h.get_by_label("Play").click();
    h.step();
    h.step();
    assert!(h.state().state.playing, "the Play button works");
    screenshot(&mut h, "editor_crowd_timeline.png");
}

#[test]
fn dragging_where_a_character_stands_still_takes_its_pinned_frame() {
    // Issue 17: on the relay, A stands still around its pinned hand-over frame 354; a press there
    // picked the first still frame (308 in the build, 327 here), the drag put a second pin on the stand and failed with
    // a conflict, leaving the pin behind. It must take the frame that is already pinned.
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/relay.json");
    let mut state = EditorState::open(&path).unwrap();
    // This is about what a press picks; discrete editing after the drags (on the relay of ten, the
    // second drag stretches A's walk against its handles enough to insert a step, which renumbers
    // its frames) is tested on its own.
    state.discrete = false;
    let pins = state.scene.scene.constraints.len();
    let mut h = harness_on(TroupeApp::new(state));
    settle(&mut h);
    let a = h.state().state.edited_points(0).to_vec();
    // The frames standing on A's pinned spot: the first is well before the pinned one.
    let still: Vec<usize> = (1..a.len())
        .filter(|&f| a[f].distance(a[354]) < 0.02)
        .collect();
    assert!(
        still.len() > 20 && still[0] + 20 < 354,
        "A stands still: {still:?}"
    );
    // A press where a user would: the middle of the cluster the stand draws on screen.
    let on_screen: Vec<egui::Pos2> = still
        .iter()
        .filter_map(|&f| h.state().screen_of(0, f))
        .collect();
    let start = on_screen.iter().fold(egui::Pos2::ZERO, |c, p| {
        c + p.to_vec2() / on_screen.len() as f32
    });
    h.hover_at(start);
    settle(&mut h);
    h.drag_at(start);
    settle(&mut h);
    for k in 1..=4 {
        h.hover_at(start + egui::vec2(5.0 * k as f32, 0.0));
        settle(&mut h);
    }
    h.drop_at(start + egui::vec2(20.0, 0.0));
    settle(&mut h);
    let sel = h.state().state.selection.unwrap();
    assert_eq!(
        (sel.character, sel.frame),
        (0, 354),
        "the pinned frame is taken"
    );
    assert_eq!(
        h.state().state.scene.scene.constraints.len(),
        pins,
        "no pin is added: {:?}",
        h.state().state.status.message
    );
    assert!(
        h.state().state.edited_points(0)[354].distance(a[354]) > 0.05,
        "the pin moved"
    );

    // With the playhead on a frame of the stand, a click picks that frame (the pose on screen), and a
    // drag from it moves the stand's pin: no second pin, no conflict.
    let f = still[5];
    let t = h.state().state.times(0)[f];
    h.state_mut()
        .state
        .apply(troupe_editor::state::Command::Seek(t))
        .unwrap();
    settle(&mut h);
    let on_screen: Vec<egui::Pos2> = still
        .iter()
        .filter_map(|&g| h.state().screen_of(0, g))
        .collect();
    let centre = on_screen.iter().fold(egui::Pos2::ZERO, |c, p| {
        c + p.to_vec2() / on_screen.len() as f32
    });
    h.hover_at(centre);
    settle(&mut h);
    h.drag_at(centre);
    h.drop_at(centre);
    settle(&mut h);
    let sel = h.state().state.selection.unwrap();
    assert_eq!(
        (sel.character, sel.frame),
        (0, f),
        "the frame at the playhead is picked"
    );
    let moved = h.state().state.edited_points(0)[354];
    h.drag_at(centre);
    settle(&mut h);
    for k in 1..=4 {
        h.hover_at(centre + egui::vec2(0.0, 5.0 * k as f32));
        settle(&mut h);
    }
    h.drop_at(centre + egui::vec2(0.0, 20.0));
    settle(&mut h);
    assert_eq!(
        h.state().state.scene.scene.constraints.len(),
        pins,
        "no second pin on the stand: {:?}",
        h.state().state.status.message
    );
    assert!(
        h.state().state.status.message.is_none(),
        "{:?}",
        h.state().state.status.message
    );
    assert!(
        h.state().state.edited_points(0)[354].distance(moved) > 0.05,
        "the stand moved"
    );
}

#[test]
fn f1_lists_every_binding_and_the_readme_lists_them_too() {
    // Issue 17: the bindings lived in a source comment only.
    let mut h = harness();
    settle(&mut h);
    h.key_press(egui::Key::F1);
    h.step();
    h.step();
    assert!(h.state().help, "F1 opens the help");
    h.get_by_label("Keys and mouse");
    for (keys, action) in troupe_editor::app::BINDINGS {
        h.get_by_label(keys);
        h.get_by_label(action);
    }
    for _ in 0..4 {
        h.step();
    }
    screenshot(&mut h, "editor_help.png");
    h.key_press(egui::Key::F1);
    h.step();
    assert!(!h.state().help, "F1 again closes it");
    let readme = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"),
    )
    .unwrap();
    for (keys, action) in troupe_editor::app::BINDINGS {
        assert!(
            readme.contains(&format!("| {keys} | {action} |")),
            "README lacks the binding {keys}: {action}"
        );
    }
}

/// A click at `pos` with `modifiers` held (Shift-click, Ctrl-click).
fn click_with(h: &mut Harness<'static, TroupeApp>, pos: egui::Pos2, modifiers: egui::Modifiers) {
    h.hover_at(pos);
    h.step();
    h.input_mut()
        .events
        .push(egui::Event::ModifiersChanged(modifiers));
    for pressed in [true, false] {
        h.input_mut().events.push(egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers,
        });
        h.step();
    }
    h.input_mut()
        .events
        .push(egui::Event::ModifiersChanged(egui::Modifiers::NONE));
    h.step();
}

#[test]
fn shift_click_linking_keeps_the_carried_crate_in_the_carriers_hands() {
    // Issue 17: selecting A at frame 135 and Shift-clicking C's frame 30 holds C there and synchronises
    // it with A, which delays and slows C by seconds; the crate's put-down stayed at 8.5 s, so it was
    // left in mid-air while C walked on reaching back for it. The put-down follows C's frames now.
    let mut h = harness();
    settle(&mut h);
    let n = h.state().state.scene.scene.constraints.len();
    let a = h.state().screen_of(0, 135).unwrap();
    click_with(&mut h, a, egui::Modifiers::NONE);
    settle(&mut h);
    let sel = h.state().state.selection.unwrap();
    assert!(
        sel.character == 0 && sel.frame.abs_diff(135) <= 2,
        "{sel:?}"
    );
    let c = h.state().screen_of(2, 30).unwrap();
    click_with(&mut h, c, egui::Modifiers::SHIFT);
    settle(&mut h);
    let s = &h.state().state;
    assert_eq!(
        s.scene.scene.constraints.len(),
        n + 2,
        "{:?}",
        s.status.message
    );
    let times = s.times(2).to_vec();
    let (t0, t1) = (times[0], *times.last().unwrap());
    assert!(t1 > 10.0, "C is retimed: ends at {t1}");
    let attachment = &s.scene.scene.props[0].attachments[0];
    assert!(
        (attachment.put_down - (t1 - 0.03)).abs() < 0.05,
        "the put-down follows C's frames: {} against C's end {t1}",
        attachment.put_down
    );
    // Over C's whole motion the crate stays between C's hands, in front of C.
    let root_at = |k: usize, t: f64| s.root_at(k, t);
    let hands_at = |k: usize, t: f64| s.hands_at(k, t);
    let motion = motion_core::scene::props::PropMotion::new(
        &s.scene.scene.props[0],
        &s.scene,
        &root_at,
        &hands_at,
    );
    let mut worst = 0.0f64;
    let steps = 200;
    for i in 0..=steps {
        let t = t0 + (t1 - t0) * f64::from(i) / f64::from(steps);
        let centre = motion.pose(t, &root_at, &hands_at).translation;
        let [l, r] = s.hands_at(2, t).unwrap();
        worst = worst.max(centre.distance(0.5 * (l + r)));
        let root = s.root_at(2, t);
        let ahead = root
            .transform_vector3(glam::DVec3::Z)
            .dot(centre - root.translation);
        assert!(ahead > 0.0, "the crate is behind C at {t:.2} s");
    }
    assert!(worst < 0.35, "the crate leaves C's hands by {worst:.2} m");
}

#[test]
fn clicking_a_body_picks_the_character_and_its_gizmo_moves_it_in_one_undo_step() {
    let mut h = harness();
    settle(&mut h);
    // C's body: its pelvis on screen at the playhead.
    let app = h.state();
    let rect = app.viewport_rect.unwrap();
    let size = [rect.width(), rect.height()];
    let vp = app.camera.view_proj(size[0] / size[1]);
    let pelvis = app.state.pose_at(2, app.state.playhead)[0]
        .translation
        .as_vec3();
    let s = troupe_editor::view::project(&vp, pelvis, size).unwrap();
    let body = egui::pos2(rect.left() + s[0], rect.top() + s[1]);
    let before = app.state.edited_points(2).to_vec();
    click_with(&mut h, body, egui::Modifiers::NONE);
    settle(&mut h);
    assert_eq!(h.state().picked, vec![2], "the click picks C");
    assert_eq!(h.state().state.selection.map(|s| s.character), Some(2));
    let (centre, _) = h.state().gizmo().unwrap();
    // Drag the gizmo's centre 60 px to the right: C moves on the ground, partners stay.
    let rect = h.state().viewport_rect.unwrap();
    let vp = h.state().camera.view_proj(rect.width() / rect.height());
    let c = troupe_editor::view::project(
        &vp,
        glam::Vec3::new(centre.x as f32, 0.0, centre.y as f32),
        [rect.width(), rect.height()],
    )
    .unwrap();
    let start = egui::pos2(rect.left() + c[0], rect.top() + c[1]);
    let a_before = h.state().state.edited_points(0).to_vec();
    h.hover_at(start);
    h.step();
    h.drag_at(start);
    h.step();
    for k in 1..=6 {
        h.hover_at(start + egui::vec2(10.0 * k as f32, 0.0));
        h.step();
    }
    h.drop_at(start + egui::vec2(60.0, 0.0));
    settle(&mut h);
    let after = h.state().state.edited_points(2).to_vec();
    let moved = after[0].distance(before[0]);
    assert!(
        moved > 0.2,
        "C moved {moved} m: {:?}",
        h.state().state.status.message
    );
    assert!(
        h.state().state.edited_points(0)[0].distance(a_before[0]) < 1e-9,
        "A stays"
    );
    h.state_mut()
        .state
        .apply(troupe_editor::state::Command::Undo)
        .unwrap();
    assert!(h.state().state.edited_points(2)[0].distance(before[0]) < 1e-9);
}

#[test]
fn arrow_keys_step_one_frame_and_the_frame_field_shows_it() {
    let mut h = harness();
    settle(&mut h);
    let rate = h.state().state.scene.scene.frame_rate;
    h.key_press(egui::Key::ArrowRight);
    h.step();
    h.key_press(egui::Key::ArrowRight);
    h.step();
    assert!((h.state().state.playhead - 2.0 / rate).abs() < 1e-9);
    h.key_press_modifiers(egui::Modifiers::SHIFT, egui::Key::ArrowRight);
    h.step();
    assert!((h.state().state.playhead - 12.0 / rate).abs() < 1e-9);
    h.key_press(egui::Key::ArrowLeft);
    h.step();
    assert!((h.state().state.playhead - 11.0 / rate).abs() < 1e-9);
    h.key_press(egui::Key::End);
    h.step();
    assert!((h.state().state.playhead - h.state().state.end_time()).abs() < 1e-9);
    // A play range: playback loops inside it.
    h.state_mut().state.play_range = Some([1.0, 1.5]);
    h.key_press(egui::Key::Home);
    h.step();
    assert!((h.state().state.playhead - 1.0).abs() < 1e-9);
    h.state_mut().state.playing = true;
    h.state_mut().state.tick(0.7);
    let t = h.state().state.playhead;
    assert!((t - 1.2).abs() < 1e-9, "looped inside the range: {t}");
}

#[test]
fn a_conflict_lists_its_constraints_in_the_problems_panel_and_the_outliner_filters() {
    // The relay: A stands still around its pinned hand-over frame 354; a hard pin on another frame
    // of the stand, a metre away, contradicts it.
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/relay.json");
    let state = EditorState::open(&path).unwrap();
    let mut h = harness_on(TroupeApp::new(state));
    settle(&mut h);
    let a = h.state().state.edited_points(0).to_vec();
    let other = (300..354).find(|&f| a[f].distance(a[354]) < 0.02).unwrap();
    let r = h
        .state_mut()
        .state
        .apply(troupe_editor::state::Command::SetPin {
            character: 0,
            frame: other,
            target: [a[354].x + 1.0, a[354].y],
        });
    assert!(r.is_err(), "a second pin on the stand conflicts");
    settle(&mut h);
    let (message, faults) = h.state().fault.clone().expect("the problems panel is up");
    assert!(!faults.is_empty(), "{message}");
    let pinned = h
        .state()
        .state
        .scene
        .scene
        .constraints
        .iter()
        .position(|c| {
            matches!(c, motion_core::scene::Constraint::PinPosition { character, frames: motion_core::solver::constraints::Frames::Instant { frame: 354 }, .. } if character == "A")
        })
        .unwrap();
    assert!(faults.contains(&pinned), "{message}: {faults:?}");
    assert_eq!(h.state().highlighted, faults, "the viewport points at them");
    h.get_by_label_contains("The last change failed");
    // The outliner lists the pin as a row; its filter keeps only what matches.
    let row = |h: &Harness<'static, TroupeApp>, i: usize| {
        let c = &h.state().state.scene.scene.constraints[i];
        format!(
            "{i}: {}",
            motion_core::solver::solve_format::describe_constraint(c).replace('\u{2194}', "<->")
        )
    };
    let label = row(&h, pinned);
    h.state_mut().filter = "pin_position".into();
    settle(&mut h);
    assert!(h.query_by_label(&label).is_some(), "no row {label}");
    let other = (0..h.state().state.scene.scene.constraints.len())
        .find(|&i| i != pinned && !row(&h, i).contains("pin_position A @354"))
        .unwrap();
    let other_label = row(&h, other);
    h.state_mut().filter = String::new();
    h.state_mut().filter = other_label[other_label.find(": ").unwrap() + 2..].to_owned();
    settle(&mut h);
    assert!(
        h.query_by_label(&other_label).is_some(),
        "no row {other_label}"
    );
    h.state_mut().filter = "pin_position A @354".into();
    settle(&mut h);
    assert!(h.query_by_label(&label).is_some(), "no row {label}");
    assert!(
        h.query_by_label(&other_label).is_none(),
        "{other_label} is filtered out"
    );
    screenshot(&mut h, "problems.png");
}
