//! Discrete path editing (Section 5.2): candidates, pruning, the deformation energy of Eq. (10), and the
//! greedy optimiser of Algorithm 1.
//!
//! On every update of the constraints, [`DiscreteEditor::update`] enumerates the transformations of
//! [`crate::timeline`] that the motion graph allows for every character, prunes them (below), evaluates
//! each survivor and the unchanged motion with Laplacian editing, and applies the one transformation with
//! the lowest energy if it is lower than the unchanged motion's — at most one per update, so the motion
//! changes in small, predictable steps while the user drags. Then the continuous solve runs once on the
//! result (full-body refinement follows, in the caller).
//!
//! **Energy (Eq. 10).** `E = E_shape + E_scale + E_time + c_s |L_s(P') − L_s(P)| + c_t |L_t(P') − L_t(P)|`,
//! with `P` the character's motion when the editor was created and `P'` the transformed, deformed,
//! time-warped one. `E_shape` and `E_scale` are the residuals of the two spatial phases (m²), `E_time` that
//! of the time warp (s², [`motion_core::solver::timewarp`]); energies of a subsampled path are brought to the
//! full-resolution scale (a step standing for `m` frames weighs `1/m`). `c_s =` [`Settings::c_s`]`= 0.01` per
//! metre and `c_t =` [`Settings::c_t`]` = 0.01` per second of length change: small, so a transformation that
//! removes a real stretch (one 2.85 s walk pulled to 1.5× its length has `E_scale ≈ 0.05`) wins, but large
//! enough to break ties towards the motion that keeps its length (an idle rather than a walk cycle to fill
//! time).
//!
//! **Evaluation.** Each candidate is evaluated on its own character's path, *subsampled* (one frame in
//! [`Settings::subsample`], 25 as in the paper, plus every frame that a constraint, a splice or a rigid run
//! needs), with the other characters held where the last full solve put them: a relative constraint
//! becomes a pin at the partner's current position and a synchronisation an absolute time. That is the
//! paper's Algorithm 1 with one approximation — partners do not respond while a candidate is scored —
//! which makes a candidate cost tens of microseconds. [`Evaluation::Full`] scores a candidate the exact
//! way (all paths, every frame) for checking the ranking ([`DiscreteEditor::rank_check`]).
//!
//! **Pruning.** Duration: removed and inserted intervals within [`Settings::min_interval_s`] …
//! [`Settings::max_interval_s`] (0.3–2.0 s). Enclosing: a candidate whose span contains another candidate's
//! of the same kind is dropped. Constraints: no removal of a frame under an instant constraint or of a
//! variational constraint's boundary frames, and relative constraints over a range keep their one-to-one
//! pairing (their length cannot change). Locality: transformation kinds, characters, time zones and ground
//! regions ([`Settings`]).
//!
//! About 1 600 lines: Algorithm 1 with its caches (per-character evaluation systems, pruning by
//! Eq. (10) on subsampled paths, the rank check against the exact evaluation) is one optimiser whose
//! state is shared across its steps.

use std::collections::HashMap;

use glam::{DAffine3, DVec2};
use motion_core::Clip;
use motion_core::body::contact::{self, ContactOptions};
use motion_core::body::path::{PathOptions, RootPath};
use motion_core::clock::Stopwatch;
use motion_core::solver::constraints::{Constraint, Frames, Strength, Target};
use motion_core::solver::edit::{EditResult, PathEditor};
use motion_core::solver::laplacian::{
    EditError, Options, PathSpec, Tangents, rot_left, stationary_runs,
};
use rayon::prelude::*;

use crate::graph::{FrameRef, MotionGraph};
use crate::timeline::{
    Kind, Piece, Timeline, Transformation, build_clip, remap_constraints, spliced_path,
};

/// Factor by which the time-step bounds are widened for the search when the motion as it is cannot meet
/// its time constraints within them ([`DiscreteEditor::new`]).
pub const STEP_BOUND_WIDENING: f64 = 4.0;

/// Settings of discrete editing (the scene's `discrete` block).
#[non_exhaustive]
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::struct_excessive_bools)] // independent on/off switches, one per transformation kind
pub struct Settings {
    /// Shortest interval a transformation may remove or insert, seconds.
    pub min_interval_s: f64,
    /// Longest, seconds.
    pub max_interval_s: f64,
    /// Deletions allowed.
    pub deletion: bool,
    /// Duplications allowed (insertions of the motion's own frames).
    pub duplication: bool,
    /// Insertions of other frames allowed.
    pub insertion: bool,
    /// Replacements allowed.
    pub replacement: bool,
    /// Characters that may change (all when `None`).
    pub characters: Option<Vec<usize>>,
    /// Scene-time intervals where changes may happen (anywhere when empty).
    pub time_zones: Vec<[f64; 2]>,
    /// Ground rectangles `[min, max]` where changes may happen (anywhere when empty).
    pub regions: Vec<[DVec2; 2]>,
    /// Subsampling of the evaluation paths (1 = every frame).
    pub subsample: usize,
    /// `c_s` of Eq. (10), per metre of path-length change.
    pub c_s: f64,
    /// `c_t` of Eq. (10), per second of duration change.
    pub c_t: f64,
    /// A candidate must lower the energy by this fraction of the unchanged motion's energy to be applied
    /// (hysteresis: near-ties such as a cycle replaced by an equal one do not churn the motion).
    pub margin: f64,
    /// … and by at least this much in absolute terms (m²; 2·10⁻⁴ is a centimetre and a half of RMS
    /// deformation over one row — nothing anyone could see).
    pub min_gain: f64,
    /// Weight (in the solver's soft-constraint scale, see [`motion_core::solver::constraints::Strength`]) that
    /// hard constraints take in the subsampled evaluation: 3000 at 30 fps counts as a hundred frames'
    /// shape rows, so they hold to well under a millimetre.
    pub stiff_weight: f64,
}

impl Settings {
    /// These options with [`Settings::min_interval_s`] set to `value`.
    #[must_use]
    pub fn with_min_interval_s(mut self, value: f64) -> Self {
        self.min_interval_s = value;
        self
    }

    /// These options with [`Settings::max_interval_s`] set to `value`.
    #[must_use]
    pub fn with_max_interval_s(mut self, value: f64) -> Self {
        self.max_interval_s = value;
        self
    }

    /// These options with [`Settings::deletion`] set to `value`.
    #[must_use]
    pub fn with_deletion(mut self, value: bool) -> Self {
        self.deletion = value;
        self
    }

    /// These options with [`Settings::duplication`] set to `value`.
    #[must_use]
    pub fn with_duplication(mut self, value: bool) -> Self {
        self.duplication = value;
        self
    }

    /// These options with [`Settings::insertion`] set to `value`.
    #[must_use]
    pub fn with_insertion(mut self, value: bool) -> Self {
        self.insertion = value;
        self
    }

    /// These options with [`Settings::replacement`] set to `value`.
    #[must_use]
    pub fn with_replacement(mut self, value: bool) -> Self {
        self.replacement = value;
        self
    }

    /// These options with [`Settings::characters`] set to `value`.
    #[must_use]
    pub fn with_characters(mut self, value: Option<Vec<usize>>) -> Self {
        self.characters = value;
        self
    }

    /// These options with [`Settings::time_zones`] set to `value`.
    #[must_use]
    pub fn with_time_zones(mut self, value: Vec<[f64; 2]>) -> Self {
        self.time_zones = value;
        self
    }

