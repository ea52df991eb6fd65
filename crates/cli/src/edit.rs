//! `troupe scene`, `troupe solve` and `troupe edit`: checking a scene, solving a path problem, and
//! editing a scene into BVH, GLB and a report (with discrete editing when the scene asks for it).

#![allow(clippy::wildcard_imports)]

use crate::*;

pub(crate) fn scene(args: &SceneArgs) -> anyhow::Result<()> {
    #[derive(Serialize)]
    struct CharacterSummary {
        name: String,
        joints: usize,
        frames: usize,
        duration_s: f64,
        time_offset_s: f64,
    }
    let loaded = motion_core::scene::Scene::load(&args.file)?;
    let summary: Vec<CharacterSummary> = loaded
        .characters
        .iter()
        .zip(&loaded.scene.characters)
        .map(|(c, spec)| CharacterSummary {
            name: c.name.clone(),
            joints: c.skeleton.joint_count(),
            frames: c.clip.frame_count(),
            duration_s: c.clip.duration(),
            time_offset_s: spec.time_offset,
        })
        .collect();
    if args.json {
        say!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "file": args.file.display().to_string(),
                "characters": summary,
                "props": loaded.scene.props.len(),
                "constraints": loaded.scene.constraints.len(),
                "discrete_enabled": loaded.scene.discrete.enabled,
            }))?
        );
    } else {
        say!(
            "{}: {} characters, {} props, {} constraints",
            args.file.display(),
            summary.len(),
            loaded.scene.props.len(),
            loaded.scene.constraints.len()
        );
        for c in &summary {
            say!(
                "  {}: {} joints, {} frames ({:.2} s) from t = {:.2} s",
                c.name,
                c.joints,
                c.frames,
                c.duration_s,
                c.time_offset_s
            );
        }
    }
    Ok(())
}

pub(crate) fn solve(args: &SolveArgs) -> anyhow::Result<()> {
    let file = args.problem.display().to_string();
    let bytes = motion_core::io::read_file(&args.problem)?;
    let text = std::str::from_utf8(&bytes).map_err(|_| MotionError::Json {
        file: file.clone(),
        path: "(document)".into(),
        message: "not UTF-8 text".into(),
    })?;
    let problem = motion_core::solver::solve_format::Problem::from_json(text, &file)?;
    let solution = problem.solve(&file)?;
    let mut json = serde_json::to_string_pretty(&solution)?;
    json.push('\n');
    if let Some(path) = &args.output {
        write_output(path, json.as_bytes())?;
    } else {
        say!("{}", json.trim_end());
    }
    Ok(())
}

/// Discrete editing of a scene whose `discrete.enabled` is set: the edited scene (its clip paths made
/// relative to `out`) and the report section.
pub(crate) fn discrete_stage(
    loaded: &motion_core::scene::LoadedScene,
    file: &str,
    out: &Path,
) -> anyhow::Result<(motion_core::scene::Scene, serde_json::Value)> {
    let start = std::time::Instant::now();
    let outcome = motion_graph::scene_edit::edit_scene(loaded, file, 50)?;
    let total_ms = start.elapsed().as_secs_f64() * 1e3;
    let changes: Vec<serde_json::Value> = outcome
        .changes
        .iter()
        .map(|c| {
            let t = c.candidate.transformation;
            serde_json::json!({
                "character": c.character_name,
                "kind": t.kind(),
                "after_frame": t.after(),
                "removed_frames": c.removed_frames,
                "inserted_frames": c.inserted_frames,
                "energy_before": c.energy_before,
                "energy_after": c.energy_after,
            })
        })
        .collect();
    let updates: Vec<serde_json::Value> = outcome
        .updates
        .iter()
        .map(|u| {
            serde_json::json!({
                "enumerated": u.enumerated, "after_pruning": u.after_structural_pruning,
                "evaluated": u.evaluated, "gated": u.gated, "discrete_ms": u.discrete_ms,
                "continuous_ms": u.continuous_ms,
            })
        })
        .collect();
    let g = &outcome.graph;
    let section = serde_json::json!({
        "graph": {"clips": g.sources, "frames": g.frames, "similar_pairs": g.pairs, "build_ms": g.build_ms},
        "changes": changes,
        "updates": updates,
        "rank_correlation": outcome.rank.map(|(r, n)| serde_json::json!({"spearman": r, "candidates": n})),
        "total_ms": total_ms,
    });
    Ok((outcome.scene.rebased(&loaded.base_dir, out), section))
}

