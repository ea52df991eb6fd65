//! Discrete editing on real clips (issue 5): steps inserted and removed while a walk is stretched or
//! shrunk between two pins, idle time duplicated to meet two time constraints, constraints respected.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want
#![allow(clippy::print_stdout)] // helpers print the measurements the tests assert on

use glam::{DAffine3, DVec2};
use motion_core::io::bvh::{self, BvhOptions};
use motion_core::solver::constraints::{Constraint, Frames, Strength, Target};
use motion_core::solver::laplacian::Options;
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
        character: 0,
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

#[test]
fn time_stretching_start_walk_stop_duplicates_the_idle_part() {
    // The paper's own example (Section 6): two time constraints pull the clip's end later; the standing
    // parts are duplicated rather than the walk slowed down or more walking added.
    let Some((mut ed, _skel, clip)) = single(
        "cmu_131_01_start_walk_stop.bvh",
        |_, n| {
            vec![
                Constraint::AbsoluteTime {
                    character: 0,
                    frame: 0,
                    time: 0.0,
                    strength: Strength::hard(),
                },
                Constraint::AbsoluteTime {
                    character: 0,
                    frame: n - 1,
                    time: (n - 1) as f64 * H,
                    strength: Strength::hard(),
                },
            ]
        },
        Settings::default(),
    ) else {
        return;
    };
    let n = clip.frame_count();
    let speeds = motion_core::body::path::RootPath::extract(
        &ed.graph().sources[0].skeleton,
        &clip,
        &motion_core::body::path::PathOptions::default(),
    )
    .speeds();
    // One speed per frame (the steps' speeds, the last one repeated).
    let speeds: Vec<f64> = (0..clip.frame_count())
        .map(|f| speeds[f.min(speeds.len() - 1)])
        .collect();
    let length0: f64 = ed.characters()[0].original_length;
    let duration0 = (n - 1) as f64 * H;
    let mut changes = Vec::new();
    for s in 1..=20 {
        let t = duration0 * (1.0 + 0.5 * s as f64 / 20.0);
        ed.set_target(1, Target::Scalar(t)).unwrap();
        let r = ed.update().unwrap();
        if let Some(c) = r.change {
            println!(
                "step {s}: {:?}, energy {:.4} -> {:.4}",
                c.candidate.transformation, c.energy_before, c.energy_after
            );
            changes.push(c);
        }
    }
    assert!(!changes.is_empty(), "nothing was duplicated");
    for c in &changes {
        // Every change adds time.
        assert!(c.inserted_frames > c.removed_frames, "{c:?}");
    }
    // The frames played again stand still in the source (mean speed under 0.2 m/s); the walk is there once.
    let ch = &ed.characters()[0];
    for piece in ch.timeline.pieces().iter().skip(1) {
        let mean: f64 = speeds[piece.from..piece.to].iter().sum::<f64>() / piece.len() as f64;
        println!("piece {piece:?}: mean source speed {mean:.2} m/s");
    }
    let played: usize = ch
        .timeline
        .pieces()
        .iter()
        .map(motion_graph::timeline::Piece::len)
        .sum();
    assert!(played > n);
    let mut counts = vec![0usize; n];
    for p in ch.timeline.pieces() {
        for c in &mut counts[p.from..p.to] {
            *c += 1;
        }
    }
    for (f, c) in counts.iter().enumerate() {
        if *c > 1 {
            assert!(
                speeds[f] < 0.2,
                "frame {f} played {c} times moves at {} m/s",
                speeds[f]
            );
        }
    }
    let out = &ed.result().paths[0];
    let length: f64 = out.points.windows(2).map(|w| (w[1] - w[0]).length()).sum();
    let duration = out.times[out.times.len() - 1] - out.times[0];
    println!(
        "length {length0:.3} -> {length:.3} m, duration {duration0:.2} -> {duration:.2} s, {} frames -> {}",
        n,
        out.points.len()
    );
    assert!(
        (length / length0 - 1.0).abs() <= 0.05,
        "{length0} -> {length}"
    );
    assert!((duration - 1.5 * duration0).abs() < 1e-6);
}

