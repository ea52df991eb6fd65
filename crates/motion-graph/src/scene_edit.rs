//! Discrete editing of a scene file: the scene's clips become the motion graph, its characters'
//! segments the timelines, its constraints the solver's, and Algorithm 1 runs update after update until
//! no transformation lowers the energy (at most one change per update, as in an interactive drag). The
//! result is again a scene — segments rewritten, every constraint's frames renumbered — so it can be
//! saved, loaded and edited further.
//!
//! End-effector constraints are not rows of the path solver; their frames are protected
//! ([`crate::discrete::DiscreteEditor::protect`]) so that no transformation removes them. Prop
//! attachments are on the scene clock (seconds) and are not renumbered.

use std::collections::HashMap;

use glam::DVec2;
use motion_core::MotionError;
use motion_core::laplacian::Options;
use motion_core::path::{PathOptions, RootPath};
use motion_core::reconstruct::ScenePaths;
use motion_core::scene::{self, LoadedScene, Scene, Segment};

use crate::discrete::{Change, Character, DiscreteEditor, Settings, UpdateReport};
use crate::graph::{GraphOptions, GraphStats, MotionGraph, Source};
use crate::timeline::{Piece, Timeline, placement_of};

/// What discrete editing did to a scene.
#[derive(Debug)]
pub struct SceneOutcome {
    /// The edited scene (segments and constraint frames renumbered).
    pub scene: Scene,
    /// Changes applied, in order.
    pub changes: Vec<Change>,
    /// Every update's counts and timings.
    pub updates: Vec<UpdateReport>,
    /// The graph that was built.
    pub graph: GraphStats,
    /// Spearman correlation of the subsampled ranking with the full evaluation on the first update's
    /// candidates, and how many were compared.
    pub rank: Option<(f64, usize)>,
}

fn json_err(file: &str, path: impl Into<String>, message: impl Into<String>) -> MotionError {
    MotionError::Json {
        file: file.to_owned(),
        path: path.into(),
        message: message.into(),
    }
}

/// The scene's discrete-editing settings in the optimiser's form.
pub fn settings_of(loaded: &LoadedScene, file: &str) -> Result<Settings, MotionError> {
    let d = &loaded.scene.discrete;
    let mut characters = None;
    if !d.characters.is_empty() {
        let mut v = Vec::new();
        for (i, name) in d.characters.iter().enumerate() {
            v.push(loaded.character_index(name).ok_or_else(|| {
                json_err(
                    file,
                    format!("discrete.characters[{i}]"),
                    format!("unknown character \"{name}\""),
                )
            })?);
        }
        characters = Some(v);
    }
    if !(d.min_interval_s > 0.0 && d.min_interval_s <= d.max_interval_s) {
        return Err(json_err(
            file,
            "discrete.min_interval_s",
            "need 0 < min_interval_s ≤ max_interval_s",
        ));
    }
    Ok(Settings {
        min_interval_s: d.min_interval_s,
        max_interval_s: d.max_interval_s,
        deletion: d.deletion,
        duplication: d.insertion,
        insertion: d.insertion,
        replacement: d.replacement,
        characters,
        time_zones: d.time_zones.clone(),
        regions: d
            .regions
            .iter()
            .map(|r| [DVec2::from(r.min), DVec2::from(r.max)])
            .collect(),
        ..Settings::default()
    })
}

