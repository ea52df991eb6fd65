//! Motion quality on real capture (issue 13), measured the independent way: forward kinematics of the
//! BVH files an edit writes, read back, against the source's own figures.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::{DVec2, DVec3};
use motion_core::Clip;
use motion_core::body::path::{PathOptions, RootPath};
use motion_core::body::skeleton::Skeleton;
use motion_core::io::bvh::{self, BvhOptions, BvhWriteOptions};
use motion_core::solver::laplacian::Options;

const H: f64 = troupe::TEST_FRAME_TIME;

/// Body yaw per frame (degrees, unwrapped) from the hip joints' world positions: the direction
/// `(left hip − right hip) × up` on the ground.
fn body_yaw(skel: &Skeleton, clip: &Clip) -> Vec<f64> {
    let (l, r) = skel.hip_pair().expect("the clip has a hip pair");
    let mut world = Vec::new();
    let mut out: Vec<f64> = Vec::with_capacity(clip.frame_count());
    for f in 0..clip.frame_count() {
        clip.world_transforms(skel, f, &mut world);
        let fwd = (world[l].translation - world[r].translation).cross(DVec3::Y);
        let mut a = fwd.x.atan2(fwd.z).to_degrees();
        if let Some(prev) = out.last() {
            while a - prev > 180.0 {
                a -= 360.0;
            }
            while a - prev < -180.0 {
                a += 360.0;
            }
        }
        out.push(a);
    }
    out
}

/// Largest body-yaw change between two consecutive frames (degrees).
fn largest_yaw_step(yaw: &[f64]) -> f64 {
    yaw.windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max)
}

/// Writes `clip` as BVH text and reads it back, as another tool would see the file.
fn written(skel: &Skeleton, clip: &Clip, name: &str) -> (Skeleton, Clip) {
    let text = bvh::write(skel, clip, &BvhWriteOptions::default()).unwrap();
    let imp = bvh::read_str(&text, name, &BvhOptions::default()).unwrap();
    (imp.skeleton, imp.clip)
}

/// Loads the scene `json` (written to a temporary `name`), solves it from scratch and returns the
/// loaded scene, the edit and every character's refined full-body clip.
fn edit_scene(
    json: &serde_json::Value,
    name: &str,
) -> (
    motion_core::scene::LoadedScene,
    motion_core::scene::reconstruct::SceneEdit,
    Vec<Clip>,
) {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join(name);
    std::fs::write(&path, serde_json::to_string(json).unwrap()).unwrap();
    let loaded = motion_core::scene::Scene::load(&path).unwrap();
    let edit =
        motion_core::scene::reconstruct::SceneEdit::new(&loaded, Options::default(), name).unwrap();
    let (clips, _feet, _effectors) = edit.full_clips(&loaded);
    (loaded, edit, clips)
}

/// A scene of one character "W" playing `file` (read at `fps` when given), its frame 0 pinned hard
/// at `start` and frame `last` at `end`, discrete editing on or off.
fn pinned_clip(
    file: &std::path::Path,
    fps: Option<f64>,
    start: DVec2,
    (last, end): (usize, DVec2),
    discrete: bool,
) -> serde_json::Value {
    let import = fps.map_or_else(|| serde_json::json!({}), |f| serde_json::json!({"fps": f}));
    serde_json::json!({
        "version": 1,
        "characters": [{"name": "W", "segments": [{"clip": file.to_string_lossy(), "import": import}]}],
        "constraints": [
            {"type": "pin_position", "character": "W", "frame": 0, "target": [start.x, start.y], "hard": true},
            {"type": "pin_position", "character": "W", "frame": last, "target": [end.x, end.y], "hard": true}
        ],
        "discrete": {"enabled": discrete}
    })
}

/// Runs discrete editing on the scene `json` (written to a temporary `name`) as `troupe edit` does,
/// loads the edited scene back and returns the outcome, the loaded edited scene, the edit, and every
/// character's refined full-body clip on the output clock (what `troupe edit` writes).
fn discrete_edit(
    json: &serde_json::Value,
    name: &str,
) -> (
    motion_graph::scene_edit::SceneOutcome,
    motion_core::scene::LoadedScene,
    motion_core::scene::reconstruct::SceneEdit,
    Vec<Clip>,
) {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join(name);
    std::fs::write(&path, serde_json::to_string(json).unwrap()).unwrap();
    let loaded = motion_core::scene::Scene::load(&path).unwrap();
    let outcome = motion_graph::scene_edit::edit_scene(&loaded, name, 50).unwrap();
    let text = serde_json::to_string(&outcome.scene).unwrap();
    let edited = tmp.path().join(format!("edited-{name}"));
    std::fs::write(&edited, &text).unwrap();
    let loaded = motion_core::scene::Scene::load(&edited).unwrap();
    let edit =
        motion_core::scene::reconstruct::SceneEdit::new(&loaded, Options::default(), name).unwrap();
    let (clips, _report) = edit.outputs(&loaded).unwrap();
    (outcome, loaded, edit, clips)
}

