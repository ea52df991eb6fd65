//! Criterion group `table1`: the paper's scenes as shipped (`assets/scenes`): per scene, one Laplacian
//! drag update with cached factorisations (`laplacian_SCENE`) and one Algorithm 1 update of discrete
//! evaluation (`discrete_SCENE`: enumerate, prune, evaluate, nothing applied), each iteration after a new
//! step of the scene's scripted drag (alternating between two neighbouring targets half-way along it).
//! `troupe bench table1` measures the same over the whole drag and prints it beside the paper's Table 1.

use criterion::{Criterion, criterion_group, criterion_main};
use motion_core::scene::Scene;
use motion_core::scene::reconstruct::SceneEdit;
use motion_core::solver::constraints::Target;
use motion_core::solver::laplacian::Options;
use troupe_content::demo_scenes::SCENES;

fn bench(c: &mut Criterion) {
    motion_core::solver::sparse::use_one_thread();
    let mut group = c.benchmark_group("table1");
    group.sample_size(20);
    for name in SCENES {
        let path = troupe::workspace_root()
            .join("assets/scenes")
            .join(format!("{name}.json"));
        let file = path.display().to_string();
        let loaded = Scene::load(&path).expect("the scene loads");
        let script = loaded.scene.script[0].clone();
        let point = |t: [f64; 2]| Target::Point(glam::DVec2::new(t[0], t[1]));
        let half = script.targets.len() / 2;
        let targets = [point(script.targets[half]), point(script.targets[half - 1])];
        let mut edit =
            SceneEdit::new(&loaded, Options::default(), &file).expect("the scene solves");
        let index = edit
            .paths
            .scene_index
            .iter()
            .position(|&i| i == script.constraint)
            .expect("the handle is a path constraint");
        edit.editor.begin_drag(index).expect("drag starts");
        let mut flip = 0usize;
        group.bench_function(format!("laplacian_{name}"), |b| {
            b.iter(|| {
                flip ^= 1;
                std::hint::black_box(edit.editor.drag_to(targets[flip]).expect("drag step"));
            });
        });
        let (mut ed, _, _) =
            motion_graph::scene_edit::scene_editor(&loaded, &file).expect("discrete editor");
        for t in &script.targets[..half] {
            ed.set_target(index, point(*t)).expect("drag step");
        }
        group.bench_function(format!("discrete_{name}"), |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    flip ^= 1;
                    ed.set_target(index, targets[flip]).expect("drag step");
                    let start = std::time::Instant::now();
                    std::hint::black_box(ed.propose());
                    total += start.elapsed();
                }
                total
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