/// A scene's discrete editor: the motion graph of its clip files, one character per scene character
/// (playing its segments as graph pieces), the scene's path constraints and discrete settings, and the
/// end-effector frames protected. Returns the editor, each source's segment template and the graph's
/// statistics.
pub fn scene_editor(
    loaded: &LoadedScene,
    file: &str,
) -> Result<(DiscreteEditor, Vec<Segment>, GraphStats), MotionError> {
    let settings = settings_of(loaded, file)?;
    let frame_time = 1.0 / loaded.scene.frame_rate;
    // Sources: every distinct segment file (with its import settings), whole.
    let mut sources: Vec<Source> = Vec::new();
    let mut templates: Vec<Segment> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut timelines = Vec::new();
    for (i, spec) in loaded.scene.characters.iter().enumerate() {
        let mut pieces = Vec::new();
        for (j, seg) in spec.segments.iter().enumerate() {
            let key = format!("{}\u{0}{:?}\u{0}{:?}", seg.clip, seg.animation, seg.import);
            let s = if let Some(&s) = index.get(&key) {
                s
            } else {
                let (skel, clip) = scene::load_segment_source(&loaded.base_dir, seg, frame_time)
                    .map_err(|e| {
                        json_err(
                            file,
                            format!("characters[{i}].segments[{j}].clip"),
                            e.to_string(),
                        )
                    })?;
                sources.push(Source::new(seg.clip.clone(), skel, clip));
                templates.push(seg.clone());
                index.insert(key, sources.len() - 1);
                sources.len() - 1
            };
            let n = sources[s].clip.frame_count();
            pieces.push(Piece {
                source: s,
                from: seg.from,
                to: seg.to.unwrap_or(n),
            });
        }
        timelines.push(Timeline::new(pieces));
    }
    let graph = MotionGraph::build(sources, &GraphOptions::default());
    let paths = ScenePaths::new(loaded, file)?;
    let mut characters = Vec::new();
    for (k, (c, timeline)) in loaded.characters.iter().zip(timelines).enumerate() {
        let rp = RootPath::extract(&c.skeleton, &c.clip, &PathOptions::default());
        let first = timeline.pieces()[0];
        let placement = placement_of(&rp, &graph.sources[first.source].path, first.from);
        let t0 = loaded.scene.characters[k].time_offset;
        characters.push(Character::new(
            &graph,
            c.name.clone(),
            timeline,
            placement,
            t0,
        )?);
    }
    let graph_stats = graph.stats.clone();
    let mut ed = DiscreteEditor::new(
        graph,
        characters,
        paths.constraints.clone(),
        Options::default(),
        settings,
    )
    .map_err(|e| paths.error(loaded, &e, file))?;
    for c in &loaded.scene.constraints {
        if let scene::Constraint::EndEffector {
            character, frames, ..
        } = c
            && let Some(k) = loaded.character_index(character)
        {
            ed.protect(k, frames.clone());
        }
    }
    Ok((ed, templates, graph_stats))
}

/// Runs discrete editing on `loaded` (up to `max_updates` updates), whatever its `enabled` flag says.
pub fn edit_scene(
    loaded: &LoadedScene,
    file: &str,
    max_updates: usize,
) -> Result<SceneOutcome, MotionError> {
    let (mut ed, templates, graph_stats) = scene_editor(loaded, file)?;
    let rank = ed.rank_check(40).ok();
    let mut updates = Vec::new();
    for _ in 0..max_updates {
        let r = ed
            .update()
            .map_err(|e| MotionError::invalid(format!("{file}: discrete editing: {e}")))?;
        let done = r.change.is_none();
        updates.push(r);
        if done {
            break;
        }
    }
    let changes = ed.history().to_vec();
    // The edited scene: segments from the timelines, constraint frames renumbered change by change.
    let mut out = loaded.scene.clone();
    for (spec, ch) in out.characters.iter_mut().zip(ed.characters()) {
        spec.segments = ch
            .timeline
            .pieces()
            .iter()
            .map(|p| Segment {
                from: p.from,
                to: Some(p.to),
                ..templates[p.source].clone()
            })
            .collect();
    }
    for change in &changes {
        let name = &ed.characters()[change.candidate.character].name;
        let tr = change.candidate.transformation;
        for (i, c) in out.constraints.iter_mut().enumerate() {
            if !c.remap_frames(name, &|f| tr.map(f)) {
                return Err(json_err(
                    file,
                    format!("constraints[{i}]"),
                    format!(
                        "a discrete change of \"{name}\" removed a frame this constraint needs (an internal error)"
                    ),
                ));
            }
        }
    }
    Ok(SceneOutcome {
        scene: out,
        changes,
        updates,
        graph: graph_stats,
        rank,
    })
}