#[test]
fn a_partner_held_at_a_handshake_turns_with_its_standing_run_not_against_it() {
    // Defect 1 of issue 13: the CMU 18_01/19_01 handshake pair, A's start and end pinned hard, B held to
    // A at the handshake by a hard relative position and direction, A's start moved 1.5 m sideways.
    // B walks in, stands to shake hands and walks back. Its walk-in once hung on the standing run by
    // one point and did not follow the run's turn: the written B.bvh turned the body 171° between two
    // frames (the source's largest step is a few degrees).
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    let troupe::HandshakePair {
        a,
        b,
        sa,
        ca,
        sb,
        cb,
        ha: _,
        hb: _,
        shake,
    } = troupe::handshake_pair(&dir);
    let last = ca.frame_count() - 1;
    let p0 = RootPath::extract(&sa, &ca, &PathOptions::default()).points;
    let t = (p0[1] - p0[0]).normalize();
    let source_b = largest_yaw_step(&body_yaw(&sb, &cb));
    let source_a = largest_yaw_step(&body_yaw(&sa, &ca));
    println!("source: largest body-yaw step A {source_a:.1}°, B {source_b:.1}°");
    for (step, d) in [0.05, 0.5, 1.0, 1.5].into_iter().enumerate() {
        let side = p0[0] + DVec2::new(t.y, -t.x) * d;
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
                {"type": "relative_direction", "character": "B", "frame": shake, "other": "A", "other_frame": shake, "hard": true}
            ]
        });
        let (loaded, edit, clips) = edit_scene(&scene, "shake.json");
        let mut steps = [0.0; 2];
        for (k, (skel, clip)) in loaded
            .characters
            .iter()
            .map(|c| &c.skeleton)
            .zip(&clips)
            .enumerate()
        {
            let (ws, wc) = written(skel, clip, &format!("step{step}_{k}.bvh"));
            steps[k] = largest_yaw_step(&body_yaw(&ws, &wc));
        }
        println!(
            "A's start moved {d} m: largest body-yaw step of the written A {:.1}°, B {:.1}°",
            steps[0], steps[1]
        );
        // The target of issue 13: no new pose jump above three times the source's own. Before the
        // shape rows at the ends of stationary runs, B's walk-in did not follow its standing run and
        // the written B turned 31.8° in one frame at a 0.5 m move.
        assert!(
            steps[1] <= 3.0 * source_b,
            "A's start moved {d} m: B's body yaw steps {:.1}° against the source's {source_b:.1}°",
            steps[1]
        );
        // A's own walk-out after its stand is 12 frames long and its end is pinned where it was: with
        // the stand turned 31–35° by the move, the walk-out must turn 120–165° in those 12 frames to
        // reach the pin (the path itself bends so; the body follows it). That is beyond what the
        // capture does, and the report must say so.
        let warnings = edit.report(&loaded).warnings;
        let warned = warnings
            .iter()
            .any(|w| w.contains("\"A\"") && w.contains("turns at"));
        println!("  warnings: {warnings:?}");
        assert!(
            steps[0] <= 3.0 * source_a || warned,
            "A's start moved {d} m: A's body yaw steps {:.1}° against the source's {source_a:.1}°, \
             and no warning says the edit turns it faster than the source",
            steps[0]
        );
    }
}

/// World positions of joint `j` at every frame of `clip`.
fn joint_track(skel: &Skeleton, clip: &Clip, j: usize) -> Vec<DVec3> {
    let mut world = Vec::new();
    (0..clip.frame_count())
        .map(|f| {
            clip.world_positions(skel, f, &mut world);
            world[j]
        })
        .collect()
}

/// Largest move of a joint between two consecutive frames (metres).
fn largest_step(track: &[DVec3]) -> f64 {
    track
        .windows(2)
        .map(|w| w[0].distance(w[1]))
        .fold(0.0, f64::max)
}

#[test]
fn a_splice_carries_a_root_above_the_hips_without_a_teleport() {
    // Defect 3 of issue 13: in Bandai captures whose travel is on `Hips`, `joint_Root` above it stays at
    // the source's origin; every splice moved it by metres in one frame while the body stayed
    // continuous. A scene of three segments of one walk (each join at a similar frame), written as
    // BVH and read back: the root bone and the hips move no more in one frame than the source's own.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    for name in [
        "bandai1_walk_normal_001.bvh",
        "bandai2_walk-turn-left_normal_001.bvh",
        "bandai1_walk-back_normal_001.bvh",
    ] {
        let file = dir.join("mocap").join(name);
        let (skel, clip) = troupe::load_bvh(&file, None);
        let n = clip.frame_count();
        let root = 0;
        let hips = skel.pelvis();
        assert_ne!(root, hips, "{name}: the root is above the hips");
        let src_root = largest_step(&joint_track(&skel, &clip, root));
        let src_hips = largest_step(&joint_track(&skel, &clip, hips));
        // Three pieces, each starting a third of the clip further on than the previous one ended.
        let third = n / 3;
        let pieces = [
            (0, third),
            (third / 2 + third, n),
            (third / 2, third + third / 2),
        ];
        let segments: Vec<serde_json::Value> = pieces
            .iter()
            .map(|(a, b)| serde_json::json!({"clip": file.to_string_lossy(), "from": a, "to": b}))
            .collect();
        let scene = serde_json::json!({
            "version": 1,
            "characters": [{"name": "W", "segments": segments}],
            "constraints": []
        });
        let (loaded, _, clips) = edit_scene(&scene, "spliced.json");
        let (ws, wc) = written(&loaded.characters[0].skeleton, &clips[0], "spliced.bvh");
        let out_root = largest_step(&joint_track(&ws, &wc, 0));
        let out_hips = largest_step(&joint_track(&ws, &wc, ws.pelvis()));
        println!(
            "{name}: largest step of the root {out_root:.3} m (source {src_root:.3}), of the hips \
             {out_hips:.3} m (source {src_hips:.3}) over {} frames",
            wc.frame_count()
        );
        assert!(
            out_root <= 3.0 * src_root + 0.01,
            "{name}: the root bone moves {out_root:.3} m in one frame (source {src_root:.3})"
        );
        assert!(
            out_hips <= 3.0 * src_hips + 0.01,
            "{name}: the hips move {out_hips:.3} m in one frame (source {src_hips:.3})"
        );
    }
}

#[test]
fn a_path_that_doubles_back_bends_without_a_full_body_spin() {
    // Defect 1 of issue 13: on a clip whose path reverses (CMU 01_01 jumps forward and turns around),
    // dragging the end turned the whole body round in a few frames at the tangent-flip repair. The
    // start stays pinned, the end moves 0.5 and 1 m to either side, 2 m to the left and 1.5–3 m on
    // along its tangent (where 3–6 frames are repaired as flips); the written BVH may turn the body no
    // more in one frame than three times the source's own largest step (8.3°). Measured before turns
    // were taken over a 0.1 m chord and eased into runs: 36.6° and 77.7° at 1.5 and 2 m; after: 8.1°
    // and 16.2°, and 139–140° at 2.5 and 3 m, where the chord across the jump's turn-around bent back
    // on itself. With such chords' turns interpolated from their neighbours: 8.3° at every move.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    let file = dir
        .join("mocap")
        .join("cmu_01_01_forward_jumps_turn_around.bvh");
    let (skel, clip) = troupe::load_bvh(&file, None);
    let source = largest_yaw_step(&body_yaw(&skel, &clip));
    let p0 = RootPath::extract(&skel, &clip, &PathOptions::default()).points;
    let last = p0.len() - 1;
    println!(
        "source: {} frames, largest body-yaw step {source:.1}°",
        p0.len()
    );
    let t = (p0[last] - p0[last - 5]).normalize_or(DVec2::X);
    let left = DVec2::new(t.y, -t.x);
    for (side, d, dir) in [
        ("left", 0.5, left),
        ("left", 1.0, left),
        ("right", 1.0, -left),
        ("on", 1.5, t),
        ("on", 2.0, t),
        ("on", 2.5, t),
        ("on", 3.0, t),
        ("left", 2.0, left),
    ] {
        let end = p0[last] + dir * d;
        let scene = pinned_clip(&file, None, p0[0], (last, end), false);
        let (loaded, edit, clips) = edit_scene(&scene, "jumps.json");
        let flipped: usize = edit.editor.result().paths[0]
            .flipped
            .iter()
            .filter(|f| **f)
            .count();
        let (ws, wc) = written(&loaded.characters[0].skeleton, &clips[0], "jumps.bvh");
        let step = largest_yaw_step(&body_yaw(&ws, &wc));
        println!(
            "end moved {d} m {side}: largest body-yaw step {step:.1}° ({flipped} frames repaired as flips)"
        );
        assert!(
            step <= 3.0 * source,
            "end moved {d} m {side}: the body turns {step:.1}° in one frame (source {source:.1}°)"
        );
    }
}