#[test]
fn no_transformation_removes_a_frame_under_an_instant_constraint() {
    // A hard pin in the middle of the walk (frame 40, where it is) while the end is pulled out and back.
    let Some((mut ed, _, _)) = single(
        "cmu_02_01_walk.bvh",
        |p, n| vec![pin(0, p[0]), pin(n - 1, p[n - 1]), pin(40, p[40])],
        Settings::default(),
    ) else {
        return;
    };
    let p = ed.characters()[0].spec.points.clone();
    let (a, b) = (p[0], p[p.len() - 1]);
    let source_40 = ed.characters()[0].timeline.source_at(40).unwrap();
    let mut changes = 0;
    for s in (1..=20).chain((0..20).rev()) {
        let f = 1.0 + 0.6 * f64::from(s) / 20.0 - 0.3 * f64::from(u8::from(s < 10));
        ed.set_target(1, Target::Point(a + (b - a) * f)).unwrap();
        changes += usize::from(ed.update().unwrap().change.is_some());
        let Constraint::PinPosition {
            frames: Frames::Instant { frame },
            target,
            ..
        } = ed.constraints()[2]
        else {
            panic!("the pin changed kind");
        };
        assert_eq!(
            ed.characters()[0].timeline.source_at(frame),
            Some(source_40)
        );
        assert!((ed.result().paths[0].points[frame] - target).length() < 1e-6);
    }
    println!("{changes} changes, the pinned frame kept");
    assert!(changes > 0);
}

#[test]
fn locality_settings_are_obeyed() {
    let stretch_with = |settings: Settings| {
        let (mut ed, _, _) = single(
            "cmu_02_01_walk.bvh",
            |p, n| vec![pin(0, p[0]), pin(n - 1, p[n - 1])],
            settings,
        )?;
        let p = ed.characters()[0].spec.points.clone();
        let (a, b) = (p[0], p[p.len() - 1]);
        let mut changes = Vec::new();
        for s in 1..=20 {
            ed.set_target(
                1,
                Target::Point(a + (b - a) * (1.0 + 0.5 * f64::from(s) / 20.0)),
            )
            .unwrap();
            if let Some(c) = ed.update().unwrap().change {
                let times = ed.result().paths[0].times.clone();
                let points = ed.result().paths[0].points.clone();
                changes.push((c, times, points));
            }
        }
        Some(changes)
    };
    let Some(none) = stretch_with(Settings::default().with_characters(Some(Vec::new()))) else {
        return;
    };
    assert!(none.is_empty(), "a character that may not change changed");
    let only_deletion = stretch_with(
        Settings::default()
            .with_duplication(false)
            .with_insertion(false)
            .with_replacement(false),
    )
    .unwrap();
    assert!(
        only_deletion
            .iter()
            .all(|(c, _, _)| c.candidate.transformation.kind() == Kind::Deletion)
    );
    // Changes only in the first 1.2 s of the motion.
    let zoned = stretch_with(Settings::default().with_time_zones(vec![[0.0, 1.2]])).unwrap();
    assert!(!zoned.is_empty());
    for (c, times, _) in &zoned {
        let (s, m) = c.candidate.transformation.new_span();
        let after = c.candidate.transformation.after();
        println!(
            "zoned: {:?} at {:.2} s",
            c.candidate.transformation, times[after]
        );
        assert!(s <= times.len() && m < times.len());
        assert!(times[after] <= 1.2 + 1e-9);
    }
    // And only where x is below the walk's start (an empty region: nothing may change).
    let p0 = single(
        "cmu_02_01_walk.bvh",
        |p, n| vec![pin(0, p[0]), pin(n - 1, p[n - 1])],
        Settings::default(),
    )
    .unwrap()
    .0
    .characters()[0]
        .spec
        .points[0];
    let far = stretch_with(
        Settings::default().with_regions(vec![[p0 + DVec2::splat(50.0), p0 + DVec2::splat(60.0)]]),
    )
    .unwrap();
    assert!(far.is_empty(), "changed outside every region");
}

