//! Profiling aid: repeats the scripted drag (or, with the argument `refresh`, the full update) of the
//! 8x250 benchmark scene; run it under `perf record`.
fn main() {
    motion_core::solver::sparse::use_one_thread();
    let sources = troupe::bench_sources(1.0 / 30.0);
    let s = troupe_content::bench::laplacian_scene(&sources, 8, 250, 1.0 / 30.0);
    let mut ed = motion_core::solver::edit::PathEditor::new(
        s.paths.clone(),
        s.constraints.clone(),
        motion_core::solver::laplacian::Options::default(),
    )
    .expect("solves");
    if std::env::args().any(|a| a == "cold") {
        let t = std::time::Instant::now();
        for _ in 0..100 {
            let e = motion_core::solver::edit::PathEditor::new(
                s.paths.clone(),
                s.constraints.clone(),
                motion_core::solver::laplacian::Options::default(),
            )
            .expect("solves");
            std::hint::black_box(e);
        }
        eprintln!("cold {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / 100.0);
        return;
    }
    if std::env::args().any(|a| a == "refresh") {
        let t = std::time::Instant::now();
        for _ in 0..300 {
            ed.refresh().expect("refresh");
        }
        eprintln!("refresh {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / 300.0);
        return;
    }
    ed.begin_drag(s.drag_constraint).expect("exists");
    let t = std::time::Instant::now();
    let n = 3000;
    for k in 0..n {
        ed.drag_to(s.drag_targets[k % s.drag_targets.len()])
            .expect("drag");
    }
    eprintln!("drag {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / n as f64);
}
