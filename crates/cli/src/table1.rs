//! `troupe bench table1`: the paper's Table 1 on our demo scenes.
//!
//! For each scene: characters, frames, soft and hard path constraints, plausible discrete transformations
//! after pruning (at the end of the scripted drag, and at the start in parentheses, as the paper counts
//! them), discrete changes applied, and the median and 95th-percentile time per update over the scene's
//! scripted drag of discrete evaluation (one Algorithm 1 update: enumerating, pruning and evaluating the
//! plausible transformations, as the paper's column measures; the continuous solve after an applied
//! change is recorded apart) and of Laplacian editing (the continuous drag update with factor reuse). Printed beside the paper's figures, and written as JSON
//! and an SVG plot of per-update latency over the drag.
#![allow(clippy::print_stdout)] // a command's output

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use motion_core::scene::{Constraint, Scene};
use motion_core::solver::constraints::Target;
use serde::Serialize;

/// The paper's Table 1 per example: characters, discrete ms, Laplacian ms (Pentium-era PC, 2009).
pub const PAPER: [(&str, usize, f64, f64); 5] = [
    ("high-five", 4, 45.8, 58.9),
    ("chair", 3, 68.8, 80.2),
    ("adventure", 8, 123.1, 332.4),
    ("stacking", 10, 112.7, 282.5),
    ("relay", 10, 82.8, 206.1),
];

/// The paper's Table 1 per example, as means over its characters: soft and hard path constraints
/// (its hard ones are mostly the rigid rows of stationary sub-paths) and plausible discrete
/// transformations after the edit and (in its parentheses) before it.
pub const PAPER_PER_CHARACTER: [(&str, [f64; 4]); 5] = [
    ("high-five", [10.25, 30.0, 7.75, 4.0]),
    ("chair", [19.0, 84.0, 9.0, 4.0]),
    ("adventure", [9.375, 49.0, 6.375, 6.0]),
    ("stacking", [10.1, 81.2, 6.4, 4.0]),
    ("relay", [12.6, 53.7, 4.0, 3.5]),
];

/// Soft samples a variational constraint over frames `a..=b` stands for, counted as the paper counts
/// them: one every tenth frame, both ends included.
fn samples(a: usize, b: usize) -> usize {
    b.abs_diff(a).div_ceil(10) + 1
}

/// The demo scenes, in table order.
pub use troupe_content::demo_scenes::SCENES;

/// One scene's row.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Scene name.
    pub scene: String,
    /// Characters.
    pub characters: usize,
    /// Frames over all characters.
    pub frames: usize,
    /// Soft path and time constraints (end effectors apart).
    pub soft: usize,
    /// Hard path and time constraints.
    pub hard: usize,
    /// Per character, the way the paper's Table 1 counts: soft constraints (a variational one as its
    /// soft samples every tenth frame), hard constraints (the user's hard ones and one per frame of the
    /// stationary sub-paths kept rigid, at the end of the drag), plausible discrete transformations
    /// after and before the drag — all means over the characters.
    pub per_character: [f64; 4],
    /// Frames of stationary sub-paths kept rigid (hard rows), over all characters.
    pub rigid_frames: usize,
    /// The paper's per-character means for this example ([`PAPER_PER_CHARACTER`]), when it has one.
    pub paper_per_character: Option<[f64; 4]>,
    /// Plausible discrete transformations after pruning at the end of the drag.
    pub discrete_after: usize,
    /// The same at the start.
    pub discrete_before: usize,
    /// Discrete changes applied during the drag.
    pub changes: usize,
    /// Per-update discrete evaluation times, ms, in drag order.
    pub discrete_ms: Vec<f64>,
    /// Per-update Laplacian editing times, ms, in drag order.
    pub laplacian_ms: Vec<f64>,
    /// Per-update time of the continuous solve after an applied discrete change, ms (0 without one).
    pub apply_ms: Vec<f64>,
    /// Median and 95th percentile of `discrete_ms`.
    pub discrete_median_p95: [f64; 2],
    /// Median and 95th percentile of `laplacian_ms`.
    pub laplacian_median_p95: [f64; 2],
    /// The paper's discrete and Laplacian ms for this example, when it has one.
    pub paper_ms: Option<[f64; 2]>,
    /// Largest condition estimate of the continuous core's factorisations at the end of the drag.
    pub condition: f64,
}

fn median_p95(v: &[f64]) -> [f64; 2] {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return [0.0, 0.0];
    }
    let q = |p: f64| s[((s.len() as f64 - 1.0) * p).round() as usize];
    [q(0.5), q(0.95)]
}

