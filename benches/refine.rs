//! Criterion group `refine`: full-body refinement (foot contacts) of every character of Table-1-shaped
//! scenes (4×150, 8×250, 78×200 frames) after their paths were edited.
//!
//! Characters are windows of the shared captured walks (the project's own walk when `../shared` is
//! absent), laid side by side; each path is bent by pinning its start and middle and turning its end by
//! 60° about the middle, then every character is refined.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DMat2, DVec2};
use motion_core::Clip;
use motion_core::body::contact::ContactOptions;
use motion_core::body::path::{PathOptions, RootPath};
use motion_core::body::skeleton::Skeleton;
use motion_core::io::bvh::{self, BvhOptions};
use motion_core::solver::constraints::{Constraint, Frames, Strength};
use motion_core::solver::edit::PathEditor;
use motion_core::solver::laplacian::{Options, PathSpec};

const H: f64 = 1.0 / 30.0;

fn sources() -> Vec<(Skeleton, Clip)> {
    let mut files = Vec::new();
    if let Some(dir) = troupe::shared_dir() {
        for f in [
            "cmu_16_11_walk_veer_left.bvh",
            "bandai1_walk_normal_001.bvh",
            "cmu_131_01_start_walk_stop.bvh",
        ] {
            files.push(dir.join("mocap").join(f));
        }
    }
    if files.is_empty() {
        files.push(troupe::workspace_root().join("assets/clips/walk_start_stop.bvh"));
    }
    files
        .iter()
        .map(|f| {
            let imp = bvh::read_file(f, &BvhOptions::default()).expect("bench clip loads");
            (imp.skeleton, imp.clip.resampled(H).expect("resamples"))
        })
        .collect()
}

/// Characters (skeleton, source window, path-edited window).
fn scene(characters: usize, frames: usize) -> Vec<(Skeleton, Clip, Clip)> {
    let src = sources();
    (0..characters)
        .map(|c| {
            let (skel, clip) = &src[c % src.len()];
            let n = clip.frame_count();
            // Tile short clips by repeating them (only the motion of the window matters here).
            let mut long = clip.clone();
            while long.frame_count() < frames {
                long.concatenate(clip).expect("same skeleton");
            }
            let offset = (c * 17) % (long.frame_count() - frames + 1).max(1);
            let window = long.trimmed(offset..offset + frames).expect("window fits");
            let rp = RootPath::extract(skel, &window, &PathOptions::default());
            let p = &rp.points;
            let (mid, last) = (frames / 2, frames - 1);
            let turn = DMat2::from_angle(1.05);
            let pin = |frame: usize, target: DVec2| Constraint::PinPosition {
                character: 0,
                frames: Frames::Instant { frame },
                target,
                strength: Strength::hard(),
            };
            let cons = vec![
                pin(0, p[0]),
                pin(mid, p[mid]),
                pin(last, p[mid] + turn * (p[last] - p[mid])),
            ];
            let spec = PathSpec {
                facings: Some(rp.facings.clone()),
                ..PathSpec::new(p.clone(), H)
            };
            let ed =
                PathEditor::new(vec![spec], cons, Options::default()).expect("bench path solves");
            let out = &ed.result().paths[0];
            let edited = motion_core::scene::reconstruct::with_roots(
                &window,
                &rp.recompose_with(&out.points, &out.flipped, &out.rigid_rotation),
            );
            let _ = n;
            (skel.clone(), window, edited)
        })
        .collect()
}

fn bench_refine(c: &mut Criterion) {
    let mut group = c.benchmark_group("refine");
    group.sample_size(10);
    for (characters, frames) in [(4, 150), (8, 250), (78, 200)] {
        let s = scene(characters, frames);
        group.bench_function(troupe::bench_id(&format!("{characters}x{frames}")), |b| {
            b.iter(|| {
                for (skel, source, edited) in &s {
                    std::hint::black_box(motion_core::body::refine::refine_feet(
                        skel,
                        source,
                        edited,
                        &ContactOptions::default(),
                    ));
                }
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench_refine);
criterion_main!(benches);
