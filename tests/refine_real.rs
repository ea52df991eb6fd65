//! Full-body refinement on real walks (issue 4): planted feet after a 90° bend and a 30% stretch.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::{DMat2, DVec2};
use motion_core::Clip;
use motion_core::body::contact::ContactOptions;
use motion_core::body::path::{PathOptions, RootPath};
use motion_core::body::refine::refine_feet;
use motion_core::body::skeleton::Skeleton;
use motion_core::io::bvh::{self, BvhOptions};
use motion_core::solver::constraints::{Constraint, Frames, Strength};
use motion_core::solver::edit::PathEditor;
use motion_core::solver::laplacian::{Options, PathSpec};

const H: f64 = 1.0 / 30.0;

fn pin(frame: usize, target: DVec2) -> Constraint {
    Constraint::PinPosition {
        character: 0,
        frames: Frames::Instant { frame },
        target,
        strength: Strength::hard(),
    }
}

/// Edits the clip's path under `constraints(points)` and returns the edited clip (no refinement).
fn edit(skel: &Skeleton, clip: &Clip, constraints: impl Fn(&[DVec2]) -> Vec<Constraint>) -> Clip {
    let rp = RootPath::extract(skel, clip, &PathOptions::default());
    let spec = PathSpec {
        facings: Some(rp.facings.clone()),
        ..PathSpec::new(rp.points.clone(), clip.frame_time())
    };
    let ed = PathEditor::new(vec![spec], constraints(&rp.points), Options::default()).unwrap();
    let out = &ed.result().paths[0];
    motion_core::scene::reconstruct::with_roots(
        clip,
        &rp.recompose_with(&out.points, &out.flipped, &out.rigid_rotation),
    )
}

fn walks() -> Vec<(String, Skeleton, Clip)> {
    let mut v = Vec::new();
    if let Some(dir) = troupe::shared_dir() {
        for f in [
            "cmu_02_01_walk.bvh",
            "cmu_16_11_walk_veer_left.bvh",
            "bandai1_walk_normal_001.bvh",
            "cmu_iclone_07_01_walk.bvh",
        ] {
            let imp = bvh::read_file(&dir.join("mocap").join(f), &BvhOptions::default()).unwrap();
            v.push((f.to_owned(), imp.skeleton, imp.clip.resampled(H).unwrap()));
        }
    }
    let imp = bvh::read_file(
        &troupe::workspace_root().join("assets/clips/walk.bvh"),
        &BvhOptions::default(),
    )
    .unwrap();
    v.push(("assets walk.bvh".into(), imp.skeleton, imp.clip));
    v
}

#[test]
fn refined_feet_slide_no_more_than_the_source_under_a_bend_and_a_stretch() {
    for (name, skel, clip) in walks() {
        let n = clip.frame_count();
        let (mid, last) = (n / 2, n - 1);
        let bend = |p: &[DVec2]| {
            vec![
                pin(0, p[0]),
                pin(mid, p[mid]),
                pin(
                    last,
                    p[mid] + DMat2::from_angle(std::f64::consts::FRAC_PI_2) * (p[last] - p[mid]),
                ),
            ]
        };
        let stretch = |p: &[DVec2]| vec![pin(0, p[0]), pin(last, p[0] + (p[last] - p[0]) * 1.3)];
        for (what, edited) in [
            ("90° bend", edit(&skel, &clip, bend)),
            ("30% stretch", edit(&skel, &clip, stretch)),
        ] {
            let (refined, r) = refine_feet(&skel, &clip, &edited, &ContactOptions::default());
            let [src, ed, fixed] = r.foot_sliding_m_s;
            println!(
                "{name}, {what}: sliding {src:.4} / {ed:.4} / {fixed:.4} m/s (source / edited / refined), {} contact frames, max error {:.1e} m, {} unreachable, max angular accel {:.0} -> {:.0} rad/s²",
                r.contact_frames,
                r.max_contact_error_m,
                r.unreachable_frames,
                r.max_angular_acceleration[0],
                r.max_angular_acceleration[1]
            );
            assert!(
                r.legs_found && r.contact_frames > n / 4,
                "{name}: contacts {}",
                r.contact_frames
            );
            assert!(
                ed > src,
                "{name} {what}: the edit should make feet slide ({ed} vs {src})"
            );
            assert!(
                fixed <= src * 1.05 + 1e-3,
                "{name} {what}: refined sliding {fixed} vs source {src}"
            );
            assert!(refined.rotations(0).iter().all(|q| q.is_finite()));
            // No pops: the largest angular acceleration of the leg joints grows by at most 3× (measured:
            // unchanged under the bends of the captured walks, up to 1.5× under their stretches, 1.2× and
            // 2.6× for the project's smooth procedural walk, whose legs must swing 30% farther in the same
            // time).
            let [before, after] = r.max_angular_acceleration;
            assert!(
                after <= 3.0 * before,
                "{name} {what}: angular acceleration {before} -> {after}"
            );
        }
    }
}

