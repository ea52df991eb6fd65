//! `troupe graph`: the motion graph of a set of clips.

#![allow(clippy::wildcard_imports)]

use crate::*;

/// Clip files named on the command line: files as given, directories expanded (sorted).
pub(crate) fn clip_files(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("{}: cannot list the directory", p.display()))?
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|f| {
                    matches!(
                        f.extension()
                            .and_then(|e| e.to_str())
                            .map(str::to_ascii_lowercase)
                            .as_deref(),
                        Some("bvh" | "glb" | "gltf")
                    )
                })
                .collect();
            v.sort();
            out.extend(v);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Loads clips as motion-graph sources at `fps`.
pub fn load_sources(inputs: &[PathBuf], fps: f64) -> anyhow::Result<Vec<motion_graph::Source>> {
    anyhow::ensure!(
        fps.is_finite() && fps > 0.0,
        "--fps must be a positive number"
    );
    let mut sources = Vec::new();
    for f in clip_files(inputs)? {
        let (skeleton, clip) =
            motion_core::io::load_clip_file(&f).with_context(|| format!("{}", f.display()))?;
        let clip = clip
            .resampled(1.0 / fps)
            .with_context(|| format!("{}: resampling", f.display()))?;
        let name = f.file_name().map_or_else(
            || f.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        sources.push(motion_graph::Source::new(name, skeleton, clip));
    }
    anyhow::ensure!(!sources.is_empty(), "no clip files given");
    Ok(sources)
}

pub(crate) fn graph(args: &GraphArgs) -> anyhow::Result<()> {
    let load = std::time::Instant::now();
    let sources = load_sources(&args.clips, args.fps)?;
    let load_ms = load.elapsed().as_secs_f64() * 1e3;
    let mut options = motion_graph::GraphOptions::default();
    if let Some(d) = args.max_distance {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--max-distance must be a positive number"
        );
        options.max_distance = d;
    }
    let g = motion_graph::MotionGraph::build(sources, &options);
    let s = &g.stats;
    let per_clip: Vec<serde_json::Value> = g
        .sources
        .iter()
        .enumerate()
        .map(|(i, src)| {
            let within = g.pairs.iter().filter(|p| p.a.source == i && p.b.source == i).count();
            let across = g
                .pairs
                .iter()
                .filter(|p| (p.a.source == i) != (p.b.source == i))
                .count();
            serde_json::json!({"clip": src.name, "frames": src.clip.frame_count(), "group": src.group,
                "pairs_within": within, "pairs_with_other_clips": across})
        })
        .collect();
    if args.json {
        let v = serde_json::json!({
            "sources": s.sources, "groups": s.groups, "frames": s.frames, "similar_pairs": s.pairs,
            "transitions": 2 * s.pairs, "load_ms": load_ms, "build_ms": s.build_ms,
            "max_distance": options.max_distance,
            "nearest_distance": {"min": s.nearest_min, "median": s.nearest_median, "max": s.nearest_max},
            "pair_distance_median": s.pair_median, "clips": per_clip,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "{} clips in {} skeleton groups, {} frames at {} fps (loaded in {load_ms:.0} ms)",
        s.sources, s.groups, s.frames, args.fps
    );
    println!(
        "{} similar pairs = {} transitions (forward and backward), built in {:.1} ms",
        s.pairs,
        2 * s.pairs,
        s.build_ms
    );
    println!(
        "nearest-frame distance min / median / max: {:.3} / {:.3} / {:.3}; kept pairs median {:.3} (threshold {})",
        s.nearest_min, s.nearest_median, s.nearest_max, s.pair_median, options.max_distance
    );
    for c in &per_clip {
        println!(
            "  {:<48} {:>5} frames  group {}  {:>4} within  {:>4} with other clips",
            c["clip"].as_str().unwrap_or(""),
            c["frames"],
            c["group"],
            c["pairs_within"],
            c["pairs_with_other_clips"]
        );
    }
    Ok(())
}