/// Mean horizontal speed (m/s) of joint `j` of `(skel, clip)` over `frames`, from central differences.
fn mean_speed_on(skel: &Skeleton, clip: &Clip, j: usize, frames: &[usize]) -> f64 {
    let track = joint_track(skel, clip, j);
    let n = track.len();
    let speed = |f: usize| {
        let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
        let d = track[b] - track[a];
        d.x.hypot(d.z) / ((b - a) as f64 * clip.frame_time())
    };
    frames.iter().map(|&f| speed(f)).sum::<f64>() / frames.len().max(1) as f64
}

#[test]
fn a_stretched_walk_keeps_its_feet_planted_on_every_stance() {
    // Defect 4 of issue 13: a stance a few centimetres above the clip's usual floor was never found
    // as a contact, so refinement never planted it and the stretched walk skated there. CMU 02_01's
    // left foot is such a clip (the clip-wide floor found it planted on 47 % of the frames, the right
    // on 47 %; with a local floor 66 % and 51 %). The walk is stretched 1.3× by its end pin, refined
    // and written; the feet's speed on the source's stance frames (where the source's ankle moves
    // under 0.15 m/s, an independent meter) may be at most 1.25× the source's there + 0.01 m/s. The
    // iClone walk skated on the first frame of every stance (0.136 m/s against 0.058 stretched 1.3×):
    // its heel stops moving a frame before it is below the contact's on height, which a contact now
    // also starts from (hysteresis both ways in time). Squeezes too; every case now equals its source.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    for (name, factor) in [
        ("cmu_02_01_walk.bvh", 1.3),
        ("cmu_02_01_walk.bvh", 0.8),
        ("cmu_iclone_07_01_walk.bvh", 1.3),
        ("cmu_iclone_07_01_walk.bvh", 0.8),
        ("cmu_16_11_walk_veer_left.bvh", 1.3),
        ("bandai1_walk_normal_001.bvh", 1.3),
    ] {
        let file = dir.join("mocap").join(name);
        let (skel, clip) = troupe::load_bvh(&file, None);
        let p0 = RootPath::extract(&skel, &clip, &PathOptions::default()).points;
        let last = p0.len() - 1;
        let end = p0[0] + (p0[last] - p0[0]) * factor;
        let scene = pinned_clip(&file, None, p0[0], (last, end), false);
        let (loaded, _, clips) = edit_scene(&scene, "stretch.json");
        let (ws, wc) = written(&loaded.characters[0].skeleton, &clips[0], "stretch.bvh");
        assert_eq!(wc.frame_count(), clip.frame_count(), "no time change");
        let pe = joint_track(&ws, &wc, ws.pelvis());
        let ps = joint_track(&skel, &clip, skel.pelvis());
        let (len_out, len_src) = (
            pe[0].distance(pe[pe.len() - 1]),
            ps[0].distance(ps[ps.len() - 1]),
        );
        println!("{name} x{factor}: pelvis travel {len_out:.2} m (source {len_src:.2})");
        assert!(
            (len_out / len_src - factor).abs() < 0.1,
            "{name}: the walk is stretched {factor}x"
        );
        let ankles = motion_core::body::contact::ankles(&skel).unwrap();
        let ankles_out = motion_core::body::contact::ankles(&ws).unwrap();
        for side in 0..2 {
            let track = joint_track(&skel, &clip, ankles[side]);
            let stance: Vec<usize> = (1..track.len() - 1)
                .filter(|&f| {
                    let d = track[f + 1] - track[f - 1];
                    d.x.hypot(d.z) / (2.0 * H) < 0.15
                })
                .collect();
            let source = mean_speed_on(&skel, &clip, ankles[side], &stance);
            let edited = mean_speed_on(&ws, &wc, ankles_out[side], &stance);
            println!(
                "{name} x{factor} side {side}: {} stance frames, ankle speed there {edited:.3} m/s (source {source:.3})",
                stance.len()
            );
            assert!(
                edited <= 1.25 * source + 0.01,
                "{name} x{factor} side {side}: the edited walk's ankle moves {edited:.3} m/s on the source's stance \
                 frames (source {source:.3})"
            );
        }
    }
}