    /// These options with [`Settings::regions`] set to `value`.
    #[must_use]
    pub fn with_regions(mut self, value: Vec<[DVec2; 2]>) -> Self {
        self.regions = value;
        self
    }

    /// These options with [`Settings::subsample`] set to `value`.
    #[must_use]
    pub fn with_subsample(mut self, value: usize) -> Self {
        self.subsample = value;
        self
    }

    /// These options with [`Settings::c_s`] set to `value`.
    #[must_use]
    pub fn with_c_s(mut self, value: f64) -> Self {
        self.c_s = value;
        self
    }

    /// These options with [`Settings::c_t`] set to `value`.
    #[must_use]
    pub fn with_c_t(mut self, value: f64) -> Self {
        self.c_t = value;
        self
    }

    /// These options with [`Settings::margin`] set to `value`.
    #[must_use]
    pub fn with_margin(mut self, value: f64) -> Self {
        self.margin = value;
        self
    }

    /// These options with [`Settings::min_gain`] set to `value`.
    #[must_use]
    pub fn with_min_gain(mut self, value: f64) -> Self {
        self.min_gain = value;
        self
    }

    /// These options with [`Settings::stiff_weight`] set to `value`.
    #[must_use]
    pub fn with_stiff_weight(mut self, value: f64) -> Self {
        self.stiff_weight = value;
        self
    }
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            min_interval_s: 0.3,
            max_interval_s: 2.0,
            deletion: true,
            duplication: true,
            insertion: true,
            replacement: true,
            characters: None,
            time_zones: Vec::new(),
            regions: Vec::new(),
            subsample: 25,
            c_s: 0.001,
            c_t: 0.001,
            margin: 0.05,
            min_gain: 2e-4,
            stiff_weight: 3000.0,
        }
    }
}

impl Settings {
    fn allows(&self, kind: Kind) -> bool {
        match kind {
            Kind::Deletion => self.deletion,
            Kind::Duplication => self.duplication,
            Kind::Insertion => self.insertion,
            Kind::Replacement => self.replacement,
        }
    }
}

/// One character under discrete editing.
#[derive(Clone, Debug)]
pub struct Character {
    /// Name.
    pub name: String,
    /// Its pieces.
    pub timeline: Timeline,
    /// Ground transform of the first piece.
    pub placement: DAffine3,
    /// The motion (pieces joined).
    pub clip: Clip,
    /// The solver's input for it.
    pub spec: PathSpec,
    /// `L_s(P)`: path length when editing started, metres.
    pub original_length: f64,
    /// `L_t(P)`: duration when editing started, seconds.
    pub original_duration: f64,
}

fn polyline_length(p: &[DVec2]) -> f64 {
    p.windows(2).map(|w| (w[1] - w[0]).length()).sum()
}

impl Character {
    /// A character playing `timeline` of `graph`'s clips, its first piece moved by `placement`, frame 0
    /// at scene time `t0`.
    pub fn new(
        graph: &MotionGraph,
        name: impl Into<String>,
        timeline: Timeline,
        placement: DAffine3,
        t0: f64,
    ) -> Result<Self, motion_core::MotionError> {
        let clip = build_clip(graph, &timeline, &placement)?;
        let first = timeline.pieces()[0].source;
        let spec = spec_of(&graph.sources[first].skeleton, &clip, t0);
        Ok(Self {
            name: name.into(),
            original_length: polyline_length(&spec.points),
            original_duration: clip.duration(),
            timeline,
            placement,
            clip,
            spec,
        })
    }

    /// Mean stride of the edited motion `edited` of this character (see [`mean_stride`]).
    #[must_use]
    pub fn mean_stride(&self, graph: &MotionGraph, edited: &Clip) -> Option<(f64, usize)> {
        let skel = &graph.sources[self.timeline.pieces()[0].source].skeleton;
        mean_stride(skel, &self.clip, edited)
    }
}

/// Mean stride: ground distance between consecutive plants of the same foot (metres), with the number of
/// strides measured; `None` without two plants of one foot. The plants are the contacts of `motion` (the
/// unedited motion, whose feet really stop), the positions those of the same frames in `edited` (which
/// may be path-edited without refinement, where feet slide and contacts cannot be detected).
#[must_use]
pub fn mean_stride(
    skel: &motion_core::Skeleton,
    motion: &Clip,
    edited: &Clip,
) -> Option<(f64, usize)> {
    let c = contact::detect(skel, motion, &ContactOptions::default());
    if !c.found_feet || edited.frame_count() != motion.frame_count() {
        return None;
    }
    let feet = motion_core::body::contact::ankles(skel)?;
    let mut total = 0.0;
    let mut count = 0;
    let mut w = Vec::new();
    for (side, foot) in feet.iter().enumerate() {
        let mut last: Option<DVec2> = None;
        let planted = &c.planted[side];
        for f in 0..planted.len() {
            if planted[f] && (f == 0 || !planted[f - 1]) {
                edited.world_positions(skel, f, &mut w);
                let p = DVec2::new(w[*foot].x, w[*foot].z);
                if let Some(l) = last {
                    total += (p - l).length();
                    count += 1;
                }
                last = Some(p);
            }
        }
    }
    (count > 0).then(|| (total / count as f64, count))
}

fn spec_of(skel: &motion_core::Skeleton, clip: &Clip, t0: f64) -> PathSpec {
    let rp = RootPath::extract(skel, clip, &PathOptions::default());
    let contacts = contact::detect(skel, clip, &ContactOptions::default());
    PathSpec {
        points: rp.points,
        frame_time: clip.frame_time(),
        t0,
        facings: Some(rp.facings),
        planted: contacts.found_feet.then(|| contacts.both()),
        rigid: Vec::new(),
        steps: None,
    }
}

/// A transformation of one character.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Candidate {
    /// The character.
    pub character: usize,
    /// What changes.
    pub transformation: Transformation,
}

/// A transformation applied by an update.
#[derive(Clone, Debug, PartialEq)]
pub struct Change {
    /// Character and transformation.
    pub candidate: Candidate,
    /// Name of the character.
    pub character_name: String,
    /// Energy of the unchanged motion (Eq. 10, as evaluated).
    pub energy_before: f64,
    /// Energy with the transformation.
    pub energy_after: f64,
    /// Frames removed and inserted.
    pub removed_frames: usize,
    /// Frames inserted.
    pub inserted_frames: usize,
}

/// Counts and timings of one update.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UpdateReport {
    /// Transformations the graph allows (before pruning).
    pub enumerated: usize,
    /// After the duration, enclosing and constraint rules.
    pub after_structural_pruning: usize,
    /// After locality: the candidates evaluated in this update.
    pub evaluated: usize,
    /// Candidates of characters whose inputs did not change since their last evaluation (scores reused).
    pub reused: usize,
    /// Candidates of characters too little deformed to gain anything (see [`DiscreteEditor::full_energy`]).
    pub gated: usize,
    /// The change applied, if any.
    pub change: Option<Change>,
    /// Milliseconds spent on enumeration, pruning and evaluation.
    pub discrete_ms: f64,
    /// Milliseconds of the continuous solve after a change (0 when nothing changed).
    pub continuous_ms: f64,
}

/// How a candidate is scored.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Evaluation {
    /// The character's path subsampled, partners held (what [`DiscreteEditor::update`] uses).
    Subsampled,
    /// Every path, every frame (Algorithm 1 exactly).
    Full,
}