/// Measures one scene file.
pub fn measure(path: &Path, name: &str) -> anyhow::Result<Row> {
    let file = path.display().to_string();
    let loaded = Scene::load(path)?;
    let scene = &loaded.scene;
    let script = scene
        .script
        .first()
        .with_context(|| format!("{file}: the scene has no scripted drag (\"script\")"))?;
    let frames = loaded.characters.iter().map(|c| c.clip.frame_count()).sum();
    let (mut soft, mut hard) = (0, 0);
    let (mut soft_samples, mut hard_rows) = (0usize, 0usize);
    for c in &scene.constraints {
        if matches!(c, Constraint::EndEffector { .. }) {
            continue;
        }
        let range = match c {
            Constraint::PinPosition { frames, .. }
            | Constraint::PinDirection { frames, .. }
            | Constraint::RelativePosition { frames, .. }
            | Constraint::RelativeDirection { frames, .. }
            | Constraint::PropRelative { frames, .. } => match frames {
                motion_core::solver::constraints::Frames::Range { frames, .. } => Some(*frames),
                motion_core::solver::constraints::Frames::Instant { .. } => None,
            },
            _ => None,
        };
        if c.strength().hard {
            hard += 1;
            hard_rows += 1;
        } else {
            soft += 1;
            soft_samples += range.map_or(1, |[a, b]| samples(a, b));
        }
    }
    let target = |t: &[f64; 2]| Target::Point(glam::DVec2::new(t[0], t[1]));

    // Laplacian editing over the drag.
    let mut edit = motion_core::scene::reconstruct::SceneEdit::new(
        &loaded,
        motion_core::solver::laplacian::Options::default(),
        &file,
    )?;
    let index = edit
        .paths
        .solver_index(script.constraint)
        .with_context(|| format!("{file}: script[0].constraint: not a path constraint"))?;
    edit.editor
        .begin_drag(index)
        .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let mut laplacian_ms = Vec::new();
    for t in &script.targets {
        let t0 = Instant::now();
        edit.editor
            .drag_to(target(t))
            .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        laplacian_ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    edit.editor.end_drag();
    let condition = edit.editor.result().spatial.condition;
    let rigid_frames: usize = edit
        .editor
        .result()
        .paths
        .iter()
        .map(|p| p.rigid.iter().filter(|r| **r).count())
        .sum();

    // Discrete evaluation over the same drag (one Algorithm 1 update per target).
    let (mut ed, _, _) = motion_graph::scene_edit::scene_editor(&loaded, &file)?;
    let discrete_before = ed.candidates().2.len();
    let mut discrete_ms = Vec::new();
    let mut apply_ms = Vec::new();
    let mut changes = 0;
    for t in &script.targets {
        ed.set_target(index, target(t))
            .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        let r = ed.update().map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        // The paper's column: enumerating and evaluating the plausible transformations (not the
        // continuous solve that follows an applied change, which `apply_ms` holds).
        discrete_ms.push(r.discrete_ms);
        apply_ms.push(r.continuous_ms);
        changes += usize::from(r.change.is_some());
    }
    let discrete_after = ed.candidates().2.len();
    let paper_ms = PAPER.iter().find(|p| p.0 == name).map(|p| [p.2, p.3]);
    let n = loaded.characters.len().max(1) as f64;
    let per_character = [
        soft_samples as f64 / n,
        (hard_rows + rigid_frames) as f64 / n,
        discrete_after as f64 / n,
        discrete_before as f64 / n,
    ];
    Ok(Row {
        per_character,
        rigid_frames,
        paper_per_character: PAPER_PER_CHARACTER
            .iter()
            .find(|p| p.0 == name)
            .map(|p| p.1),
        scene: name.to_owned(),
        characters: loaded.characters.len(),
        frames,
        soft,
        hard,
        discrete_after,
        discrete_before,
        changes,
        discrete_median_p95: median_p95(&discrete_ms),
        laplacian_median_p95: median_p95(&laplacian_ms),
        discrete_ms,
        laplacian_ms,
        apply_ms,
        paper_ms,
        condition,
    })
}

/// The table as text, ours beside the paper's.
#[must_use]
pub fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "scene          chars  frames  soft  hard  discrete    changes  discrete ms (p95)   Laplacian ms (p95)  condition  | per character: soft  hard  discrete | paper: chars  soft  hard  discrete  discrete ms  Laplacian ms"
    );
    for r in rows {
        let paper = PAPER.iter().find(|p| p.0 == r.scene).map_or_else(
            || "|            -     -     -         -            -             -".to_owned(),
            |p| {
                let c = r.paper_per_character.unwrap_or_default();
                format!(
                    "| {:>12}  {:>4.1}  {:>4.1}  {:>3.1} ({:>3.1})  {:>11.1}  {:>12.1}",
                    p.1, c[0], c[1], c[2], c[3], p.2, p.3
                )
            },
        );
        let c = r.per_character;
        let ours = format!(
            "| {:>18.1}  {:>4.1}  {:>3.1} ({:>3.1})",
            c[0], c[1], c[2], c[3]
        );
        let _ = writeln!(
            s,
            "{:<13}  {:>5}  {:>6}  {:>4}  {:>4}  {:>5} ({:>5})  {:>7}  {:>8.2} ({:>7.2})  {:>8.2} ({:>7.2})  {:>9.1e}  {ours} {paper}",
            r.scene,
            r.characters,
            r.frames,
            r.soft,
            r.hard,
            r.discrete_after,
            r.discrete_before,
            r.changes,
            r.discrete_median_p95[0],
            r.discrete_median_p95[1],
            r.laplacian_median_p95[0],
            r.laplacian_median_p95[1],
            r.condition,
        );
    }
    s
}