#[test]
fn a_squeezed_walk_ends_at_its_pin_and_plays_nothing_after_it() {
    // Defect 6 of issue 13: a walk squeezed to 0.8× of its length with discrete editing on. Frames
    // after the pinned end frame were played again: the walker went on past the pinned target. The
    // written BVH must end its motion on the pinned frame, with the pelvis within 5 cm of the target.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    for (name, factor, before_end) in [
        ("bandai1_walk_normal_001.bvh", 0.8, 0),
        ("bandai1_walk_normal_001.bvh", 0.8, 2),
        ("bandai2_walk-turn-left_normal_001.bvh", 0.8, 0),
        ("cmu_02_01_walk.bvh", 0.8, 1),
        ("cmu_iclone_07_01_walk.bvh", 0.8, 0),
    ] {
        let file = dir.join("mocap").join(name);
        let (skel, clip) = troupe::load_bvh(&file, None);
        let p0 = RootPath::extract(&skel, &clip, &PathOptions::default()).points;
        let last = p0.len() - 1 - before_end;
        let end = p0[0] + (p0[last] - p0[0]) * factor;
        let scene = pinned_clip(&file, None, p0[0], (last, end), true);
        let (outcome, loaded, _, clips) = discrete_edit(&scene, "squeeze.json");
        for c in &outcome.changes {
            println!("{name}: {:?}", c.candidate.transformation);
        }
        let (ws, wc) = written(&loaded.characters[0].skeleton, &clips[0], "squeeze.bvh");
        let track = joint_track(&ws, &wc, ws.pelvis());
        let ground = |p: DVec3| DVec2::new(p.x, p.z);
        let miss: Vec<f64> = track.iter().map(|p| ground(*p).distance(end)).collect();
        let (best, at) =
            miss.iter().enumerate().fold(
                (f64::INFINITY, 0),
                |b, (f, d)| if *d < b.0 { (*d, f) } else { b },
            );
        // The pinned frame is followed by the source's own tail of `before_end` frames, no more.
        let pinned = miss.len() - 1 - before_end;
        let final_miss = miss[pinned];
        println!(
            "{name}, pin {before_end} frames before the end: {} frames written, pelvis {before_end} \
             frames before the end {final_miss:.3} m from the target (closest {best:.3} m at frame {at})",
            track.len()
        );
        assert!(
            final_miss <= 0.05 && at + 2 >= pinned,
            "{name}: the squeezed walk passes its pin at frame {at} and is {final_miss:.3} m from it \
             {before_end} frames before its end (frame {pinned})"
        );
    }
}

#[test]
fn an_edit_beyond_what_the_source_supports_is_warned_about() {
    // Issue 13: a walk dragged far became a 3 m/s crouch-run with the pelvis at 0.6 m and no warning.
    // CMU 02_01 stretched to 2× its length by its end pin (the same two seconds): the report names the
    // speed and the pelvis drop; stretched 1.3× (which refinement carries with the source's gait) it
    // names nothing.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    let file = dir.join("mocap").join("cmu_02_01_walk.bvh");
    let (skel, clip) = troupe::load_bvh(&file, None);
    let p0 = RootPath::extract(&skel, &clip, &PathOptions::default()).points;
    let last = p0.len() - 1;
    for factor in [1.3, 2.0] {
        let end = p0[0] + (p0[last] - p0[0]) * factor;
        let scene = pinned_clip(&file, None, p0[0], (last, end), false);
        let (loaded, edit, clips) = edit_scene(&scene, "far.json");
        let warnings = edit.report(&loaded).warnings;
        println!("stretched {factor}x: {warnings:#?}");
        // The warnings' figures are those of the written file: its pelvis speed, read back.
        let (ws, wc) = written(&loaded.characters[0].skeleton, &clips[0], "far.bvh");
        let times: Vec<f64> = edit.editor.result().paths[0].times.clone();
        let range = motion_core::body::range::MotionRange::of(&ws, &wc, Some(&times)).unwrap();
        let source = motion_core::body::range::MotionRange::of(&skel, &clip, None).unwrap();
        println!(
            "pelvis speed {:.2} m/s (source {:.2}), lowest {:.2} m (source {:.2})",
            range.speed_max.value,
            source.speed_max.value,
            range.pelvis_min.value,
            source.pelvis_min.value
        );
        if factor < 1.5 {
            assert!(warnings.is_empty(), "{warnings:?}");
        } else {
            assert!(
                warnings
                    .iter()
                    .any(|w| w.contains("m/s") && w.contains("\"W\"")),
                "{warnings:?}"
            );
            assert!(
                warnings.iter().any(|w| w.contains("pelvis drops")),
                "{warnings:?}"
            );
            assert!(range.speed_max.value > 1.25 * source.speed_max.value);
        }
    }
}

/// Frames of `(skel, clip)` whose pelvis moves slower than `limit` m/s over ±2 frames.
fn slow_frames(skel: &Skeleton, clip: &Clip, limit: f64) -> usize {
    let track = joint_track(skel, clip, skel.pelvis());
    let n = track.len();
    (0..n)
        .filter(|&f| {
            let (a, b) = (f.saturating_sub(2), (f + 2).min(n - 1));
            let d = track[b] - track[a];
            d.x.hypot(d.z) / ((b - a).max(1) as f64 * clip.frame_time()) < limit
        })
        .count()
}

#[test]
fn a_time_stretch_with_discrete_editing_repeats_standing_not_walking() {
    // Defects 5 and 8 of issue 13: a start-walk-stop capture stretched in time by two time constraints
    // should repeat its idling (the paper's own example, Section 6), and a stretch beyond the step
    // bounds (2.5× against the 2× that retiming alone allows) once failed before discrete editing could
    // add a frame. Measured on the written BVH: the frames added are those below 0.2 m/s beyond the
    // source's own count, against all frames added.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    for (name, factor) in [
        ("cmu_131_01_start_walk_stop.bvh", 1.3),
        ("cmu_131_01_start_walk_stop.bvh", 1.5),
        ("cmu_131_01_start_walk_stop.bvh", 2.5),
        ("cmu_131_03_start_hop_stop.bvh", 1.3),
        ("cmu_131_03_start_hop_stop.bvh", 1.5),
        ("cmu_131_03_start_hop_stop.bvh", 2.5),
    ] {
        let file = dir.join("mocap").join(name);
        let (skel, clip) = troupe::load_bvh(&file, None);
        let last = clip.frame_count() - 1;
        let scene = serde_json::json!({
            "version": 1,
            "characters": [{"name": "W", "segments": [{"clip": file.to_string_lossy()}]}],
            "constraints": [
                {"type": "absolute_time", "character": "W", "frame": 0, "time": 0.0, "hard": true},
                {"type": "absolute_time", "character": "W", "frame": last, "time": last as f64 * H * factor, "hard": true}
            ],
            "discrete": {"enabled": true}
        });
        let (outcome, loaded, _, clips) = discrete_edit(&scene, "slow.json");
        let (ws, wc) = written(&loaded.characters[0].skeleton, &clips[0], "slow.bvh");
        let added = wc.frame_count() as f64 - clip.frame_count() as f64;
        let slow_added = slow_frames(&ws, &wc, 0.2) as f64 - slow_frames(&skel, &clip, 0.2) as f64;
        let share = slow_added / added.max(1.0);
        let rank = outcome.rank.map_or(f64::NAN, |r| r.0);
        println!(
            "{name} stretched {factor}x: {} changes, {} frames written (source {}), {:.0} % of the added \
             frames below 0.2 m/s, rank correlation {rank:.2}",
            outcome.changes.len(),
            wc.frame_count(),
            clip.frame_count(),
            100.0 * share
        );
        assert!(
            added >= 0.2 * clip.frame_count() as f64,
            "{name}: frames were added"
        );
        assert!(
            share >= 0.8,
            "{name}: {:.0} % of the added frames stand",
            100.0 * share
        );
        assert!(
            rank.is_nan() || rank >= 0.5,
            "{name}: rank correlation {rank}"
        );
    }
}

