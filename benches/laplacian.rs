//! Criterion group `laplacian`: the continuous core on Table-1-shaped scenes built from real clips.
//!
//! For each scene size (characters × frames) three measurements:
//! - `structure`: a new editor from scratch: rows, sparsity patterns, symbolic analyses, numeric
//!   factorisations and solves of the three systems — what a new kind of constraint costs;
//! - `full`: [`PathEditor::refresh`]: every row re-assembled, every system numerically refactored
//!   (symbolic analyses kept) and solved — the "full update";
//! - `drag`: the dragged pin's target moves with everything cached, in steady state.
//!
//! Sources: the root paths of the long captured clips in `../shared/mocap` at 30 fps (the project's own
//! `assets/clips` when `../shared` is absent).

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec2;
use motion_core::solver::edit::PathEditor;
use motion_core::solver::laplacian::Options;
use troupe_content::bench::{BenchScene, laplacian_scene};

const H: f64 = 1.0 / 30.0;

fn sources() -> Vec<Vec<DVec2>> {
    troupe::bench_sources(H)
}

fn scene(characters: usize, frames: usize) -> BenchScene {
    laplacian_scene(&sources(), characters, frames, H)
}

fn bench_laplacian(c: &mut Criterion) {
    motion_core::solver::sparse::use_one_thread();
    let mut group = c.benchmark_group("laplacian");
    group.sample_size(20);
    for (characters, frames) in [(4, 150), (8, 250), (10, 250), (78, 200)] {
        let s = scene(characters, frames);
        let label = troupe::bench_id(&format!("{characters}x{frames}"));
        group.bench_function(format!("structure/{label}"), |b| {
            b.iter(|| {
                PathEditor::new(s.paths.clone(), s.constraints.clone(), Options::default())
                    .expect("bench scene solves")
            });
        });
        let mut editor =
            PathEditor::new(s.paths.clone(), s.constraints.clone(), Options::default())
                .expect("bench scene solves");
        group.bench_function(format!("full/{label}"), |b| {
            b.iter(|| {
                editor.refresh().expect("bench scene solves");
            });
        });
        editor
            .begin_drag(s.drag_constraint)
            .expect("drag constraint exists");
        let mut k = 0usize;
        group.bench_function(format!("drag/{label}"), |b| {
            b.iter(|| {
                let t = s.drag_targets[k % s.drag_targets.len()];
                k += 1;
                editor.drag_to(t).expect("drag solves");
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench_laplacian);
criterion_main!(benches);