#[test]
fn handshake_grip_is_kept_after_the_pair_is_dragged() {
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    // The handshake frame at 30 fps: right hands closest.
    let troupe::HandshakePair {
        a,
        b,
        sa,
        ca,
        sb,
        cb,
        ha,
        hb,
        shake,
    } = troupe::handshake_pair(&dir);
    let last = ca.frame_count() - 1;
    let p0 = RootPath::extract(&sa, &ca, &PathOptions::default()).points;
    // The captured grip: A's hand in B's hand frame at the handshake (the joints are centimetres apart,
    // not coincident), which the end-effector constraint keeps.
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    ca.world_transforms(&sa, shake, &mut ta);
    cb.world_transforms(&sb, shake, &mut tb);
    let grip = tb[hb].inverse().transform_point3(ta[ha].translation);
    println!("grip offset {grip:?} ({:.3} m)", grip.length());
    // A's start moves 1.5 m to its left.
    let t = (p0[1] - p0[0]).normalize();
    let side = p0[0] + DVec2::new(t.y, -t.x) * 1.5;
    let scene = serde_json::json!({
        "version": 1,
        "characters": [
            {"name": "A", "segments": [{"clip": a.to_string_lossy()}]},
            {"name": "B", "segments": [{"clip": b.to_string_lossy()}]}
        ],
        "constraints": [
            {"type": "pin_position", "character": "A", "frame": 0, "target": [side.x, side.y], "hard": true},
            {"type": "pin_position", "character": "A", "frame": last, "target": [p0[last].x, p0[last].y], "hard": true},
            {"type": "relative_position", "character": "B", "frame": shake, "other": "A", "other_frame": shake, "hard": true},
            {"type": "relative_direction", "character": "B", "frame": shake, "other": "A", "other_frame": shake, "hard": true},
            {"type": "end_effector", "character": "A", "joint": "RightHand", "frames": [shake - 3, shake + 3],
             "target": {"joint": {"character": "B", "joint": "RightHand", "offset": [grip.x, grip.y, grip.z]}}, "hard": true}
        ]
    });
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("shake.json");
    std::fs::write(&path, serde_json::to_string(&scene).unwrap()).unwrap();
    let loaded = motion_core::scene::Scene::load(&path).unwrap();
    let edit =
        motion_core::scene::reconstruct::SceneEdit::new(&loaded, Options::default(), "shake.json")
            .unwrap();
    let (clips, _feet, effectors) = edit.full_clips(&loaded);
    let r = &effectors[0][0];
    println!(
        "handshake frame {shake}: hand distance after editing and refinement {:.2e} m, {} unreachable",
        r.max_distance_m, r.unreachable_frames
    );
    assert_eq!(r.unreachable_frames, 0);
    assert!(
        r.max_distance_m < 0.01,
        "hands {} m apart",
        r.max_distance_m
    );
    // Check it independently: A's hand against B's hand plus the grip in the refined clips at the same
    // frames (the pair keeps its clock: no time constraints).
    for f in shake - 3..=shake + 3 {
        clips[0].world_transforms(&loaded.characters[0].skeleton, f, &mut ta);
        clips[1].world_transforms(&loaded.characters[1].skeleton, f, &mut tb);
        let d = (ta[ha].translation - tb[hb].transform_point3(grip)).length();
        assert!(d < 0.01, "frame {f}: {d}");
    }
}