pub(crate) fn edit(args: &EditArgs) -> anyhow::Result<()> {
    let file = args.scene.display().to_string();
    let mut loaded = motion_core::scene::Scene::load(&args.scene)?;
    // Everything is written into a staging directory beside `--out` and renamed into place at the end.
    let out = motion_core::io::OutputDir::prepare(&args.out)?;
    let stage = out.staging().to_path_buf();
    let mut discrete = None;
    if loaded.scene.discrete.enabled {
        // Clip paths relative to the staging directory are relative to `--out` too: both are children
        // of the same directory.
        let (scene, section) = discrete_stage(&loaded, &file, &stage)?;
        let mut text = serde_json::to_string_pretty(&scene)?;
        text.push('\n');
        // The edited scene is loaded back from its own text, as a user would open it.
        let edited_path = args.out.join("scene.json");
        let reloaded =
            motion_core::scene::Scene::from_json(&text, &edited_path.display().to_string())?
                .resolve(&stage, &edited_path.display().to_string())?;
        loaded = reloaded;
        discrete = Some((text, section, edited_path));
    }
    let edit = motion_core::scene::reconstruct::SceneEdit::new(
        &loaded,
        motion_core::solver::laplacian::Options::default(),
        &file,
    )?;
    // Everything is computed before anything is written.
    let (clips, report) = edit.outputs(&loaded)?;
    let glb = motion_core::io::export::scene_glb(&loaded, &clips, &report.clock, !args.no_mesh)?;
    let mut report_value = serde_json::to_value(&report)?;
    if let (Some((_, section, _)), Some(obj)) = (&discrete, report_value.as_object_mut()) {
        obj.insert("discrete".into(), section.clone());
    }
    // The file each character is written to (names that sanitise alike get -2, -3, …).
    let stems =
        motion_core::io::export::unique_stems(loaded.characters.iter().map(|c| c.name.as_str()));
    if let Some(list) = report_value
        .get_mut("characters")
        .and_then(serde_json::Value::as_array_mut)
    {
        for (c, stem) in list.iter_mut().zip(&stems) {
            c["file"] = serde_json::json!(format!("{stem}.bvh"));
        }
    }
    let mut report_json = serde_json::to_string_pretty(&report_value)?;
    report_json.push('\n');
    let written = motion_core::io::export::write_bvhs(&loaded, &clips, &stage)?;
    motion_core::io::write_atomic(&stage.join("scene.glb"), &glb)?;
    motion_core::io::write_atomic(&stage.join("report.json"), report_json.as_bytes())?;
    if let Some((text, _, _)) = &discrete {
        motion_core::io::write_atomic(&stage.join("scene.json"), text.as_bytes())?;
    }
    out.commit()?;
    let glb_path = args.out.join("scene.glb");
    let report_path = args.out.join("report.json");
    if let Some((_, section, path)) = &discrete {
        let n = section["changes"].as_array().map_or(0, Vec::len);
        say!(
            "discrete editing: {n} changes in {} updates ({:.0} ms); edited scene written to {}",
            section["updates"].as_array().map_or(0, Vec::len),
            section["total_ms"].as_f64().unwrap_or(0.0),
            path.display()
        );
    }
    say!(
        "{}: {} characters edited, {:.3} s of motion, {} frames per file",
        file,
        loaded.characters.len(),
        edit.end_time(),
        report.clock.frames
    );
    if report.clock.start_s < 0.0 {
        say!(
            "  a character starts before 0 s: frame 0 of every file is at {:.3} s (report.json: clock.start_s)",
            report.clock.start_s
        );
    }
    for c in &report.characters {
        say!(
            "  {}: path {:.2} m -> {:.2} m, time {:.2}-{:.2} s, steps x{:.2}-x{:.2}, {} rigid frames",
            c.name,
            c.path_length_m[0],
            c.path_length_m[1],
            if c.time_span_s[0].abs() < 5e-3 {
                0.0
            } else {
                c.time_span_s[0]
            },
            c.time_span_s[1],
            c.time_step_ratio[0],
            c.time_step_ratio[1],
            c.rigid_frames
        );
        let r = &c.refinement;
        if r.legs_found {
            say!(
                "    feet: sliding {:.3} m/s in the source, {:.3} after path editing, {:.3} after refinement; contact error {:.1e} m, {} unreachable frames",
                r.foot_sliding_m_s[0],
                r.foot_sliding_m_s[1],
                r.foot_sliding_m_s[2],
                r.max_contact_error_m,
                r.unreachable_frames
            );
        }
    }
    say!(
        "  hard residual {:.1e}, soft rms {:.1e} m, solve {:.2} ms",
        report.solution.residuals.hard_max,
        report.solution.residuals.soft_rms,
        report.solution.timing_ms.total_ms
    );
    for w in &report.warnings {
        eprintln!("troupe: warning: {}", printable(&format!("{file}: {w}")));
    }
    for c in &report.characters {
        for e in &c.effectors {
            if e.unreachable_frames > 0 {
                eprintln!(
                    "troupe: warning: {file}: constraints[{}]: target out of reach at {} frames (stays {:.3} m away)",
                    e.constraint, e.unreachable_frames, e.max_distance_m
                );
            }
        }
    }
    say!(
        "wrote {} BVH files, {}, {}",
        written.len(),
        glb_path.display(),
        report_path.display()
    );
    Ok(())
}