#[test]
fn a_carried_box_is_put_down_when_its_carrier_arrives_after_discrete_changes() {
    // Defect 8 of issue 13: prop attachment times stayed on the scene clock when a discrete change
    // before them inserted frames, so a box left the hands at the wrong moment. A carry (the shipped
    // procedural clip) holds its box from 0 s and puts it down at 3 s, where frame 90 is pinned; the pin
    // is pulled to 1.5× the distance and discrete editing inserts steps before it. Measured on the
    // written motion: the box's centre keeps its distance to the hands from the pick-up to the pinned
    // frame (it was left 2 m behind).
    let clip = troupe::workspace_root().join("assets/clips/carry.bvh");
    let scene = serde_json::json!({
        "version": 1,
        "characters": [{"name": "A", "segments": [{"clip": clip.to_string_lossy()}]}],
        "props": [{"name": "box", "kind": "box", "size": [0.36, 0.44, 0.32],
                   "placement": {"position": [0.0, 0.32], "heading_deg": 0}, "height": 0.54,
                   "attachments": [{"characters": ["A"], "pick_up": 0.0, "put_down": 3.0}]}],
        "constraints": [
            {"type": "pin_position", "character": "A", "frame": 0, "target": [0.0, 0.0], "hard": true},
            {"type": "absolute_time", "character": "A", "frame": 0, "time": 0.0, "hard": true},
            {"type": "pin_position", "character": "A", "frame": 90, "target": [0.0, 5.85], "hard": true}
        ],
        "discrete": {"enabled": true}
    });
    let (outcome, loaded, edit, clips) = discrete_edit(&scene, "carry.json");
    let inserted: usize = outcome.changes.iter().map(|c| c.inserted_frames).sum();
    assert!(inserted > 0, "discrete editing inserts steps");
    let pinned = loaded
        .scene
        .constraints
        .iter()
        .find_map(|c| match c {
            motion_core::scene::Constraint::PinPosition { frames, .. } if frames.bounds().0 > 0 => {
                Some(frames.bounds().0)
            }
            _ => None,
        })
        .unwrap();
    let t_pinned = edit.editor.result().paths[0].times[pinned];
    let a = &loaded.characters[0];
    let written = &clips[0];
    let h = written.frame_time();
    let [l, r] = motion_core::body::ik::arm_chains(&a.skeleton).unwrap();
    let root_at = |_: usize, t: f64| {
        motion_core::scene::reconstruct::joint_world_at(&a.skeleton, written, 0, t / h)
    };
    let hand = |j: usize, t: f64| {
        motion_core::scene::reconstruct::joint_world_at(&a.skeleton, written, j, t / h).translation
    };
    let hands_at = |_: usize, t: f64| Some([hand(l.end, t), hand(r.end, t)]);
    let spec = &loaded.scene.props[0];
    let motion = motion_core::scene::props::PropMotion::new(spec, &loaded, &root_at, &hands_at);
    let gap = |t: f64| {
        let centre = motion
            .pose(t, &root_at, &hands_at)
            .transform_point3(DVec3::new(0.0, 0.5 * spec.size[1], 0.0));
        centre.distance(0.5 * (hand(l.end, t) + hand(r.end, t)))
    };
    let attachment = &spec.attachments[0];
    println!(
        "{inserted} frames inserted; pinned frame {pinned} at {t_pinned:.3} s, put-down at {:.3} s; \
         box to hands {:.3} m at the pick-up, {:.3} m at the pinned frame",
        attachment.put_down,
        gap(0.0),
        gap(t_pinned)
    );
    assert!((attachment.put_down - t_pinned).abs() < 1e-6);
    assert!(
        (gap(t_pinned) - gap(0.0)).abs() < 0.05,
        "the box is {:.3} m from the hands at the pinned frame ({:.3} m at the pick-up)",
        gap(t_pinned),
        gap(0.0)
    );
}

