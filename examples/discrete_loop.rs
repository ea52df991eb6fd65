//! Profiling helper: repeats one discrete-evaluation update of the 4×150 benchmark scene.
//! `cargo run --release --example discrete_loop [characters frames iterations]`

use motion_core::io::bvh::{self, BvhOptions};
use motion_graph::Source;
use motion_graph::bench::discrete_scene;
use motion_graph::discrete::Settings;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (characters, frames, iterations) = match args[..] {
        [c, f, i] => (c, f, i),
        _ => (4, 150, 200),
    };
    let dir = troupe::workspace_root().join("assets/clips");
    let sources: Vec<Source> = ["walk.bvh", "walk_start_stop.bvh"]
        .iter()
        .map(|f| {
            let imp = bvh::read_file(&dir.join(f), &BvhOptions::default()).expect("clip loads");
            Source::new(*f, imp.skeleton, imp.clip)
        })
        .collect();
    let mut scene =
        discrete_scene(sources, characters, frames, Settings::default()).expect("scene builds");
    let t = scene.drag_targets[10];
    scene
        .editor
        .set_target(scene.drag_constraint, t)
        .expect("drag solves");
    let start = std::time::Instant::now();
    let mut evaluated = 0;
    for _ in 0..iterations {
        evaluated = scene.editor.propose().0.evaluated;
    }
    let ms = start.elapsed().as_secs_f64() * 1e3 / iterations as f64;
    eprintln!("{evaluated} candidates, {ms:.2} ms per update");
}
