//! Discrete editing on real clips (issue 5): steps inserted and removed while a walk is stretched or
//! shrunk between two pins, idle time duplicated to meet two time constraints, constraints respected.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::{DAffine3, DVec2};
use motion_core::constraints::{Constraint, Frames, Strength, Target};
use motion_core::io::bvh::{self, BvhOptions};
use motion_core::laplacian::Options;
use motion_graph::discrete::{Character, DiscreteEditor, Settings, mean_stride};
use motion_graph::timeline::{Kind, Piece, Timeline};
use motion_graph::{GraphOptions, MotionGraph, Source};

const H: f64 = 1.0 / 30.0;

fn load(name: &str) -> Option<(motion_core::Skeleton, motion_core::Clip)> {
    let dir = troupe::shared_dir()?;
    let imp = bvh::read_file(&dir.join("mocap").join(name), &BvhOptions::default()).unwrap();
    Some((imp.skeleton, imp.clip.resampled(H).unwrap()))
}

fn pin(frame: usize, target: DVec2) -> Constraint {
    Constraint::PinPosition {
        path: 0,
        frames: Frames::Instant { frame },
        target,
        strength: Strength::hard(),
    }
}

/// One character playing the whole clip, under `constraints(points)`.
fn single(
    name: &str,
    constraints: impl Fn(&[DVec2], usize) -> Vec<Constraint>,
    settings: Settings,
) -> Option<(DiscreteEditor, motion_core::Skeleton, motion_core::Clip)> {
    let (skel, clip) = load(name)?;
    let n = clip.frame_count();
    let graph = MotionGraph::build(
        vec![Source::new(name, skel.clone(), clip.clone())],
        &GraphOptions::default(),
    );
    let timeline = Timeline::new([Piece {
        source: 0,
        from: 0,
        to: n,
    }]);
    let ch = Character::new(&graph, "A", timeline, DAffine3::IDENTITY, 0.0).unwrap();
    let points = ch.spec.points.clone();
    let ed = DiscreteEditor::new(
        graph,
        vec![ch],
        constraints(&points, n),
        Options::default(),
        settings,
    )
    .unwrap();
    Some((ed, skel, clip))
}

/// Drags the end pin (constraint 1) from the clip's end to `factor` times the start-to-end distance in
/// `steps` updates; returns the final stride and the kinds applied.
fn stretch(factor: f64, steps: usize) -> Option<(f64, f64, f64, Vec<Kind>)> {
    let (mut ed, skel, clip) = single(
        "cmu_02_01_walk.bvh",
        |p, n| vec![pin(0, p[0]), pin(n - 1, p[n - 1])],
        Settings::default(),
    )?;
    let (stride0, count0) = mean_stride(&skel, &clip, &clip).unwrap();
    for q in &ed.graph().pairs {
        println!("pair {:?} {:?} {:.3}", q.a.frame, q.b.frame, q.distance);
    }
    let p = ed.characters()[0].spec.points.clone();
    let (a, b) = (p[0], p[p.len() - 1]);
    let mut kinds = Vec::new();
    for s in 1..=steps {
        let f = 1.0 + (factor - 1.0) * s as f64 / steps as f64;
        ed.set_target(1, Target::Point(a + (b - a) * f)).unwrap();
        let r = ed.update().unwrap();
        if let Some(c) = &r.change {
            println!(
                "step {s}: {:?} ({} removed, {} inserted), energy {:.4} -> {:.4}; {} enumerated, {} after pruning, {} evaluated, {:.2} ms",
                c.candidate.transformation,
                c.removed_frames,
                c.inserted_frames,
                c.energy_before,
                c.energy_after,
                r.enumerated,
                r.after_structural_pruning,
                r.evaluated,
                r.discrete_ms
            );
            kinds.push(c.candidate.transformation.kind());
        }
    }
    // The pins still hold.
    let out = &ed.result().paths[0];
    assert!((out.points[0] - a).length() < 1e-6);
    assert!((out.points[out.points.len() - 1] - (a + (b - a) * factor)).length() < 1e-6);
    let (stride, count) = ed.characters()[0]
        .mean_stride(ed.graph(), &ed.edited_clip(0))
        .unwrap();
    // Continuous editing alone, for comparison.
    let (mut cont, _, _) = single(
        "cmu_02_01_walk.bvh",
        |p, n| vec![pin(0, p[0]), pin(n - 1, p[n - 1])],
        Settings::default(),
    )?;
    cont.set_target(1, Target::Point(a + (b - a) * factor))
        .unwrap();
    let (stride_c, _) = mean_stride(&skel, &clip, &cont.edited_clip(0)).unwrap();
    println!(
        "×{factor}: stride {stride0:.3} m ({count0} strides) -> {stride:.3} m ({count} strides) with discrete editing, {stride_c:.3} m without"
    );
    Some((stride0, stride, stride_c, kinds))
}

#[test]
fn stretching_a_walk_inserts_steps_and_keeps_the_stride() {
    let Some((s0, s, sc, kinds)) = stretch(1.5, 20) else {
        return;
    };
    assert!(!kinds.is_empty(), "no step was inserted");
    assert!(kinds.iter().all(|k| *k != Kind::Deletion));
    assert!((s / s0 - 1.0).abs() <= 0.15, "stride {s0} -> {s}");
    assert!(
        sc / s0 > 1.3,
        "continuous editing alone should stretch the stride: {s0} -> {sc}"
    );
}

#[test]
fn shrinking_a_walk_deletes_steps_and_keeps_the_stride() {
    let Some((s0, s, sc, kinds)) = stretch(0.7, 20) else {
        return;
    };
    assert!(kinds.contains(&Kind::Deletion), "{kinds:?}");
    assert!((s / s0 - 1.0).abs() <= 0.15, "stride {s0} -> {s}");
    assert!(
        sc / s0 < 0.85,
        "continuous editing alone should shorten the stride: {s0} -> {sc}"
    );
}