#[test]
fn an_end_effector_is_met_and_reported_on_the_written_frames() {
    // Defect 7 of issue 13: an end effector was met, and its error reported, at a scene time between
    // two written frames, while the written files had the hands centimetres apart at those frames.
    // The CMU 18_01/19_01 pair: B held to A at the handshake, A retimed 1.116× so that its frames fall
    // between the output clock's, A's right hand put on B's right hand at the handshake. Measured on
    // the written BVH files read back: the hands at the two written frames around that moment, and the
    // report's figure against that measurement.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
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
    // Where A's hand is in B's hand's frame at the handshake of the capture (the wrists of two people
    // shaking hands are centimetres apart): the target, so that it is as reachable as in the source.
    let (mut wa0, mut wb0) = (Vec::new(), Vec::new());
    ca.world_transforms(&sa, shake, &mut wa0);
    cb.world_transforms(&sb, shake, &mut wb0);
    let offset = wb0[hb].inverse().transform_point3(wa0[ha].translation);
    let scene = serde_json::json!({
        "version": 1,
        "characters": [
            {"name": "A", "segments": [{"clip": a.to_string_lossy()}]},
            {"name": "B", "segments": [{"clip": b.to_string_lossy()}]}
        ],
        "constraints": [
            {"type": "absolute_time", "character": "A", "frame": 0, "time": 0.0, "hard": true},
            {"type": "absolute_time", "character": "A", "frame": last, "time": last as f64 * H * 1.116, "hard": true},
            {"type": "relative_position", "character": "B", "frame": shake, "other": "A", "other_frame": shake, "hard": true},
            {"type": "sync", "character": "B", "frame": shake, "other": "A", "other_frame": shake, "hard": true},
            {"type": "end_effector", "character": "A", "joint": "RightHand", "frame": shake,
             "target": {"joint": {"character": "B", "joint": "RightHand", "offset": [offset.x, offset.y, offset.z]}}, "hard": true}
        ]
    });
    let (loaded, edit, _) = edit_scene(&scene, "shake-hands.json");
    let (clips, report) = edit.outputs(&loaded).unwrap();
    let t = edit.editor.result().paths[0].times[shake];
    let u = (t - report.clock.start_s) / report.clock.frame_time_s;
    println!("the handshake at {t:.4} s: output frame {u:.3}");
    assert!(
        (u - u.round()).abs() > 0.1,
        "the moment falls between written frames"
    );
    let (wa, wca) = written(&loaded.characters[0].skeleton, &clips[0], "A.bvh");
    let (wb, wcb) = written(&loaded.characters[1].skeleton, &clips[1], "B.bvh");
    let (ja, jb) = (wa.find("RightHand").unwrap(), wb.find("RightHand").unwrap());
    let mut worst = 0.0f64;
    let mut world = Vec::new();
    for m in [u.floor() as usize, u.ceil() as usize] {
        wcb.world_transforms(&wb, m, &mut world);
        let target = world[jb].transform_point3(offset);
        let d = joint_track(&wa, &wca, ja)[m].distance(target);
        println!("written frame {m}: A's hand {d:.4} m from its target on B's");
        worst = worst.max(d);
    }
    let reported = report.characters[0].effectors[0].max_distance_m;
    println!(
        "reported {reported:.4} m: {:?}",
        report.characters[0].effectors
    );
    assert!(worst <= 0.01, "the written hands are {worst:.3} m apart");
    assert!(
        (reported - worst).abs() < 1e-4,
        "the report says {reported:.4} m, the written files {worst:.4} m"
    );
}

#[test]
fn sliding_in_the_source_is_the_source_files_and_a_splices_shows_as_the_edits() {
    // Defect 7 of issue 13: "sliding in the source" was measured on the already spliced motion, so
    // sliding that splices cause never showed. Three pieces of one capture, joined at frames that do
    // not match: the report's source figure is the source file's own (measured on the file alone) to
    // within 15 % (the pieces weight the file's steps differently), and the edit's figure includes
    // what the joins add.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    for name in ["cmu_02_01_walk.bvh", "bandai1_walk_normal_001.bvh"] {
        let file = dir.join("mocap").join(name);
        let (skel, clip) = troupe::load_bvh(&file, None);
        let n = clip.frame_count();
        let opts = motion_core::body::contact::ContactOptions::default();
        let own = motion_core::body::refine::refine_feet(&skel, &clip, &clip, &opts)
            .1
            .foot_sliding_m_s[0];
        let third = n / 3;
        let pieces = [(0, third), (third + 7, 2 * third), (third / 2, n)];
        let segments: Vec<serde_json::Value> = pieces
            .iter()
            .map(|(a, b)| serde_json::json!({"clip": file.to_string_lossy(), "from": a, "to": b}))
            .collect();
        let scene = serde_json::json!({
            "version": 1,
            "characters": [{"name": "W", "segments": segments}],
            "constraints": []
        });
        let (loaded, edit, _) = edit_scene(&scene, "pieces.json");
        let r = &edit.report(&loaded).characters[0].refinement;
        println!(
            "{name}: source file alone {own:.3} m/s; report: source {:.3}, after path editing {:.3}, after refinement {:.3}",
            r.foot_sliding_m_s[0], r.foot_sliding_m_s[1], r.foot_sliding_m_s[2]
        );
        // Measured before the fix: the source figure equalled the edit's (0.226 and 0.191 m/s), as
        // if the joins slid in the source files too; after: 0.232 against 0.237, 0.219 against 0.220
        // (the files alone 0.213 and 0.209, with both-way contact hysteresis).
        assert!(
            (r.foot_sliding_m_s[0] - own).abs() <= 0.15 * own,
            "{name}: the report's source sliding {:.3} m/s, the file's own {own:.3}",
            r.foot_sliding_m_s[0]
        );
        assert!(
            r.foot_sliding_m_s[1] > r.foot_sliding_m_s[0] + 1e-4,
            "{name}: the joins' sliding shows as the edit's ({:.3} against the source's {:.3} m/s)",
            r.foot_sliding_m_s[1],
            r.foot_sliding_m_s[0]
        );
    }
}

/// Per frame step `f → f + 1`: the largest move of any joint (metres, world positions).
fn joint_steps(skel: &Skeleton, clip: &Clip) -> Vec<f64> {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    (0..clip.frame_count().saturating_sub(1))
        .map(|f| {
            clip.world_positions(skel, f, &mut a);
            clip.world_positions(skel, f + 1, &mut b);
            a.iter()
                .zip(&b)
                .map(|(p, q)| p.distance(*q))
                .fold(0.0, f64::max)
        })
        .collect()
}

/// The worst ratio over frames of `edited[f]` to three times the largest of `source` within ±`half`
/// frames of `f` (at least `floor`), and the frame where it is.
fn worst_local_ratio(edited: &[f64], source: &[f64], half: usize, floor: f64) -> (f64, usize) {
    let n = edited.len().min(source.len());
    (0..n)
        .map(|f| {
            let local = source[f.saturating_sub(half)..(f + half + 1).min(n)]
                .iter()
                .copied()
                .fold(0.0, f64::max);
            (edited[f] / (3.0 * local).max(floor), f)
        })
        .fold((0.0, 0), |b, x| if x.0 > b.0 { x } else { b })
}