#[derive(Clone, Debug, PartialEq)]
struct Memo {
    key: Vec<u64>,
    /// Energy of the unchanged motion, and the best candidate with its energy change.
    base: f64,
    best: Option<(Transformation, f64)>,
}

#[derive(Clone, Debug, Default)]
struct CandidateCache {
    /// Enumerated count and the structurally pruned candidates.
    enumerated: usize,
    kept: Vec<Transformation>,
}

/// Discrete editing of a scene's characters (Algorithm 1) over a motion graph.
pub struct DiscreteEditor {
    graph: MotionGraph,
    characters: Vec<Character>,
    constraints: Vec<Constraint>,
    options: Options,
    settings: Settings,
    editor: PathEditor,
    cache: Vec<Option<CandidateCache>>,
    /// Per character, the inputs of its last evaluation and what it found (exact memoisation: a character
    /// whose constraints, partners and motion did not change scores the same).
    memo: Vec<Option<Memo>>,
    /// Frames of other constraints (end effectors, say) that no transformation may remove.
    protected: Vec<(usize, Frames)>,
    history: Vec<Change>,
    /// Per character, the tangents the solver measures on its path (see [`Tangents`]).
    tangents: Vec<Tangents>,
}

impl std::fmt::Debug for DiscreteEditor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DiscreteEditor")
            .field("characters", &self.characters.len())
            .field("constraints", &self.constraints.len())
            .field("history", &self.history)
            .finish_non_exhaustive()
    }
}

/// Replaces "keep the current relation" in instant relative constraints by the explicit offset or angle
/// (the same numbers: directions measured with the solver's `tangents`), so that the relation survives
/// transformations that move the frames' sources.
fn explicit_relations(specs: &[PathSpec], tangents: &[Tangents], constraints: &mut [Constraint]) {
    for c in constraints.iter_mut() {
        match c {
            Constraint::RelativePosition {
                character: path,
                frames: Frames::Instant { frame },
                other,
                other_frame,
                offset,
                ..
            } if offset.is_none() => {
                let (a, b) = (&specs[*path], &specs[*other]);
                let (Some(pa), Some(pb)) = (a.points.get(*frame), b.points.get(*other_frame))
                else {
                    continue;
                };
                let fwd = facing(b, *other_frame);
                let w = *pa - *pb;
                *offset = Some(DVec2::new(w.dot(fwd), w.dot(rot_left(fwd))));
            }
            Constraint::RelativeDirection {
                character: path,
                frames: Frames::Instant { frame },
                other,
                other_frame,
                angle,
                ..
            } if angle.is_none() => {
                let (ta, tb) = (
                    tangents[*path].at(&specs[*path].points, *frame),
                    tangents[*other].at(&specs[*other].points, *other_frame),
                );
                if ta.length() > 1e-9 && tb.length() > 1e-9 {
                    *angle = Some(signed_angle(tb, ta));
                }
            }
            _ => {}
        }
    }
}

fn facing(spec: &PathSpec, f: usize) -> DVec2 {
    match spec.facings.as_ref().and_then(|v| v.get(f)) {
        Some(psi) => DVec2::new(psi.sin(), psi.cos()),
        None => tangent(&spec.points, f).normalize_or(DVec2::Y),
    }
}

fn tangent(p: &[DVec2], f: usize) -> DVec2 {
    let n = p.len();
    if n < 2 {
        return DVec2::ZERO;
    }
    let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
    p[b] - p[a]
}

/// Angle from `from` to `to`, counter-clockwise seen from above (towards `rot_left`).
fn signed_angle(from: DVec2, to: DVec2) -> f64 {
    let l = rot_left(from);
    to.dot(l).atan2(to.dot(from))
}

fn rotate(v: DVec2, angle: f64) -> DVec2 {
    // Positive angles turn towards rot_left.
    let l = rot_left(v);
    v * angle.cos() + l * angle.sin()
}

impl DiscreteEditor {
    /// An editor over `graph` for `characters` under `constraints` (solver form, path `k` = character `k`).
    pub fn new(
        graph: MotionGraph,
        characters: Vec<Character>,
        mut constraints: Vec<Constraint>,
        options: Options,
        settings: Settings,
    ) -> Result<Self, EditError> {
        let specs: Vec<PathSpec> = characters.iter().map(|c| c.spec.clone()).collect();
        let tangents: Vec<Tangents> = specs.iter().map(|s| Tangents::new(s, &options)).collect();
        explicit_relations(&specs, &tangents, &mut constraints);
        let mut options = options;
        let editor = match PathEditor::new(specs.clone(), constraints.clone(), options.clone()) {
            // A time stretch beyond the step bounds (Section 4.4) is what inserting or removing frames
            // can meet: the search runs with the bounds widened by `STEP_BOUND_WIDENING`, and the time
            // energy (Eq. 8) then favours the transformations that bring the steps back. The edited
            // motion is solved again under the caller's bounds (`troupe edit` reloads the scene), which
            // reports the stretch plainly if discrete editing could not bring it within them.
            Err(EditError::TimeBounds { .. }) => {
                options.h_min_ratio /= STEP_BOUND_WIDENING;
                options.h_max_ratio *= STEP_BOUND_WIDENING;
                PathEditor::new(specs, constraints.clone(), options.clone())?
            }
            other => other?,
        };
        Ok(Self {
            cache: vec![None; characters.len()],
            memo: vec![None; characters.len()],
            protected: Vec::new(),
            graph,
            characters,
            constraints,
            options,
            settings,
            editor,
            history: Vec::new(),
            tangents,
        })
    }

    /// The graph.
    #[must_use]
    pub fn graph(&self) -> &MotionGraph {
        &self.graph
    }

    /// The characters as they are now.
    #[must_use]
    pub fn characters(&self) -> &[Character] {
        &self.characters
    }

    /// The constraints, frames in the current timelines.
    #[must_use]
    pub fn constraints(&self) -> &[Constraint] {
        &self.constraints
    }

    /// The latest continuous result.
    #[must_use]
    pub fn result(&self) -> &EditResult {
        self.editor.result()
    }

    /// The settings.
    #[must_use]
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Changes the settings (the candidate caches are rebuilt).
    pub fn set_settings(&mut self, settings: Settings) {
        self.settings = settings;
        self.cache.iter_mut().for_each(|c| *c = None);
        self.memo.iter_mut().for_each(|c| *c = None);
    }

    /// Protects frames of character `k` that constraints outside the path solver use (end effectors):
    /// as for path constraints, an instant frame and a range's boundaries are never removed, and their
    /// numbers follow the transformations ([`DiscreteEditor::protected`]).
    pub fn protect(&mut self, k: usize, frames: Frames) {
        self.protected.push((k, frames));
        self.cache[k] = None;
    }

    /// The protected frames, renumbered after the changes so far.
    #[must_use]
    pub fn protected(&self) -> &[(usize, Frames)] {
        &self.protected
    }

    /// Every change applied so far.
    #[must_use]
    pub fn history(&self) -> &[Change] {
        &self.history
    }

    /// Moves a constraint's target (a drag step) and solves the continuous problem; call
    /// [`DiscreteEditor::update`] afterwards for discrete editing.
    pub fn set_target(&mut self, index: usize, target: Target) -> Result<(), EditError> {
        self.editor.set_target(index, target)?;
        self.constraints = self.editor.constraints().to_vec();
        Ok(())
    }