#[test]
fn a_hand_reaches_a_world_target_and_lets_go_smoothly() {
    let imp = bvh::read_file(
        &troupe::workspace_root().join("assets/clips/walk.bvh"),
        &BvhOptions::default(),
    )
    .unwrap();
    let (skel, clip) = (imp.skeleton, imp.clip);
    let hand = skel.find("RightHand").unwrap();
    let mut world = Vec::new();
    clip.world_positions(&skel, 65, &mut world);
    // Reach 15 cm forward and up from where the hand is at frame 65, over frames 60..=70 (of 121).
    let target = world[hand] + glam::DVec3::new(0.0, 0.15, 0.15);
    let frames: Vec<usize> = (60..=70).collect();
    let goal = motion_core::body::refine::EffectorGoal {
        constraint: 0,
        joint: hand,
        frames: frames.clone(),
        targets: vec![target; frames.len()],
        orientations: None,
        pull: 1.0,
    };
    let (out, reports) = motion_core::body::refine::refine_effectors(&skel, &clip, &[goal]);
    assert_eq!(reports[0].unreachable_frames, 0);
    assert!(
        reports[0].max_distance_m < 1e-6,
        "{}",
        reports[0].max_distance_m
    );
    for f in frames {
        out.world_positions(&skel, f, &mut world);
        assert!((world[hand] - target).length() < 1e-6);
    }
    // More than two coarse knot spans (32 frames) from the goal the motion is untouched, and the arm adds
    // no pop.
    assert_eq!(out.rotations(20), clip.rotations(20));
    assert_eq!(out.rotations(110), clip.rotations(110));
    let arm: Vec<usize> = ["RightArm", "RightForeArm", "RightHand"]
        .iter()
        .map(|n| skel.find(n).unwrap())
        .collect();
    let (before, after) = (
        motion_core::body::refine::max_angular_acceleration_of(&clip, &arm),
        motion_core::body::refine::max_angular_acceleration_of(&out, &arm),
    );
    println!("arm angular acceleration {before:.0} -> {after:.0} rad/s²");
    assert!(after < 3.0 * before.max(50.0), "{before} -> {after}");
}

