//! The continuous core on real captured clips from `../shared/mocap` (skipped when it is absent).

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::{DMat2, DVec2};
use motion_core::Clip;
use motion_core::body::path::RootPath;
use motion_core::body::skeleton::Skeleton;
use motion_core::io::bvh::{self, BvhOptions};
use motion_core::solver::constraints::{Constraint, Frames, Strength, Target};
use motion_core::solver::edit::PathEditor;
use motion_core::solver::laplacian::{Options, PathSpec, rot_left};

const H: f64 = 1.0 / 30.0;

fn load(name: &str, fps: Option<f64>) -> Option<(Skeleton, Clip)> {
    let dir = troupe::shared_dir()?;
    let imp = bvh::read_file(
        &dir.join("mocap").join(name),
        &BvhOptions::default().with_fps(fps),
    )
    .unwrap();
    Some((imp.skeleton, imp.clip.resampled(H).unwrap()))
}

fn spec(skel: &Skeleton, clip: &Clip) -> (PathSpec, RootPath) {
    troupe::path_spec(skel, clip)
}

fn hard_pin(path: usize, frame: usize, target: DVec2) -> Constraint {
    Constraint::PinPosition {
        character: path,
        frames: Frames::Instant { frame },
        target,
        strength: Strength::hard(),
    }
}

/// Offset of `p` from `origin` in the frame of unit forward `f`: (forward, left).
fn local(p: DVec2, origin: DVec2, f: DVec2) -> DVec2 {
    let d = p - origin;
    DVec2::new(d.dot(f), d.dot(rot_left(f)))
}

#[test]
fn handshake_pair_keeps_the_relative_position_when_a_is_dragged() {
    let (Some((sa, ca)), Some((sb, cb))) = (
        load("cmu_18_01_walk_shake_hands_subjA.bvh", None),
        load("cmu_19_01_walk_shake_hands_subjB.bvh", None),
    ) else {
        eprintln!("../shared not found: skipping");
        return;
    };
    // The handshake frame: right hands closest.
    let (ha, hb) = (sa.find("RightHand").unwrap(), sb.find("RightHand").unwrap());
    let n = ca.frame_count().min(cb.frame_count());
    let (mut wa, mut wb) = (Vec::new(), Vec::new());
    let shake = (0..n)
        .min_by(|&i, &j| {
            let d = |f: usize, wa: &mut Vec<_>, wb: &mut Vec<_>| {
                ca.world_positions(&sa, f, wa);
                cb.world_positions(&sb, f, wb);
                (wa[ha] - wb[hb]).length()
            };
            d(i, &mut wa, &mut wb).total_cmp(&d(j, &mut wa, &mut wb))
        })
        .unwrap();
    let (pa, _) = spec(&sa, &ca);
    let (pb, _) = spec(&sb, &cb);
    let (a0, b0) = (pa.points.clone(), pb.points.clone());
    let last = pa.points.len() - 1;
    let sideways = rot_left((a0[1] - a0[0]).normalize()) * 2.0;
    let constraints = vec![
        hard_pin(0, 0, a0[0]),
        hard_pin(0, last, a0[last]),
        Constraint::RelativePosition {
            character: 1,
            frames: Frames::Instant { frame: shake },
            other: 0,
            other_frame: shake,
            offset: None,
            strength: Strength::hard(),
        },
        Constraint::PinPosition {
            character: 1,
            frames: Frames::Instant { frame: 0 },
            target: b0[0],
            strength: Strength::soft(1.0),
        },
    ];
    let mut ed = PathEditor::new(vec![pa, pb], constraints, Options::default()).unwrap();
    ed.begin_drag(0).unwrap();
    for k in 1..=10 {
        ed.drag_to(Target::Point(a0[0] + sideways * (k as f64 / 10.0)))
            .unwrap();
    }
    let r = ed.result();
    let (a1, b1) = (&r.paths[0].points, &r.paths[1].points);
    assert!((a1[0] - (a0[0] + sideways)).length() < 1e-9);
    // B's offset from A in A's own facing frame at the handshake, before and after.
    let f0 = (a0[shake + 1] - a0[shake - 1]).normalize();
    let f1 = (a1[shake + 1] - a1[shake - 1]).normalize();
    let before = local(b0[shake], a0[shake], f0);
    let after = local(b1[shake], a1[shake], f1);
    println!(
        "handshake frame {shake}: offset before {before:?}, after {after:?}, A moved {:.3} m there",
        (a1[shake] - a0[shake]).length()
    );
    assert!(
        (before - after).length() < 1e-3,
        "offset changed by {} m",
        (before - after).length()
    );
    assert!(
        (a1[shake] - a0[shake]).length() > 0.3,
        "the drag should move A at the handshake"
    );
    assert!(
        r.spatial.hard_max < 1e-9,
        "hard residual {}",
        r.spatial.hard_max
    );
}