    /// The edited clip of character `k` (root path applied, no full-body refinement).
    #[must_use]
    pub fn edited_clip(&self, k: usize) -> Clip {
        let ch = &self.characters[k];
        let skel = &self.graph.sources[ch.timeline.pieces()[0].source].skeleton;
        let rp = RootPath::extract(skel, &ch.clip, &PathOptions::default());
        let out = &self.editor.result().paths[k];
        motion_core::scene::reconstruct::with_roots(
            &ch.clip,
            &rp.recompose_with(&out.points, &out.flipped, &out.rigid_rotation),
        )
    }

    fn structural_candidates(&self, k: usize) -> CandidateCache {
        let ch = &self.characters[k];
        let t = &ch.timeline;
        let n = t.len();
        let h = ch.spec.frame_time;
        let min = ((self.settings.min_interval_s / h).round() as usize).max(1);
        let max = ((self.settings.max_interval_s / h).round() as usize).max(min);
        let sources: Vec<FrameRef> = (0..n).filter_map(|p| t.source_at(p)).collect();
        let mut at: HashMap<FrameRef, Vec<usize>> = HashMap::new();
        for (p, r) in sources.iter().enumerate() {
            at.entry(*r).or_default().push(p);
        }
        let own = |after: usize, piece: &Piece| -> bool {
            let s = t.slice(after + 1..after + 1 + piece.len());
            s.len() == 1 && s[0] == *piece
        };
        let mut all: Vec<Transformation> = Vec::new();
        let g = &self.graph;
        for p in 0..n.saturating_sub(1) {
            let r = sources[p];
            let similar: Vec<FrameRef> = g.similar_to(r).map(|(s, _)| s).collect();
            for s in &similar {
                if let Some(qs) = at.get(s) {
                    for &q in qs.iter().filter(|&&q| q > p) {
                        if q + 1 < n {
                            all.push(Transformation::Deletion { after: p, last: q });
                        }
                        all.push(Transformation::Duplication { after: p, last: q });
                    }
                }
                for s2 in &similar {
                    if s2.source == s.source && s2.frame > s.frame {
                        let piece = Piece {
                            source: s.source,
                            from: s.frame + 1,
                            to: s2.frame + 1,
                        };
                        if !own(p, &piece) {
                            all.push(Transformation::Insertion { after: p, piece });
                        }
                    }
                }
            }
            // Replacements: p → k + 1 and l → q + 1.
            let end = (p + max + 1).min(n.saturating_sub(1));
            for (q, &here) in sources.iter().enumerate().take(end).skip(p + min) {
                for s in &similar {
                    for (s2, _) in g.similar_to(here) {
                        if s2.source == s.source && s2.frame > s.frame {
                            let piece = Piece {
                                source: s.source,
                                from: s.frame + 1,
                                to: s2.frame + 1,
                            };
                            if !own(p, &piece) || q - p != piece.len() {
                                all.push(Transformation::Replacement {
                                    after: p,
                                    last: q,
                                    piece,
                                });
                            }
                        }
                    }
                }
            }
        }
        all.sort_by_key(|t| (t.kind(), t.span(), t.after(), t.inserted()));
        all.dedup();
        let enumerated = all.len();
        let in_range = |m: usize| (min..=max).contains(&m);
        let varying: Vec<usize> = self
            .constraints
            .iter()
            .filter_map(|c| match c {
                Constraint::RelativePosition {
                    character: path,
                    frames: frames @ Frames::Range { .. },
                    other,
                    other_frame,
                    offset: None,
                    ..
                } if *path == k || *other == k => {
                    let (a, b) = frames.bounds();
                    Some(if *path == k { b } else { other_frame + (b - a) })
                }
                Constraint::RelativeDirection {
                    character: path,
                    frames: frames @ Frames::Range { .. },
                    other,
                    other_frame,
                    angle: None,
                    ..
                } if *path == k || *other == k => {
                    let (a, b) = frames.bounds();
                    Some(if *path == k { b } else { other_frame + (b - a) })
                }
                _ => None,
            })
            .collect();
        let relevant: Vec<Constraint> = self
            .constraints
            .iter()
            .filter(|c| c.path() == k || c.other() == Some(k))
            .cloned()
            .collect();
        // A constrained frame at the end of the motion (within the shortest interval a transformation
        // inserts) ends it: nothing may be played after that frame. Frames appended there are free of
        // every constraint and would only serve the length and duration terms of Eq. (10): a squeezed
        // walk would walk on past its pinned end.
        let held = relevant
            .iter()
            .filter_map(|c| {
                let (a, b) = c.frame_span();
                if c.path() == k {
                    Some(b)
                } else if c.other() == Some(k) {
                    Some(c.partner_frame().unwrap_or(0) + (b - a))
                } else {
                    None
                }
            })
            .chain(
                self.protected
                    .iter()
                    .filter(|(c, _)| *c == k)
                    .map(|(_, f)| f.bounds().1),
            )
            .max();
        let end = held.filter(|&f| f < n && n - 1 - f < min);
        let kept: Vec<Transformation> = all
            .into_iter()
            .filter(|tr| self.settings.allows(tr.kind()))
            .filter(|tr| end.is_none_or(|e| tr.inserted() == 0 || tr.new_span().0 <= e))
            .filter(|tr| {
                let removed = tr.removed().len();
                let inserted = tr.inserted();
                (removed == 0 || in_range(removed)) && (inserted == 0 || in_range(inserted))
            })
            .filter(|tr| varying.iter().all(|&last| tr.after() > last))
            .filter(|tr| remap_constraints(&relevant, k, tr).is_ok())
            .filter(|tr| {
                self.protected
                    .iter()
                    .filter(|(c, _)| *c == k)
                    .all(|(_, f)| {
                        let (a, b) = f.bounds();
                        tr.map(a).is_some() && tr.map(b).is_some()
                    })
            })
            .collect();
        // Enclosing: drop a candidate whose span strictly contains another of the same kind.
        let mut keep = vec![true; kept.len()];
        for (i, a) in kept.iter().enumerate() {
            let (a0, a1) = a.span();
            for (j, b) in kept.iter().enumerate() {
                if i == j || a.kind() != b.kind() {
                    continue;
                }
                let (b0, b1) = b.span();
                let contains = match (a, b) {
                    (
                        Transformation::Insertion {
                            after: x,
                            piece: pa,
                        },
                        Transformation::Insertion {
                            after: y,
                            piece: pb,
                        },
                    ) => {
                        x == y
                            && pa.source == pb.source
                            && pa.from <= pb.from
                            && pb.to <= pa.to
                            && pa != pb
                    }
                    _ => a0 <= b0 && b1 <= a1 && (a0, a1) != (b0, b1),
                };
                if contains {
                    keep[i] = false;
                    break;
                }
            }
        }
        CandidateCache {
            enumerated,
            kept: kept
                .into_iter()
                .zip(keep)
                .filter_map(|(t, k)| k.then_some(t))
                .collect(),
        }
    }