#[test]
fn a_carried_box_follows_its_carrier_and_the_hands_stay_on_it() {
    let walk = troupe::workspace_root().join("assets/clips/walk.bvh");
    let imp = bvh::read_file(&walk, &BvhOptions::default()).unwrap();
    let n = imp.clip.frame_count();
    let duration = imp.clip.duration();
    let mut w = Vec::new();
    imp.clip.world_positions(&imp.skeleton, 0, &mut w);
    let (l, r) = (
        imp.skeleton.find("LeftHand").unwrap(),
        imp.skeleton.find("RightHand").unwrap(),
    );
    // The box starts held in front of the pelvis: 10 cm above it and 35 cm ahead (the walk faces +z).
    let mid = w[imp.skeleton.pelvis()] + glam::DVec3::new(0.0, 0.1, 0.35);
    let p = RootPath::extract(&imp.skeleton, &imp.clip, &PathOptions::default()).points;
    let end = p[n - 1] + DVec2::new(1.5, -0.5);
    let scene = serde_json::json!({
        "version": 1,
        "characters": [{"name": "A", "segments": [{"clip": walk.to_string_lossy()}]}],
        "props": [{"name": "box", "kind": "box", "size": [0.4, 0.3, 0.3], "placement": {"position": [mid.x, mid.z]}, "height": mid.y,
                   "attachments": [{"characters": ["A"], "pick_up": 0.0, "put_down": duration}]}],
        "constraints": [
            {"type": "pin_position", "character": "A", "frame": 0, "target": [p[0].x, p[0].y], "hard": true},
            {"type": "pin_position", "character": "A", "frame": n - 1, "target": [end.x, end.y], "hard": true},
            {"type": "end_effector", "character": "A", "joint": "LeftHand", "frames": [0, n - 1], "target": {"prop": {"prop": "box", "offset": [0.2, 0.0, 0.0]}}, "hard": true},
            {"type": "end_effector", "character": "A", "joint": "RightHand", "frames": [0, n - 1], "target": {"prop": {"prop": "box", "offset": [-0.2, 0.0, 0.0]}}, "hard": true}
        ]
    });
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("carry.json");
    std::fs::write(&path, serde_json::to_string(&scene).unwrap()).unwrap();
    let loaded = motion_core::scene::Scene::load(&path).unwrap();
    let edit =
        motion_core::scene::reconstruct::SceneEdit::new(&loaded, Options::default(), "carry.json")
            .unwrap();
    let (clips, _, effectors) = edit.full_clips(&loaded);
    for e in &effectors[0] {
        println!(
            "constraint {}: max distance {:.2e} m, {} unreachable",
            e.constraint, e.max_distance_m, e.unreachable_frames
        );
        assert_eq!(e.unreachable_frames, 0);
        assert!(e.max_distance_m < 0.01);
    }
    let report = edit.report(&loaded);
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    // The hands end up where they started relative to each other: 0.4 m apart, holding the box.
    clips[0].world_positions(&loaded.characters[0].skeleton, n - 1, &mut w);
    assert!(
        ((w[l] - w[r]).length() - 0.4).abs() < 0.02,
        "hands {} m apart",
        (w[l] - w[r]).length()
    );
    // Without end-effector constraints the carry is flagged.
    let mut bare = scene.clone();
    bare["constraints"].as_array_mut().unwrap().truncate(2);
    std::fs::write(&path, serde_json::to_string(&bare).unwrap()).unwrap();
    let loaded = motion_core::scene::Scene::load(&path).unwrap();
    let edit =
        motion_core::scene::reconstruct::SceneEdit::new(&loaded, Options::default(), "carry.json")
            .unwrap();
    let warnings = edit.report(&loaded).warnings;
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("props[0].attachments[0]") && w.contains("no end-effector")),
        "{warnings:?}"
    );
}

#[test]
fn contacts_of_the_generated_walk_match_its_gait() {
    // The project's walk plants each foot for about 60% of a stride with two double-support phases.
    let imp = bvh::read_file(
        &troupe::workspace_root().join("assets/clips/walk.bvh"),
        &BvhOptions::default(),
    )
    .unwrap();
    let c =
        motion_core::body::contact::detect(&imp.skeleton, &imp.clip, &ContactOptions::default());
    let n = imp.clip.frame_count() as f64;
    let share = |v: &[bool]| v.iter().filter(|x| **x).count() as f64 / n;
    let (l, r, both) = (share(&c.planted[0]), share(&c.planted[1]), share(&c.both()));
    println!(
        "planted: left {l:.2}, right {r:.2}, both {both:.2}; leg {:.2} m",
        c.leg_length
    );
    assert!(
        (0.5..0.8).contains(&l) && (0.5..0.8).contains(&r),
        "{l} {r}"
    );
    assert!((0.1..0.4).contains(&both), "double support {both}");
    // Never both feet in the air while walking.
    assert!(
        c.planted[0]
            .iter()
            .zip(&c.planted[1])
            .all(|(a, b)| *a || *b)
    );
    // The jog has flight phases instead.
    let jog = bvh::read_file(
        &troupe::workspace_root().join("assets/clips/jog.bvh"),
        &BvhOptions::default(),
    )
    .unwrap();
    let cj =
        motion_core::body::contact::detect(&jog.skeleton, &jog.clip, &ContactOptions::default());
    assert!(
        cj.planted[0]
            .iter()
            .zip(&cj.planted[1])
            .any(|(a, b)| !*a && !*b),
        "the jog should have flight frames"
    );
    assert!(cj.both().iter().all(|x| !*x), "a jog has no double support");
}

