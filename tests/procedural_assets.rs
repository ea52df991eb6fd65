//! The procedural clips committed in `assets/clips/` (see `assets/README.md`): they equal a fresh
//! regeneration byte for byte, load in metres with no T-pose dropped, keep planted feet still, move at
//! plausible speeds and bend the knees smoothly and always forwards.
//!
//! Regenerate them with `cargo test --test procedural_assets -- --ignored`.

use std::path::PathBuf;

use glam::DVec3;
use motion_core::io::bvh::{self, BvhImport, BvhOptions};
use troupe_content::procedural::{self, FPS, foot_skating};

const REGENERATE: &str = "cargo test --test procedural_assets -- --ignored";

fn clips_dir() -> PathBuf {
    troupe::workspace_root().join("assets").join("clips")
}

/// Every committed clip, read back with the default BVH options, in library order.
fn committed() -> Vec<(String, BvhImport)> {
    procedural::library()
        .into_iter()
        .map(|(name, _)| {
            let path = clips_dir().join(format!("{name}.bvh"));
            let imp = bvh::read_file(&path, &BvhOptions::default())
                .unwrap_or_else(|e| panic!("{e} (regenerate with `{REGENERATE}`)"));
            (name, imp)
        })
        .collect()
}

/// Horizontal root position per frame.
fn root_track(imp: &BvhImport) -> Vec<DVec3> {
    (0..imp.clip.frame_count())
        .map(|f| {
            let p = imp.clip.root_translation(f);
            DVec3::new(p.x, 0.0, p.z)
        })
        .collect()
}

/// Root speeds averaged over windows of `frames` frames (one gait cycle, so that sway averages out).
fn windowed_speeds(track: &[DVec3], frames: usize) -> Vec<f64> {
    track
        .windows(frames + 1)
        .map(|w| (w[frames] - w[0]).length() * FPS / frames as f64)
        .collect()
}