    fn local(&self, k: usize, tr: &Transformation) -> bool {
        if let Some(chars) = &self.settings.characters
            && !chars.contains(&k)
        {
            return false;
        }
        let out = &self.editor.result().paths[k];
        let (a, b) = tr.span();
        let frames = [
            tr.after(),
            a.min(out.times.len() - 1),
            b.min(out.times.len() - 1),
        ];
        let times_ok = self.settings.time_zones.is_empty()
            || frames.iter().all(|&f| {
                self.settings
                    .time_zones
                    .iter()
                    .any(|z| z[0] <= out.times[f] && out.times[f] <= z[1])
            });
        let space_ok = self.settings.regions.is_empty()
            || frames.iter().all(|&f| {
                let p = out.points[f];
                self.settings
                    .regions
                    .iter()
                    .any(|r| r[0].x <= p.x && p.x <= r[1].x && r[0].y <= p.y && p.y <= r[1].y)
            });
        times_ok && space_ok
    }

    /// The candidates of this update: `(enumerated, after structural pruning, evaluated candidates)`.
    pub fn candidates(&mut self) -> (usize, usize, Vec<Candidate>) {
        let (e, s, _, c) = self.candidates_gated(false);
        (e, s, c)
    }

    /// [`DiscreteEditor::candidates`], optionally skipping characters too little deformed to gain
    /// anything (their candidates are counted in the third number).
    fn candidates_gated(&mut self, gate: bool) -> (usize, usize, usize, Vec<Candidate>) {
        let mut enumerated = 0;
        let mut structural = 0;
        let mut gated = 0;
        let mut out = Vec::new();
        for k in 0..self.characters.len() {
            if self
                .settings
                .characters
                .as_ref()
                .is_some_and(|c| !c.contains(&k))
            {
                continue;
            }
            if self.cache[k].is_none() {
                self.cache[k] = Some(self.structural_candidates(k));
            }
            let Some(cache) = &self.cache[k] else {
                continue;
            };
            enumerated += cache.enumerated;
            structural += cache.kept.len();
            // A character whose own energy in the last full solve is below the smallest gain that is
            // applied cannot gain that much: no transformation lowers a non-negative energy by more.
            if gate && self.full_energy(k) < self.settings.min_gain {
                gated += cache.kept.len();
                continue;
            }
            for tr in &cache.kept {
                if self.local(k, tr) {
                    out.push(Candidate {
                        character: k,
                        transformation: *tr,
                    });
                }
            }
        }
        (enumerated, structural, gated, out)
    }

    /// Energy (Eq. 10) of character `k` with `tr` applied (or unchanged), scored by `mode`.
    pub fn evaluate(
        &self,
        k: usize,
        tr: Option<&Transformation>,
        mode: Evaluation,
    ) -> Result<f64, EditError> {
        self.ctx(&[k]).evaluate(k, tr, mode)
    }

    /// The evaluation context, with the constraints of the characters `chars` gathered.
    fn ctx(&self, chars: &[usize]) -> Ctx<'_> {
        let mut wanted = vec![false; self.characters.len()];
        for &k in chars {
            wanted[k] = true;
        }
        let mut relevant = vec![Vec::new(); self.characters.len()];
        for c in &self.constraints {
            if wanted[c.path()] {
                relevant[c.path()].push(c.clone());
            }
            if let Some(o) = c.other()
                && o != c.path()
                && wanted[o]
            {
                relevant[o].push(c.clone());
            }
        }
        Ctx {
            relevant,
            graph: &self.graph,
            characters: &self.characters,
            constraints: &self.constraints,
            options: &self.options,
            settings: &self.settings,
            result: self.editor.result(),
            tangents: &self.tangents,
        }
    }

    /// Eq. (10) for character `k` from the last full solve: its own shape, scale and time energies plus
    /// the length and duration terms.
    #[must_use]
    pub fn full_energy(&self, k: usize) -> f64 {
        let r = self.editor.result();
        let ch = &self.characters[k];
        let Some(p) = r.paths.get(k) else {
            return 0.0;
        };
        let d = p.times.last().copied().unwrap_or(0.0) - p.times.first().copied().unwrap_or(0.0);
        r.spatial.path_energy.get(k).copied().unwrap_or(0.0)
            + r.time_path_energy.get(k).copied().unwrap_or(0.0)
            + self.settings.c_s * (polyline_length(&p.points) - ch.original_length).abs()
            + self.settings.c_t * (d - ch.original_duration).abs()
    }

    /// Lines 3–11 of Algorithm 1 without applying anything: enumerate, prune, evaluate every candidate and
    /// the unchanged motion (in parallel), and return the counts with the best candidate, its character's
    /// unchanged energy and the energy change, when one lowers the energy by more than the margin.
    pub fn propose(&mut self) -> (UpdateReport, Option<(Candidate, f64, f64)>) {
        let start = Stopwatch::start();
        let (enumerated, structural, gated, candidates) = self.candidates_gated(true);
        let mut chars: Vec<usize> = candidates.iter().map(|c| c.character).collect();
        chars.dedup();
        let ctx = self.ctx(&chars);
        let this = &ctx;
        let keys: Vec<Vec<u64>> = chars.iter().map(|&k| this.fingerprint(k)).collect();
        let fresh: Vec<usize> = chars
            .iter()
            .zip(&keys)
            .filter(|(k, key)| self.memo[**k].as_ref().is_none_or(|m| m.key != **key))
            .map(|(k, _)| *k)
            .collect();
        let baselines: Vec<(usize, Option<f64>)> = fresh
            .par_iter()
            .map(|&k| (k, this.evaluate(k, None, Evaluation::Subsampled).ok()))
            .collect();
        let base: HashMap<usize, f64> = baselines
            .into_iter()
            .filter_map(|(k, e)| e.map(|e| (k, e)))
            .collect();
        let to_score: Vec<&Candidate> = candidates
            .iter()
            .filter(|c| base.contains_key(&c.character))
            .collect();
        let scored: Vec<(Candidate, f64)> = to_score
            .par_iter()
            .filter_map(|c| {
                let b = base.get(&c.character)?;
                let e = this
                    .evaluate(c.character, Some(&c.transformation), Evaluation::Subsampled)
                    .ok()?;
                Some((**c, e - b))
            })
            .filter(|(_, d)| d.is_finite())
            .collect();
        drop(ctx);
        for (k, key) in chars.iter().zip(keys) {
            if let Some(&b) = base.get(k) {
                // The lowest energy change; ties broken by the candidate order (deterministic).
                let best = scored
                    .iter()
                    .filter(|(c, _)| c.character == *k)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(c, d)| (c.transformation, *d));
                self.memo[*k] = Some(Memo { key, base: b, best });
            } else if !fresh.contains(k) {
                // Unchanged: keep the memo.
            } else {
                self.memo[*k] = None;
            }
        }
        let best = chars
            .iter()
            .filter_map(|&k| {
                let m = self.memo[k].as_ref()?;
                let (t, d) = m.best?;
                Some((
                    Candidate {
                        character: k,
                        transformation: t,
                    },
                    m.base,
                    d,
                ))
            })
            .min_by(|a, b| a.2.total_cmp(&b.2))
            .filter(|(_, b, d)| *d < -(self.settings.min_gain + self.settings.margin * b.abs()));
        let report = UpdateReport {
            enumerated,
            after_structural_pruning: structural,
            evaluated: to_score.len(),
            reused: candidates.len() - to_score.len(),
            gated,
            discrete_ms: start.ms(),
            ..Default::default()
        };
        (report, best)
    }

    /// One update of Algorithm 1: [`DiscreteEditor::propose`], then apply the best candidate if there is
    /// one and solve the continuous problem once on the result.
    pub fn update(&mut self) -> Result<UpdateReport, EditError> {
        let (mut report, best) = self.propose();
        if let Some((cand, before, delta)) = best {
            let t0 = Stopwatch::start();
            self.apply(cand)?;
            report.continuous_ms = t0.ms();
            let change = Change {
                candidate: cand,
                character_name: self.characters[cand.character].name.clone(),
                energy_before: before,
                energy_after: before + delta,
                removed_frames: cand.transformation.removed().len(),
                inserted_frames: cand.transformation.inserted(),
            };
            self.history.push(change.clone());
            report.change = Some(change);
        }
        Ok(report)
    }

    /// Applies a candidate: new timeline, clip and path for its character, remapped constraints, and a
    /// new continuous solve.
    pub fn apply(&mut self, cand: Candidate) -> Result<(), EditError> {
        let k = cand.character;
        let tr = cand.transformation;
        let constraints =
            remap_constraints(&self.constraints, k, &tr).map_err(|b| EditError::Invalid {
                index: b.constraint,
                kind: "discrete",
                message: "the transformation removes a constrained frame".into(),
            })?;
        let ch = &self.characters[k];
        let timeline = tr.apply(&ch.timeline);
        let clip =
            build_clip(&self.graph, &timeline, &ch.placement).map_err(|e| EditError::Path {
                path: k,
                message: e.to_string(),
            })?;
        let skel = &self.graph.sources[timeline.pieces()[0].source].skeleton;
        let spec = spec_of(skel, &clip, ch.spec.t0);
        let mut specs: Vec<PathSpec> = self.characters.iter().map(|c| c.spec.clone()).collect();
        specs[k] = spec.clone();
        let editor = PathEditor::new(specs, constraints.clone(), self.options.clone())?;
        self.tangents[k] = Tangents::new(&spec, &self.options);
        let ch = &mut self.characters[k];
        ch.timeline = timeline;
        ch.clip = clip;
        ch.spec = spec;
        self.constraints = constraints;
        self.editor = editor;
        for (c, f) in &mut self.protected {
            if *c == k {
                let (a, b) = f.bounds();
                if let (Some(a2), Some(b2)) = (tr.map(a), tr.map(b)) {
                    *f = match *f {
                        Frames::Instant { .. } => Frames::Instant { frame: a2 },
                        Frames::Range { sample_every, .. } => Frames::Range {
                            frames: [a2, b2],
                            sample_every,
                        },
                    };
                }
            }
        }
        self.cache[k] = None;
        self.memo.iter_mut().for_each(|c| *c = None);
        // Other characters' candidates depend on this one only through constraint frames, which a
        // transformation of k remaps; their structural pruning must see the new frames.
        for (j, c) in self.cache.iter_mut().enumerate() {
            if j != k
                && self.constraints.iter().any(|x| {
                    (x.path() == j && x.other() == Some(k))
                        || (x.path() == k && x.other() == Some(j))
                })
            {
                *c = None;
            }
        }
        Ok(())
    }

    /// Rank agreement of the subsampled evaluation with the full one over the current candidates:
    /// Spearman's correlation of the energy changes, and the number of candidates compared.
    pub fn rank_check(&mut self, limit: usize) -> Result<(f64, usize), EditError> {
        // The candidates an update evaluates (characters too little deformed to gain are skipped, as
        // in an update), at most `limit` of them spread evenly.
        let (_, _, _, all) = self.candidates_gated(true);
        let step = all.len().div_ceil(limit.max(1)).max(1);
        let candidates: Vec<Candidate> = all.into_iter().step_by(step).collect();
        let mut pairs: Vec<(f64, f64)> = Vec::new();
        let mut chars: Vec<usize> = candidates.iter().map(|c| c.character).collect();
        chars.sort_unstable();
        chars.dedup();
        let ctx = self.ctx(&chars);
        let this = &ctx;
        let mut base = HashMap::new();
        for &k in &chars {
            base.insert(
                k,
                (
                    this.evaluate(k, None, Evaluation::Subsampled)?,
                    this.evaluate(k, None, Evaluation::Full)?,
                ),
            );
        }
        let scored: Vec<Option<(f64, f64)>> = candidates
            .par_iter()
            .map(|c| {
                let (bs, bf) = base[&c.character];
                let s = this
                    .evaluate(c.character, Some(&c.transformation), Evaluation::Subsampled)
                    .ok()?;
                let f = this
                    .evaluate(c.character, Some(&c.transformation), Evaluation::Full)
                    .ok()?;
                Some((s - bs, f - bf))
            })
            .collect();
        pairs.extend(scored.into_iter().flatten());
        Ok((spearman(&pairs), pairs.len()))
    }
}