#[test]
fn moving_a_resting_prop_moves_the_character_constrained_to_it() {
    let walk = troupe::workspace_root().join("assets/clips/walk.bvh");
    let imp = bvh::read_file(&walk, &BvhOptions::default()).unwrap();
    let n = imp.clip.frame_count();
    let p = RootPath::extract(&imp.skeleton, &imp.clip, &PathOptions::default()).points;
    let run = |box_at: DVec2| {
        let scene = serde_json::json!({
            "version": 1,
            "characters": [{"name": "A", "segments": [{"clip": walk.to_string_lossy()}]}],
            "props": [{"name": "box", "kind": "box", "size": [0.4, 0.3, 0.3], "placement": {"position": [box_at.x, box_at.y], "heading_deg": 180}}],
            "constraints": [
                {"type": "pin_position", "character": "A", "frame": 0, "target": [p[0].x, p[0].y], "hard": true},
                // Stop half a metre in front of the box (the box faces -z, towards the walker).
                {"type": "prop_relative", "character": "A", "frame": n - 1, "prop": "box", "offset": [0.5, 0.0], "hard": true}
            ]
        });
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("prop.json");
        std::fs::write(&path, serde_json::to_string(&scene).unwrap()).unwrap();
        let loaded = motion_core::scene::Scene::load(&path).unwrap();
        let edit = motion_core::scene::reconstruct::SceneEdit::new(
            &loaded,
            Options::default(),
            "prop.json",
        )
        .unwrap();
        edit.editor.result().paths[0].points[n - 1]
    };
    let box_a = p[n - 1] + DVec2::new(0.0, 0.5);
    let end_a = run(box_a);
    assert!(
        (end_a - (box_a + DVec2::new(0.0, -0.5))).length() < 1e-9,
        "{end_a:?}"
    );
    let box_b = box_a + DVec2::new(1.0, -0.3);
    let end_b = run(box_b);
    assert!(
        ((end_b - end_a) - DVec2::new(1.0, -0.3)).length() < 1e-9,
        "the walker follows the box: {end_a:?} -> {end_b:?}"
    );
}

#[test]
fn a_target_beyond_the_arm_is_reached_by_leaning_the_spine() {
    let imp = bvh::read_file(
        &troupe::workspace_root().join("assets/clips/idle.bvh"),
        &BvhOptions::default(),
    )
    .unwrap();
    let (skel, clip) = (imp.skeleton, imp.clip);
    let (shoulder, hand) = (
        skel.find("RightArm").unwrap(),
        skel.find("RightHand").unwrap(),
    );
    let mut w = Vec::new();
    clip.world_positions(&skel, 60, &mut w);
    let arm = (w[skel.find("RightForeArm").unwrap()] - w[shoulder]).length()
        + (w[hand] - w[skel.find("RightForeArm").unwrap()]).length();
    // Forward and a little down, 6 cm beyond the arm's reach from the shoulder.
    let dir = glam::DVec3::new(0.0, -0.3, 1.0).normalize();
    let target = w[shoulder] + dir * (arm + 0.06);
    let frames: Vec<usize> = (55..=65).collect();
    let goal = motion_core::body::refine::EffectorGoal {
        constraint: 0,
        joint: hand,
        frames: frames.clone(),
        targets: vec![target; frames.len()],
        orientations: None,
        pull: 1.0,
    };
    let (out, reports) = motion_core::body::refine::refine_effectors(&skel, &clip, &[goal]);
    println!(
        "arm {arm:.3} m: reached within {:.2e} m, {} frames out of reach",
        reports[0].max_distance_m, reports[0].unreachable_frames
    );
    // The arm alone would stay 6 cm short; leaning brings the hand within a centimetre (the limb is still
    // stretched to its end, so the frames are honestly reported as out of the limb's reach).
    assert!(reports[0].max_distance_m < 0.01, "{:?}", reports[0]);
    // The spine leaned, each joint by at most the documented 2 × 15° (plus the smoothing's share).
    for name in ["Spine", "Chest", "RightShoulder"] {
        let j = skel.find(name).unwrap();
        let turn = out.rotations(60)[j].angle_between(clip.rotations(60)[j]);
        assert!(
            turn < motion_core::body::ik::MAX_LEAN * 1.5 + 1e-6,
            "{name} turned {turn} rad"
        );
    }
}