/// Largest distance of `b` from the best rigid (rotation + translation) fit of `a` onto it.
fn rigid_fit_error(a: &[DVec2], b: &[DVec2]) -> f64 {
    let ca: DVec2 = a.iter().copied().sum::<DVec2>() / a.len() as f64;
    let cb: DVec2 = b.iter().copied().sum::<DVec2>() / b.len() as f64;
    let (mut s, mut c) = (0.0, 0.0);
    for (p, q) in a.iter().zip(b) {
        let (u, v) = (*p - ca, *q - cb);
        c += u.dot(v);
        s += u.perp_dot(v);
    }
    let rot = DMat2::from_angle(s.atan2(c));
    a.iter()
        .zip(b)
        .map(|(p, q)| (rot * (*p - ca) + cb - *q).length())
        .fold(0.0, f64::max)
}

#[test]
fn start_walk_stop_keeps_its_idles_rigid_when_the_end_is_dragged() {
    let Some((s, c)) = load("cmu_131_01_start_walk_stop.bvh", None) else {
        return;
    };
    let (p, _) = spec(&s, &c);
    let p0 = p.points.clone();
    let last = p0.len() - 1;
    let constraints = vec![hard_pin(0, 0, p0[0]), hard_pin(0, last, p0[last])];
    let mut ed = PathEditor::new(vec![p], constraints, Options::default()).unwrap();
    let target = p0[last] + DVec2::new(1.5, -1.0);
    ed.begin_drag(1).unwrap();
    for k in 1..=10 {
        ed.drag_to(Target::Point(
            p0[last] + (target - p0[last]) * (k as f64 / 10.0),
        ))
        .unwrap();
    }
    let r = &ed.result().paths[0];
    // The rigid runs: at least one at each end (the idles).
    let mut runs = Vec::new();
    let mut i = 0;
    while i <= last {
        if r.rigid[i] {
            let a = i;
            while i < last && r.rigid[i + 1] {
                i += 1;
            }
            runs.push((a, i));
        }
        i += 1;
    }
    println!("rigid runs {runs:?} of {} frames", last + 1);
    assert!(
        runs.first().is_some_and(|r| r.0 == 0 && r.1 > 15),
        "no idle found at the start: {runs:?}"
    );
    assert!(
        runs.last().is_some_and(|r| r.1 == last && r.1 - r.0 > 15),
        "no idle found at the end: {runs:?}"
    );
    for (a, b) in runs {
        let err = rigid_fit_error(&p0[a..=b], &r.points[a..=b]);
        println!("run {a}..={b}: shape error {err:.2e} m");
        assert!(err <= 1e-3, "run {a}..={b} deformed by {err} m");
    }
    assert!((r.points[last] - target).length() < 1e-9);
}

#[test]
fn salsa_partners_synchronised_and_stretched_by_thirty_percent() {
    let (Some((s1, c1)), Some((s2, c2))) = (
        load("cmu_salsa_t10_dancer1.bvh", Some(60.0)),
        load("cmu_salsa_t10_dancer2.bvh", Some(60.0)),
    ) else {
        return;
    };
    let (p1, _) = spec(&s1, &c1);
    let (p2, _) = spec(&s2, &c2);
    let n = p1.points.len().min(p2.points.len());
    let mut constraints = vec![
        Constraint::AbsoluteTime {
            character: 0,
            frame: 0,
            time: 0.0,
            strength: Strength::hard(),
        },
        Constraint::Duration {
            character: 0,
            from: 0,
            to: n - 1,
            duration: 1.3 * (n - 1) as f64 * H,
            strength: Strength::hard(),
        },
    ];
    let syncs: Vec<usize> = (1..6).map(|k| k * (n - 1) / 6).collect();
    for &f in &syncs {
        constraints.push(Constraint::Sync {
            character: 1,
            frame: f,
            other: 0,
            other_frame: f,
            offset: 0.0,
            strength: Strength::hard(),
        });
    }
    let ed = PathEditor::new(vec![p1, p2], constraints, Options::default()).unwrap();
    let r = ed.result();
    let (t1, t2) = (&r.paths[0].times, &r.paths[1].times);
    assert!((t1[n - 1] - t1[0] - 1.3 * (n - 1) as f64 * H).abs() < 1e-9);
    for &f in &syncs {
        assert!(
            (t1[f] - t2[f]).abs() < 1e-9,
            "sync at {f}: {} vs {}",
            t1[f],
            t2[f]
        );
    }
    let opts = Options::default();
    for t in [t1, t2] {
        for w in t.windows(2) {
            let step = w[1] - w[0];
            assert!(
                step > 0.0
                    && step >= opts.h_min_ratio * H - 1e-12
                    && step <= opts.h_max_ratio * H + 1e-12
            );
        }
    }
    // The partner is stretched with its lead: between synchronised frames both spans are equal, and
    // longer than the original (the warp spreads the 30% over both tracks' uniformity rows, so the
    // leader stretches a little more outside the synchronised window).
    let span = t2[syncs[4]] - t2[syncs[0]];
    let orig = (syncs[4] - syncs[0]) as f64 * H;
    println!(
        "partner stretch {:.3}, inequality rounds {}",
        span / orig,
        r.inequality_iterations
    );
    assert!((span - (t1[syncs[4]] - t1[syncs[0]])).abs() < 1e-9);
    assert!(span / orig > 1.15, "partner stretch {}", span / orig);
}

