//! `troupe bench scale`: how each stage's cost grows with the crowd — relay crowds of the spiral relay's
//! procedure at about 10, 78, 300 and 1 000 characters (`troupe_content::crowd::relay_crowd`), each
//! dragged by its scripted handle.
//!
//! Per size: building and loading the scene; the first continuous solve (`SceneEdit::new`: structure,
//! factorisations, both phases, the time warp); the Laplacian drag update (`drag_to`, factorisations
//! kept); a whole drag update of the discrete editor (`set_target` — the continuous solve — and one
//! Algorithm 1 update: enumerating, pruning and evaluating the plausible transformations, then the
//! continuous solve of an applied change); full-body refinement of every character once; and the
//! process's peak resident memory after the size (`VmHWM`, Linux; sizes grow, so it is that size's).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use motion_core::solver::constraints::Target;
use serde::Serialize;

use crate::bench::percentile;

/// Median and 95th percentile, milliseconds.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
}

fn spread(v: &[f64]) -> Spread {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    Spread {
        median: percentile(&s, 0.5),
        p95: percentile(&s, 0.95),
    }
}

/// One crowd size.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Characters.
    pub characters: usize,
    /// Frames, all characters.
    pub frames: usize,
    /// Scene constraints.
    pub constraints: usize,
    /// Drag updates measured.
    pub updates: usize,
    /// Whole drag update (continuous solve + discrete evaluation), median ms.
    pub update_ms: f64,
    /// Whole drag update, 95th percentile ms.
    pub update_p95_ms: f64,
    /// Building the scene and loading its clips, ms (once).
    pub build_ms: f64,
    /// The first continuous solve, ms (once).
    pub first_solve_ms: f64,
    /// Laplacian drag update (the continuous editor alone).
    pub laplacian_ms: Spread,
    /// The discrete editor's continuous solve for the new target (`set_target`).
    pub continuous_ms: Spread,
    /// Discrete evaluation of one update (Algorithm 1).
    pub discrete_ms: Spread,
    /// The continuous solve after an applied discrete change (0 for an update without one).
    pub apply_ms: Spread,
    /// Updates that applied a discrete change.
    pub changes: usize,
    /// Candidates evaluated per update (median): those locality and the energy gate left.
    pub evaluated: usize,
    /// Candidates whose scores were reused per update (median): their characters' inputs did not change.
    pub reused: usize,
    /// Candidates skipped per update (median) because their characters were too little deformed.
    pub gated: usize,
    /// Full-body refinement of every character, ms (once).
    pub refine_ms: f64,
    /// Peak resident memory of the process after this size, MB (`None` where it cannot be read).
    pub peak_rss_mb: Option<f64>,
}

/// Peak resident set size of this process, MB, from `/proc/self/status` (Linux).
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Measures the relay crowd of `groups` groups over `clips` with `updates` drag updates.
pub fn measure(clips: &Path, groups: usize, updates: usize) -> anyhow::Result<Row> {
    let t = Instant::now();
    let loaded = troupe_content::crowd::relay_crowd(clips, groups)?;
    let build_ms = ms(t);
    let file = loaded.scene.name.clone();
    let script = loaded
        .scene
        .script
        .first()
        .context("the relay crowd has a scripted drag")?
        .clone();
    let targets: Vec<Target> = script
        .targets
        .iter()
        .map(|t| Target::Point(glam::DVec2::from_array(*t)))
        .collect();
    let frames = loaded.characters.iter().map(|c| c.clip.frame_count()).sum();

    let t = Instant::now();
    let mut edit = motion_core::scene::reconstruct::SceneEdit::new(
        &loaded,
        motion_core::solver::laplacian::Options::default(),
        &file,
    )?;
    let first_solve_ms = ms(t);
    let index = edit
        .paths
        .solver_index(script.constraint)
        .context("the scripted handle is a path constraint")?;
    edit.editor.begin_drag(index)?;
    let mut laplacian = Vec::with_capacity(updates);
    for k in 0..updates {
        let t = Instant::now();
        edit.editor.drag_to(targets[k % targets.len()])?;
        laplacian.push(ms(t));
    }
    edit.editor.end_drag();

    let t = Instant::now();
    let refined = edit.full_clips(&loaded);
    let refine_ms = ms(t);
    drop(refined);
    drop(edit);

    let (mut ed, _, _) = motion_graph::scene_edit::scene_editor(&loaded, &file)?;
    let (mut update, mut continuous, mut discrete, mut apply) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut changes = 0;
    let (mut evaluated, mut reused, mut gated) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..updates {
        let t = Instant::now();
        ed.set_target(index, targets[k % targets.len()])?;
        let set = ms(t);
        let r = ed.update()?;
        update.push(ms(t));
        continuous.push(set);
        discrete.push(r.discrete_ms);
        apply.push(r.continuous_ms);
        changes += usize::from(r.change.is_some());
        evaluated.push(r.evaluated);
        reused.push(r.reused);
        gated.push(r.gated);
    }
    let median_count = |v: &mut Vec<usize>| {
        v.sort_unstable();
        v.get(v.len() / 2).copied().unwrap_or(0)
    };
    let update_spread = spread(&update);
    Ok(Row {
        characters: loaded.characters.len(),
        frames,
        constraints: loaded.scene.constraints.len(),
        updates,
        update_ms: update_spread.median,
        update_p95_ms: update_spread.p95,
        build_ms,
        first_solve_ms,
        laplacian_ms: spread(&laplacian),
        continuous_ms: spread(&continuous),
        discrete_ms: spread(&discrete),
        apply_ms: spread(&apply),
        changes,
        evaluated: median_count(&mut evaluated),
        reused: median_count(&mut reused),
        gated: median_count(&mut gated),
        refine_ms,
        peak_rss_mb: peak_rss_mb(),
    })
}

