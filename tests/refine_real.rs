//! Full-body refinement on real walks (issue 4): planted feet after a 90° bend and a 30% stretch.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::{DMat2, DVec2};
use motion_core::Clip;
use motion_core::constraints::{Constraint, Frames, Strength};
use motion_core::contact::ContactOptions;
use motion_core::edit::PathEditor;
use motion_core::io::bvh::{self, BvhOptions};
use motion_core::laplacian::{Options, PathSpec};
use motion_core::path::{PathOptions, RootPath};
use motion_core::refine::refine_feet;
use motion_core::skeleton::Skeleton;

const H: f64 = 1.0 / 30.0;

fn pin(frame: usize, target: DVec2) -> Constraint {
    Constraint::PinPosition {
        path: 0,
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
    motion_core::reconstruct::with_roots(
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