#[test]
fn a_box_handed_over_between_two_characters_stays_in_both_pairs_of_hands() {
    // A walks carrying a box and hands it, two seconds in, to B who stands facing A (placed facing -z; an
    // idle has no tangent to direct) and holds it after.
    let root = troupe::workspace_root();
    let walk = root.join("assets/clips/walk.bvh");
    let idle = root.join("assets/clips/idle.bvh");
    let imp = bvh::read_file(&walk, &BvhOptions::default()).unwrap();
    let k = 60;
    let t_h = k as f64 * H;
    let mut w = Vec::new();
    imp.clip.world_positions(&imp.skeleton, 0, &mut w);
    let mid = w[imp.skeleton.pelvis()] + glam::DVec3::new(0.0, 0.1, 0.35);
    let p = RootPath::extract(&imp.skeleton, &imp.clip, &PathOptions::default()).points;
    let scene_json = |end_shift: f64| {
        let end = p[120] + DVec2::new(end_shift, 0.0);
        serde_json::json!({
            "version": 1,
            "characters": [
                {"name": "A", "segments": [{"clip": walk.to_string_lossy()}]},
                {"name": "B", "segments": [{"clip": idle.to_string_lossy()}], "placement": {"position": [0.0, 3.0], "heading_deg": 180}}
            ],
            "props": [{"name": "box", "kind": "box", "size": [0.4, 0.3, 0.3], "placement": {"position": [mid.x, mid.z]}, "height": mid.y,
                       "attachments": [{"characters": ["A"], "pick_up": 0.0, "put_down": t_h},
                                       {"characters": ["B"], "pick_up": t_h, "put_down": 6.0}]}],
            "constraints": [
                {"type": "pin_position", "character": "A", "frame": 0, "target": [p[0].x, p[0].y], "hard": true},
                {"type": "pin_position", "character": "A", "frame": 120, "target": [end.x, end.y], "hard": true},
                {"type": "relative_position", "character": "B", "frame": k, "other": "A", "other_frame": k, "offset": [0.7, 0.0], "hard": true},
                {"type": "end_effector", "character": "A", "joint": "LeftHand", "frames": [0, k], "target": {"prop": {"prop": "box", "offset": [0.2, 0.0, 0.0]}}, "hard": true},
                {"type": "end_effector", "character": "A", "joint": "RightHand", "frames": [0, k], "target": {"prop": {"prop": "box", "offset": [-0.2, 0.0, 0.0]}}, "hard": true},
                // B faces the other way: its left hand takes the box's -x side.
                {"type": "end_effector", "character": "B", "joint": "LeftHand", "frames": [k, 180], "target": {"prop": {"prop": "box", "offset": [-0.2, 0.0, 0.0]}}, "hard": true},
                {"type": "end_effector", "character": "B", "joint": "RightHand", "frames": [k, 180], "target": {"prop": {"prop": "box", "offset": [0.2, 0.0, 0.0]}}, "hard": true}
            ]
        })
    };
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("handover.json");
    let mut handover_points = Vec::new();
    for shift in [0.0, 0.8] {
        std::fs::write(&path, serde_json::to_string(&scene_json(shift)).unwrap()).unwrap();
        let loaded = motion_core::scene::Scene::load(&path).unwrap();
        let edit = motion_core::scene::reconstruct::SceneEdit::new(
            &loaded,
            Options::default(),
            "handover.json",
        )
        .unwrap();
        let (clips, _, effectors) = edit.full_clips(&loaded);
        for (c, list) in effectors.iter().enumerate() {
            for e in list {
                println!(
                    "shift {shift}: character {c} constraint {}: max distance {:.2e} m, {} unreachable",
                    e.constraint, e.max_distance_m, e.unreachable_frames
                );
                assert_eq!(e.unreachable_frames, 0);
                assert!(e.max_distance_m < 0.01, "{}", e.max_distance_m);
            }
        }
        let report = edit.report(&loaded);
        assert!(report.warnings.is_empty(), "{:?}", report.warnings);
        // At the hand-over all four hands hold the box: A's and B's hands meet on its two sides.
        let (l, r) = (
            imp.skeleton.find("LeftHand").unwrap(),
            imp.skeleton.find("RightHand").unwrap(),
        );
        let mut wa = Vec::new();
        let mut wb = Vec::new();
        clips[0].world_positions(&loaded.characters[0].skeleton, k, &mut wa);
        clips[1].world_positions(&loaded.characters[1].skeleton, k, &mut wb);
        assert!(
            (wa[l] - wb[r]).length() < 0.02,
            "{}",
            (wa[l] - wb[r]).length()
        );
        assert!(
            (wa[r] - wb[l]).length() < 0.02,
            "{}",
            (wa[r] - wb[l]).length()
        );
        // B stands 0.7 m in front of A.
        let pa = &edit.editor.result().paths[0].points;
        let pb = &edit.editor.result().paths[1].points;
        assert!(((pb[k] - pa[k]).length() - 0.7).abs() < 1e-6);
        handover_points.push(pb[k]);
        // B's hands stay on the box until its put-down, without pops.
        clips[1].world_positions(&loaded.characters[1].skeleton, 180, &mut wb);
        assert!(((wb[l] - wb[r]).length() - 0.4).abs() < 0.02);
    }
    // Moving A's end moves the meeting point, and B with it.
    assert!((handover_points[1] - handover_points[0]).length() > 0.2);
}

