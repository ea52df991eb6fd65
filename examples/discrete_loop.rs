//! Profiling helper: repeats one discrete-evaluation update of the 4×150 benchmark scene.
//! `cargo run --release --example discrete_loop [characters frames iterations]`

use motion_core::io::bvh::{self, BvhOptions};
use motion_graph::Source;
use motion_graph::discrete::Settings;
use troupe_content::bench::discrete::discrete_scene;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (characters, frames, iterations) = match args[..] {
        [c, f, i] => (c, f, i),
        _ => (4, 150, 200),
    };
    // The project's walks, or with SHARED set the shared captured walks the criterion bench uses.
    let files: Vec<std::path::PathBuf> = match troupe::shared_dir() {
        Some(d) if std::env::var_os("SHARED").is_some() => [
            "cmu_16_11_walk_veer_left.bvh",
            "bandai1_walk_normal_001.bvh",
            "cmu_02_01_walk.bvh",
            "cmu_iclone_07_01_walk.bvh",
        ]
        .iter()
        .map(|f| d.join("mocap").join(f))
        .collect(),
        _ => ["walk.bvh", "walk_start_stop.bvh"]
            .iter()
            .map(|f| troupe::workspace_root().join("assets/clips").join(f))
            .collect(),
    };
    let sources: Vec<Source> = files
        .iter()
        .map(|f| {
            let imp = bvh::read_file(f, &BvhOptions::default()).expect("clip loads");
            let clip = imp.clip.resampled(1.0 / 30.0).expect("resamples");
            Source::new(f.display().to_string(), imp.skeleton, clip)
        })
        .collect();
    let mut scene =
        discrete_scene(sources, characters, frames, Settings::default()).expect("scene builds");
    if std::env::var_os("BASE").is_some() {
        let r = scene.editor.result();
        eprintln!(
            "full solve: shape {:.3e} scale {:.3e} time {:.3e}",
            r.spatial.shape, r.spatial.scale, r.time_energy
        );
        for k in 0..characters {
            let e = scene
                .editor
                .evaluate(k, None, motion_graph::discrete::Evaluation::Subsampled);
            let f = scene
                .editor
                .evaluate(k, None, motion_graph::discrete::Evaluation::Full);
            eprintln!("character {k}: unchanged energy {e:?} subsampled, {f:?} full");
        }
        return;
    }
    if std::env::var_os("KINDS").is_some() {
        let t = scene.drag_targets[10];
        scene
            .editor
            .set_target(scene.drag_constraint, t)
            .expect("drag solves");
        let (_, _, c) = scene.editor.candidates();
        let mut counts = std::collections::BTreeMap::new();
        for x in &c {
            if scene.editor.full_energy(x.character) >= scene.editor.settings().min_gain {
                *counts
                    .entry((x.character, format!("{:?}", x.transformation.kind())))
                    .or_insert(0) += 1;
            }
        }
        eprintln!("{counts:?}");
        return;
    }
    if std::env::var_os("TRACE").is_some() {
        trace(&mut scene);
        return;
    }
    let mut total = 0.0;
    let mut evaluated = 0;
    for i in 0..iterations {
        // A new drag step before every update (alternating between two targets), not timed.
        let t = scene.drag_targets[10 + i % 2];
        scene
            .editor
            .set_target(scene.drag_constraint, t)
            .expect("drag solves");
        let start = std::time::Instant::now();
        let (report, _) = scene.editor.propose();
        total += start.elapsed().as_secs_f64();
        evaluated = report.evaluated;
    }
    let ms = total * 1e3 / iterations as f64;
    eprintln!("{evaluated} candidates evaluated, {ms:.2} ms per update");
}

/// Prints the changes Algorithm 1 makes along the scripted drag (for checking the energies).
#[allow(dead_code)]
fn trace(scene: &mut troupe_content::bench::discrete::DiscreteScene) {
    for (i, t) in scene.drag_targets.clone().iter().enumerate() {
        scene
            .editor
            .set_target(scene.drag_constraint, *t)
            .expect("drag solves");
        let r = scene.editor.update().expect("update");
        if let Some(c) = r.change {
            eprintln!(
                "step {i}: {} {:?}: {:.6} -> {:.6}",
                c.character_name, c.candidate.transformation, c.energy_before, c.energy_after
            );
        }
    }
}