#[test]
fn a_single_pin_moves_a_clip_with_stops_without_breaking_it() {
    // Regression: with one pinned frame the shape rows leave a turn and a scaling free; the Tikhonov term
    // alone made the factorisation blow up on 131_01 (residual 1e39). A gauge row now keeps it well-posed.
    // The answer is close to, not exactly, a translation: the rigid stops still leave a weak mode that
    // the regularisation settles (measured: at most 2.3 cm over a 5 m move).
    let Some((s, c)) = load("cmu_131_01_start_walk_stop.bvh", None) else {
        return;
    };
    let (p, _) = spec(&s, &c);
    let p0 = p.points.clone();
    for frame in [0, 150, 205, p0.len() - 2] {
        let target = DVec2::new(-2.0, 1.0);
        let ed = PathEditor::new(
            vec![p.clone()],
            vec![hard_pin(0, frame, target)],
            Options::default(),
        )
        .unwrap();
        let out = &ed.result().paths[0].points;
        assert!((out[frame] - target).length() < 1e-9);
        let shift = target - p0[frame];
        let worst = out
            .iter()
            .zip(&p0)
            .map(|(a, b)| (*a - (*b + shift)).length())
            .fold(0.0, f64::max);
        println!("pin at {frame}: largest departure from a translation {worst:.2e} m");
        assert!(worst < 0.03, "pin at {frame}: {worst} m from a translation");
    }
}

/// What an embedder gets from the solver's own constructors on a captured clip (CMU `18_01`, shipped in
/// `assets/mocap`) is what a scene builds, and `EditedPath::apply_to` turns a stationary stretch by the
/// solver's rigid rotation (which `RootPath::apply` cannot know).
#[test]
fn a_clip_gives_the_solver_the_same_input_as_a_scene() {
    use motion_core::scene::reconstruct::ScenePaths;
    let file = troupe::workspace_root().join("assets/mocap/cmu_18_01_walk_shake_hands_subjA.bvh");
    let dir = tempfile::tempdir().unwrap();
    let scene_file = dir.path().join("a.json");
    let scene = serde_json::json!({
        "version": 1,
        "characters": [{"name": "A", "segments": [{"clip": file.to_string_lossy()}]}],
    });
    std::fs::write(&scene_file, scene.to_string()).unwrap();
    let loaded = motion_core::scene::Scene::load(&scene_file).unwrap();
    let scene_paths = ScenePaths::new(&loaded, "a.json").unwrap();
    let (skel, clip) = (&loaded.characters[0].skeleton, &loaded.characters[0].clip);
    let (from_clip, rp) = PathSpec::from_clip(skel, clip, 0.0);
    assert_eq!(from_clip.points, scene_paths.specs[0].points);
    assert_eq!(from_clip.facings, scene_paths.specs[0].facings);
    assert_eq!(from_clip.planted, scene_paths.specs[0].planted);
    let bare = PathSpec::new(from_clip.points.clone(), H);
    let count = |p: &PathSpec| -> usize {
        motion_core::solver::laplacian::stationary_runs(p, &Options::default())
            .iter()
            .map(|r| r[1] - r[0] + 1)
            .sum()
    };
    let (with_contacts, without) = (count(&from_clip), count(&bare));
    println!("stationary frames: {with_contacts} from the clip, {without} from bare points");
    assert!(with_contacts >= without);
    // Turn the whole walk by 0.4 rad about its start: the stationary handshake stretch turns rigidly.
    let n = from_clip.points.len();
    let p0 = from_clip.points[0];
    let end = p0 + DMat2::from_angle(0.4) * (from_clip.points[n - 1] - p0);
    let cons = vec![hard_pin(0, 0, p0), hard_pin(0, n - 1, end)];
    let ed = PathEditor::new(vec![from_clip], cons, Options::default()).unwrap();
    let edited = &ed.result().paths[0];
    let ours = edited.apply_to(&rp, clip);
    let yaw = |c: &Clip, f: usize| {
        let z = c.rotations(f)[0] * glam::DVec3::Z;
        z.x.atan2(z.z)
    };
    let rigid: Vec<(usize, f64)> = edited
        .rigid_rotation
        .iter()
        .enumerate()
        .filter_map(|(i, a)| a.map(|a| (i, a)))
        .collect();
    assert!(!rigid.is_empty(), "the handshake stop is stationary");
    for &(i, alpha) in &rigid {
        let turned = yaw(&ours, i) - yaw(clip, i);
        let d = (turned - alpha).sin().abs();
        assert!(
            d < 1e-6,
            "frame {i}: turned {turned}, rigid rotation {alpha}"
        );
    }
    println!(
        "{} rigid frames turned by {:.3} rad",
        rigid.len(),
        rigid[0].1
    );
    // The root follows the edited points.
    let root = ours.translations(n - 1)[0];
    assert!((DVec2::new(root.x, root.z) - edited.points[n - 1]).length() < 0.05);
}