/// Largest frame-to-frame change of any joint's local rotation below the pelvis (radians) and of the
/// pelvis's world position (metres) over frames `range` of `clip`. (Joints above the pelvis, such as
/// Bandai's stationary `joint_Root`, carry the ground alignment of a splice, which moves nothing.)
fn steps(
    skel: &motion_core::Skeleton,
    clip: &motion_core::Clip,
    range: std::ops::Range<usize>,
) -> (f64, f64) {
    let pelvis = skel.pelvis();
    let mut rot: f64 = 0.0;
    let mut root: f64 = 0.0;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for f in range.start.max(1)..range.end.min(clip.frame_count()) {
        for (k, (x, y)) in clip
            .rotations(f - 1)
            .iter()
            .zip(clip.rotations(f))
            .enumerate()
        {
            if k >= pelvis {
                rot = rot.max(x.angle_between(*y));
            }
        }
        clip.world_positions(skel, f - 1, &mut a);
        clip.world_positions(skel, f, &mut b);
        root = root.max((b[pelvis] - a[pelvis]).length());
    }
    (rot, root)
}

/// Angular velocity (rotation vector per frame) of every joint below the pelvis from frame `f − 1` to `f`.
fn omegas(skel: &motion_core::Skeleton, clip: &motion_core::Clip, f: usize) -> Vec<glam::DVec3> {
    let pelvis = skel.pelvis();
    clip.rotations(f - 1)
        .iter()
        .zip(clip.rotations(f))
        .enumerate()
        .filter(|(k, _)| *k >= pelvis)
        .map(|(_, (a, b))| {
            let mut d = a.inverse() * *b;
            if d.w < 0.0 {
                d = -d;
            }
            let (axis, angle) = d.to_axis_angle();
            axis * angle
        })
        .collect()
}

/// Largest change of any joint's angular velocity between consecutive frame pairs, over frames `range`
/// (radians per frame, per frame).
fn velocity_jump(
    skel: &motion_core::Skeleton,
    clip: &motion_core::Clip,
    range: std::ops::Range<usize>,
) -> f64 {
    let mut m: f64 = 0.0;
    for f in range.start.max(2)..range.end.min(clip.frame_count()) {
        let (a, b) = (omegas(skel, clip, f - 1), omegas(skel, clip, f));
        for (x, y) in a.iter().zip(&b) {
            m = m.max((*y - *x).length());
        }
    }
    m
}

#[test]
fn every_splice_of_every_transition_is_smooth() {
    let mut clips: Vec<(String, motion_core::Skeleton, motion_core::Clip)> = Vec::new();
    for name in [
        "cmu_02_01_walk.bvh",
        "cmu_131_01_start_walk_stop.bvh",
        "cmu_16_11_walk_veer_left.bvh",
        "bandai1_walk_normal_001.bvh",
    ] {
        if let Some((s, c)) = load(name) {
            clips.push((name.into(), s, c));
        }
    }
    for name in ["walk.bvh", "walk_start_stop.bvh"] {
        let imp = bvh::read_file(
            &troupe::workspace_root().join("assets/clips").join(name),
            &BvhOptions::default(),
        )
        .unwrap();
        clips.push((name.into(), imp.skeleton, imp.clip));
    }
    for (name, skel, clip) in clips {
        let n = clip.frame_count();
        let graph = MotionGraph::build(
            vec![Source::new(&name, skel.clone(), clip.clone())],
            &GraphOptions::default(),
        );
        let (own_rot, own_root) = steps(&skel, &clip, 0..n);
        let whole = Timeline::new([Piece {
            source: 0,
            from: 0,
            to: n,
        }]);
        let mut worst: (f64, f64) = (0.0, 0.0);
        let mut splices = 0;
        let opts = motion_core::body::contact::ContactOptions::default();
        let own_slide = motion_core::body::refine::refine_feet(&skel, &clip, &clip, &opts)
            .1
            .foot_sliding_m_s[0];
        let mut worst_slide: f64 = 0.0;
        let own_jump = velocity_jump(&skel, &clip, 0..n);
        let mut worst_jump: f64 = 0.0;
        for pair in &graph.pairs {
            let (p, q) = (pair.a.frame, pair.b.frame);
            let mut trs =
                vec![motion_graph::timeline::Transformation::Duplication { after: p, last: q }];
            if q + 1 < n {
                trs.push(motion_graph::timeline::Transformation::Deletion { after: p, last: q });
            }
            for tr in trs {
                let t = tr.apply(&whole);
                let c =
                    motion_graph::timeline::build_clip(&graph, &t, &DAffine3::IDENTITY).unwrap();
                assert_eq!(c.frame_count(), t.len());
                worst_slide = worst_slide.max(
                    motion_core::body::refine::refine_feet(&skel, &c, &c, &opts)
                        .1
                        .foot_sliding_m_s[0],
                );
                for j in t.joins() {
                    let s = steps(&skel, &c, j.saturating_sub(1)..(j + 2).min(c.frame_count()));
                    worst_jump = worst_jump.max(velocity_jump(
                        &skel,
                        &c,
                        j.saturating_sub(1)..(j + 3).min(c.frame_count()),
                    ));
                    worst = (worst.0.max(s.0), worst.1.max(s.1));
                    splices += 1;
                }
            }
        }
        println!(
            "{name}: {} pairs, {splices} splices; worst step at a splice {:.3} rad / {:.3} m, clip's own largest {:.3} rad / {:.3} m; planted-foot sliding {:.3} m/s at worst, the clip's own {:.3}",
            graph.pairs.len(),
            worst.0,
            worst.1,
            own_rot,
            own_root,
            worst_slide,
            own_slide
        );
        // Splicing may add a little sliding (the similar frames differ), never a visible skid: the mean
        // planted-foot speed of the spliced clip stays within 1.5 times the clip's own plus 2 cm/s.
        assert!(
            worst_slide <= 1.5 * own_slide + 0.02,
            "{name}: sliding {worst_slide} vs {own_slide}"
        );
        println!(
            "{name}: joint-velocity jump at a splice {worst_jump:.3} rad/frame², the clip's own largest {own_jump:.3}"
        );
        assert!(splices > 0, "{name}: no transitions");
        assert!(
            worst_jump <= 2.0 * own_jump,
            "{name}: velocity jump {worst_jump} vs {own_jump}"
        );
        assert!(
            worst.0 <= 2.0 * own_rot,
            "{name}: rotation jump {} vs {own_rot}",
            worst.0
        );
        assert!(
            worst.1 <= 2.0 * own_root,
            "{name}: root jump {} vs {own_root}",
            worst.1
        );
    }
}

