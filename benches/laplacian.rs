//! Criterion group `laplacian`: the continuous core on Table-1-shaped scenes built from real clips.
//!
//! For each scene size (characters × frames) two measurements:
//! - `full`: build the structure (rows, sparsity pattern, symbolic analysis), assemble, factor and solve
//!   the three systems (shape phase, scale compensation, time warp) — what a new constraint costs;
//! - `drag`: move the dragged pin's target with everything cached — one back-substitution per phase.
//!
//! Sources: the root paths of the long captured clips in `../shared/mocap` at 30 fps (the project's own
//! `assets/clips` when `../shared` is absent).

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use glam::DVec2;
use motion_core::benchmark::{BenchScene, laplacian_scene};
use motion_core::edit::PathEditor;
use motion_core::laplacian::Options;

const H: f64 = 1.0 / 30.0;

fn sources() -> Vec<Vec<DVec2>> {
    troupe::bench_sources(H)
}

fn scene(characters: usize, frames: usize) -> BenchScene {
    laplacian_scene(&sources(), characters, frames, H)
}

fn bench_laplacian(c: &mut Criterion) {
    motion_core::sparse::use_one_thread();
    let mut group = c.benchmark_group("laplacian");
    group.sample_size(20);
    for (characters, frames) in [(4, 150), (8, 250), (10, 250), (78, 200)] {
        let s = scene(characters, frames);
        let label = format!("{characters}x{frames}");
        group.bench_function(format!("full/{label}"), |b| {
            b.iter(|| {
                PathEditor::new(s.paths.clone(), s.constraints.clone(), Options::default())
                    .expect("bench scene solves")
            });
        });
        group.bench_function(format!("drag/{label}"), |b| {
            b.iter_batched_ref(
                || {
                    let mut ed =
                        PathEditor::new(s.paths.clone(), s.constraints.clone(), Options::default())
                            .expect("bench scene solves");
                    ed.begin_drag(s.drag_constraint)
                        .expect("drag constraint exists");
                    (ed, 0usize)
                },
                |(ed, k)| {
                    let t = s.drag_targets[*k % s.drag_targets.len()];
                    *k += 1;
                    ed.drag_to(t).expect("drag solves");
                },
                BatchSize::LargeInput,
            );
        });
    }
    group.finish();
}

criterion_group!(benches, bench_laplacian);
criterion_main!(benches);
