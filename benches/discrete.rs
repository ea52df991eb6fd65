//! Criterion group `discrete`: one update of discrete-transform evaluation (enumerate, prune, evaluate
//! every candidate; Algorithm 1 lines 3–11 without applying) on Table-1-shaped scenes of 4×150, 10×250 and
//! 78×200 frames, half-way through the scripted drag.
//!
//! Sources: the shared captured walks (the project's own walks when `../shared` is absent). The
//! candidate counts before and after pruning are printed once per scene (on standard error).

use criterion::{Criterion, criterion_group, criterion_main};
use motion_core::io::bvh::{self, BvhOptions};
use motion_graph::Source;
use motion_graph::discrete::Settings;
use troupe_content::bench::discrete::discrete_scene;

const H: f64 = 1.0 / 30.0;

fn sources() -> Vec<Source> {
    let mut files = Vec::new();
    if let Some(dir) = troupe::shared_dir() {
        for f in [
            "cmu_16_11_walk_veer_left.bvh",
            "bandai1_walk_normal_001.bvh",
            "cmu_02_01_walk.bvh",
            "cmu_iclone_07_01_walk.bvh",
        ] {
            files.push(dir.join("mocap").join(f));
        }
    }
    if files.is_empty() {
        for f in ["walk.bvh", "walk_start_stop.bvh"] {
            files.push(troupe::workspace_root().join("assets/clips").join(f));
        }
    }
    files
        .iter()
        .map(|f| {
            let imp = bvh::read_file(f, &BvhOptions::default()).expect("bench clip loads");
            Source::new(
                f.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                imp.skeleton,
                imp.clip.resampled(H).expect("resamples"),
            )
        })
        .collect()
}

/// Every clip of `../shared/mocap` (or the project's own) at 30 fps.
fn all_clips() -> Vec<Source> {
    let dir = troupe::shared_dir().map_or_else(
        || troupe::workspace_root().join("assets/clips"),
        |d| d.join("mocap"),
    );
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("clip directory")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            let imp = bvh::read_file(f, &BvhOptions::default()).expect("clip loads");
            Source::new(
                f.display().to_string(),
                imp.skeleton,
                imp.clip.resampled(H).expect("resamples"),
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("discrete");
    group.sample_size(20);
    let clips = all_clips();
    let frames: usize = clips.iter().map(|s| s.clip.frame_count()).sum();
    eprintln!("graph: {} clips, {frames} frames", clips.len());
    group.bench_function(troupe::bench_id("graph_all_clips"), |b| {
        b.iter(|| {
            motion_graph::MotionGraph::build(clips.clone(), &motion_graph::GraphOptions::default())
        });
    });
    for (characters, frames) in [(4, 150), (10, 250), (78, 200)] {
        let mut scene = discrete_scene(sources(), characters, frames, Settings::default())
            .expect("bench scene builds");
        let half = scene.drag_targets.len() / 2;
        let mut changes = 0;
        for t in &scene.drag_targets[..half] {
            scene
                .editor
                .set_target(scene.drag_constraint, *t)
                .expect("drag step solves");
            changes += usize::from(scene.editor.update().expect("update").change.is_some());
        }
        let (report, best) = scene.editor.propose();
        let counts = scene
            .editor
            .constraints()
            .iter()
            .fold([0usize; 2], |mut a, k| {
                a[usize::from(k.strength().hard)] += 1;
                a
            });
        eprintln!(
            "{characters}×{frames}: {} soft / {} hard constraints; candidates {} enumerated, {} after structural pruning, {} evaluated; {changes} changes in the first {half} drag steps; best now {:?}",
            counts[0],
            counts[1],
            report.enumerated,
            report.after_structural_pruning,
            report.evaluated,
            best.map(|b| b.0.transformation.kind())
        );
        // Each iteration follows a new drag step (untimed: that is the continuous solve), alternating
        // between two neighbouring targets so that every update sees changed constraints.
        let targets = [scene.drag_targets[half], scene.drag_targets[half - 1]];
        scene
            .editor
            .set_target(scene.drag_constraint, targets[0])
            .expect("drag step solves");
        let (timed, _) = scene.editor.propose();
        eprintln!(
            "{characters}×{frames}, one timed update: {} evaluated, {} reused, {} skipped as too little deformed",
            timed.evaluated, timed.reused, timed.gated
        );
        let mut flip = 0usize;
        group.bench_function(
            troupe::bench_id(&format!("evaluate_{characters}x{frames}")),
            |b| {
                b.iter_custom(|iters| {
                    let mut total = std::time::Duration::ZERO;
                    for _ in 0..iters {
                        flip ^= 1;
                        scene
                            .editor
                            .set_target(scene.drag_constraint, targets[flip])
                            .expect("drag step solves");
                        let start = std::time::Instant::now();
                        std::hint::black_box(scene.editor.propose());
                        total += start.elapsed();
                    }
                    total
                });
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
