//! Laplacian path editing and time warping (issue 3): synthetic invariants first, then real clips.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::{DMat2, DVec2};
use motion_core::solver::constraints::{Constraint, Frames, Strength, Target};
use motion_core::solver::edit::PathEditor;
use motion_core::solver::laplacian::{Options, PathSpec};

const H: f64 = 1.0 / 30.0;

fn pin(path: usize, frame: usize, target: DVec2, hard: bool) -> Constraint {
    Constraint::PinPosition {
        character: path,
        frames: Frames::Instant { frame },
        target,
        strength: if hard {
            Strength::hard()
        } else {
            Strength::soft(1.0)
        },
    }
}

/// A gently curving walk: 1.3 m/s along an arc of radius 6 m.
fn arc(n: usize) -> Vec<DVec2> {
    (0..n)
        .map(|i| {
            let s = i as f64 * 1.3 * H;
            let a = s / 6.0;
            DVec2::new(6.0 * (1.0 - a.cos()), 6.0 * a.sin())
        })
        .collect()
}

fn straight(n: usize) -> Vec<DVec2> {
    (0..n)
        .map(|i| DVec2::new(0.0, i as f64 * 1.3 * H))
        .collect()
}

fn max_dist(a: &[DVec2], b: &[DVec2]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max)
}

fn length(p: &[DVec2]) -> f64 {
    p.windows(2).map(|w| (w[1] - w[0]).length()).sum()
}

#[test]
fn original_constraints_give_the_original() {
    let pts = arc(120);
    let cons = vec![
        pin(0, 0, pts[0], true),
        pin(0, 60, pts[60], false),
        pin(0, 119, pts[119], true),
    ];
    let ed = PathEditor::new(
        vec![PathSpec::new(pts.clone(), H)],
        cons,
        Options::default(),
    )
    .unwrap();
    let out = &ed.result().paths[0];
    assert!(
        max_dist(&out.points, &pts) < 1e-9,
        "{}",
        max_dist(&out.points, &pts)
    );
}

#[test]
fn hard_pins_hold_to_a_nanometre() {
    let pts = arc(150);
    let cons = vec![
        pin(0, 0, DVec2::new(-1.0, 0.5), true),
        pin(0, 149, DVec2::new(3.0, 4.0), true),
        pin(0, 75, DVec2::new(2.0, 2.0), true),
    ];
    let ed = PathEditor::new(
        vec![PathSpec::new(pts, H)],
        cons.clone(),
        Options::default(),
    )
    .unwrap();
    let out = &ed.result().paths[0];
    for c in &cons {
        if let Constraint::PinPosition {
            frames: Frames::Instant { frame },
            target,
            ..
        } = c
        {
            assert!((out.points[*frame] - *target).length() < 1e-9);
        }
    }
    assert!(ed.result().spatial.hard_max < 1e-9);
}

#[test]
fn straight_path_stretched_stays_uniform() {
    let pts = straight(100);
    let len = length(&pts);
    let end = pts[99] + DVec2::new(0.0, 0.5 * len);
    let cons = vec![pin(0, 0, pts[0], true), pin(0, 99, end, true)];
    let ed = PathEditor::new(
        vec![PathSpec::new(pts.clone(), H)],
        cons,
        Options::default(),
    )
    .unwrap();
    let out = &ed.result().paths[0].points;
    let steps: Vec<f64> = out.windows(2).map(|w| (w[1] - w[0]).length()).collect();
    let (lo, hi) = steps
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(*s), b.max(*s)));
    assert!((hi - lo) < 1e-6, "non-uniform stretch {lo}..{hi}");
    assert!((length(out) - 1.5 * len).abs() < 1e-6);
    assert!(out.iter().all(|p| p.x.abs() < 1e-9));
}