/// What evaluating candidates reads (shared between threads).
struct Ctx<'a> {
    /// Per character, the constraints that involve it (as path or partner), in order.
    relevant: Vec<Vec<Constraint>>,
    graph: &'a MotionGraph,
    characters: &'a [Character],
    constraints: &'a [Constraint],
    options: &'a Options,
    settings: &'a Settings,
    result: &'a EditResult,
    tangents: &'a [Tangents],
}

impl Ctx<'_> {
    /// Everything character `k`'s evaluation reads, as bits: its constraints, and its partners' current
    /// positions and times at the frames those constraints reference.
    fn fingerprint(&self, k: usize) -> Vec<u64> {
        let mut v: Vec<u64> = Vec::new();
        let push_partner = |j: usize, f: usize, v: &mut Vec<u64>| {
            let p = &self.result.paths[j];
            if let (Some(q), Some(t)) = (p.points.get(f), p.times.get(f)) {
                v.extend([q.x.to_bits(), q.y.to_bits(), t.to_bits()]);
            }
            // The frames its tangent is measured between (relative constraints turn with it).
            let (lo, hi) = self.tangents[j]
                .frames(f)
                .unwrap_or((f.saturating_sub(1), f + 1));
            for d in [lo, hi] {
                if let Some(q) = p.points.get(d) {
                    v.extend([q.x.to_bits(), q.y.to_bits()]);
                }
            }
        };
        for c in &self.relevant[k] {
            let text = format!("{c:?}");
            v.extend(text.bytes().map(u64::from));
            let mine = c.path() == k;
            if let Some(o) = c.other() {
                let partner = if mine { o } else { c.path() };
                let (a, b) = c.frame_span();
                let first = if mine {
                    c.partner_frame().unwrap_or(0)
                } else {
                    a
                };
                for f in first..=first + (b - a) {
                    push_partner(partner, f, &mut v);
                }
            }
        }
        v
    }

    /// Energy (Eq. 10) of character `k` with `tr` applied (or unchanged), scored by `mode`.
    pub fn evaluate(
        &self,
        k: usize,
        tr: Option<&Transformation>,
        mode: Evaluation,
    ) -> Result<f64, EditError> {
        match mode {
            Evaluation::Subsampled => self.evaluate_subsampled(k, tr, self.settings.subsample),
            Evaluation::Full => self.evaluate_full(k, tr),
        }
    }

    fn candidate_path(&self, k: usize, tr: Option<&Transformation>) -> (Timeline, PathSpec) {
        let ch = &self.characters[k];
        let timeline = tr.map_or_else(|| ch.timeline.clone(), |t| t.apply(&ch.timeline));
        let (points, facings) = spliced_path(self.graph, &timeline, &ch.placement);
        let spec = PathSpec {
            points,
            facings: Some(facings),
            planted: None,
            ..PathSpec::new(Vec::new(), ch.spec.frame_time)
        };
        let spec = PathSpec {
            t0: ch.spec.t0,
            ..spec
        };
        (timeline, spec)
    }

    fn energy_terms(&self, k: usize, spatial: f64, time: f64, length: f64, duration: f64) -> f64 {
        let ch = &self.characters[k];
        spatial
            + time
            + self.settings.c_s * (length - ch.original_length).abs()
            + self.settings.c_t * (duration - ch.original_duration).abs()
    }

    fn evaluate_full(&self, k: usize, tr: Option<&Transformation>) -> Result<f64, EditError> {
        let (_, spec) = self.candidate_path(k, tr);
        let constraints = match tr {
            Some(t) => {
                remap_constraints(self.constraints, k, t).map_err(|b| EditError::Invalid {
                    index: b.constraint,
                    kind: "discrete",
                    message: "the transformation removes a constrained frame".into(),
                })?
            }
            None => self.constraints.to_vec(),
        };
        let mut specs: Vec<PathSpec> = self.characters.iter().map(|c| c.spec.clone()).collect();
        specs[k] = spec;
        let ed = PathEditor::new(specs, constraints, self.options.clone())?;
        let r = ed.result();
        let mut e = r.spatial.shape + r.spatial.scale + r.time_energy;
        for (j, p) in r.paths.iter().enumerate() {
            let ch = &self.characters[j];
            e += self.settings.c_s * (polyline_length(&p.points) - ch.original_length).abs();
            let d =
                p.times.last().copied().unwrap_or(0.0) - p.times.first().copied().unwrap_or(0.0);
            e += self.settings.c_t * (d - ch.original_duration).abs();
        }
        Ok(e)
    }

    fn evaluate_subsampled(
        &self,
        k: usize,
        tr: Option<&Transformation>,
        stride: usize,
    ) -> Result<f64, EditError> {
        let stride = stride.max(1);
        let (timeline, full) = self.candidate_path(k, tr);
        let n = full.points.len();
        let new_constraints = match tr {
            Some(t) => {
                remap_constraints(&self.relevant[k], k, t).map_err(|b| EditError::Invalid {
                    index: b.constraint,
                    kind: "discrete",
                    message: "the transformation removes a constrained frame".into(),
                })?
            }
            None => self.relevant[k].clone(),
        };
        let result = self.result;
        // Frames the subsample must keep.
        let mut keep: Vec<usize> = (0..n).step_by(stride).collect();
        keep.push(n - 1);
        keep.extend(
            timeline
                .joins()
                .iter()
                .flat_map(|&j| [j.saturating_sub(1), j]),
        );
        if let Some(t) = tr {
            let (s, m) = t.new_span();
            keep.extend([s.saturating_sub(1), s, (s + m).min(n - 1)]);
        }
        let mut rigid_opts = self.options.clone();
        let rigid_full = stationary_runs(&full, &rigid_opts);
        for r in &rigid_full {
            keep.extend([r[0], r[1]]);
        }
        for c in &new_constraints {
            let mine = c.path() == k;
            let theirs = c.other() == Some(k);
            if !mine && !theirs {
                continue;
            }
            match c {
                Constraint::PinPosition { frames, .. }
                | Constraint::PinDirection { frames, .. } => {
                    let (a, b) = frames.bounds();
                    keep.extend([a, b]);
                }
                Constraint::RelativePosition {
                    frames,
                    other_frame,
                    ..
                }
                | Constraint::RelativeDirection {
                    frames,
                    other_frame,
                    ..
                } => {
                    let (a, _) = frames.bounds();
                    for f in frames.samples() {
                        keep.push(if mine { f } else { other_frame + (f - a) });
                    }
                }
                Constraint::AbsoluteTime { frame, .. } => keep.push(*frame),
                Constraint::Duration { from, to, .. } => keep.extend([*from, *to]),
                Constraint::Sync {
                    frame, other_frame, ..
                } => keep.push(if mine { *frame } else { *other_frame }),
                // Scene-only kinds never reach the path solver (its `validate` rejects them).
                Constraint::PropRelative { .. } | Constraint::EndEffector { .. } => {}
            }
        }
        keep.retain(|&f| f < n);
        keep.sort_unstable();
        keep.dedup();
        let idx = |f: usize| {
            keep.binary_search(&f)
                .unwrap_or_else(|i| i.min(keep.len() - 1))
        };
        let m = keep.len();
        if m < 3 {
            return Err(EditError::Path {
                path: k,
                message: "too few frames to evaluate".into(),
            });
        }
        let h = full.frame_time;
        let facings = full.facings.as_ref();
        let sub = PathSpec {
            points: keep.iter().map(|&f| full.points[f]).collect(),
            frame_time: h,
            t0: full.t0 + keep[0] as f64 * h,
            facings: facings.map(|v| keep.iter().map(|&f| v[f]).collect()),
            planted: None,
            rigid: rigid_full
                .iter()
                .map(|r| [idx(r[0]), idx(r[1])])
                .filter(|r| r[1] > r[0])
                .collect(),
            steps: Some(keep.windows(2).map(|w| (w[1] - w[0]) as f64 * h).collect()),
        };
        rigid_opts.auto_stationary = false;
        rigid_opts.h_min_ratio = rigid_opts.h_min_ratio.min(0.1);
        rigid_opts.h_max_ratio = rigid_opts.h_max_ratio.max(10.0);
        // The partners, as the last full solve left them.
        let partner_point = |j: usize, f: usize| result.paths[j].points.get(f).copied();
        // Directions as the solvers measure them: the partners' on their full paths, this character's
        // on the subsample it is solved on.
        let partner_tangent = |j: usize, f: usize| self.tangents[j].at(&result.paths[j].points, f);
        let orig_tangent =
            |j: usize, f: usize| self.tangents[j].at(&self.characters[j].spec.points, f);
        let sub_tangents = Tangents::new(&sub, &rigid_opts);
        let my_tangent = |f: usize| sub_tangents.at(&sub.points, idx(f));
        let mut sub_constraints: Vec<Constraint> = Vec::new();
        for (old, c) in self.relevant[k].iter().zip(&new_constraints) {
            let mine = c.path() == k;
            let theirs = c.other() == Some(k);
            if !mine && !theirs {
                continue;
            }
            // Hard constraints become stiff soft ones: partners held fixed need not be exactly
            // consistent with this path (its rigid runs, the time its inserted frames take), and a
            // conflict must cost energy, not abort the evaluation. Temporal ones are ten times less
            // stiff, and the step bounds wide (below), so that the time system stays well conditioned.
            let strength = match (c.strength().hard, c.is_temporal()) {
                (true, false) => Strength::soft(self.settings.stiff_weight),
                (true, true) => Strength::soft(self.settings.stiff_weight / 10.0),
                _ => c.strength().clone(),
            };
            let instant = |frame: usize| Frames::Instant { frame: idx(frame) };
            match c {
                Constraint::PinPosition { frames, target, .. } => {
                    sub_constraints.push(Constraint::PinPosition {
                        character: 0,
                        frames: sub_frames(frames, &idx),
                        target: *target,
                        strength,
                    });
                }
                Constraint::PinDirection {
                    frames, direction, ..
                } => {
                    // A subsample that is one rigid body (it may only translate) has no direction
                    // to hold.
                    if sub_tangents.frames(idx(frames.bounds().0)).is_some() {
                        sub_constraints.push(Constraint::PinDirection {
                            character: 0,
                            frames: sub_frames(frames, &idx),
                            direction: *direction,
                            strength,
                        });
                    }
                }
                Constraint::RelativePosition {
                    character: path,
                    frames,
                    other,
                    other_frame,
                    offset,
                    ..
                } => {
                    let (a, _) = frames.bounds();
                    let (old_a, _) = old.frame_span();
                    let old_other = old.partner_frame().unwrap_or(0);
                    for f in frames.samples() {
                        let d = f - a;
                        // The partner keeps its frame numbers (only this character's change), so its
                        // current result is read at the old ones.
                        let (me, me_old, partner, pf_old) = if mine {
                            (f, old_a + d, *other, old_other + d)
                        } else {
                            (other_frame + d, old_other + d, *path, old_a + d)
                        };
                        if mine {
                            // p_me = P_partner[j] + R(Δ_partner) · world offset.
                            let Some(pp) = partner_point(partner, pf_old) else {
                                continue;
                            };
                            let world = match offset {
                                Some(o) => {
                                    let fwd = facing(&self.characters[partner].spec, pf_old);
                                    fwd * o.x + rot_left(fwd) * o.y
                                }
                                None => {
                                    full.points[me] - self.characters[partner].spec.points[pf_old]
                                }
                            };
                            let turn = signed_angle(
                                orig_tangent(partner, pf_old),
                                partner_tangent(partner, pf_old),
                            );
                            sub_constraints.push(Constraint::PinPosition {
                                character: 0,
                                frames: instant(me),
                                target: pp + rotate(world, turn),
                                strength: strength.clone(),
                            });
                        } else {
                            // The partner is placed relative to me: p_me = P_partner[f] − R(Δ_me) · world.
                            let Some(pp) = partner_point(partner, pf_old) else {
                                continue;
                            };
                            let world = match offset {
                                Some(o) => {
                                    let fwd = facing(&full, me);
                                    fwd * o.x + rot_left(fwd) * o.y
                                }
                                None => {
                                    self.characters[partner].spec.points[pf_old] - full.points[me]
                                }
                            };
                            let turn =
                                signed_angle(orig_tangent(k, me_old), partner_tangent(k, me_old));
                            sub_constraints.push(Constraint::PinPosition {
                                character: 0,
                                frames: instant(me),
                                target: pp - rotate(world, turn),
                                strength: strength.clone(),
                            });
                        }
                    }
                }
                Constraint::RelativeDirection {
                    character: path,
                    frames,
                    other,
                    other_frame,
                    angle,
                    ..
                } => {
                    let (a, _) = frames.bounds();
                    let (old_a, _) = old.frame_span();
                    let old_other = old.partner_frame().unwrap_or(0);
                    for f in frames.samples() {
                        let d = f - a;
                        let (me, partner, pf_old) = if mine {
                            (f, *other, old_other + d)
                        } else {
                            (other_frame + d, *path, old_a + d)
                        };
                        let pt = partner_tangent(partner, pf_old);
                        if pt.length() < 1e-12 || sub_tangents.frames(idx(me)).is_none() {
                            continue;
                        }
                        let ang = angle.unwrap_or_else(|| {
                            let (ta, tb) = if mine {
                                (my_tangent(me), orig_tangent(partner, pf_old))
                            } else {
                                (orig_tangent(partner, pf_old), my_tangent(me))
                            };
                            signed_angle(tb, ta)
                        });
                        let dir = if mine {
                            rotate(pt, ang)
                        } else {
                            rotate(pt, -ang)
                        };
                        sub_constraints.push(Constraint::PinDirection {
                            character: 0,
                            frames: instant(me),
                            direction: dir,
                            strength: strength.clone(),
                        });
                    }
                }
                Constraint::AbsoluteTime { frame, time, .. } => {
                    sub_constraints.push(Constraint::AbsoluteTime {
                        character: 0,
                        frame: idx(*frame),
                        time: *time,
                        strength,
                    });
                }
                Constraint::Duration {
                    from, to, duration, ..
                } => sub_constraints.push(Constraint::Duration {
                    character: 0,
                    from: idx(*from),
                    to: idx(*to),
                    duration: *duration,
                    strength,
                }),
                Constraint::Sync {
                    character: path,
                    frame,
                    other,
                    other_frame,
                    offset,
                    ..
                } => {
                    // t_path(frame) = t_other(other_frame) + offset.
                    let (me, time) = if mine {
                        let old_of = old.partner_frame().unwrap_or(0);
                        (
                            *frame,
                            result.paths[*other].times.get(old_of).map(|t| t + offset),
                        )
                    } else {
                        let (old_f, _) = old.frame_span();
                        (
                            *other_frame,
                            result.paths[*path].times.get(old_f).map(|t| t - offset),
                        )
                    };
                    if let Some(time) = time {
                        sub_constraints.push(Constraint::AbsoluteTime {
                            character: 0,
                            frame: idx(me),
                            time,
                            strength,
                        });
                    }
                }
                Constraint::PropRelative { .. } | Constraint::EndEffector { .. } => {}
            }
        }
        let ed = PathEditor::new(vec![sub.clone()], sub_constraints, rigid_opts)?;
        let r = ed.result();
        let scale = (m - 1) as f64 / (n - 1) as f64;
        let spatial = (r.spatial.shape + r.spatial.scale) * scale;
        // Path length: each deformed chord scaled by the undeformed arc/chord ratio of its span.
        let deformed = &r.paths[0].points;
        let mut length = 0.0;
        for (w, s) in keep.windows(2).zip(deformed.windows(2)) {
            let arc = polyline_length(&full.points[w[0]..=w[1]]);
            let chord = (full.points[w[1]] - full.points[w[0]]).length();
            let ratio = if chord > 1e-9 { arc / chord } else { 1.0 };
            length += (s[1] - s[0]).length() * ratio;
        }
        let times = &r.paths[0].times;
        let duration = times[times.len() - 1] - times[0];
        Ok(self.energy_terms(k, spatial, r.time_energy, length, duration))
    }
}