/// A soft end effector goes part of the way: `w·h / (1 + w·h)` of it (`refine::soft_pull`), measured by
/// forward kinematics of the written clips on a captured wave (CMU `141_16`, shipped in `assets/mocap`).
#[test]
fn a_soft_hand_goes_part_of_the_way_by_its_weight() {
    use motion_core::Ensemble;
    use motion_core::scene::{self, EffectorTarget};
    let file = troupe::workspace_root().join("assets/mocap/cmu_141_16_wave_hello.bvh");
    let mut distances = Vec::new();
    let (mut reach, mut target) = (0.0, glam::DVec3::ZERO);
    for strength in [
        Strength::soft(1.0),
        Strength::soft(30.0),
        Strength::soft(300.0),
        Strength::hard(),
    ] {
        let mut e = Ensemble::new(30.0);
        e.add_character_file("A", &file).unwrap();
        let hand = e.joint("A", "RightHand").unwrap();
        let skeleton = e.skeleton("A").unwrap().clone();
        let before = e.clips().unwrap().remove(0);
        let mut world = Vec::new();
        before.world_positions(&skeleton, 60, &mut world);
        // 25 cm forward-up-left of where the captured hand is at frame 60, within the arm's reach.
        target = world[hand] + glam::DVec3::new(0.1, 0.15, 0.17);
        reach = (target - world[hand]).length();
        e.add_constraint(scene::Constraint::EndEffector {
            character: "A".into(),
            joint: "RightHand".into(),
            frames: Frames::Instant { frame: 60 },
            target: EffectorTarget::World(target.to_array()),
            orientation: None,
            strength: strength.clone(),
        })
        .unwrap();
        let after = e.clips().unwrap().remove(0);
        after.world_positions(&skeleton, 60, &mut world);
        distances.push((world[hand] - target).length());
    }
    println!("captured hand {reach:.3} m from the target; soft 1, 30, 300, hard: {distances:.3?}");
    let h = 1.0 / 30.0;
    for (w, d) in [1.0, 30.0, 300.0].iter().zip(&distances) {
        let expected = reach * (1.0 - motion_core::body::refine::soft_pull(*w, h));
        assert!(
            (d - expected).abs() < 0.01,
            "weight {w}: {d} m from the target, expected {expected}"
        );
    }
    assert!(distances[3] < 0.005, "hard: {} m", distances[3]);
    assert!(target.is_finite());
}