#[test]
fn rigid_motion_of_all_pins_moves_the_scene_rigidly() {
    let a = arc(120);
    let b: Vec<DVec2> = a.iter().map(|p| *p + DVec2::new(1.0, 0.0)).collect();
    let cons0 = |rot: DMat2, shift: DVec2| {
        let f = |p: DVec2| rot * p + shift;
        vec![
            pin(0, 0, f(a[0] + DVec2::new(0.2, 0.0)), true),
            pin(0, 119, f(a[119] + DVec2::new(0.5, 0.3)), true),
            Constraint::RelativePosition {
                character: 1,
                frames: Frames::Instant { frame: 60 },
                other: 0,
                other_frame: 60,
                offset: None,
                strength: Strength::hard(),
            },
            pin(1, 0, f(b[0]), false),
        ]
    };
    let paths = vec![PathSpec::new(a.clone(), H), PathSpec::new(b.clone(), H)];
    let ed1 = PathEditor::new(
        paths,
        cons0(DMat2::IDENTITY, DVec2::ZERO),
        Options::default(),
    )
    .unwrap();
    let rot = DMat2::from_angle(0.7);
    let shift = DVec2::new(-2.0, 5.0);
    let moved = vec![
        PathSpec::new(a.iter().map(|p| rot * *p + shift).collect(), H),
        PathSpec::new(b.iter().map(|p| rot * *p + shift).collect(), H),
    ];
    let ed2 = PathEditor::new(moved, cons0(rot, shift), Options::default()).unwrap();
    for k in 0..2 {
        let expect: Vec<DVec2> = ed1.result().paths[k]
            .points
            .iter()
            .map(|p| rot * *p + shift)
            .collect();
        let d = max_dist(&expect, &ed2.result().paths[k].points);
        assert!(d < 1e-8, "path {k}: {d}");
    }
}

#[test]
fn dragging_away_and_back_restores_the_original() {
    let pts = arc(120);
    let cons = vec![pin(0, 0, pts[0], true), pin(0, 119, pts[119], true)];
    let mut ed = PathEditor::new(
        vec![PathSpec::new(pts.clone(), H)],
        cons,
        Options::default(),
    )
    .unwrap();
    ed.begin_drag(1).unwrap();
    for k in 1..=20 {
        ed.drag_to(Target::Point(
            pts[119] + DVec2::new(0.1 * k as f64, -0.05 * k as f64),
        ))
        .unwrap();
    }
    for k in (0..20).rev() {
        ed.drag_to(Target::Point(
            pts[119] + DVec2::new(0.1 * k as f64, -0.05 * k as f64),
        ))
        .unwrap();
    }
    ed.end_drag();
    assert!(max_dist(&ed.result().paths[0].points, &pts) < 1e-9);
}

#[test]
fn contradictory_hard_constraints_are_named() {
    let pts = arc(60);
    let cons = vec![
        pin(0, 0, pts[0], true),
        pin(0, 30, pts[30], false),
        pin(0, 10, DVec2::new(1.0, 1.0), true),
        pin(0, 10, DVec2::new(2.0, 1.0), true),
    ];
    let err = PathEditor::new(vec![PathSpec::new(pts, H)], cons, Options::default()).unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(&err, motion_core::solver::laplacian::EditError::Conflict { constraints, .. } if constraints == &vec![2, 3]),
        "{text}"
    );
}

#[test]
fn time_warp_is_monotone_bounded_and_exact() {
    let paths = vec![
        PathSpec::new(straight(100), H),
        PathSpec::new(straight(100), H),
    ];
    let cons = vec![
        Constraint::AbsoluteTime {
            character: 0,
            frame: 0,
            time: 0.0,
            strength: Strength::hard(),
        },
        Constraint::Duration {
            character: 0,
            from: 0,
            to: 99,
            duration: 99.0 * H * 1.3,
            strength: Strength::hard(),
        },
        Constraint::Sync {
            character: 1,
            frame: 50,
            other: 0,
            other_frame: 20,
            offset: 0.0,
            strength: Strength::hard(),
        },
        // Squeeze the first ten frames hard: the bounds must hold.
        Constraint::Duration {
            character: 0,
            from: 0,
            to: 10,
            duration: 10.0 * H * 0.2,
            strength: Strength::soft(1000.0),
        },
    ];
    let opts = Options::default();
    let ed = PathEditor::new(paths, cons, opts.clone()).unwrap();
    let r = ed.result();
    let t0 = &r.paths[0].times;
    let t1 = &r.paths[1].times;
    for t in [t0, t1] {
        for w in t.windows(2) {
            let step = w[1] - w[0];
            assert!(
                step >= opts.h_min_ratio * H - 1e-9 && step <= opts.h_max_ratio * H + 1e-9,
                "step {step}"
            );
        }
    }
    assert!((t0[99] - t0[0] - 99.0 * H * 1.3).abs() < 1e-9);
    assert!((t1[50] - t0[20]).abs() < 1e-9);
    assert!(r.inequality_iterations > 1, "the squeeze should hit h_min");
}