#[test]
fn subsampled_evaluation_ranks_candidates_as_the_full_one_does() {
    // Spearman correlation of the energy changes of the candidates, subsampled (1/25, partners held)
    // against full resolution with every path solved (Algorithm 1 exactly).
    let mut checked = Vec::new();
    if let Some((mut ed, _, _)) = single(
        "cmu_02_01_walk.bvh",
        |p, n| vec![pin(0, p[0]), pin(n - 1, p[n - 1])],
        Settings::default(),
    ) {
        let p = ed.characters()[0].spec.points.clone();
        let (a, b) = (p[0], p[p.len() - 1]);
        for factor in [1.4, 0.75] {
            ed.set_target(1, Target::Point(a + (b - a) * factor))
                .unwrap();
            let (rho, n) = ed.rank_check(60).unwrap();
            println!("02_01 pulled to ×{factor}: Spearman {rho:.3} over {n} candidates");
            checked.push((rho, n));
        }
    }
    let clips = troupe::workspace_root().join("assets/clips");
    let sources: Vec<Source> = ["walk.bvh", "walk_start_stop.bvh"]
        .iter()
        .map(|f| {
            let imp = bvh::read_file(&clips.join(f), &BvhOptions::default()).unwrap();
            Source::new(*f, imp.skeleton, imp.clip)
        })
        .collect();
    let mut scene =
        troupe_content::bench::discrete::discrete_scene(sources, 4, 250, Settings::default())
            .unwrap();
    for t in &scene.drag_targets.clone() {
        scene.editor.set_target(scene.drag_constraint, *t).unwrap();
    }
    let (rho, n) = scene.editor.rank_check(40).unwrap();
    println!("4×250 Table-1 scene after the drag: Spearman {rho:.3} over {n} candidates");
    checked.push((rho, n));
    // The 4×250 scene's candidate count moves with micrometre changes of the clips (5 with the clips
    // written with a root OFFSET, 4 since the root is written absolute): at least 4 in each check, and
    // enough over all of them.
    let total: usize = checked.iter().map(|(_, n)| n).sum();
    assert!(
        total >= 20,
        "too few candidates compared over all checks ({total})"
    );
    for (rho, n) in checked {
        assert!(n >= 4, "too few candidates compared ({n})");
        assert!(rho >= 0.6, "rank correlation {rho} over {n} candidates");
    }
}