/// The rows as a text table.
#[must_use]
pub fn table(rows: &[Row]) -> String {
    let mut out = format!(
        "{:>6} {:>8} {:>7} {:>12} {:>12} {:>12} {:>12} {:>10} {:>10} {:>9}\n",
        "chars",
        "frames",
        "updates",
        "update ms",
        "(p95)",
        "laplacian",
        "discrete",
        "refine",
        "1st solve",
        "peak MB"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:>6} {:>8} {:>7} {:>12.1} {:>12.1} {:>12.2} {:>12.1} {:>10.0} {:>10.0} {:>9.0}",
            r.characters,
            r.frames,
            r.updates,
            r.update_ms,
            r.update_p95_ms,
            r.laplacian_ms.median,
            r.discrete_ms.median,
            r.refine_ms,
            r.first_solve_ms,
            r.peak_rss_mb.unwrap_or(f64::NAN)
        );
    }
    out
}

/// A log–log SVG plot of each stage's time per update (median) against characters, with the slope
/// of a linear cost for reference.
#[must_use]
pub fn plot(rows: &[Row]) -> String {
    type Stage = (&'static str, &'static str, fn(&Row) -> f64);
    let (w, h, left, right, top, bottom) = (720.0, 440.0, 70.0, 170.0, 30.0, 50.0);
    let stages: [Stage; 5] = [
        ("whole update", "#222222", |r| r.update_ms),
        ("discrete", "#d62728", |r| r.discrete_ms.median),
        ("continuous (discrete editor)", "#1f77b4", |r| {
            r.continuous_ms.median
        }),
        ("Laplacian drag", "#2ca02c", |r| r.laplacian_ms.median),
        ("refinement (all)", "#9467bd", |r| r.refine_ms),
    ];
    let xs: Vec<f64> = rows.iter().map(|r| r.characters as f64).collect();
    let ys: Vec<f64> = rows
        .iter()
        .flat_map(|r| stages.iter().map(move |s| (s.2)(r)))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let (x0, x1) = (
        xs.iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .max(1.0)
            .log10(),
        xs.iter().copied().fold(1.0, f64::max).log10(),
    );
    let (y0, y1) = (
        ys.iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .log10()
            .floor(),
        ys.iter().copied().fold(1e-3, f64::max).log10().ceil(),
    );
    let (x1, y1) = (x1.max(x0 + 1e-9), y1.max(y0 + 1.0));
    let px = |x: f64| left + (x.max(1e-12).log10() - x0) / (x1 - x0) * (w - left - right);
    let py = |y: f64| h - bottom - (y.max(1e-12).log10() - y0) / (y1 - y0) * (h - top - bottom);
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">
<rect width="{w}" height="{h}" fill="white"/>
<text x="{left}" y="18">time per update against characters (log-log); dotted: linear growth from the smallest crowd</text>
"#
    );
    let mut decade = y0;
    while decade <= y1 + 1e-9 {
        let y = py(10f64.powf(decade));
        let _ = writeln!(
            svg,
            r##"<line x1="{left}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#dddddd"/><text x="{}" y="{:.1}" text-anchor="end">{} ms</text>"##,
            w - right,
            left - 6.0,
            y + 4.0,
            10f64.powf(decade)
        );
        decade += 1.0;
    }
    for r in rows {
        let x = px(r.characters as f64);
        let _ = writeln!(
            svg,
            r##"<line x1="{x:.1}" x2="{x:.1}" y1="{top}" y2="{}" stroke="#eeeeee"/><text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"##,
            h - bottom,
            h - bottom + 16.0,
            r.characters
        );
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle">characters</text>"#,
        (left + w - right) / 2.0,
        h - 12.0
    );
    for (i, (name, colour, value)) in stages.iter().enumerate() {
        let points: Vec<String> = rows
            .iter()
            .filter(|r| value(r).is_finite() && value(r) > 0.0)
            .map(|r| format!("{:.1},{:.1}", px(r.characters as f64), py(value(r))))
            .collect();
        let _ = writeln!(
            svg,
            r#"<polyline fill="none" stroke="{colour}" stroke-width="2" points="{}"/>"#,
            points.join(" ")
        );
        if let (Some(first), Some(last)) = (rows.first(), rows.last()) {
            let v = value(first);
            if v.is_finite() && v > 0.0 {
                let linear = v * last.characters as f64 / first.characters as f64;
                let _ = writeln!(
                    svg,
                    r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{colour}" stroke-dasharray="2,3" opacity="0.6"/>"#,
                    px(first.characters as f64),
                    py(v),
                    px(last.characters as f64),
                    py(linear)
                );
            }
        }
        let ly = top + 20.0 + 18.0 * i as f64;
        let _ = writeln!(
            svg,
            r#"<line x1="{}" x2="{}" y1="{ly:.1}" y2="{ly:.1}" stroke="{colour}" stroke-width="2"/><text x="{}" y="{:.1}">{name}</text>"#,
            w - right + 8.0,
            w - right + 28.0,
            w - right + 32.0,
            ly + 4.0
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// Runs the bench over the sizes named in `only` (character counts, e.g. `78`; all when empty), with
/// at most `runs` drag updates per size (the script has 24), and writes `scale.json`, `scale.svg` and
/// `scale.txt` to `out` when given.
pub fn run(
    clips: &Path,
    only: &[String],
    runs: usize,
    out: Option<&PathBuf>,
    json: bool,
) -> anyhow::Result<()> {
    let sizes: Vec<String> = troupe_content::crowd::SCALE_GROUPS
        .iter()
        .map(|g| (4 * g + 2).to_string())
        .collect();
    if let Some(unknown) = only.iter().find(|o| !sizes.contains(o)) {
        anyhow::bail!(
            "no relay crowd of {unknown} characters: `--scene` takes {}",
            sizes.join(", ")
        );
    }
    motion_core::solver::sparse::use_one_thread();
    let mut rows = Vec::new();
    for groups in troupe_content::crowd::SCALE_GROUPS {
        let characters = 4 * groups + 2;
        if !only.is_empty() && !only.iter().any(|o| *o == characters.to_string()) {
            continue;
        }
        let row = measure(clips, groups, runs.clamp(1, 24))
            .with_context(|| format!("the relay crowd of {characters} characters"))?;
        if !json {
            eprintln!(
                "{characters} characters: update {:.1} ms (p95 {:.1})",
                row.update_ms, row.update_p95_ms
            );
        }
        rows.push(row);
    }
    let text = table(&rows);
    if json {
        say!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{text}");
        say!(
            "update = a whole drag update of the discrete editor (continuous solve + discrete evaluation, \
             medians and 95th percentiles over the updates); laplacian = the continuous editor's drag \
             update alone; refine = full-body refinement of every character, once; one solver thread"
        );
    }
    if let Some(out) = out {
        std::fs::create_dir_all(out).map_err(|e| motion_core::MotionError::io(out, e))?;
        let mut j = serde_json::to_string_pretty(&rows)?;
        j.push('\n');
        motion_core::io::write_atomic(&out.join("scale.json"), j.as_bytes())?;
        motion_core::io::write_atomic(&out.join("scale.svg"), plot(&rows).as_bytes())?;
        motion_core::io::write_atomic(&out.join("scale.txt"), text.as_bytes())?;
    }
    Ok(())
}
