//! Discrete editing of a scene file: the scene's clips become the motion graph, its characters'
//! segments the timelines, its constraints the solver's, and Algorithm 1 runs update after update until
//! no transformation lowers the energy (at most one change per update, as in an interactive drag). The
//! result is again a scene — segments rewritten, every constraint's frames renumbered — so it can be
//! saved, loaded and edited further.
//!
//! End-effector constraints are not rows of the path solver; their frames are protected
//! ([`crate::discrete::DiscreteEditor::protect`]) so that no transformation removes them. Prop
//! attachments are on the scene clock (seconds): the frames each pick-up and put-down falls between are
//! protected the same way, and the times follow those frames through the changes (a box put down at
//! the end of a walk that gained two steps is put down two steps later).

use std::collections::HashMap;

use glam::DVec2;
use motion_core::MotionError;
use motion_core::body::path::{PathOptions, RootPath};
use motion_core::scene::reconstruct::ScenePaths;
use motion_core::scene::{self, LoadedScene, Scene, Segment};
use motion_core::solver::constraints::Frames;
use motion_core::solver::laplacian::Options;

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

/// A prop attachment's pick-up or put-down, held to the frames of a carrier it falls between.
struct HeldTime {
    /// Prop, attachment, and 0 for the pick-up or 1 for the put-down.
    at: (usize, usize, usize),
    /// The carrier.
    character: usize,
    /// Index of the frame before the time in the editor's protected frames (the frame after follows).
    protected: usize,
    /// Where between the two frames the time falls (0..1).
    fraction: f64,
}

/// Protects, for every carrier of every prop attachment, the two frames its pick-up and put-down
/// times fall between (as solved before any change), so that no transformation removes the moment
/// a prop changes hands and its frames can be followed through the changes.
fn hold_attachment_frames(loaded: &LoadedScene, ed: &mut DiscreteEditor) -> Vec<HeldTime> {
    let paths = ed.result().paths.clone();
    let mut held = Vec::new();
    for (i, prop) in loaded.scene.props.iter().enumerate() {
        for (j, a) in prop.attachments.iter().enumerate() {
            for (end, t) in [a.pick_up, a.put_down].into_iter().enumerate() {
                for name in &a.characters {
                    let Some(k) = loaded.character_index(name) else {
                        continue;
                    };
                    let times = &paths[k].times;
                    if times.len() < 2 {
                        continue;
                    }
                    let u = motion_core::scene::reconstruct::frame_at_time(times, t);
                    let f0 = (u.floor() as usize).min(times.len() - 2);
                    held.push(HeldTime {
                        at: (i, j, end),
                        character: k,
                        protected: ed.protected().len(),
                        fraction: (u - f0 as f64).clamp(0.0, 1.0),
                    });
                    ed.protect(k, Frames::Instant { frame: f0 });
                    ed.protect(k, Frames::Instant { frame: f0 + 1 });
                }
            }
        }
    }
    held
}

/// Prop attachment times follow their carriers' frames through the discrete changes: a time that fell
/// a fraction of the way from frame `f` to `f + 1` falls as far from where those frames play after the
/// changes. The carrier whose motion changed decides (the first carrier when none did, or several did);
/// a hand-over (a put-down at the time of the next pick-up) stays one moment.
fn retime_attachments(scene: &mut Scene, ed: &DiscreteEditor, held: &[HeldTime]) {
    let paths = &ed.result().paths;
    let protected = ed.protected();
    let changed = |k: usize| ed.history().iter().any(|c| c.candidate.character == k);
    let frame_of = |i: usize| match protected.get(i).map(|(_, f)| f) {
        Some(Frames::Instant { frame }) => Some(*frame),
        _ => None,
    };
    for (i, prop) in scene.props.iter_mut().enumerate() {
        let old: Vec<[f64; 2]> = prop
            .attachments
            .iter()
            .map(|a| [a.pick_up, a.put_down])
            .collect();
        for (j, a) in prop.attachments.iter_mut().enumerate() {
            for end in 0..2 {
                // A hand-over's pick-up is the previous put-down (set below).
                if end == 0
                    && j > 0
                    && motion_core::scene::props::is_hand_over(old[j - 1][1], old[j][0])
                {
                    continue;
                }
                let mine: Vec<&HeldTime> = held.iter().filter(|h| h.at == (i, j, end)).collect();
                let Some(h) = mine
                    .iter()
                    .find(|h| changed(h.character))
                    .or_else(|| mine.first())
                else {
                    continue;
                };
                let (Some(f0), Some(f1)) = (frame_of(h.protected), frame_of(h.protected + 1))
                else {
                    continue;
                };
                let times = &paths[h.character].times;
                let (Some(&t0), Some(&t1)) = (times.get(f0), times.get(f1)) else {
                    continue;
                };
                // Frames inserted between the two: the time stays after the first, by the same step.
                let t1 = if f1 == f0 + 1 {
                    t1
                } else {
                    times.get(f0 + 1).copied().unwrap_or(t1)
                };
                let t = match h.fraction {
                    x if x < 1e-6 => t0,
                    x if x > 1.0 - 1e-6 => t1,
                    x => t0 + x * (t1 - t0),
                };
                // A moment the changes did not move (to solver round-off: a re-solve after a change
                // elsewhere moves it by a few 1e-8 s) keeps its written value.
                let t = if (t - old[j][end]).abs() < motion_core::scene::props::TIME_ROUND_OFF {
                    old[j][end]
                } else {
                    t
                };
                if end == 0 {
                    a.pick_up = t;
                } else {
                    a.put_down = t;
                }
            }
        }
        for j in 1..prop.attachments.len() {
            if motion_core::scene::props::is_hand_over(old[j - 1][1], old[j][0]) {
                prop.attachments[j].pick_up = prop.attachments[j - 1].put_down;
            }
        }
    }
}

/// Runs discrete editing on `loaded` (up to `max_updates` updates), whatever its `enabled` flag says.
pub fn edit_scene(
    loaded: &LoadedScene,
    file: &str,
    max_updates: usize,
) -> Result<SceneOutcome, MotionError> {
    let (mut ed, templates, graph_stats) = scene_editor(loaded, file)?;
    let held = hold_attachment_frames(loaded, &mut ed);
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
    if !changes.is_empty() {
        retime_attachments(&mut out, &ed, &held);
    }
    Ok(SceneOutcome {
        scene: out,
        changes,
        updates,
        graph: graph_stats,
        rank,
    })
}