#[test]
fn a_dancing_couple_dragged_apart_turns_without_a_twitch_where_they_reverse() {
    // Defect 2 of issue 13: a salsa couple kept together by relative position and direction over the
    // whole dance and synchronised at both ends, one dancer's end dragged 1–1.5 m: where a dancer
    // reverses, the chord a frame's turn is measured over points between the ways in and out, which
    // the bend turns differently from either, and the body twitched 25–43° in a frame (CMU salsa t10,
    // dancer 2, frame 412: 3.7–5.8× the source's own steps within half a second). The written BVH of
    // each dancer may turn the body, and move any joint, in a frame no more than three times the
    // source's largest within ±0.5 s.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    let mocap = dir.join("mocap");
    let load = |p: &std::path::Path| troupe::load_bvh(p, Some(60.0));
    for take in ["t10", "t12"] {
        let a = mocap.join(format!("cmu_salsa_{take}_dancer1.bvh"));
        let b = mocap.join(format!("cmu_salsa_{take}_dancer2.bvh"));
        let sources = [load(&a), load(&b)];
        let last = sources[0].1.frame_count().min(sources[1].1.frame_count()) - 1;
        let p0 = RootPath::extract(&sources[0].0, &sources[0].1, &PathOptions::default()).points;
        let t = (p0[last] - p0[last - 10]).normalize_or(DVec2::X);
        for (d, hard) in [(1.0, false), (1.0, true), (1.5, false), (1.5, true)] {
            let end = p0[last] + DVec2::new(t.y, -t.x) * d;
            let scene = serde_json::json!({
                "version": 1,
                "characters": [
                    {"name": "A", "segments": [{"clip": a.to_string_lossy(), "import": {"fps": 60.0}}]},
                    {"name": "B", "segments": [{"clip": b.to_string_lossy(), "import": {"fps": 60.0}}]}
                ],
                "constraints": [
                    {"type": "pin_position", "character": "A", "frame": 0, "target": [p0[0].x, p0[0].y], "hard": true},
                    {"type": "pin_position", "character": "A", "frame": last, "target": [end.x, end.y], "hard": true},
                    {"type": "relative_position", "character": "B", "frames": [0, last], "other": "A", "other_frame": 0, "hard": hard},
                    {"type": "relative_direction", "character": "B", "frames": [0, last], "other": "A", "other_frame": 0, "hard": hard},
                    {"type": "sync", "character": "B", "frame": 0, "other": "A", "other_frame": 0, "hard": true},
                    {"type": "sync", "character": "B", "frame": last, "other": "A", "other_frame": last, "hard": true}
                ]
            });
            let (loaded, _, clips) = edit_scene(&scene, "salsa.json");
            for (k, (skel, clip)) in sources.iter().enumerate() {
                let (ws, wc) = written(&loaded.characters[k].skeleton, &clips[k], "dancer.bvh");
                let yaw = |s: &Skeleton, c: &Clip| -> Vec<f64> {
                    body_yaw(s, c)
                        .windows(2)
                        .map(|w| (w[1] - w[0]).abs())
                        .collect()
                };
                let (turn, at) = worst_local_ratio(&yaw(&ws, &wc), &yaw(skel, clip), 15, 1.0);
                let (jump, jat) =
                    worst_local_ratio(&joint_steps(&ws, &wc), &joint_steps(skel, clip), 15, 0.01);
                println!(
                    "{take} dancer {} (end moved {d} m, hard {hard}): body turn per frame at most \
                     {turn:.2}× 3× the source's local largest (frame {at}), joint step {jump:.2}× \
                     (frame {jat})",
                    k + 1
                );
                assert!(
                    turn <= 1.0 && jump <= 1.0,
                    "{take} dancer {}: the body turns {turn:.2}× (frame {at}) and a joint jumps \
                     {jump:.2}× (frame {jat}) three times the source's local largest",
                    k + 1
                );
            }
        }
    }
}

