//! `troupe bench laplacian`, and the dispatch of `table1` (`table1.rs`), `scale` (`scale.rs`) and `editor`
//! (`gui`).

#![allow(clippy::wildcard_imports)]

use crate::*;

pub(crate) fn bench_clip_paths(paths: &[PathBuf]) -> Result<Vec<Vec<glam::DVec2>>, MotionError> {
    let mut files = Vec::new();
    let inputs: Vec<PathBuf> = if paths.is_empty() {
        vec![PathBuf::from("assets/clips")]
    } else {
        paths.to_vec()
    };
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(&p)
                .map_err(|e| MotionError::io(&p, e))?
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|f| f.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")))
                .collect();
            v.sort();
            files.extend(v);
        } else {
            files.push(p);
        }
    }
    let mut out = Vec::new();
    for f in &files {
        let imp = bvh::read_file(f, &BvhOptions::default())?;
        let clip = imp.clip.resampled(1.0 / 30.0)?;
        out.push(RootPath::extract(&imp.skeleton, &clip, &PathOptions::default()).points);
    }
    if out.is_empty() {
        return Err(MotionError::invalid(
            "no clips to build benchmark scenes from (pass --clips DIR)",
        ));
    }
    Ok(out)
}

pub(crate) fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

pub(crate) fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    use motion_core::solver::edit::PathEditor;
    use std::time::Instant;
    use troupe_content::bench::laplacian_scene;
    motion_core::solver::sparse::use_one_thread();
    if args.runs == 0 {
        anyhow::bail!("--runs must be at least 1 (a median of no runs is no measurement)");
    }
    if matches!(args.kind, BenchKind::Editor) {
        return gui::bench_editor(args);
    }
    if matches!(args.kind, BenchKind::Scale) {
        let clips = workspace_file("assets/clips");
        return crate::scale::run(&clips, &args.scene, args.runs, args.out.as_ref(), args.json);
    }
    if matches!(args.kind, BenchKind::Table1) {
        let dir = demo_scene()
            .parent()
            .map_or_else(|| PathBuf::from("assets/scenes"), Path::to_path_buf);
        return crate::table1::run(&dir, &args.scene, args.out.as_ref(), args.json);
    }
    let sources = bench_clip_paths(&args.clips)?;
    let runs = args.runs.max(3);
    let mut rows = Vec::new();
    for (characters, frames) in [(4usize, 150usize), (8, 250), (10, 250), (78, 200)] {
        if !args.scene.is_empty() && !args.scene.contains(&format!("{characters}x{frames}")) {
            continue;
        }
        let s = laplacian_scene(&sources, characters, frames, 1.0 / 30.0);
        let options = motion_core::solver::laplacian::Options::default();
        let mut structure = Vec::with_capacity(runs);
        let mut editor = None;
        for _ in 0..runs.min(10) {
            let t = Instant::now();
            let ed = PathEditor::new(s.paths.clone(), s.constraints.clone(), options.clone())?;
            structure.push(t.elapsed().as_secs_f64() * 1e3);
            editor = Some(ed);
        }
        let Some(mut ed) = editor else { continue };
        let mut full = Vec::with_capacity(runs);
        for _ in 0..runs {
            let t = Instant::now();
            ed.refresh()?;
            full.push(t.elapsed().as_secs_f64() * 1e3);
        }
        ed.begin_drag(s.drag_constraint)?;
        let mut drag = Vec::new();
        for k in 0..runs.max(s.drag_targets.len()) {
            let t = Instant::now();
            ed.drag_to(s.drag_targets[k % s.drag_targets.len()])?;
            drag.push(t.elapsed().as_secs_f64() * 1e3);
        }
        full.sort_by(f64::total_cmp);
        drag.sort_by(f64::total_cmp);
        structure.sort_by(f64::total_cmp);
        let counts = s.counts();
        rows.push(serde_json::json!({
            "scene": format!("{characters}x{frames}"),
            "characters": characters,
            "frames": s.frames(),
            "spatial_soft": counts[0], "spatial_hard": counts[1], "temporal_soft": counts[2], "temporal_hard": counts[3],
            "structure_ms": {"median": percentile(&structure, 0.5), "p95": percentile(&structure, 0.95)},
            "full_ms": {"median": percentile(&full, 0.5), "p95": percentile(&full, 0.95)},
            "drag_ms": {"median": percentile(&drag, 0.5), "p95": percentile(&drag, 0.95)},
            "hard_residual": ed.result().spatial.hard_max.max(ed.result().time_hard_max),
        }));
    }
    if args.json {
        say!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        say!(
            "full = assemble + factor + solve all three systems (symbolic analysis cached); structure = a new editor from scratch"
        );
        say!(
            "{:<8} {:>7} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "scene",
            "frames",
            "soft/hard",
            "structure",
            "full med",
            "full p95",
            "drag med",
            "drag p95",
            "hard res"
        );
        for r in &rows {
            say!(
                "{:<8} {:>7} {:>10} {:>8.3}ms {:>8.3}ms {:>8.3}ms {:>8.3}ms {:>8.3}ms {:>10.1e}",
                r["scene"].as_str().unwrap_or(""),
                r["frames"],
                format!(
                    "{}/{}",
                    r["spatial_soft"].as_u64().unwrap_or(0)
                        + r["temporal_soft"].as_u64().unwrap_or(0),
                    r["spatial_hard"].as_u64().unwrap_or(0)
                        + r["temporal_hard"].as_u64().unwrap_or(0)
                ),
                r["structure_ms"]["median"].as_f64().unwrap_or(f64::NAN),
                r["full_ms"]["median"].as_f64().unwrap_or(f64::NAN),
                r["full_ms"]["p95"].as_f64().unwrap_or(f64::NAN),
                r["drag_ms"]["median"].as_f64().unwrap_or(f64::NAN),
                r["drag_ms"]["p95"].as_f64().unwrap_or(f64::NAN),
                r["hard_residual"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}
