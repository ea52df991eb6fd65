//! Criterion group `scale`: how the per-update cost grows with the crowd, on the relay crowds of
//! `troupe bench scale` (the spiral relay's procedure over the project's `assets/clips`, the same input
//! on every machine: IDs end `assets`).
//!
//! - `laplacian/N`: the continuous editor's drag update (factorisations kept), N = 10, 78, 302, 1 002
//!   characters;
//! - `update/N`: a whole drag update of the discrete editor — the continuous solve for the new target and
//!   one Algorithm 1 update (enumerate, prune, evaluate, apply the best change and solve once more) —
//!   at 10, 78 and 302 characters (the 1 002 crowd's update takes seconds: `troupe bench scale`
//!   measures it).

use criterion::{Criterion, criterion_group, criterion_main};
use motion_core::scene::LoadedScene;
use motion_core::solver::constraints::Target;
use troupe_content::crowd::{SCALE_GROUPS, relay_crowd};

fn crowd(groups: usize) -> (LoadedScene, Vec<Target>) {
    let clips = troupe::workspace_root().join("assets/clips");
    let loaded = relay_crowd(&clips, groups).expect("the relay crowd builds");
    let targets = loaded.scene.script[0]
        .targets
        .iter()
        .map(|t| Target::Point(glam::DVec2::from_array(*t)))
        .collect();
    (loaded, targets)
}

fn bench_scale(c: &mut Criterion) {
    motion_core::solver::sparse::use_one_thread();
    let mut group = c.benchmark_group("scale");
    group.sample_size(10);
    for groups in SCALE_GROUPS {
        let (loaded, targets) = crowd(groups);
        let n = loaded.characters.len();
        let file = loaded.scene.name.clone();
        let handle = loaded.scene.script[0].constraint;
        let mut edit = motion_core::scene::reconstruct::SceneEdit::new(
            &loaded,
            motion_core::solver::laplacian::Options::default(),
            &file,
        )
        .expect("the relay crowd solves");
        let index = edit
            .paths
            .solver_index(handle)
            .expect("the handle is a pin");
        edit.editor.begin_drag(index).expect("the handle drags");
        let mut k = 0usize;
        group.bench_function(format!("laplacian/{n}/assets"), |b| {
            b.iter(|| {
                edit.editor
                    .drag_to(targets[k % targets.len()])
                    .expect("the drag solves");
                k += 1;
            });
        });
        drop(edit);
        if n > 500 {
            continue;
        }
        let (mut ed, _, _) =
            motion_graph::scene_edit::scene_editor(&loaded, &file).expect("discrete editor");
        let mut k = 0usize;
        group.bench_function(format!("update/{n}/assets"), |b| {
            b.iter(|| {
                ed.set_target(index, targets[k % targets.len()])
                    .expect("the drag solves");
                ed.update().expect("the update runs");
                k += 1;
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench_scale);
criterion_main!(benches);