/// An SVG plot of per-update latency over the drag: one line per scene, discrete solid, Laplacian
/// dashed, log-scaled milliseconds.
#[must_use]
pub fn plot(rows: &[Row]) -> String {
    let (w, h, left, bottom, top, right) = (900.0, 480.0, 70.0, 50.0, 30.0, 170.0);
    let colours = [
        "#d9593f", "#3f7fd9", "#4db35a", "#e6bf33", "#a666cc", "#33bfbf",
    ];
    let all: Vec<f64> = rows
        .iter()
        .flat_map(|r| r.discrete_ms.iter().chain(&r.laplacian_ms))
        .copied()
        .filter(|v| *v > 0.0)
        .collect();
    let lo = all
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
        .max(1e-3)
        .log10()
        .floor();
    let hi = all
        .iter()
        .copied()
        .fold(0.0, f64::max)
        .max(1e-2)
        .log10()
        .ceil()
        .max(lo + 1.0);
    let steps = rows
        .iter()
        .map(|r| r.laplacian_ms.len())
        .max()
        .unwrap_or(1)
        .max(2);
    let x = |i: usize| left + (w - left - right) * i as f64 / (steps - 1) as f64;
    let y = |v: f64| {
        let l = v.max(10f64.powf(lo)).log10();
        top + (h - top - bottom) * (1.0 - (l - lo) / (hi - lo))
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let mut e = lo;
    while e <= hi + 1e-9 {
        let yy = y(10f64.powf(e));
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{yy:.1}" x2="{:.1}" y2="{yy:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{} ms</text>"##,
            w - right,
            left - 6.0,
            yy + 4.0,
            10f64.powf(e)
        );
        e += 1.0;
    }
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">update of the scripted drag</text>"#,
        0.5 * (left + w - right),
        h - 15.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{left}" y="18">time per update (solid: discrete evaluation, dashed: Laplacian editing)</text>"#
    );
    for (k, r) in rows.iter().enumerate() {
        let c = colours[k % colours.len()];
        for (series, dash) in [
            (&r.discrete_ms, ""),
            (&r.laplacian_ms, r#" stroke-dasharray="5,3""#),
        ] {
            let pts: Vec<String> = series
                .iter()
                .enumerate()
                .map(|(i, v)| format!("{:.1},{:.1}", x(i), y(*v)))
                .collect();
            let _ = writeln!(
                s,
                r#"<polyline fill="none" stroke="{c}" stroke-width="1.6"{dash} points="{}"/>"#,
                pts.join(" ")
            );
        }
        let ly = top + 18.0 * k as f64 + 10.0;
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{c}" stroke-width="2"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            w - right + 10.0,
            w - right + 30.0,
            w - right + 36.0,
            ly + 4.0,
            r.scene
        );
    }
    s.push_str("</svg>\n");
    s
}

/// Runs the bench on the demo scenes in `dir` (those named in `only`, all when empty) and writes
/// `table1.json` and `table1.svg` to `out` when given.
pub fn run(dir: &Path, only: &[String], out: Option<&PathBuf>, json: bool) -> anyhow::Result<()> {
    let names: Vec<&str> = SCENES
        .iter()
        .chain(&troupe_content::demo_scenes::MOCAP_SCENES)
        .copied()
        .collect();
    if let Some(unknown) = only.iter().find(|o| !names.contains(&o.as_str())) {
        anyhow::bail!(
            "no Table 1 scene named {unknown:?}: `--scene` takes {}",
            names.join(", ")
        );
    }
    motion_core::solver::sparse::use_one_thread();
    let mut rows = Vec::new();
    for name in names {
        if !only.is_empty() && !only.iter().any(|o| o == name) {
            continue;
        }
        rows.push(measure(&dir.join(format!("{name}.json")), name)?);
    }
    let text = table(&rows);
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{text}");
        println!(
            "discrete = plausible transformations after pruning at the end of the drag (at its start); \
             changes = discrete changes applied; medians (95th percentiles) over {} drag updates; \
             per character = means over the characters counted as the paper's Table 1 counts: a \
             variational constraint as soft samples every tenth frame, the stationary sub-paths' \
             rigid frames as hard constraints",
            rows.first().map_or(0, |r| r.laplacian_ms.len())
        );
    }
    if let Some(out) = out {
        std::fs::create_dir_all(out).map_err(|e| motion_core::MotionError::io(out, e))?;
        let mut j = serde_json::to_string_pretty(&rows)?;
        j.push('\n');
        motion_core::io::write_atomic(&out.join("table1.json"), j.as_bytes())?;
        motion_core::io::write_atomic(&out.join("table1.svg"), plot(&rows).as_bytes())?;
        motion_core::io::write_atomic(&out.join("table1.txt"), text.as_bytes())?;
    }
    Ok(())
}