fn sub_frames(frames: &Frames, idx: &dyn Fn(usize) -> usize) -> Frames {
    match frames {
        Frames::Instant { frame } => Frames::Instant { frame: idx(*frame) },
        Frames::Range { frames: [a, b], .. } => Frames::Range {
            frames: [idx(*a), idx(*b)],
            sample_every: 1,
        },
    }
}

fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]].total_cmp(&v[order[i]]).is_eq() {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0;
        for &o in &order[i..=j] {
            r[o] = avg;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation of pairs (1 when there are fewer than two).
#[must_use]
pub fn spearman(pairs: &[(f64, f64)]) -> f64 {
    if pairs.len() < 2 {
        return 1.0;
    }
    let a = ranks(&pairs.iter().map(|p| p.0).collect::<Vec<_>>());
    let b = ranks(&pairs.iter().map(|p| p.1).collect::<Vec<_>>());
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(&b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return 1.0;
    }
    sab / (saa * sbb).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_monotone_pairs_is_one() {
        let p: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, (i * i) as f64)).collect();
        assert!((spearman(&p) - 1.0).abs() < 1e-12);
        let q: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, -(i as f64))).collect();
        assert!((spearman(&q) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn rotate_and_signed_angle_agree() {
        let v = DVec2::new(0.3, 1.0);
        for a in [-2.0, -0.5, 0.0, 0.7, 3.0] {
            assert!((signed_angle(v, rotate(v, a)) - a).abs() < 1e-12);
        }
    }
}