fn max(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

#[test]
#[ignore = "writes assets/clips: run to regenerate the committed clips"]
fn regenerate_assets() {
    let paths = procedural::write_library(&clips_dir()).unwrap();
    for path in paths {
        let bytes = std::fs::metadata(&path).unwrap().len();
        println!(
            "{}: {bytes} bytes",
            path.file_name().unwrap().to_string_lossy()
        );
    }
}

#[test]
fn committed_clips_equal_a_fresh_regeneration() {
    let tmp = tempfile::tempdir().unwrap();
    let fresh = procedural::write_library(tmp.path()).unwrap();
    let mut total = 0;
    let mut expected = Vec::new();
    for path in &fresh {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let committed = std::fs::read(clips_dir().join(&name))
            .unwrap_or_else(|e| panic!("{name}: {e} (regenerate with `{REGENERATE}`)"));
        let regenerated = std::fs::read(path).unwrap();
        assert!(
            committed == regenerated,
            "{name} differs from a fresh regeneration: the generator changed or is not deterministic \
             (regenerate with `{REGENERATE}` if the change is intended)"
        );
        total += committed.len();
        expected.push(name);
    }
    let mut on_disk: Vec<String> = std::fs::read_dir(clips_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| {
            let lower = n.to_ascii_lowercase();
            std::path::Path::new(&lower)
                .extension()
                .is_some_and(|e| e == "bvh")
                || lower.ends_with(".events.json")
        })
        .collect();
    on_disk.sort();
    expected.sort();
    assert_eq!(on_disk, expected, "stale or missing clips in assets/clips");
    assert!(total < 4_000_000, "the clips take {total} bytes");
}

#[test]
fn committed_clips_load_in_metres_without_a_tpose() {
    let skeleton = procedural::biped_skeleton();
    let generated = procedural::library();
    for ((name, imp), (_, clip)) in committed().iter().zip(&generated) {
        let r = &imp.report;
        println!(
            "{name}: {} frames, {:.2} s, height {:.3} m, unit {} quirks {:?}",
            imp.clip.frame_count(),
            imp.clip.duration(),
            r.figure_height_m,
            r.unit,
            r.quirks
        );
        assert_eq!(r.unit, "metres", "{name}");
        assert!(
            r.unit_detected && (r.metres_per_unit - 1.0).abs() < 1e-12,
            "{name}"
        );
        assert!(
            !r.tpose_detected && !r.tpose_dropped,
            "{name}: T-pose detected"
        );
        assert!(
            (r.frame_time - 1.0 / FPS).abs() < 1e-9,
            "{name}: {}",
            r.frame_time
        );
        assert_eq!(imp.clip.frame_count(), r.file_frames, "{name}");
        assert!(
            (1.6..1.8).contains(&r.figure_height_m),
            "{name}: {}",
            r.figure_height_m
        );
        // The file holds the biped and the generated motion, to the writer's precision.
        assert_eq!(imp.skeleton.names(), skeleton.names(), "{name}");
        assert_eq!(imp.skeleton.parents(), skeleton.parents(), "{name}");
        assert_eq!(imp.clip.frame_count(), clip.frame_count(), "{name}");
        let mut a = Vec::new();
        let mut b = Vec::new();
        for f in 0..clip.frame_count() {
            imp.clip.world_positions(&imp.skeleton, f, &mut a);
            clip.world_positions(&skeleton, f, &mut b);
            for (j, (p, q)) in a.iter().zip(&b).enumerate() {
                assert!(
                    (*p - *q).length() < 1e-5,
                    "{name}: joint {j} frame {f}: {p} vs {q}"
                );
            }
        }
    }
}

#[test]
fn planted_feet_do_not_slide() {
    for (name, imp) in committed() {
        let skel = &imp.skeleton;
        let [left, right] = ["LeftFoot", "RightFoot"]
            .map(|foot| foot_skating(skel, &imp.clip, skel.find(foot).unwrap()).contact_frames);
        let frames = imp.clip.frame_count();
        if name == "jog" {
            assert!(
                left + right < frames,
                "{name}: no flight phase ({left} + {right} contacts)"
            );
        } else {
            assert!(
                left + right > frames,
                "{name}: no double support ({left} + {right} contacts)"
            );
        }
        for foot in ["LeftFoot", "RightFoot", "LeftToe", "RightToe"] {
            let s = foot_skating(skel, &imp.clip, skel.find(foot).unwrap());
            let fraction = s.contact_frames as f64 / s.frames as f64;
            println!(
                "{name} {foot}: mean {:.5} m/s, max {:.5} m/s, contacts {}/{} ({:.0}%)",
                s.mean_speed,
                s.max_speed,
                s.contact_frames,
                s.frames,
                100.0 * fraction
            );
            assert!(s.mean_speed < 0.01, "{name} {foot}: {s:?}");
            // A foot sliding faster than the detector's speed threshold would show as missing contacts.
            let min_fraction = if name == "jog" { 0.25 } else { 0.3 };
            assert!(fraction > min_fraction, "{name} {foot}: contacts {s:?}");
        }
    }
}

#[test]
fn root_speeds_are_plausible() {
    for (name, imp) in committed() {
        let track = root_track(&imp);
        let n = track.len();
        let displacement = track[n - 1] - track[0];
        let duration = imp.clip.duration();
        let per_frame: Vec<f64> = windowed_speeds(&track, 1);
        let second = windowed_speeds(&track, 30);
        println!(
            "{name}: displacement ({:.2}, {:.2}) m over {duration:.2} s, 1 s window speeds {:.2}..{:.2} m/s, \
             peak frame speed {:.2} m/s",
            displacement.x,
            displacement.z,
            second.iter().copied().fold(f64::INFINITY, f64::min),
            max(&second),
            max(&per_frame)
        );
        match name.as_str() {
            "walk" => {
                let v = displacement.length() / duration;
                assert!((1.2..1.5).contains(&v), "{name}: {v} m/s");
                assert!(
                    displacement.z > 0.99 * displacement.length(),
                    "{name}: not along +Z"
                );
                assert!(max(&per_frame) < 2.0, "{name}");
            }
            "jog" => {
                let v = displacement.length() / duration;
                assert!((2.5..3.0).contains(&v), "{name}: {v} m/s");
                assert!(
                    displacement.z > 0.99 * displacement.length(),
                    "{name}: not along +Z"
                );
                assert!(max(&per_frame) < 3.5, "{name}");
            }
            "turn_left" | "turn_right" => {
                for v in &second {
                    assert!((1.0..1.5).contains(v), "{name}: {v} m/s");
                }
                // The last second heads along ±X: a 90° turn to the character's left (+X) or right.
                let last = track[n - 1] - track[n - 31];
                let sign = if name == "turn_left" { 1.0 } else { -1.0 };
                assert!(
                    sign * last.x > 0.98 * last.length(),
                    "{name}: ends heading {last}"
                );
                assert!(max(&per_frame) < 2.0, "{name}");
            }
            "walk_start_stop" => {
                let peak = max(&second);
                assert!((1.2..1.5).contains(&peak), "{name}: peak {peak} m/s");
                let still = 24; // 0.8 s standing at each end
                assert!(
                    (track[still] - track[0]).length() < 0.03,
                    "{name}: moves at the start"
                );
                assert!(
                    (track[n - 1] - track[n - 1 - still]).length() < 0.03,
                    "{name}: moves at the end"
                );
                assert!(
                    (5.0..5.6).contains(&displacement.z),
                    "{name}: {displacement}"
                );
                assert!(max(&per_frame) < 2.0, "{name}");
            }
            "side_step_left" | "side_step_right" => {
                let sign = if name == "side_step_left" { 1.0 } else { -1.0 };
                assert!(
                    (1.0..1.4).contains(&(sign * displacement.x)),
                    "{name}: {displacement}"
                );
                assert!(displacement.z.abs() < 0.05, "{name}: drifts along Z");
                // One side-step cycle is 1.2 s.
                let cycle = max(&windowed_speeds(&track, 36));
                assert!((0.2..0.8).contains(&cycle), "{name}: {cycle} m/s");
                assert!(max(&per_frame) < 1.2, "{name}");
            }
            "idle" | "wave" => {
                let wander = track
                    .iter()
                    .map(|p| (*p - track[0]).length())
                    .fold(0.0, f64::max);
                assert!(wander < 0.05, "{name}: wanders {wander} m");
                assert!(max(&per_frame) < 0.1, "{name}");
            }
            other => panic!("no speed expectation for clip {other}"),
        }
    }
}

#[test]
fn knees_bend_forwards_and_smoothly() {
    for (name, imp) in committed() {
        let skel = &imp.skeleton;
        for side in ["Left", "Right"] {
            let [hip, knee, ankle] =
                ["UpLeg", "Leg", "Foot"].map(|p| skel.find(&format!("{side}{p}")).unwrap());
            let mut world = Vec::new();
            let mut previous: Option<f64> = None;
            let (mut lo, mut hi, mut jump) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
            for f in 0..imp.clip.frame_count() {
                imp.clip.world_positions(skel, f, &mut world);
                let flex = (world[knee] - world[hip])
                    .angle_between(world[ankle] - world[knee])
                    .to_degrees();
                if let Some(p) = previous {
                    jump = jump.max((flex - p).abs());
                }
                previous = Some(flex);
                lo = lo.min(flex);
                hi = hi.max(flex);
                // The knee is a hinge about its local X axis that only ever flexes (no hyperextension).
                let q = imp.clip.rotations(f)[knee];
                let q = if q.w < 0.0 { -q } else { q };
                assert!(
                    q.y.abs() < 1e-5 && q.z.abs() < 1e-5,
                    "{name} {side} frame {f}: {q}"
                );
                assert!(
                    q.x > 0.0,
                    "{name} {side} frame {f}: knee straight or hyperextended ({q})"
                );
            }
            println!("{name} {side}Leg: flexion {lo:.1}..{hi:.1}°, largest step {jump:.1}°/frame");
            assert!(
                jump <= 20.0,
                "{name} {side}: knee angle jumps {jump}° in one frame"
            );
            assert!(lo > 2.0 && hi < 120.0, "{name} {side}: flexion {lo}..{hi}");
        }
    }
}