#[test]
fn every_shared_capture_bends_stretches_and_squeezes_within_the_targets() {
    // Issue 13's targets on every kind of capture in ../shared, the way the hidden set is measured:
    // the end of each clip moved by a 45° and a 90° bend about its start, a 1.3× stretch and a 0.8×
    // squeeze, with discrete editing off and on; read back from the written BVH: the pelvis within
    // 5 cm of the pinned target on the written frame, no body turn or joint step above three times the
    // source's largest within ±0.5 s, and (where frames map one to one) the ankles on the source's
    // stance frames no faster than 1.25× the source's + 0.01 m/s, measured at the warped times. Clips
    // that stand still all through (a wave, a scoop) are one rigid stationary run: moving one end pin
    // against the other is a conflict, and the error must name the pins and the stationary stretch.
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    let clips = [
        ("cmu_02_01_walk.bvh", None),
        ("cmu_16_11_walk_veer_left.bvh", None),
        ("cmu_131_01_start_walk_stop.bvh", None),
        ("cmu_131_03_start_hop_stop.bvh", None),
        ("cmu_01_01_forward_jumps_turn_around.bvh", None),
        ("cmu_iclone_07_01_walk.bvh", None),
        ("cmu_iclone_06_02_basketball_forward_dribble.bvh", None),
        ("cmu_iclone_02_06_bend_scoop_up_lift_arm.bvh", None),
        ("cmu_141_16_wave_hello.bvh", None),
        ("bandai1_walk_normal_001.bvh", None),
        ("bandai2_walk-turn-left_normal_001.bvh", None),
        ("bandai1_walk-back_normal_001.bvh", None),
        ("cmu_18_01_walk_shake_hands_subjA.bvh", None),
        ("cmu_salsa_t10_dancer1.bvh", Some(60.0)),
    ];
    let mut fails = Vec::new();
    for (name, fps) in clips {
        let file = dir.join("mocap").join(name);
        let (skel, clip) = troupe::load_bvh(&file, fps);
        let p0 = RootPath::extract(&skel, &clip, &PathOptions::default()).points;
        let last = p0.len() - 1;
        let d = p0[last] - p0[0];
        let rot = |a: f64| {
            let (s, c) = a.to_radians().sin_cos();
            DVec2::new(c * d.x - s * d.y, s * d.x + c * d.y)
        };
        let edits: Vec<(String, DVec2)> = vec![
            ("bend45".into(), p0[0] + rot(45.0)),
            ("bend90".into(), p0[0] + rot(90.0)),
            ("x1.3".into(), p0[0] + d * 1.3),
            ("x0.8".into(), p0[0] + d * 0.8),
        ];
        for (label, end) in edits {
            for disc in [false, true] {
                let scene = pinned_clip(&file, fps, p0[0], (last, end), disc);
                let tmp = tempfile::tempdir().unwrap();
                let path = tmp.path().join("s.json");
                std::fs::write(&path, serde_json::to_string(&scene).unwrap()).unwrap();
                let mut loaded = motion_core::scene::Scene::load(&path).unwrap();
                if disc {
                    let outcome = match motion_graph::scene_edit::edit_scene(&loaded, "s.json", 50)
                    {
                        Ok(o) => o,
                        Err(e) => {
                            println!("{name} {label} discrete: {e}");
                            check_conflict(name, &e.to_string(), &mut fails);
                            continue;
                        }
                    };
                    let text = serde_json::to_string(&outcome.scene).unwrap();
                    let p2 = tmp.path().join("e.json");
                    std::fs::write(&p2, &text).unwrap();
                    loaded = motion_core::scene::Scene::load(&p2).unwrap();
                }
                let edit = match motion_core::scene::reconstruct::SceneEdit::new(
                    &loaded,
                    Options::default(),
                    "s.json",
                ) {
                    Ok(e) => e,
                    Err(e) => {
                        println!("{name} {label}: {e}");
                        check_conflict(name, &e.to_string(), &mut fails);
                        continue;
                    }
                };
                let (out, report) = edit.outputs(&loaded).unwrap();
                let (ws, wc) = written(&loaded.characters[0].skeleton, &out[0], "w.bvh");
                // pin error on written frames: pelvis ground at the pinned frame's time
                let times = &edit.editor.result().paths[0].times;
                let lastc = loaded.characters[0].clip.frame_count() - 1;
                let pinned_frame = loaded
                    .scene
                    .constraints
                    .iter()
                    .filter_map(|c| match c {
                        motion_core::scene::Constraint::PinPosition { frames, .. } => {
                            Some(frames.bounds().0)
                        }
                        _ => None,
                    })
                    .max()
                    .unwrap();
                let t = times[pinned_frame.min(lastc)];
                let m = ((t - report.clock.start_s) / report.clock.frame_time_s).round() as usize;
                let pe = RootPath::extract(&ws, &wc, &PathOptions::default()).points;
                let pin_err = pe[m.min(pe.len() - 1)].distance(end);
                // pose jumps
                let yaw = |s: &Skeleton, c: &Clip| -> Vec<f64> {
                    body_yaw(s, c)
                        .windows(2)
                        .map(|w| (w[1] - w[0]).abs())
                        .collect()
                };
                let (turn, tat) = worst_local_ratio(&yaw(&ws, &wc), &yaw(&skel, &clip), 15, 1.0);
                let (jump, jat) =
                    worst_local_ratio(&joint_steps(&ws, &wc), &joint_steps(&skel, &clip), 15, 0.01);
                // Sliding on the source's stance frames, where frames map one to one.
                let mut slide = Vec::new();
                if !disc {
                    let clock = (report.clock.start_s, report.clock.frame_time_s);
                    for (side, (s1, s0)) in stance_speeds((&skel, &clip), (&ws, &wc), times, clock)
                        .into_iter()
                        .enumerate()
                    {
                        let bad = s1 > 1.25 * s0 + 0.01;
                        slide.push(format!("slide{side} {s1:.3}/{s0:.3}"));
                        if bad {
                            fails.push(format!("{name} {label} slide{side} {s1:.3}/{s0:.3}"));
                        }
                    }
                }
                let warn = report.warnings.len();
                let flag = |b: bool| if b { "!" } else { "" };
                println!(
                    "{name} {label} disc={disc} frames {}->{}: pin {pin_err:.3}{} turn {turn:.2}@{tat}{} jump {jump:.2}@{jat}{} {} warnings {warn}",
                    clip.frame_count(),
                    wc.frame_count(),
                    flag(pin_err > 0.05),
                    flag(turn > 1.0),
                    flag(jump > 1.0),
                    slide.join(" ")
                );
                if pin_err > 0.05 {
                    fails.push(format!("{name} {label} {disc} pin {pin_err:.3}"));
                }
                if turn > 1.0 {
                    fails.push(format!(
                        "{name} {label} {disc} turn {turn:.2}@{tat} warn {warn}"
                    ));
                }
                if jump > 1.0 {
                    fails.push(format!(
                        "{name} {label} {disc} jump {jump:.2}@{jat} warn {warn}"
                    ));
                }
            }
        }
    }
    assert!(
        fails.is_empty(),
        "{} failures:\n{}",
        fails.len(),
        fails.join("\n")
    );
}

/// An edit of `name` failed with `message`: right only for the clips that stand still throughout,
/// and only with an error naming both pins and the stationary stretch.
fn check_conflict(name: &str, message: &str, fails: &mut Vec<String>) {
    let standing = name.contains("wave_hello") || name.contains("scoop_up");
    let named = message.contains("constraints[0]")
        && message.contains("constraints[1]")
        && message.contains("stationary stretch");
    if !(standing && named) {
        fails.push(format!("{name}: {message}"));
    }
}

/// Per side, the mean ankle ground speed of the written motion `(ws, wc)` (on the output clock
/// `(start, frame time)`) and of the source `(skel, clip)` over the source's stance frames (where its
/// ankle moves under 0.15 m/s), the written one taken at the warped times `times` of those frames.
fn stance_speeds(
    (skel, clip): (&Skeleton, &Clip),
    (ws, wc): (&Skeleton, &Clip),
    times: &[f64],
    (start, step): (f64, f64),
) -> Vec<(f64, f64)> {
    let (Some(a), Some(b)) = (
        motion_core::body::contact::ankles(skel),
        motion_core::body::contact::ankles(ws),
    ) else {
        return Vec::new();
    };
    (0..2)
        .map(|side| {
            let track = joint_track(skel, clip, a[side]);
            let stance: Vec<usize> = (1..track.len() - 1)
                .filter(|&f| {
                    let d = track[f + 1] - track[f - 1];
                    d.x.hypot(d.z) / (2.0 * H) < 0.15
                })
                .collect();
            let source = mean_speed_on(skel, clip, a[side], &stance);
            let out = joint_track(ws, wc, b[side]);
            let at = |t: f64| {
                let u = ((t - start) / step).clamp(0.0, (out.len() - 1) as f64);
                let f0 = u.floor() as usize;
                let f1 = (f0 + 1).min(out.len() - 1);
                out[f0].lerp(out[f1], u - f0 as f64)
            };
            let edited = stance
                .iter()
                .map(|&f| {
                    let d = at(times[f + 1]) - at(times[f - 1]);
                    d.x.hypot(d.z) / (times[f + 1] - times[f - 1])
                })
                .sum::<f64>()
                / stance.len().max(1) as f64;
            (edited, source)
        })
        .collect()
}