#[test]
fn tangent_flipping_is_detected_and_headings_stay_continuous() {
    // Squeeze a straight walk: frame 70 is pinned behind frame 40's original place, so the middle of the
    // path must fold back and its tangent turns around there.
    let pts = straight(100);
    let cons = vec![
        pin(0, 0, pts[0], true),
        pin(0, 40, pts[40], true),
        pin(0, 70, pts[30] + DVec2::new(0.02, 0.0), true),
        pin(0, 99, pts[99], true),
    ];
    let opts = Options::default().with_auto_stationary(false);
    let ed = PathEditor::new(vec![PathSpec::new(pts.clone(), H)], cons, opts).unwrap();
    let out = &ed.result().paths[0];
    let flipped: Vec<usize> = out
        .flipped
        .iter()
        .enumerate()
        .filter(|(_, f)| **f)
        .map(|(i, _)| i)
        .collect();
    assert!(
        !flipped.is_empty(),
        "a fold must be reported as tangent flipping"
    );
    assert!(
        flipped.iter().all(|&i| (30..=85).contains(&i)),
        "flips away from the fold: {flipped:?}"
    );
    // The repair (headings interpolated over flagged frames) makes the largest frame-to-frame turn of
    // the recomposed body smaller than it is with the raw, flipped tangents.
    let rp = motion_core::body::path::RootPath {
        points: pts.clone(),
        directions: vec![0.0; 100],
        residuals: vec![glam::DAffine3::IDENTITY; 100],
        facings: vec![0.0; 100],
        degenerate: vec![false; 100],
        frame_time: H,
        degenerate_speed: 0.05,
    };
    let max_turn = |mask: &[bool]| {
        let roots = rp.recompose_with(&out.points, mask, &out.rigid_rotation);
        roots
            .windows(2)
            .map(|w| {
                w[0].transform_vector3(glam::DVec3::Z)
                    .angle_between(w[1].transform_vector3(glam::DVec3::Z))
            })
            .fold(0.0f64, f64::max)
    };
    let raw = max_turn(&[false; 100]);
    let repaired = max_turn(&out.flipped);
    println!(
        "largest turn between frames: raw {:.1}°, repaired {:.1}°",
        raw.to_degrees(),
        repaired.to_degrees()
    );
    assert!(repaired < 0.5 * raw, "repair {repaired} vs raw {raw}");
}

#[test]
fn a_partner_frame_far_out_of_range_is_an_error_not_an_overflow() {
    let paths = vec![PathSpec::new(arc(60), H), PathSpec::new(straight(60), H)];
    let c = Constraint::RelativePosition {
        character: 1,
        frames: Frames::Range {
            frames: [0, 20],
            sample_every: 10,
        },
        other: 0,
        other_frame: usize::MAX,
        offset: None,
        strength: Strength::hard(),
    };
    let err = PathEditor::new(
        paths,
        vec![pin(0, 0, arc(60)[0], true), c],
        Options::default(),
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("frame 18446744073709551615 out of range 0..60 for path 0"),
        "{err}"
    );
}

#[test]
fn misuse_and_bad_options_are_their_own_errors() {
    let paths = vec![PathSpec::new(straight(30), H)];
    let mut editor = PathEditor::new(
        paths.clone(),
        vec![pin(0, 0, DVec2::ZERO, true)],
        Options::default(),
    )
    .unwrap();
    // Dragging before a drag begins names the misuse, not a constraint.
    let e = editor.drag_to(Target::Point(DVec2::ONE)).unwrap_err();
    assert_eq!(e, motion_core::solver::laplacian::EditError::NoDrag);
    let bad = Options::default().with_h_min_ratio(1.5);
    let e = PathEditor::new(paths, vec![pin(0, 0, DVec2::ZERO, true)], bad).unwrap_err();
    assert!(
        matches!(e, motion_core::solver::laplacian::EditError::Options { .. }),
        "{e}"
    );
    assert!(e.to_string().contains("h_min_ratio"), "{e}");
}
