//! The editor's state and commands, apart from drawing (STYLE.md §9).
//!
//! [`EditorState`] is plain data over the libraries: the loaded scene, the continuous solver
//! ([`SceneEdit`]), the motion shown for every character, the playhead and the selection. The user
//! interface reads it and sends [`Command`]s; [`EditorState::apply`] is the one place that changes the
//! scene, and it records the scene's constraints before each change so that [`Command::Undo`] restores
//! them exactly. A drag is one undo step: [`Command::BeginDrag`] records, [`Command::DragTo`] moves the
//! target with the solver's cached factorisations (a few back-substitutions), [`Command::EndDrag`]
//! refines the bodies once. Errors never panic: a command that fails leaves the last good result and
//! says why in [`Status::message`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{DAffine3, DVec2};
use motion_core::scene::reconstruct::{SceneEdit, frame_at_time};
use motion_core::scene::{self, LoadedScene, Scene};
use motion_core::solver::constraints::{Frames, Strength, Target};
use motion_core::solver::laplacian::Options;
use motion_core::{Clip, MotionError};

/// What the status bar shows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Status {
    /// Milliseconds of the last continuous solve.
    pub solve_ms: f64,
    /// Milliseconds of the last full-body refinement.
    pub refine_ms: f64,
    /// The last error, if the last command failed.
    pub message: Option<String>,
    /// Where the refined motion goes beyond what its source supports (speed, pelvis height, heading
    /// rate), from the last refinement ([`motion_core::body::range`]).
    pub warnings: Vec<String>,
}

/// One character's roots recomposed on its edited path (see `EditorState::stale_roots`).
#[derive(Clone, Debug, Default)]
struct StaleRoots {
    points: Vec<DVec2>,
    flipped: Vec<bool>,
    rotation: Vec<Option<f64>>,
    roots: Vec<DAffine3>,
}

/// A selected frame of a character.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Selection {
    /// Character index.
    pub character: usize,
    /// Frame of its motion.
    pub frame: usize,
}

/// Everything the user can do to the scene.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Pins `frame` of `character` at a ground point `(x, z)` (moves its pin, or creates a hard one).
    SetPin {
        /// Character.
        character: usize,
        /// Frame.
        frame: usize,
        /// Target `(x, z)`.
        target: [f64; 2],
    },
    /// Starts dragging the pin of `frame` of `character` (created where the frame is if missing).
    BeginDrag {
        /// Character.
        character: usize,
        /// Frame.
        frame: usize,
    },
    /// Moves the dragged pin.
    DragTo {
        /// Target `(x, z)`.
        target: [f64; 2],
    },
    /// Starts dragging the time handle of `frame` of `character` on its timeline (an absolute-time
    /// constraint, created at the frame's current time if missing).
    BeginTimeDrag {
        /// Character.
        character: usize,
        /// Frame.
        frame: usize,
    },
    /// Moves the dragged time handle to scene time `time` (seconds).
    TimeTo {
        /// Scene time.
        time: f64,
    },
    /// Starts turning the travel direction at `frame` of `character` (a direction pin, created along
    /// the current tangent if missing).
    BeginDirectionDrag {
        /// Character.
        character: usize,
        /// Frame.
        frame: usize,
    },
    /// Turns the dragged direction pin to ground direction `(x, z)` (any non-zero length).
    DirectionTo {
        /// Direction.
        direction: [f64; 2],
    },
    /// Puts `character`'s hand (`right` or left) on the opposite hand of `other` over `frames` (a
    /// handshake or a slap: an end-effector constraint to the partner's joint at the same scene time).
    HandToHand {
        /// Character.
        character: usize,
        /// First and last frame.
        frames: [usize; 2],
        /// The partner.
        other: usize,
        /// The right hand (else the left).
        right: bool,
    },
    /// Ends the drag (one undo step) and refines the bodies.
    EndDrag,
    /// Makes constraint `index` hard or soft.
    SetHard {
        /// Constraint index in the scene.
        index: usize,
        /// Hard?
        hard: bool,
    },
    /// Changes constraint `index` to its counterpart of the other kind, keeping character, frames,
    /// partner and strength: a position pin becomes a direction pin (the path's current direction
    /// there) and back (its current position); a relative position becomes a relative direction and back
    /// (both keeping the current relation); a synchronisation becomes an absolute time (the frame's current
    /// time) and back (synchronised with the character's first partner at the same scene time).
    ToggleType {
        /// Constraint index.
        index: usize,
    },
    /// Sets the weight of soft constraint `index`.
    SetWeight {
        /// Constraint index.
        index: usize,
        /// Weight (> 0).
        weight: f64,
    },
    /// Moves instant constraint `index` to another frame of its character.
    SetFrame {
        /// Constraint index.
        index: usize,
        /// The new frame.
        frame: usize,
    },
    /// Marks a moment of contact on the clip that `character` plays at `frame` (Section 6): the named
    /// joints' positions in its root's ground frame as they are now (after refinement, so end effectors
    /// pose the hands first), the prop's base if `prop` is given, where `partner`'s root stands if given;
    /// written to `CLIP.events.json` beside the clip file, replacing an event of the same name.
    Annotate {
        /// Character.
        character: usize,
        /// Its frame.
        frame: usize,
        /// Event name.
        name: String,
        /// What happens.
        kind: motion_core::scene::annotation::EventKind,
        /// Joints in contact (`LeftHand`, …); both hands when empty.
        joints: Vec<String>,
        /// Prop index, if a prop is involved.
        prop: Option<usize>,
        /// Partner character, if one is involved.
        partner: Option<usize>,
    },
    /// Turns the annotated event `event` of `character`'s clip into constraints: with `partner` and its
    /// clip's event `partner_event`, the annotated relation of the roots (hard relative position and
    /// direction) and a hard synchronisation, plus the joints both events name put together (end
    /// effectors); with `prop`, the annotated joints put on the prop (end effectors).
    UseAnnotation {
        /// Character.
        character: usize,
        /// Its clip's event.
        event: String,
        /// Partner character and its clip's event.
        partner: Option<(usize, String)>,
        /// Prop index.
        prop: Option<usize>,
    },
    /// Copies characters with the constraints among them (pins moved with them) and places the copy
    /// `offset` metres away on the ground; names get a suffix.
    Duplicate {
        /// The characters to copy.
        characters: Vec<usize>,
        /// Ground offset `(x, z)` of the copy.
        offset: [f64; 2],
    },
    /// Moves characters rigidly on the ground (the move gizmo): turned by `turn_deg` about `about`,
    /// then moved by `offset`, with their placements, the absolute targets of their constraints (pins,
    /// directions, world end-effector targets) and the props only they carry; constraints to
    /// characters outside the group stay, so partners follow or pull back as the solver decides.
    Move {
        /// The characters moved.
        characters: Vec<usize>,
        /// Ground offset `(x, z)`, metres.
        offset: [f64; 2],
        /// Turn about +Y, degrees (counter-clockwise seen from above, as placements' headings).
        turn_deg: f64,
        /// The ground point `(x, z)` turned about.
        about: [f64; 2],
    },
    /// Deletes constraint `index`.
    Delete {
        /// Constraint index.
        index: usize,
    },
    /// Holds `frame` of `character` where it now stands relative to frame `other_frame` of `other`
    /// (a hard relative-position constraint, Eq. 1), and at the same moment (a synchronisation).
    Link {
        /// The constrained character.
        character: usize,
        /// Its frame.
        frame: usize,
        /// The partner.
        other: usize,
        /// The partner's frame.
        other_frame: usize,
    },
    /// Adds a character playing a BVH or glTF/GLB clip file, its first frame placed at `position`
    /// facing +Z.
    Import {
        /// The clip file.
        path: PathBuf,
        /// Ground position `(x, z)`.
        position: [f64; 2],
    },
    /// Keeps frames `frames` of `character` where they stand relative to `other`'s frames from
    /// `other_frame` on (a variational relative-position constraint, soft, weight `weight`), and in step
    /// with them (a synchronisation at the first frame).
    LinkRange {
        /// The constrained character.
        character: usize,
        /// First and last frame.
        frames: [usize; 2],
        /// The partner.
        other: usize,
        /// The partner's first frame.
        other_frame: usize,
        /// Weight of the soft samples (the two ends are hard).
        weight: f64,
    },
    /// Puts `character`'s hands on prop `prop` over `frames` (two end-effector constraints, one per hand,
    /// on the prop's left and right faces).
    HandsOn {
        /// Character.
        character: usize,
        /// First and last frame.
        frames: [usize; 2],
        /// Prop name.
        prop: String,
    },
    /// Undoes the last change.
    Undo,
    /// Redoes the last undone change.
    Redo,
    /// Selects a frame (or nothing).
    Select(Option<Selection>),
    /// Moves the playhead (seconds on the scene clock).
    Seek(f64),
    /// Plays or pauses.
    Play(bool),
}

#[derive(Clone, Debug)]
struct Drag {
    scene_index: usize,
    before: Snapshot,
}

/// What an undo step restores: the constraints and the characters' segments (discrete editing changes
/// those).
#[derive(Clone, Debug, PartialEq)]
struct Snapshot {
    constraints: Vec<scene::Constraint>,
    characters: Vec<scene::CharacterSpec>,
    props: Vec<scene::PropSpec>,
}

/// What discrete editing on the worker hands back: the changed scene, its solver and refined clips.
struct DiscreteResult {
    scene: LoadedScene,
    edit: SceneEdit,
    clips: Vec<Clip>,
    changes: usize,
}

/// The editor's state (no egui types).
#[allow(clippy::struct_excessive_bools)] // independent switches: playing, looping, discrete editing
pub struct EditorState {
    /// The scene file, if the scene came from one.
    pub path: Option<PathBuf>,
    /// The text as opened: saved back unchanged when the constraints are as they were.
    original_text: Option<String>,
    original: Snapshot,
    original_discrete: scene::DiscreteSettings,
    /// The scene and its clips.
    pub scene: LoadedScene,
    edit: SceneEdit,
    /// Per character, the motion shown (along its edited path; refined after each change), own frames.
    pub clips: Vec<Clip>,
    /// Playhead, seconds on the scene clock.
    pub playhead: f64,
    /// Playing?
    pub playing: bool,
    /// Loop at the end?
    pub looping: bool,
    /// Playback speed.
    pub speed: f64,
    /// Selected frame.
    pub selection: Option<Selection>,
    /// The other end of a selected frame range on the selected character, if any.
    pub selection_end: Option<usize>,
    undo: Vec<Snapshot>,
    redo: Vec<Snapshot>,
    drag: Option<Drag>,
    /// Discrete editing (steps inserted and removed, [`motion_graph`]) after each drag; starts as the
    /// scene's `discrete.enabled`.
    pub discrete: bool,
    /// During a drag the shown clips' roots lag the edited paths (see [`EditorState::pose_at`]).
    roots_stale: bool,
    background: bool,
    generation: u64,
    #[allow(clippy::type_complexity)]
    pending: Option<std::sync::mpsc::Receiver<(u64, Result<Vec<Clip>, String>, f64)>>,
    /// Discrete editing running on a worker after a drag's release.
    #[allow(clippy::type_complexity)]
    pending_discrete:
        Option<std::sync::mpsc::Receiver<(u64, Result<Option<DiscreteResult>, String>, f64)>>,
    /// Timings and the last error.
    pub status: Status,
    /// Playback's range on the scene clock, seconds (`None`: the whole scene).
    pub play_range: Option<[f64; 2]>,
    /// While the shown clips' roots lag the edited paths (mid-drag, or until a refinement reports):
    /// each character's root transforms recomposed on its edited path, with the path output they
    /// came from, so that drawing, picking and props recompose a path once per change, not per call.
    stale_roots: Vec<StaleRoots>,
    /// Counts the commands that may have changed the constraints (see [`EditorState::revision`]).
    revision: u64,
    /// Every character's frame times when the props' attachment times were last set from them
    /// (`None`: set them from the next solve as they are, after a load, an undo or a discrete change,
    /// which bring their own).
    attachment_clock: Option<Vec<Vec<f64>>>,
}

impl std::fmt::Debug for EditorState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EditorState")
            .field("path", &self.path)
            .field("characters", &self.scene.characters.len())
            .field("constraints", &self.scene.scene.constraints.len())
            .field("playhead", &self.playhead)
            .finish_non_exhaustive()
    }
}

/// The folder recovery files go to: `TROUPE_RECOVERY_DIR` when set, else the user's cache folder
/// (`$XDG_CACHE_HOME/troupe/recovery`, `~/.cache/troupe/recovery`), or `troupe-recovery` in the
/// system's temporary folder.
#[must_use]
pub fn recovery_dir() -> PathBuf {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(d) = var("TROUPE_RECOVERY_DIR") {
        return d;
    }
    if let Some(d) = var("XDG_CACHE_HOME") {
        return d.join("troupe").join("recovery");
    }
    if let Some(h) = var("HOME") {
        return h.join(".cache").join("troupe").join("recovery");
    }
    std::env::temp_dir().join("troupe-recovery")
}

fn file_name(path: Option<&Path>) -> String {
    path.map_or_else(|| "scene".to_owned(), |p| p.display().to_string())
}

impl EditorState {
    /// Opens a scene file.
    pub fn open(path: &Path) -> Result<Self, MotionError> {
        let text = std::fs::read_to_string(path).map_err(|e| MotionError::io(path, e))?;
        let loaded = Scene::load(path)?;
        Self::new(loaded, Some(path.to_path_buf()), Some(text))
    }

    /// An editor over a loaded scene.
    pub fn new(
        scene: LoadedScene,
        path: Option<PathBuf>,
        original_text: Option<String>,
    ) -> Result<Self, MotionError> {
        let file = file_name(path.as_deref());
        let start = Instant::now();
        let edit = SceneEdit::new(&scene, Options::default(), &file)?;
        let solve_ms = start.elapsed().as_secs_f64() * 1e3;
        let mut state = Self {
            path,
            original_text,
            original: Snapshot {
                constraints: scene.scene.constraints.clone(),
                characters: scene.scene.characters.clone(),
                props: scene.scene.props.clone(),
            },
            original_discrete: scene.scene.discrete.clone(),
            discrete: scene.scene.discrete.enabled,
            roots_stale: false,
            background: false,
            generation: 0,
            pending: None,
            pending_discrete: None,
            clips: Vec::new(),
            scene,
            edit,
            playhead: 0.0,
            playing: false,
            looping: true,
            speed: 1.0,
            selection: None,
            selection_end: None,
            undo: Vec::new(),
            redo: Vec::new(),
            drag: None,
            status: Status {
                solve_ms,
                ..Status::default()
            },
            attachment_clock: None,
            play_range: None,
            stale_roots: Vec::new(),
            revision: 0,
        };
        state.refine();
        Ok(state)
    }

    fn file(&self) -> String {
        file_name(self.path.as_deref())
    }

    /// Full-body refinement of every character along the current result.
    fn refine(&mut self) {
        self.follow_attachments();
        if self.background && self.clips.len() == self.scene.characters.len() {
            self.refine_in_background();
            return;
        }
        let start = Instant::now();
        let (clips, _, _) = self.edit.full_clips(&self.scene);
        self.clips = clips;
        self.roots_stale = false;
        self.pending = None;
        self.status.refine_ms = start.elapsed().as_secs_f64() * 1e3;
        self.status.warnings = self.edit.range_warnings(&self.scene, &self.clips);
    }

    /// Prop attachment times follow their carriers' frames through the last change of timing
    /// ([`motion_core::scene::props::follow_carriers`]): a sync or a time handle that retimes a carrier moves
    /// its pick-up and put-down with it, so the box is not left in mid-air while the carrier walks on.
    fn follow_attachments(&mut self) {
        let now: Vec<Vec<f64>> = (0..self.scene.characters.len())
            .map(|k| self.times(k).to_vec())
            .collect();
        if let Some(old) = self.attachment_clock.take()
            && old.len() == now.len()
        {
            let names: Vec<String> = self
                .scene
                .scene
                .characters
                .iter()
                .map(|c| c.name.clone())
                .collect();
            let index = |c: &str| names.iter().position(|n| n == c);
            motion_core::scene::props::follow_carriers(
                &mut self.scene.scene.props,
                &index,
                &old,
                &now,
            );
        }
        self.attachment_clock = Some(now);
    }

    /// Full-body refinement on a worker thread (a solver of its own over a copy of the scene): until it
    /// reports, the bodies ride their edited roots. A newer request supersedes an older one.
    fn refine_in_background(&mut self) {
        self.generation += 1;
        let generation = self.generation;
        let scene = self.scene.clone();
        let file = self.file();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let start = Instant::now();
            let clips = SceneEdit::new(&scene, Options::default(), &file)
                .map(|edit| edit.full_clips(&scene).0)
                .map_err(|e| e.to_string());
            let _ = tx.send((generation, clips, start.elapsed().as_secs_f64() * 1e3));
        });
        self.pending = Some(rx);
        self.roots_stale = true;
    }

    /// Discrete editing on a worker thread over a copy of the scene, for the current request
    /// ([`EditorState::poll`] takes the result unless something newer came first).
    fn discrete_in_background(&mut self) {
        let generation = self.generation;
        let scene = self.scene.clone();
        let file = self.file();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let start = Instant::now();
            let run = || -> Result<Option<DiscreteResult>, String> {
                let outcome = motion_graph::scene_edit::edit_scene(&scene, &file, 20)
                    .map_err(|e| format!("discrete editing skipped: {e}"))?;
                if outcome.changes.is_empty() {
                    return Ok(None);
                }
                let changes = outcome.changes.len();
                let loaded = outcome
                    .scene
                    .resolve(&scene.base_dir, &file)
                    .map_err(|e| e.to_string())?;
                let edit = SceneEdit::new(&loaded, Options::default(), &file).map_err(|e| {
                    format!(
                        "discrete editing: {changes} changes left out, the changed scene does not solve: {e}"
                    )
                })?;
                let clips = edit.full_clips(&loaded).0;
                Ok(Some(DiscreteResult {
                    scene: loaded,
                    edit,
                    clips,
                    changes,
                }))
            };
            let result = run();
            let _ = tx.send((generation, result, start.elapsed().as_secs_f64() * 1e3));
        });
        self.pending_discrete = Some(rx);
    }

    /// Takes the discrete worker's result if it is for the latest request.
    fn poll_discrete(&mut self) -> bool {
        let Some(rx) = &self.pending_discrete else {
            return false;
        };
        match rx.try_recv() {
            Ok((generation, result, ms)) => {
                self.pending_discrete = None;
                if generation != self.generation || self.drag.is_some() {
                    return false;
                }
                match result {
                    Ok(Some(r)) => {
                        self.attachment_clock = None;
                        self.revision += 1;
                        self.scene = r.scene;
                        self.edit = r.edit;
                        self.clips = r.clips;
                        self.roots_stale = false;
                        // Its clips are refined already: a refinement of the old segments is stale.
                        self.pending = None;
                        self.generation += 1;
                        self.status.solve_ms = ms;
                        self.status.message =
                            Some(format!("discrete editing: {} changes", r.changes));
                        true
                    }
                    Ok(None) => false,
                    Err(e) => {
                        self.status.message = Some(e);
                        false
                    }
                }
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => false,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                self.pending_discrete = None;
                false
            }
        }
    }

    /// Takes the workers' results (refined clips, discrete changes) if they are for the latest request;
    /// returns whether the motion changed.
    pub fn poll(&mut self) -> bool {
        let discrete = self.poll_discrete();
        let Some(rx) = &self.pending else {
            return discrete;
        };
        match rx.try_recv() {
            Ok((generation, result, ms)) => {
                self.pending = None;
                if generation != self.generation {
                    return false;
                }
                match result {
                    Ok(clips) if clips.len() == self.scene.characters.len() => {
                        self.clips = clips;
                        self.roots_stale = false;
                        self.status.refine_ms = ms;
                        self.status.warnings = self.edit.range_warnings(&self.scene, &self.clips);
                        true
                    }
                    Ok(_) => false,
                    Err(e) => {
                        self.status.message = Some(e);
                        false
                    }
                }
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => discrete,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                self.pending = None;
                discrete
            }
        }
    }

    /// Whether a background refinement or discrete edit is still running.
    #[must_use]
    pub fn refining(&self) -> bool {
        self.pending.is_some() || self.pending_discrete.is_some()
    }

    /// Runs full-body refinement on a worker thread from now on (the window does; tests and the command
    /// line refine in place).
    pub fn set_background(&mut self, on: bool) {
        self.background = on;
    }

    /// Rebuilds the solver for the current constraints; on failure restores `previous`.
    fn rebuild(&mut self, previous: Vec<scene::Constraint>) -> Result<(), String> {
        let start = Instant::now();
        match SceneEdit::new(&self.scene, Options::default(), &self.file()) {
            Ok(edit) => {
                self.edit = edit;
                self.status.solve_ms = start.elapsed().as_secs_f64() * 1e3;
                self.refine();
                Ok(())
            }
            Err(e) => {
                self.scene.scene.constraints = previous;
                Err(e.to_string())
            }
        }
    }

    /// Applies a command; on error the scene is as before and the reason is in [`Status::message`].
    pub fn apply(&mut self, command: Command) -> Result<(), String> {
        // What the outliner shows of the constraints changes with every command but these.
        if !matches!(
            command,
            Command::Seek(_)
                | Command::Select(_)
                | Command::Play(_)
                | Command::DragTo { .. }
                | Command::TimeTo { .. }
                | Command::DirectionTo { .. }
        ) {
            self.revision += 1;
        }
        let result = self.apply_inner(command);
        self.status.message = result.as_ref().err().cloned();
        self.refresh_stale_roots();
        result
    }

    /// A number that changes whenever the constraints may have (every command but seeking, selecting,
    /// playing and the steps of a drag; a discrete result arriving), for views that cache what they
    /// show of them.
    #[must_use]
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Recomposes the roots of the characters whose edited path changed since the last call, while
    /// the shown clips lag the paths (a drag touches one group: the others keep theirs).
    fn refresh_stale_roots(&mut self) {
        if !self.roots_stale {
            return;
        }
        let n = self.scene.characters.len();
        self.stale_roots.resize_with(n, StaleRoots::default);
        self.stale_roots.truncate(n);
        let paths = &self.edit.editor.result().paths;
        for (k, entry) in self.stale_roots.iter_mut().enumerate() {
            let (Some(out), Some(root_path)) = (paths.get(k), self.edit.paths.root_paths.get(k))
            else {
                continue;
            };
            if entry.points == out.points
                && entry.flipped == out.flipped
                && entry.rotation == out.rigid_rotation
                && entry.roots.len() == out.points.len()
            {
                continue;
            }
            entry.roots = root_path.recompose_with(&out.points, &out.flipped, &out.rigid_rotation);
            entry.points.clone_from(&out.points);
            entry.flipped.clone_from(&out.flipped);
            entry.rotation.clone_from(&out.rigid_rotation);
        }
    }

    /// Character `k`'s roots on its edited path, from the cache when it is current (its points as the
    /// path's, compared at both ends), else recomposed now.
    fn edited_roots(&self, k: usize) -> std::borrow::Cow<'_, [DAffine3]> {
        let out = &self.edit.editor.result().paths[k];
        if let Some(e) = self.stale_roots.get(k)
            && e.roots.len() == out.points.len()
            && e.points.first() == out.points.first()
            && e.points.last() == out.points.last()
        {
            return std::borrow::Cow::Borrowed(&e.roots);
        }
        std::borrow::Cow::Owned(self.edit.paths.root_paths[k].recompose_with(
            &out.points,
            &out.flipped,
            &out.rigid_rotation,
        ))
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            constraints: self.scene.scene.constraints.clone(),
            characters: self.scene.scene.characters.clone(),
            props: self.scene.scene.props.clone(),
        }
    }

    /// Puts a snapshot back: a constraint change rebuilds the solver, a segment change reloads the scene.
    fn restore(&mut self, s: Snapshot) -> Result<(), String> {
        // The snapshot's attachment times belong to its timing.
        self.attachment_clock = None;
        if s.characters == self.scene.scene.characters && s.props == self.scene.scene.props {
            let previous = std::mem::replace(&mut self.scene.scene.constraints, s.constraints);
            return self.rebuild(previous);
        }
        let mut spec = self.scene.scene.clone();
        spec.constraints = s.constraints;
        spec.characters = s.characters;
        spec.props = s.props;
        let loaded = spec
            .resolve(&self.scene.base_dir, &self.file())
            .map_err(|e| e.to_string())?;
        let edit =
            SceneEdit::new(&loaded, Options::default(), &self.file()).map_err(|e| e.to_string())?;
        self.scene = loaded;
        self.edit = edit;
        self.refine();
        Ok(())
    }

    /// The other kind of constraint `c` (see [`Command::ToggleType`]).
    fn counterpart(&self, c: &scene::Constraint) -> Result<scene::Constraint, String> {
        use scene::Constraint as C;
        let k = self
            .scene
            .character_index(c.character())
            .ok_or("the constraint's character is gone")?;
        let points = self.edited_points(k);
        // Unit tangent of character `c`'s edited path at frame `f`; where it stands still, its facing.
        let tangent = |c: usize, f: usize| {
            let p = self.edited_points(c);
            let f = f.min(p.len() - 1);
            let d = p[(f + 1).min(p.len() - 1)] - p[f.saturating_sub(1)];
            if d.length() > 1e-6 {
                return Some(d.normalize());
            }
            let facing = self
                .root_at(c, self.times(c)[f])
                .transform_vector3(glam::DVec3::Z);
            let g = DVec2::new(facing.x, facing.z);
            (g.length() > 1e-6).then(|| g.normalize())
        };
        let partner = |name: &str| self.scene.character_index(name);
        Ok(match c.clone() {
            C::PinPosition {
                character,
                frames,
                strength,
                ..
            } => {
                let f = frames.bounds().0.min(points.len() - 1);
                let (a, b) = (f.saturating_sub(1), (f + 1).min(points.len() - 1));
                let d = points[b] - points[a];
                if d.length() < 1e-9 {
                    return Err("the path does not move there: no direction to pin".into());
                }
                C::PinDirection {
                    character,
                    frames,
                    direction: [d.x, d.y],
                    strength,
                }
            }
            C::PinDirection {
                character,
                frames,
                strength,
                ..
            } => {
                let p = points[frames.bounds().0.min(points.len() - 1)];
                C::PinPosition {
                    character,
                    frames,
                    target: [p.x, p.y],
                    strength,
                }
            }
            C::RelativePosition {
                character,
                frames,
                other,
                other_frame,
                strength,
                ..
            } => {
                // The current angle between the two paths' directions (Eq. 2's relation as it is).
                let f = frames.bounds().0;
                let angle = partner(&other).and_then(|o| {
                    let (a, b) = (tangent(k, f)?, tangent(o, other_frame)?);
                    let d =
                        motion_core::body::path::heading(a) - motion_core::body::path::heading(b);
                    Some(d.sin().atan2(d.cos()))
                });
                C::RelativeDirection {
                    character,
                    frames,
                    other,
                    other_frame,
                    angle,
                    strength,
                }
            }
            C::RelativeDirection {
                character,
                frames,
                other,
                other_frame,
                strength,
                ..
            } => {
                // Where the character stands now in the partner's frame (Eq. 1's relation as it is).
                let f = frames.bounds().0.min(points.len() - 1);
                let offset = partner(&other).and_then(|o| {
                    let t = tangent(o, other_frame)?;
                    let q = self.edited_points(o);
                    let d = points[f] - q[other_frame.min(q.len() - 1)];
                    Some([d.dot(t), d.dot(DVec2::new(t.y, -t.x))])
                });
                C::RelativePosition {
                    character,
                    frames,
                    other,
                    other_frame,
                    offset,
                    strength,
                }
            }
            C::Sync {
                character,
                frame,
                strength,
                ..
            } => C::AbsoluteTime {
                time: self.times(k)[frame.min(points.len() - 1)],
                character,
                frame,
                strength,
            },
            C::AbsoluteTime {
                character,
                frame,
                strength,
                ..
            } => {
                let t = self.times(k)[frame.min(points.len() - 1)];
                let o = (0..self.scene.characters.len())
                    .find(|&o| o != k)
                    .ok_or("a synchronisation needs another character")?;
                let fo =
                    (self.frame_at(o, t).round() as usize).min(self.edited_points(o).len() - 1);
                C::Sync {
                    character,
                    frame,
                    other: self.scene.characters[o].name.clone(),
                    other_frame: fo,
                    offset: t - self.times(o)[fo],
                    strength,
                }
            }
            C::Duration { .. } | C::PropRelative { .. } | C::EndEffector { .. } => {
                return Err(format!("a {} has no counterpart to change to", c.kind()));
            }
        })
    }

    /// The clip file of the segment `character` plays at `frame`, and that frame in the segment's clip
    /// (at the scene rate).
    fn clip_frame(&self, character: usize, frame: usize) -> Result<(PathBuf, usize), String> {
        self.check_frame(character, frame)?;
        let spec = &self.scene.scene.characters[character];
        let h = 1.0 / self.scene.scene.frame_rate;
        let mut start = 0;
        for seg in &spec.segments {
            let (_, clip) = scene::load_segment_source(&self.scene.base_dir, seg, h)
                .map_err(|e| e.to_string())?;
            let len = seg
                .to
                .unwrap_or(clip.frame_count())
                .saturating_sub(seg.from);
            if frame < start + len {
                return Ok((
                    self.scene.base_dir.join(&seg.clip),
                    seg.from + frame - start,
                ));
            }
            start += len;
        }
        Err(format!("frame {frame} is past the last segment"))
    }

    /// The annotation file beside a clip file.
    #[must_use]
    pub fn annotation_path(clip: &Path) -> PathBuf {
        let stem = clip
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        clip.with_file_name(format!("{stem}.events.json"))
    }

    /// The annotations of the clip `character` plays at `frame`, if it has a file.
    pub fn annotations_of(
        &self,
        character: usize,
        frame: usize,
    ) -> Result<Option<motion_core::scene::annotation::ClipAnnotations>, String> {
        let (clip, _) = self.clip_frame(character, frame)?;
        let path = Self::annotation_path(&clip);
        if !path.exists() {
            return Ok(None);
        }
        motion_core::scene::annotation::ClipAnnotations::load(&path)
            .map(Some)
            .map_err(|e| e.to_string())
    }

    /// Root ground frame of character `k` at its frame `f` in the current result.
    fn ground_frame_at(&self, k: usize, f: usize) -> (glam::DVec3, f64) {
        let c = &self.scene.characters[k];
        let frames = motion_core::scene::annotation::root_frames(&c.skeleton, &self.clips[k]);
        frames[f.min(frames.len().saturating_sub(1))]
    }

    #[allow(clippy::too_many_arguments)]
    fn annotate(
        &mut self,
        character: usize,
        frame: usize,
        name: &str,
        kind: motion_core::scene::annotation::EventKind,
        joints: &[String],
        prop: Option<usize>,
        partner: Option<usize>,
    ) -> Result<(), String> {
        use motion_core::scene::annotation::{self as ann, ClipAnnotations};
        if name.trim().is_empty() {
            return Err("an event needs a name".into());
        }
        let (clip_path, clip_frame) = self.clip_frame(character, frame)?;
        let c = &self.scene.characters[character];
        let root = self.ground_frame_at(character, frame);
        let mut world = Vec::new();
        self.clips[character].world_positions(&c.skeleton, frame, &mut world);
        let joints: Vec<String> = if joints.is_empty() {
            motion_core::body::ik::arm_chains(&c.skeleton)
                .map(|arms| {
                    arms.iter()
                        .map(|a| c.skeleton.names()[a.end].clone())
                        .collect()
                })
                .unwrap_or_default()
        } else {
            joints.to_vec()
        };
        let mut event_joints = std::collections::BTreeMap::new();
        for j in &joints {
            let i = c
                .skeleton
                .find(j)
                .ok_or_else(|| format!("character \"{}\" has no joint \"{j}\"", c.name))?;
            event_joints.insert(
                j.clone(),
                ann::round_mm(ann::to_ground_frame(root, world[i])),
            );
        }
        let t = self.times(character)[frame];
        let (mut prop_at, mut prop_size) = (None, None);
        if let Some(p) = prop {
            let spec = self
                .scene
                .scene
                .props
                .get(p)
                .ok_or_else(|| format!("no prop {p}"))?;
            let root_at = |k: usize, time: f64| self.root_at(k, time);
            let hands_at = |k: usize, time: f64| self.hands_at(k, time);
            let motion =
                motion_core::scene::props::PropMotion::new(spec, &self.scene, &root_at, &hands_at);
            let pose = motion.pose(t, &root_at, &hands_at);
            prop_at = Some(ann::round_mm(ann::to_ground_frame(root, pose.translation)));
            prop_size = Some(spec.size);
        }
        let mut partner_at = None;
        if let Some(o) = partner {
            self.check_frame(o, 0)?;
            let fo = (self.frame_at(o, t).round() as usize).min(self.clips[o].frame_count() - 1);
            let other = self.ground_frame_at(o, fo);
            let local = ann::to_ground_frame(root, other.0);
            partner_at = Some(ann::Partner {
                offset: [local.z, local.x],
                heading_deg: (other.1 - root.1).to_degrees(),
            });
        }
        let event = ann::ClipEvent {
            name: name.trim().to_owned(),
            kind,
            frame: clip_frame,
            joints: event_joints,
            prop: prop_at,
            prop_size,
            partner: partner_at,
        };
        let path = Self::annotation_path(&clip_path);
        let mut notes = if path.exists() {
            ClipAnnotations::load(&path).map_err(|e| e.to_string())?
        } else {
            ClipAnnotations {
                version: ann::ANNOTATION_VERSION,
                clip: clip_path
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                frame_rate: self.scene.scene.frame_rate,
                events: Vec::new(),
            }
        };
        if (notes.frame_rate - self.scene.scene.frame_rate).abs() > 1e-9 {
            return Err(format!(
                "{}: annotated at {} fps, the scene plays at {} fps",
                path.display(),
                notes.frame_rate,
                self.scene.scene.frame_rate
            ));
        }
        notes.events.retain(|e| e.name != event.name);
        notes.events.push(event);
        notes.events.sort_by_key(|e| e.frame);
        notes.save(&path).map_err(|e| e.to_string())?;
        self.status.message = Some(format!(
            "annotated \"{}\" in {}",
            name.trim(),
            path.display()
        ));
        Ok(())
    }

    /// The character frame at which clip frame `clip_frame` of `clip` plays (first segment of that
    /// clip containing it).
    fn character_frame(&self, character: usize, clip: &Path, clip_frame: usize) -> Option<usize> {
        let spec = &self.scene.scene.characters[character];
        let h = 1.0 / self.scene.scene.frame_rate;
        let mut start = 0;
        for seg in &spec.segments {
            let (_, c) = scene::load_segment_source(&self.scene.base_dir, seg, h).ok()?;
            let to = seg.to.unwrap_or(c.frame_count());
            if self.scene.base_dir.join(&seg.clip) == clip && (seg.from..to).contains(&clip_frame) {
                return Some(start + clip_frame - seg.from);
            }
            start += to.saturating_sub(seg.from);
        }
        None
    }

    /// Finds the event `name` in the annotations of any clip `character` plays: its character frame
    /// and the event.
    fn find_event(
        &self,
        character: usize,
        name: &str,
    ) -> Result<(usize, motion_core::scene::annotation::ClipEvent), String> {
        let spec = &self.scene.scene.characters[character];
        for seg in &spec.segments {
            let clip = self.scene.base_dir.join(&seg.clip);
            let path = Self::annotation_path(&clip);
            if !path.exists() {
                continue;
            }
            let notes = motion_core::scene::annotation::ClipAnnotations::load(&path)
                .map_err(|e| e.to_string())?;
            if let Some(e) = notes.event(name)
                && let Some(f) = self.character_frame(character, &clip, e.frame)
            {
                return Ok((f, e.clone()));
            }
        }
        Err(format!(
            "no clip of \"{}\" has an event \"{name}\" in the frames it plays",
            spec.name
        ))
    }

    fn use_annotation(
        &mut self,
        character: usize,
        event: &str,
        partner: Option<(usize, String)>,
        prop: Option<usize>,
    ) -> Result<(), String> {
        self.check_frame(character, 0)?;
        let (fk, e) = self.find_event(character, event)?;
        let me = self.scene.characters[character].name.clone();
        let mut added = Vec::new();
        if let Some((o, other_event)) = partner {
            self.check_frame(o, 0)?;
            let (fo, oe) = self.find_event(o, &other_event)?;
            let other = self.scene.characters[o].name.clone();
            let rel = e
                .partner
                .ok_or_else(|| format!("event \"{event}\" records no partner"))?;
            // The annotation says where the partner stands in my frame; Eq. (1) wants me in the
            // partner's frame: the inverse relation.
            let h = rel.heading_deg.to_radians();
            let mine = glam::DQuat::from_rotation_y(-h)
                * -glam::DVec3::new(rel.offset[1], 0.0, rel.offset[0]);
            added.push(scene::Constraint::RelativePosition {
                character: me.clone(),
                frames: Frames::Instant { frame: fk },
                other: other.clone(),
                other_frame: fo,
                offset: Some([mine.z, mine.x]),
                strength: Strength::hard(),
            });
            added.push(scene::Constraint::RelativeDirection {
                character: me.clone(),
                frames: Frames::Instant { frame: fk },
                other: other.clone(),
                other_frame: fo,
                angle: Some(-h),
                strength: Strength::hard(),
            });
            added.push(scene::Constraint::Sync {
                character: me.clone(),
                frame: fk,
                other: other.clone(),
                other_frame: fo,
                offset: 0.0,
                strength: Strength::hard(),
            });
            for j in e.joints.keys().filter(|j| oe.joints.contains_key(*j)) {
                added.push(scene::Constraint::EndEffector {
                    character: me.clone(),
                    joint: j.clone(),
                    frames: Frames::Instant { frame: fk },
                    target: scene::EffectorTarget::Joint {
                        character: other.clone(),
                        joint: j.clone(),
                        offset: [0.0; 3],
                        frame: Some(fo),
                    },
                    orientation: None,
                    strength: Strength::hard(),
                });
            }
        }
        if let Some(p) = prop {
            let spec = self
                .scene
                .scene
                .props
                .get(p)
                .ok_or_else(|| format!("no prop {p}"))?;
            let at = e
                .prop
                .ok_or_else(|| format!("event \"{event}\" records no prop"))?;
            for (j, local) in &e.joints {
                let off = glam::DVec3::from_array(*local) - glam::DVec3::from_array(at);
                added.push(scene::Constraint::EndEffector {
                    character: me.clone(),
                    joint: j.clone(),
                    frames: Frames::Instant { frame: fk },
                    target: scene::EffectorTarget::Prop {
                        prop: spec.name.clone(),
                        offset: [off.x, off.y, off.z],
                    },
                    orientation: None,
                    strength: Strength::hard(),
                });
            }
        }
        if added.is_empty() {
            return Err("give a partner or a prop to turn the event into constraints".into());
        }
        self.change(|cs| cs.extend(added))
    }

    /// Discrete editing of the current result (Algorithm 1 until nothing improves, at most 20 changes);
    /// returns how many changes it made.
    fn discrete_edit(&mut self) -> Result<usize, String> {
        let start = Instant::now();
        let file = self.file();
        let outcome = match motion_graph::scene_edit::edit_scene(&self.scene, &file, 20) {
            Ok(outcome) => outcome,
            Err(e) => {
                // The motion-graph pieces do not solve where the scene's own clips do (their stationary
                // stretches can differ by a frame): the drag's continuous result stands.
                self.status.message = Some(format!("discrete editing skipped: {e}"));
                return Ok(0);
            }
        };
        if outcome.changes.is_empty() {
            return Ok(0);
        }
        let loaded = outcome
            .scene
            .resolve(&self.scene.base_dir, &file)
            .map_err(|e| e.to_string())?;
        let edit = match SceneEdit::new(&loaded, Options::default(), &file) {
            Ok(edit) => edit,
            Err(e) => {
                // The changed clips do not solve under the scene's hard constraints (a stationary
                // stretch moved under a relative constraint, say): keep the continuous result, say why.
                self.status.message = Some(format!(
                    "discrete editing: {} changes left out, the changed scene does not solve: {e}",
                    outcome.changes.len()
                ));
                return Ok(0);
            }
        };
        self.attachment_clock = None;
        self.scene = loaded;
        self.edit = edit;
        self.status.solve_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(outcome.changes.len())
    }

    fn change(&mut self, f: impl FnOnce(&mut Vec<scene::Constraint>)) -> Result<(), String> {
        let before = self.snapshot();
        f(&mut self.scene.scene.constraints);
        if self.scene.scene.constraints == before.constraints {
            return Ok(());
        }
        self.rebuild(before.constraints.clone())?;
        self.undo.push(before);
        self.redo.clear();
        Ok(())
    }

    fn pin_index(&self, character: usize, frame: usize) -> Option<usize> {
        let name = &self.scene.characters[character].name;
        self.scene.scene.constraints.iter().position(|c| {
            matches!(c, scene::Constraint::PinPosition { character: ch, frames: Frames::Instant { frame: f }, .. }
                if ch == name && *f == frame)
        })
    }

    fn check_frame(&self, character: usize, frame: usize) -> Result<(), String> {
        let n = self
            .scene
            .characters
            .get(character)
            .map(|c| c.clip.frame_count())
            .ok_or_else(|| format!("no character {character}"))?;
        if frame < n {
            Ok(())
        } else {
            Err(format!("frame {frame} is outside 0..{n}"))
        }
    }

    fn apply_inner(&mut self, command: Command) -> Result<(), String> {
        match command {
            Command::SetPin {
                character,
                frame,
                target,
            } => {
                self.check_frame(character, frame)?;
                if !target.iter().all(|x| x.is_finite()) {
                    return Err("the target is not a finite point".into());
                }
                let name = self.scene.characters[character].name.clone();
                let existing = self.pin_index(character, frame);
                self.change(|cs| match existing {
                    Some(i) => {
                        if let scene::Constraint::PinPosition { target: t, .. } = &mut cs[i] {
                            *t = target;
                        }
                    }
                    None => cs.push(scene::Constraint::PinPosition {
                        character: name,
                        frames: Frames::Instant { frame },
                        target,
                        strength: Strength::hard(),
                    }),
                })
            }
            Command::BeginDrag { character, frame } => {
                let name = self.scene.characters.get(character).map(|c| c.name.clone());
                // A frame of a stationary stretch that already has a pin: the stretch is rigid, so a
                // second pin on it could only conflict with the first. The drag moves that pin.
                let pinned_at = |f: usize| {
                    self.scene.scene.constraints.iter().any(|c| {
                        matches!(c, scene::Constraint::PinPosition { character: ch, frames: Frames::Instant { frame: g }, .. }
                            if Some(ch) == name.as_ref() && *g == f)
                    })
                };
                let handle = self
                    .edit
                    .editor
                    .result()
                    .paths
                    .get(character)
                    .filter(|p| p.rigid.get(frame).copied().unwrap_or(false) && !pinned_at(frame))
                    .and_then(|p| {
                        let lo = (0..=frame).rev().take_while(|&f| p.rigid[f]).last()?;
                        let hi = (frame..p.rigid.len()).take_while(|&f| p.rigid[f]).last()?;
                        (lo..=hi).find(|&f| pinned_at(f))
                    });
                if let Some(g) = handle {
                    let r = self.begin_drag_of(
                        character,
                        g,
                        &|c: &scene::Constraint| {
                            matches!(c, scene::Constraint::PinPosition { character: ch, frames: Frames::Instant { frame: f }, .. }
                                if Some(ch) == name.as_ref() && *f == g)
                        },
                        |_: &Self| unreachable!("the stretch's pin exists"),
                    );
                    if r.is_ok() {
                        self.selection = Some(Selection { character, frame });
                    }
                    r
                } else {
                    self.begin_drag_of(
                    character,
                    frame,
                    &|c: &scene::Constraint| {
                        matches!(c, scene::Constraint::PinPosition { character: ch, frames: Frames::Instant { frame: f }, .. }
                            if Some(ch) == name.as_ref() && *f == frame)
                    },
                    |s: &Self| {
                        let p = s.edited_points(character)[frame];
                        scene::Constraint::PinPosition {
                            character: s.scene.characters[character].name.clone(),
                            frames: Frames::Instant { frame },
                            target: [p.x, p.y],
                            strength: Strength::hard(),
                        }
                    },
                )
                }
            }
            Command::BeginTimeDrag { character, frame } => {
                let name = self.scene.characters.get(character).map(|c| c.name.clone());
                self.begin_drag_of(
                    character,
                    frame,
                    &|c: &scene::Constraint| {
                        matches!(c, scene::Constraint::AbsoluteTime { character: ch, frame: f, .. }
                            if Some(ch) == name.as_ref() && *f == frame)
                    },
                    |s: &Self| scene::Constraint::AbsoluteTime {
                        character: s.scene.characters[character].name.clone(),
                        frame,
                        time: s.times(character)[frame],
                        strength: Strength::hard(),
                    },
                )
            }
            Command::BeginDirectionDrag { character, frame } => {
                let name = self.scene.characters.get(character).map(|c| c.name.clone());
                self.begin_drag_of(
                    character,
                    frame,
                    &|c: &scene::Constraint| {
                        matches!(c, scene::Constraint::PinDirection { character: ch, frames: Frames::Instant { frame: f }, .. }
                            if Some(ch) == name.as_ref() && *f == frame)
                    },
                    |s: &Self| {
                        let p = s.edited_points(character);
                        let t = p[(frame + 1).min(p.len() - 1)] - p[frame.saturating_sub(1)];
                        let t = if t.length() > 1e-9 { t } else { DVec2::Y };
                        scene::Constraint::PinDirection {
                            character: s.scene.characters[character].name.clone(),
                            frames: Frames::Instant { frame },
                            direction: [t.x, t.y],
                            strength: Strength::hard(),
                        }
                    },
                )
            }
            Command::DirectionTo { direction } => {
                let d = DVec2::from(direction);
                if !d.is_finite() || d.length() < 1e-9 {
                    return Err("a direction must be a finite, non-zero vector".into());
                }
                self.drag_target(Target::Point(d), |c| {
                    if let scene::Constraint::PinDirection { direction: t, .. } = c {
                        *t = direction;
                    }
                })
            }
            Command::HandToHand {
                character,
                frames: [a, b],
                other,
                right,
            } => {
                if b < a {
                    return Err("a range needs its last frame after its first".into());
                }
                if character == other {
                    return Err("a hand-to-hand constraint needs two characters".into());
                }
                self.check_frame(character, b)?;
                self.check_frame(other, 0)?;
                let arms = |k: usize| {
                    let sk = &self.scene.characters[k].skeleton;
                    motion_core::body::ik::arm_chains(sk)
                        .map(|c| c.map(|x| sk.names()[x.end].clone()))
                };
                let (Some(mine), Some(theirs)) = (arms(character), arms(other)) else {
                    return Err("both characters need arms the solver can find".into());
                };
                // Left is index 0, right 1: a right hand meets the partner's right hand (facing).
                let side = usize::from(right);
                let (joint, partner_joint) = (mine[side].clone(), theirs[side].clone());
                let (who, partner) = (
                    self.scene.characters[character].name.clone(),
                    self.scene.characters[other].name.clone(),
                );
                self.change(|cs| {
                    cs.push(scene::Constraint::EndEffector {
                        character: who,
                        joint,
                        frames: Frames::Range {
                            frames: [a, b],
                            sample_every: 10,
                        },
                        target: scene::EffectorTarget::Joint {
                            character: partner,
                            joint: partner_joint,
                            offset: [0.0, 0.0, 0.0],
                            frame: None,
                        },
                        orientation: None,
                        strength: Strength::soft(1.0),
                    });
                })
            }
            Command::TimeTo { time } => {
                if !time.is_finite() {
                    return Err("the time is not a number".into());
                }
                self.drag_target(Target::Scalar(time), |c| {
                    if let scene::Constraint::AbsoluteTime { time: t, .. } = c {
                        *t = time;
                    }
                })?;
                self.follow_attachments();
                Ok(())
            }
            Command::DragTo { target } => {
                if !target.iter().all(|x| x.is_finite()) {
                    return Err("the target is not a finite point".into());
                }
                self.drag_target(Target::Point(DVec2::from(target)), |c| {
                    if let scene::Constraint::PinPosition { target: t, .. } = c {
                        *t = target;
                    }
                })
            }
            Command::EndDrag => {
                let Some(drag) = self.drag.take() else {
                    return Ok(());
                };
                self.edit.editor.end_drag();
                let mut result = Ok(());
                let background = self.discrete && self.background;
                if self.discrete && !background {
                    match self.discrete_edit() {
                        Ok(0) => {}
                        Ok(n) => {
                            self.status.message = Some(format!("discrete editing: {n} changes"));
                        }
                        Err(e) => result = Err(e),
                    }
                }
                if self.snapshot() != drag.before {
                    self.undo.push(drag.before);
                    self.redo.clear();
                }
                self.refine();
                if background {
                    // The continuous result shows now; the steps inserted or removed arrive from the
                    // worker (the latest request wins, any later command supersedes it).
                    self.discrete_in_background();
                }
                result
            }
            Command::SetHard { index, hard } => {
                self.constraint_exists(index)?;
                self.change(|cs| strength_mut(&mut cs[index]).hard = hard)
            }
            Command::ToggleType { index } => {
                self.constraint_exists(index)?;
                let c = self.scene.scene.constraints[index].clone();
                let other = self.counterpart(&c)?;
                self.change(|cs| cs[index] = other)
            }
            Command::SetWeight { index, weight } => {
                self.constraint_exists(index)?;
                if !(weight.is_finite() && weight > 0.0) {
                    return Err("a weight must be a positive number".into());
                }
                self.change(|cs| strength_mut(&mut cs[index]).weight = weight)
            }
            Command::SetFrame { index, frame } => {
                self.constraint_exists(index)?;
                let c = &self.scene.scene.constraints[index];
                let k = self
                    .scene
                    .character_index(c.character())
                    .ok_or("the constraint's character is missing")?;
                self.check_frame(k, frame)?;
                self.change(|cs| match &mut cs[index] {
                    scene::Constraint::PinPosition { frames, .. }
                    | scene::Constraint::PinDirection { frames, .. }
                    | scene::Constraint::RelativePosition { frames, .. }
                    | scene::Constraint::RelativeDirection { frames, .. }
                    | scene::Constraint::PropRelative { frames, .. }
                    | scene::Constraint::EndEffector { frames, .. } => {
                        if let Frames::Instant { frame: f } = frames {
                            *f = frame;
                        }
                    }
                    scene::Constraint::AbsoluteTime { frame: f, .. }
                    | scene::Constraint::Sync { frame: f, .. } => *f = frame,
                    scene::Constraint::Duration { .. } => {}
                })
            }
            Command::Annotate {
                character,
                frame,
                name,
                kind,
                joints,
                prop,
                partner,
            } => self.annotate(character, frame, &name, kind, &joints, prop, partner),
            Command::UseAnnotation {
                character,
                event,
                partner,
                prop,
            } => self.use_annotation(character, &event, partner, prop),
            Command::Move {
                characters,
                offset,
                turn_deg,
                about,
            } => self.move_characters(&characters, offset, turn_deg, about),
            Command::Duplicate { characters, offset } => {
                if !offset.iter().all(|x| x.is_finite()) {
                    return Err("the offset is not a finite vector".into());
                }
                let before = self.snapshot();
                let mut after = before.clone();
                let taken: Vec<String> = before.characters.iter().map(|c| c.name.clone()).collect();
                let mut renamed = std::collections::BTreeMap::new();
                for &k in &characters {
                    let spec = before
                        .characters
                        .get(k)
                        .ok_or_else(|| format!("no character {k}"))?;
                    let name = (2..=taken.len() + characters.len() + 2)
                        .map(|i| format!("{} {i}", spec.name))
                        .find(|n| !taken.contains(n) && !renamed.values().any(|v: &String| v == n))
                        .ok_or("no free name")?;
                    let mut copy = spec.clone();
                    copy.name.clone_from(&name);
                    // Where frame 0 stands now, moved by the offset.
                    let p0 = self.original_points(k)[0];
                    let heading = spec.placement.as_ref().map_or(0.0, |p| p.heading_deg);
                    copy.placement = Some(match &spec.placement {
                        Some(p) => scene::Placement {
                            position: [p.position[0] + offset[0], p.position[1] + offset[1]],
                            heading_deg: p.heading_deg,
                        },
                        None => scene::Placement {
                            position: [p0.x + offset[0], p0.y + offset[1]],
                            heading_deg: heading,
                        },
                    });
                    renamed.insert(spec.name.clone(), name);
                    after.characters.push(copy);
                }
                // Props carried only by characters of the group come along, moved by the offset.
                let prop_names: Vec<String> = before.props.iter().map(|p| p.name.clone()).collect();
                let mut props_renamed = std::collections::BTreeMap::new();
                for p in &before.props {
                    let carriers: Vec<&String> =
                        p.attachments.iter().flat_map(|a| &a.characters).collect();
                    if carriers.is_empty() || !carriers.iter().all(|c| renamed.contains_key(*c)) {
                        continue;
                    }
                    let name = (2..=prop_names.len() + before.props.len() + 2)
                        .map(|i| format!("{} {i}", p.name))
                        .find(|n| {
                            !prop_names.contains(n)
                                && !props_renamed.values().any(|v: &String| v == n)
                        })
                        .ok_or("no free prop name")?;
                    let mut copy = p.clone();
                    copy.name.clone_from(&name);
                    copy.placement.position[0] += offset[0];
                    copy.placement.position[1] += offset[1];
                    for a in &mut copy.attachments {
                        for c in &mut a.characters {
                            if let Some(n) = renamed.get(c.as_str()) {
                                c.clone_from(n);
                            }
                        }
                    }
                    props_renamed.insert(p.name.clone(), name);
                    after.props.push(copy);
                }
                for c in &before.constraints {
                    let mine = renamed.get(c.character());
                    let partner = match c {
                        scene::Constraint::RelativePosition { other, .. }
                        | scene::Constraint::RelativeDirection { other, .. }
                        | scene::Constraint::Sync { other, .. } => Some(renamed.get(other)),
                        scene::Constraint::PropRelative { prop, .. } => {
                            Some(props_renamed.get(prop))
                        }
                        scene::Constraint::EndEffector { target, .. } => match target {
                            scene::EffectorTarget::World(_) => None,
                            scene::EffectorTarget::Prop { prop, .. } => {
                                Some(props_renamed.get(prop))
                            }
                            scene::EffectorTarget::Joint { character, .. } => {
                                Some(renamed.get(character))
                            }
                            // A kind of target this editor does not know refers to nobody it renames.
                            _ => None,
                        },
                        _ => None,
                    };
                    let (Some(new_name), true) = (mine, partner.is_none_or(|p| p.is_some())) else {
                        continue;
                    };
                    let mut copy = c.clone();
                    match &mut copy {
                        scene::Constraint::PinPosition {
                            character, target, ..
                        } => {
                            character.clone_from(new_name);
                            target[0] += offset[0];
                            target[1] += offset[1];
                        }
                        scene::Constraint::RelativePosition {
                            character, other, ..
                        }
                        | scene::Constraint::RelativeDirection {
                            character, other, ..
                        }
                        | scene::Constraint::Sync {
                            character, other, ..
                        } => {
                            character.clone_from(new_name);
                            if let Some(o) = renamed.get(other.as_str()) {
                                other.clone_from(o);
                            }
                        }
                        scene::Constraint::PinDirection { character, .. }
                        | scene::Constraint::AbsoluteTime { character, .. }
                        | scene::Constraint::Duration { character, .. } => {
                            character.clone_from(new_name);
                        }
                        scene::Constraint::PropRelative {
                            character, prop, ..
                        } => {
                            character.clone_from(new_name);
                            if let Some(p) = props_renamed.get(prop.as_str()) {
                                prop.clone_from(p);
                            }
                        }
                        scene::Constraint::EndEffector {
                            character, target, ..
                        } => {
                            character.clone_from(new_name);
                            match target {
                                scene::EffectorTarget::World(p) => {
                                    p[0] += offset[0];
                                    p[2] += offset[1];
                                }
                                scene::EffectorTarget::Prop { prop, .. } => {
                                    if let Some(p) = props_renamed.get(prop.as_str()) {
                                        prop.clone_from(p);
                                    }
                                }
                                scene::EffectorTarget::Joint { character, .. } => {
                                    if let Some(o) = renamed.get(character.as_str()) {
                                        character.clone_from(o);
                                    }
                                }
                                _ => {}
                            }
                        }
                    }
                    after.constraints.push(copy);
                }
                self.restore(after)?;
                self.undo.push(before);
                self.redo.clear();
                Ok(())
            }
            Command::Delete { index } => {
                self.constraint_exists(index)?;
                self.change(|cs| {
                    cs.remove(index);
                })
            }
            Command::Undo => {
                let Some(previous) = self.undo.pop() else {
                    return Ok(());
                };
                let now = self.snapshot();
                if let Err(e) = self.restore(previous.clone()) {
                    self.undo.push(previous);
                    return Err(e);
                }
                self.redo.push(now);
                Ok(())
            }
            Command::Redo => {
                let Some(next) = self.redo.pop() else {
                    return Ok(());
                };
                let now = self.snapshot();
                if let Err(e) = self.restore(next.clone()) {
                    self.redo.push(next);
                    return Err(e);
                }
                self.undo.push(now);
                Ok(())
            }
            Command::Import { path, position } => {
                if !position.iter().all(|x| x.is_finite()) {
                    return Err("the position is not a finite point".into());
                }
                let before = self.snapshot();
                let taken: Vec<&str> = self
                    .scene
                    .characters
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect();
                let stem = path.file_stem().map_or_else(
                    || "character".to_owned(),
                    |s| s.to_string_lossy().into_owned(),
                );
                let name = (1..=taken.len() + 1)
                    .map(|i| {
                        if i == 1 {
                            stem.clone()
                        } else {
                            format!("{stem} {i}")
                        }
                    })
                    .find(|n| !taken.contains(&n.as_str()))
                    .unwrap_or(stem);
                let clip = std::fs::canonicalize(&path)
                    .map_err(|e| format!("{}: {e}", path.display()))?
                    .to_string_lossy()
                    .into_owned();
                let mut after = before.clone();
                after.characters.push(scene::CharacterSpec {
                    name,
                    segments: vec![scene::Segment {
                        clip,
                        animation: None,
                        from: 0,
                        to: None,
                        import: scene::ImportSettings::default(),
                    }],
                    placement: Some(scene::Placement {
                        position,
                        heading_deg: 0.0,
                    }),
                    time_offset: 0.0,
                    color: None,
                });
                self.restore(after)?;
                self.undo.push(before);
                self.redo.clear();
                Ok(())
            }
            Command::LinkRange {
                character,
                frames: [a, b],
                other,
                other_frame,
                weight,
            } => {
                if b <= a {
                    return Err("a range needs its last frame after its first".into());
                }
                if !(weight.is_finite() && weight > 0.0) {
                    return Err("a weight must be a positive number".into());
                }
                self.check_frame(character, b)?;
                self.check_frame(other, other_frame + (b - a))?;
                if character == other {
                    return Err("a relative constraint needs two characters".into());
                }
                let (x, y) = (
                    self.scene.characters[character].name.clone(),
                    self.scene.characters[other].name.clone(),
                );
                self.change(|cs| {
                    cs.push(scene::Constraint::RelativePosition {
                        character: x.clone(),
                        frames: Frames::Range {
                            frames: [a, b],
                            sample_every: 10,
                        },
                        other: y.clone(),
                        other_frame,
                        offset: None,
                        strength: Strength { hard: true, weight },
                    });
                    cs.push(scene::Constraint::Sync {
                        character: x,
                        frame: a,
                        other: y,
                        other_frame,
                        offset: 0.0,
                        strength: Strength::hard(),
                    });
                })
            }
            Command::HandsOn {
                character,
                frames: [a, b],
                prop,
            } => {
                if b < a {
                    return Err("a range needs its last frame after its first".into());
                }
                self.check_frame(character, b)?;
                let spec = self
                    .scene
                    .scene
                    .props
                    .iter()
                    .find(|p| p.name == prop)
                    .ok_or_else(|| format!("no prop \"{prop}\""))?;
                let half = spec.size[0] * 0.5;
                let skeleton = &self.scene.characters[character].skeleton;
                let arms = motion_core::body::ik::arm_chains(skeleton)
                    .ok_or("the character has no arms the solver can find")?;
                let names = arms.map(|c| skeleton.names()[c.end].clone());
                let who = self.scene.characters[character].name.clone();
                self.change(|cs| {
                    for (joint, x) in names.into_iter().zip([half, -half]) {
                        cs.push(scene::Constraint::EndEffector {
                            character: who.clone(),
                            joint,
                            frames: Frames::Range {
                                frames: [a, b],
                                sample_every: 10,
                            },
                            target: scene::EffectorTarget::Prop {
                                prop: prop.clone(),
                                offset: [x, 0.0, 0.0],
                            },
                            orientation: None,
                            strength: Strength::soft(1.0),
                        });
                    }
                })
            }
            Command::Link {
                character,
                frame,
                other,
                other_frame,
            } => {
                self.check_frame(character, frame)?;
                self.check_frame(other, other_frame)?;
                if character == other {
                    return Err("a relative constraint needs two characters".into());
                }
                let (a, b) = (
                    self.scene.characters[character].name.clone(),
                    self.scene.characters[other].name.clone(),
                );
                self.change(|cs| {
                    cs.push(scene::Constraint::RelativePosition {
                        character: a.clone(),
                        frames: Frames::Instant { frame },
                        other: b.clone(),
                        other_frame,
                        offset: None,
                        strength: Strength::hard(),
                    });
                    cs.push(scene::Constraint::Sync {
                        character: a,
                        frame,
                        other: b,
                        other_frame,
                        offset: 0.0,
                        strength: Strength::hard(),
                    });
                })
            }
            Command::Select(s) => {
                if let Some(s) = s {
                    self.check_frame(s.character, s.frame)?;
                }
                self.selection = s;
                Ok(())
            }
            Command::Seek(t) => {
                if t.is_finite() {
                    self.playhead = t.clamp(0.0, self.end_time());
                }
                Ok(())
            }
            Command::Play(p) => {
                self.playing = p;
                Ok(())
            }
        }
    }

    /// [`Command::Move`]: one undo step; the scene is resolved again (placements move the clips).
    fn move_characters(
        &mut self,
        characters: &[usize],
        offset: [f64; 2],
        turn_deg: f64,
        about: [f64; 2],
    ) -> Result<(), String> {
        if !(offset.iter().chain(&about).all(|x| x.is_finite()) && turn_deg.is_finite()) {
            return Err("the move is not finite".into());
        }
        let before = self.snapshot();
        let mut after = before.clone();
        let turn = turn_deg.to_radians();
        let (sin, cos) = turn.sin_cos();
        let centre = DVec2::from(about);
        // Headings turn +Z towards +X: a point turns the same way.
        let point = |p: [f64; 2]| -> [f64; 2] {
            let d = DVec2::from(p) - centre;
            let q = centre
                + DVec2::new(d.x * cos + d.y * sin, -d.x * sin + d.y * cos)
                + DVec2::from(offset);
            [q.x, q.y]
        };
        let vector =
            |v: [f64; 2]| -> [f64; 2] { [v[0] * cos + v[1] * sin, -v[0] * sin + v[1] * cos] };
        let mut names = Vec::new();
        for &k in characters {
            let spec = after
                .characters
                .get_mut(k)
                .ok_or_else(|| format!("no character {k}"))?;
            names.push(spec.name.clone());
            let placement = if let Some(p) = &spec.placement {
                p.clone()
            } else {
                // Where frame 0 stands and faces now.
                let c = &self.scene.characters[k];
                let path = motion_core::body::path::RootPath::extract(
                    &c.skeleton,
                    &c.clip,
                    &motion_core::body::path::PathOptions::default(),
                );
                let g = motion_core::body::splice::ground_frame(&path, 0);
                let f = g.transform_vector3(glam::DVec3::Z);
                scene::Placement {
                    position: [g.translation.x, g.translation.z],
                    heading_deg: f.x.atan2(f.z).to_degrees(),
                }
            };
            spec.placement = Some(scene::Placement {
                position: point(placement.position),
                heading_deg: placement.heading_deg + turn_deg,
            });
        }
        let ours = |c: &str| names.iter().any(|n| n == c);
        for p in &mut after.props {
            let carriers: Vec<&String> = p.attachments.iter().flat_map(|a| &a.characters).collect();
            if !carriers.is_empty() && carriers.iter().all(|c| ours(c)) {
                p.placement.position = point(p.placement.position);
                p.placement.heading_deg += turn_deg;
            }
        }
        for c in &mut after.constraints {
            if !ours(c.character()) {
                continue;
            }
            match c {
                scene::Constraint::PinPosition { target, .. } => *target = point(*target),
                scene::Constraint::PinDirection { direction, .. } => {
                    *direction = vector(*direction);
                }
                scene::Constraint::EndEffector {
                    target: scene::EffectorTarget::World(p),
                    ..
                } => {
                    let q = point([p[0], p[2]]);
                    (p[0], p[2]) = (q[0], q[1]);
                }
                _ => {}
            }
        }
        if after == before {
            return Ok(());
        }
        self.restore(after)?;
        self.undo.push(before);
        self.redo.clear();
        Ok(())
    }

    /// Starts dragging the constraint of `character` that `find` recognises, first creating it with
    /// `make` if there is none (rebuilding the solver once); the drag is one undo step.
    fn begin_drag_of(
        &mut self,
        character: usize,
        frame: usize,
        find: &dyn Fn(&scene::Constraint) -> bool,
        make: impl FnOnce(&Self) -> scene::Constraint,
    ) -> Result<(), String> {
        self.check_frame(character, frame)?;
        let before = self.snapshot();
        if !self.scene.scene.constraints.iter().any(find) {
            let c = make(self);
            self.scene.scene.constraints.push(c);
            self.rebuild(before.constraints.clone())?;
        }
        let scene_index = self
            .scene
            .scene
            .constraints
            .iter()
            .position(find)
            .ok_or("the handle could not be made")?;
        let solver = self.solver_index(scene_index)?;
        self.edit
            .editor
            .begin_drag(solver)
            .map_err(|e| e.to_string())?;
        self.drag = Some(Drag {
            scene_index,
            before,
        });
        self.selection = Some(Selection { character, frame });
        Ok(())
    }

    /// Moves the dragged constraint's target through the solver's cached factorisations and records it
    /// in the scene with `set`. The bodies follow lazily ([`EditorState::pose_at`] moves the roots of
    /// the frames it shows onto the edited path); the clips are rebuilt and refined at the release.
    fn drag_target(
        &mut self,
        target: Target,
        set: impl FnOnce(&mut scene::Constraint),
    ) -> Result<(), String> {
        let Some(drag) = &self.drag else {
            return Err("nothing is being dragged".into());
        };
        let i = drag.scene_index;
        let start = Instant::now();
        self.edit
            .editor
            .drag_to(target)
            .map_err(|e| e.to_string())?;
        self.status.solve_ms = start.elapsed().as_secs_f64() * 1e3;
        if let Some(c) = self.scene.scene.constraints.get_mut(i) {
            set(c);
        }
        self.roots_stale = true;
        Ok(())
    }

    fn constraint_exists(&self, index: usize) -> Result<(), String> {
        if index < self.scene.scene.constraints.len() {
            Ok(())
        } else {
            Err(format!("no constraint {index}"))
        }
    }

    fn solver_index(&self, scene_index: usize) -> Result<usize, String> {
        self.edit
            .paths
            .solver_index(scene_index)
            .ok_or_else(|| format!("constraint {scene_index} is not a path constraint"))
    }

    /// Whether there is something to undo / redo.
    #[must_use]
    pub fn can_undo(&self) -> (bool, bool) {
        (!self.undo.is_empty(), !self.redo.is_empty())
    }

    /// Advances the playhead by `dt` seconds of wall time when playing.
    pub fn tick(&mut self, dt: f64) {
        if !self.playing || !dt.is_finite() {
            return;
        }
        let [start, end] = self.play_span();
        if self.playhead < start || self.playhead > end {
            self.playhead = start;
        }
        self.playhead += dt * self.speed;
        if self.playhead > end {
            let length = end - start;
            if self.looping && length > 0.0 {
                self.playhead = start + (self.playhead - start) % length;
            } else {
                self.playhead = end;
                self.playing = false;
            }
        }
    }

    /// The span playback runs over: the play range when one is set (clamped to the scene), else the
    /// whole scene.
    #[must_use]
    pub fn play_span(&self) -> [f64; 2] {
        let end = self.end_time();
        match self.play_range {
            Some([a, b]) if a.is_finite() && b.is_finite() && b > a => {
                [a.clamp(0.0, end), b.clamp(0.0, end)]
            }
            _ => [0.0, end],
        }
    }

    /// The scene's end on its clock (the latest character's last frame), seconds.
    #[must_use]
    pub fn end_time(&self) -> f64 {
        self.edit.end_time()
    }

    /// Original ground path of character `k`.
    #[must_use]
    pub fn original_points(&self, k: usize) -> &[DVec2] {
        &self.edit.paths.specs[k].points
    }

    /// Edited ground path of character `k`.
    #[must_use]
    pub fn edited_points(&self, k: usize) -> &[DVec2] {
        &self.edit.editor.result().paths[k].points
    }

    /// Scene-clock times of character `k`'s frames.
    #[must_use]
    pub fn times(&self, k: usize) -> &[f64] {
        &self.edit.editor.result().paths[k].times
    }

    /// Fractional frame of character `k` at scene time `t`.
    #[must_use]
    pub fn frame_at(&self, k: usize, t: f64) -> f64 {
        frame_at_time(self.times(k), t)
    }

    /// World positions of character `k`'s hands (the wrist joints of its arm chains) at scene time `t`:
    /// the root from [`EditorState::root_at`] and the arm's forward kinematics below it, interpolated
    /// between frames. `None` when no arms are found.
    #[must_use]
    pub fn hands_at(&self, k: usize, t: f64) -> Option<[glam::DVec3; 2]> {
        let skeleton = &self.scene.characters.get(k)?.skeleton;
        let [l, r] = motion_core::body::ik::arm_chains(skeleton)?;
        let clip = self.clips.get(k)?;
        let n = clip.frame_count();
        if n == 0 {
            return None;
        }
        let u = self.frame_at(k, t).clamp(0.0, (n - 1) as f64);
        let f0 = (u.floor() as usize).min(n - 1);
        let f1 = (f0 + 1).min(n - 1);
        let s = u - f0 as f64;
        // Position of joint `j` in its root's frame: the locals below the root, composed.
        let in_root = |f: usize, j: usize| {
            let mut m = DAffine3::IDENTITY;
            let mut x = j;
            while let Some(p) = skeleton.parents()[x] {
                m = clip.local(f, x) * m;
                x = p;
            }
            m.translation
        };
        let root = self.root_at(k, t);
        Some([l.end, r.end].map(|j| root.transform_point3(in_root(f0, j).lerp(in_root(f1, j), s))))
    }

    /// World transform of character `k`'s root (joint 0) at scene time `t`: what props follow, without
    /// the forward kinematics of the other joints.
    #[must_use]
    pub fn root_at(&self, k: usize, t: f64) -> DAffine3 {
        let clip = &self.clips[k];
        let n = clip.frame_count();
        if n == 0 {
            return DAffine3::IDENTITY;
        }
        let u = self.frame_at(k, t).clamp(0.0, (n - 1) as f64);
        let f0 = (u.floor() as usize).min(n - 1);
        let f1 = (f0 + 1).min(n - 1);
        let s = u - f0 as f64;
        let (a, b) = if self.roots_stale {
            let roots = self.edited_roots(k);
            (roots[f0], roots[f1])
        } else {
            (clip.local(f0, 0), clip.local(f1, 0))
        };
        DAffine3::from_rotation_translation(
            motion_core::body::clip::slerp_short(
                motion_core::body::ik::rotation_of(&a),
                motion_core::body::ik::rotation_of(&b),
                s,
            ),
            a.translation.lerp(b.translation, s),
        )
    }

    /// World transform of every joint of character `k` at scene time `t` (between frames, rotations
    /// slerped and positions interpolated).
    #[must_use]
    pub fn pose_at(&self, k: usize, t: f64) -> Vec<DAffine3> {
        let skeleton = &self.scene.characters[k].skeleton;
        let u = self.frame_at(k, t);
        if !self.roots_stale {
            return pose_at(skeleton, &self.clips[k], u);
        }
        // Mid-drag: the two frames around `u` with their roots recomposed on the edited path.
        let clip = &self.clips[k];
        let n = clip.frame_count();
        let f0 = (u.max(0.0).floor() as usize).min(n.saturating_sub(1));
        let f1 = (f0 + 1).min(n.saturating_sub(1));
        let roots = self.edited_roots(k);
        let Ok(two) = clip.trimmed(f0..f1 + 1) else {
            return pose_at(skeleton, clip, u);
        };
        let two = motion_core::scene::reconstruct::with_roots(&two, &roots[f0..=f1]);
        pose_at(skeleton, &two, u - f0 as f64)
    }

    /// Whether the constraints or segments differ from the file as opened.
    #[must_use]
    pub fn is_modified(&self) -> bool {
        self.snapshot() != self.original || self.scene.scene.discrete != self.original_discrete
    }

    /// The scene as text: the file as opened when nothing changed, otherwise the scene serialised.
    pub fn scene_text(&self) -> Result<String, MotionError> {
        if !self.is_modified()
            && let Some(t) = &self.original_text
        {
            return Ok(t.clone());
        }
        let mut text = serde_json::to_string_pretty(&self.scene.scene)
            .map_err(|e| MotionError::invalid(format!("the scene cannot be written: {e}")))?;
        text.push('\n');
        Ok(text)
    }

    /// Exports the edited scene to `dir`: one BVH per character and `scene.glb` (each character's own
    /// glTF meshes, or a mannequin; props as animated nodes), all characters on the output clock,
    /// refined; everything computed before anything is written.
    pub fn export(&self, dir: &Path) -> Result<Vec<PathBuf>, MotionError> {
        let (clips, report) = self.edit.outputs(&self.scene)?;
        let glb = motion_core::io::export::scene_glb(&self.scene, &clips, &report.clock, true)?;
        std::fs::create_dir_all(dir).map_err(|e| MotionError::io(dir, e))?;
        let mut written = motion_core::io::export::write_bvhs(&self.scene, &clips, dir)?;
        let path = dir.join("scene.glb");
        motion_core::io::write_atomic(&path, &glb)?;
        written.push(path);
        Ok(written)
    }

    /// Where unsaved work is kept between saves: `NAME-HASH.recovery.json` in the user's cache folder
    /// ([`recovery_dir`]), `HASH` naming the scene file's absolute path — never beside the scene, so that
    /// a scene in a checkout or a read-only folder gets no stray files.
    #[must_use]
    pub fn recovery_path(scene: &Path) -> PathBuf {
        let abs = std::fs::canonicalize(scene).unwrap_or_else(|_| {
            std::env::current_dir().map_or_else(|_| scene.to_path_buf(), |d| d.join(scene))
        });
        // FNV-1a over the path's bytes: the same file, the same name, on every run.
        let hash = abs
            .to_string_lossy()
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
            });
        let stem = scene
            .file_stem()
            .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
        recovery_dir().join(format!("{stem}-{hash:016x}.recovery.json"))
    }

    /// A recovery file for `scene` newer than the scene itself (left by a session that did not save).
    #[must_use]
    pub fn recovery_for(scene: &Path) -> Option<PathBuf> {
        let rec = Self::recovery_path(scene);
        let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        match (modified(&rec), modified(scene)) {
            (Some(r), Some(s)) if r >= s => Some(rec),
            (Some(_), None) => Some(rec),
            _ => None,
        }
    }

    /// Writes unsaved work to the recovery file (atomically); nothing when nothing changed.
    pub fn autosave(&self) -> Result<Option<PathBuf>, MotionError> {
        let Some(path) = &self.path else {
            return Ok(None);
        };
        if !self.is_modified() {
            return Ok(None);
        }
        let rec = Self::recovery_path(path);
        if let Some(dir) = rec.parent() {
            std::fs::create_dir_all(dir).map_err(|e| MotionError::io(dir, e))?;
        }
        motion_core::io::write_atomic(&rec, self.scene_text()?.as_bytes())?;
        Ok(Some(rec))
    }

    /// Opens the recovery file of `scene` in place of the scene (saving goes to `scene`).
    pub fn restore_recovery(scene: &Path) -> Result<Self, MotionError> {
        let rec = Self::recovery_path(scene);
        // The recovered text names its clips as the scene file does: relative to the scene's folder.
        let text = std::fs::read_to_string(&rec).map_err(|e| MotionError::io(&rec, e))?;
        let base = scene.parent().unwrap_or_else(|| Path::new("."));
        let loaded = Scene::from_json(&text, &rec.display().to_string())?
            .resolve(base, &rec.display().to_string())?;
        let mut state = Self::new(loaded, Some(rec.clone()), Some(text))?;
        let original = std::fs::read_to_string(scene).ok();
        state.path = Some(scene.to_path_buf());
        // Compared with the scene on disk, the recovered work counts as modified.
        if let Some(text) = original
            && let Ok(s) = Scene::from_json(&text, &scene.display().to_string())
        {
            state.original = Snapshot {
                constraints: s.constraints,
                characters: s.characters,
                props: s.props,
            };
            state.original_text = Some(text);
        }
        Ok(state)
    }

    /// Saves the scene (atomically) to `path`, or to the file it came from. Saved to another file
    /// ("save as"), its clip paths are rewritten relative to the new file's folder, and the editor goes
    /// on with the new file: its name, its folder, nothing unsaved (the old file's recovery file is
    /// removed).
    pub fn save(&mut self, path: Option<&Path>) -> Result<PathBuf, MotionError> {
        let target = path
            .map(Path::to_path_buf)
            .or_else(|| self.path.clone())
            .ok_or_else(|| MotionError::invalid("the scene has no file yet: use save as"))?;
        let save_as = path.is_some_and(|p| Some(p) != self.path.as_deref());
        if save_as {
            let to_dir = match target.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            let rebased = self.scene.scene.rebased(&self.scene.base_dir, &to_dir);
            let mut text = serde_json::to_string_pretty(&rebased)
                .map_err(|e| MotionError::invalid(format!("the scene cannot be written: {e}")))?;
            text.push('\n');
            motion_core::io::write_atomic(&target, text.as_bytes())?;
            if let Some(own) = &self.path {
                let _ = std::fs::remove_file(Self::recovery_path(own));
            }
            self.scene.scene = rebased;
            self.scene.base_dir = to_dir;
            self.path = Some(target.clone());
            self.original_text = Some(text);
            self.original = self.snapshot();
            self.original_discrete = self.scene.scene.discrete.clone();
            return Ok(target);
        }
        let text = self.scene_text()?;
        // A scene opened through a symbolic link is saved to the file the link names (the link stays).
        let file = if std::fs::symlink_metadata(&target).is_ok_and(|m| m.file_type().is_symlink()) {
            std::fs::canonicalize(&target).map_err(|e| MotionError::io(&target, e))?
        } else {
            target.clone()
        };
        motion_core::io::write_atomic(&file, text.as_bytes())?;
        if let Some(own) = &self.path {
            // Saved: the recovery file is no longer needed.
            let _ = std::fs::remove_file(Self::recovery_path(own));
        }
        if path.is_none() || Some(target.as_path()) == self.path.as_deref() {
            self.original_text = Some(text);
            self.original = self.snapshot();
            self.original_discrete = self.scene.scene.discrete.clone();
        }
        Ok(target)
    }
}

fn strength_mut(c: &mut scene::Constraint) -> &mut Strength {
    match c {
        scene::Constraint::PinPosition { strength, .. }
        | scene::Constraint::PinDirection { strength, .. }
        | scene::Constraint::RelativePosition { strength, .. }
        | scene::Constraint::RelativeDirection { strength, .. }
        | scene::Constraint::PropRelative { strength, .. }
        | scene::Constraint::EndEffector { strength, .. }
        | scene::Constraint::AbsoluteTime { strength, .. }
        | scene::Constraint::Duration { strength, .. }
        | scene::Constraint::Sync { strength, .. } => strength,
    }
}

/// World transforms of every joint at fractional frame `u` of `clip`.
#[must_use]
pub fn pose_at(skeleton: &motion_core::Skeleton, clip: &Clip, u: f64) -> Vec<DAffine3> {
    let n = clip.frame_count();
    if n == 0 {
        return Vec::new();
    }
    let u = u.clamp(0.0, (n - 1) as f64);
    let f0 = (u.floor() as usize).min(n - 1);
    let f1 = (f0 + 1).min(n - 1);
    let s = u - f0 as f64;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    clip.world_transforms(skeleton, f0, &mut a);
    if f1 == f0 || s <= 0.0 {
        return a;
    }
    clip.world_transforms(skeleton, f1, &mut b);
    a.iter()
        .zip(&b)
        .map(|(x, y)| {
            let (rx, ry) = (
                motion_core::body::ik::rotation_of(x),
                motion_core::body::ik::rotation_of(y),
            );
            DAffine3::from_rotation_translation(
                motion_core::body::clip::slerp_short(rx, ry, s),
                x.translation.lerp(y.translation, s),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo() -> EditorState {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/demo.json");
        EditorState::open(&path).unwrap()
    }

    #[test]
    fn dragging_a_pin_moves_the_path_and_undo_restores_the_file() {
        let mut s = demo();
        let original = s.scene_text().unwrap();
        let before = s.edited_points(0).to_vec();
        let last = before.len() - 1;
        s.apply(Command::BeginDrag {
            character: 0,
            frame: last,
        })
        .unwrap();
        for k in 1..=10 {
            let t = before[last] + DVec2::new(0.05 * f64::from(k), 0.0);
            s.apply(Command::DragTo { target: [t.x, t.y] }).unwrap();
        }
        s.apply(Command::EndDrag).unwrap();
        let after = s.edited_points(0).to_vec();
        assert!((after[last] - (before[last] + DVec2::new(0.5, 0.0))).length() < 1e-6);
        assert!(s.is_modified());
        // One drag is one undo step; undo gives the file back byte for byte.
        s.apply(Command::Undo).unwrap();
        assert!(!s.is_modified());
        assert_eq!(s.scene_text().unwrap(), original);
        assert!((s.edited_points(0)[last] - before[last]).length() < 1e-9);
        s.apply(Command::Redo).unwrap();
        assert!((s.edited_points(0)[last] - after[last]).length() < 1e-9);
    }

    #[test]
    fn a_constraint_changes_kind_and_back_keeping_the_result() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/high-five.json");
        let mut s = EditorState::open(&path).unwrap();
        let original = s.scene_text().unwrap();
        let before: Vec<DVec2> = s.edited_points(1).to_vec();
        // B's relative position to A at the slap (both walking); as a relative direction it keeps the
        // angle the paths make now, and back as a relative position the place B stands now.
        let i = s
            .scene
            .scene
            .constraints
            .iter()
            .position(|c| matches!(c, scene::Constraint::RelativePosition { character, .. } if character == "B"))
            .unwrap();
        s.apply(Command::ToggleType { index: i }).unwrap();
        assert!(matches!(
            s.scene.scene.constraints[i],
            scene::Constraint::RelativeDirection { angle: Some(_), .. }
        ));
        s.apply(Command::ToggleType { index: i }).unwrap();
        let scene::Constraint::RelativePosition {
            offset: Some(o), ..
        } = s.scene.scene.constraints[i]
        else {
            panic!("{:?}", s.scene.scene.constraints[i]);
        };
        // The annotated pass: B 0.6 m ahead of A and 0.6 m to its right, in A's path frame.
        assert!(
            (o[0] - 0.6).abs() < 0.05 && (o[1] + 0.6).abs() < 0.05,
            "{o:?}"
        );
        let moved = before
            .iter()
            .zip(s.edited_points(1))
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max);
        // The relation is read off the edited paths' tangents, which the solver's partner frame
        // (its tangent stencil) matches to a few millimetres.
        assert!(moved < 0.01, "B moved {moved} m");
        // A sync becomes an absolute time at the frame's current time, and the timing stays.
        let j = s
            .scene
            .scene
            .constraints
            .iter()
            .position(
                |c| matches!(c, scene::Constraint::Sync { character, .. } if character == "B"),
            )
            .unwrap();
        let scene::Constraint::Sync { frame, .. } = s.scene.scene.constraints[j].clone() else {
            unreachable!()
        };
        let t = s.times(1)[frame];
        s.apply(Command::ToggleType { index: j }).unwrap();
        let scene::Constraint::AbsoluteTime { time, .. } = s.scene.scene.constraints[j] else {
            panic!("{:?}", s.scene.scene.constraints[j]);
        };
        assert!((time - t).abs() < 1e-9 && (s.times(1)[frame] - t).abs() < 1e-6);
        // End effectors have no counterpart: an error, nothing changed.
        let e = s
            .scene
            .scene
            .constraints
            .iter()
            .position(|c| matches!(c, scene::Constraint::EndEffector { .. }))
            .unwrap();
        let text = s.scene_text().unwrap();
        assert!(s.apply(Command::ToggleType { index: e }).is_err());
        assert_eq!(s.scene_text().unwrap(), text);
        for _ in 0..3 {
            s.apply(Command::Undo).unwrap();
        }
        assert_eq!(s.scene_text().unwrap(), original);
    }

    #[test]
    fn discrete_editing_on_the_worker_arrives_after_the_release_and_undoes() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/stretch.json");
        let mut s = EditorState::open(&path).unwrap();
        s.set_background(true);
        let original = s.scene_text().unwrap();
        let n = s.edited_points(0).len();
        let end = s.edited_points(0)[n - 1];
        s.apply(Command::BeginDrag {
            character: 0,
            frame: n - 1,
        })
        .unwrap();
        for k in 1..=10 {
            let t = end + DVec2::new(0.0, 0.1 * f64::from(k));
            s.apply(Command::DragTo { target: [t.x, t.y] }).unwrap();
        }
        s.apply(Command::EndDrag).unwrap();
        // The release returns at once with the continuous result; the steps come from the worker.
        assert_eq!(s.edited_points(0).len(), n);
        assert!(s.refining());
        let start = Instant::now();
        while s.refining() && start.elapsed().as_secs() < 120 {
            s.poll();
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert!(!s.refining(), "the workers did not report");
        let m = s.edited_points(0).len();
        assert!(m > n, "no steps inserted: {n} -> {m} frames");
        assert!((s.edited_points(0)[m - 1] - (end + DVec2::new(0.0, 1.0))).length() < 1e-6);
        s.apply(Command::Undo).unwrap();
        assert_eq!(s.scene_text().unwrap(), original);
    }

    #[test]
    fn a_drag_that_stretches_a_walk_inserts_steps_and_undo_takes_them_out() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/stretch.json");
        let mut s = EditorState::open(&path).unwrap();
        assert!(s.discrete, "the scene enables discrete editing");
        let original = s.scene_text().unwrap();
        let n = s.edited_points(0).len();
        let end = s.edited_points(0)[n - 1];
        s.apply(Command::BeginDrag {
            character: 0,
            frame: n - 1,
        })
        .unwrap();
        for k in 1..=10 {
            let t = end + DVec2::new(0.0, 0.1 * f64::from(k));
            s.apply(Command::DragTo { target: [t.x, t.y] }).unwrap();
        }
        s.apply(Command::EndDrag).unwrap();
        let m = s.edited_points(0).len();
        assert!(m > n, "no steps inserted: {n} -> {m} frames");
        // The pin moved with the last frame and still holds.
        assert!((s.edited_points(0)[m - 1] - (end + DVec2::new(0.0, 1.0))).length() < 1e-6);
        s.apply(Command::Undo).unwrap();
        assert_eq!(s.edited_points(0).len(), n);
        assert_eq!(s.scene_text().unwrap(), original);
    }

    #[test]
    fn unsaved_work_is_autosaved_and_restored() {
        let dir = tempfile::tempdir().unwrap();
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/stretch.json");
        let text = std::fs::read_to_string(&src).unwrap().replace(
            "../clips/walk.bvh",
            &src.with_file_name("../clips/walk.bvh")
                .display()
                .to_string(),
        );
        let scene = dir.path().join("s.json");
        std::fs::write(&scene, &text).unwrap();
        let mut s = EditorState::open(&scene).unwrap();
        assert_eq!(
            s.autosave().unwrap(),
            None,
            "nothing to keep before a change"
        );
        s.apply(Command::SetPin {
            character: 0,
            frame: 60,
            target: [0.3, 3.0],
        })
        .unwrap();
        let rec = s.autosave().unwrap().unwrap();
        assert_ne!(
            rec.parent(),
            scene.parent(),
            "the recovery file is not beside the scene"
        );
        assert_eq!(EditorState::recovery_for(&scene), Some(rec.clone()));
        // A crash later: the next session restores the work, and saving removes the recovery file.
        let mut r = EditorState::restore_recovery(&scene).unwrap();
        assert_eq!(r.scene.scene.constraints, s.scene.scene.constraints);
        assert!(r.is_modified());
        r.save(None).unwrap();
        assert!(!rec.exists());
        assert_eq!(EditorState::recovery_for(&scene), None);
    }

    #[test]
    fn save_as_into_another_folder_rewrites_clip_paths_and_goes_on_with_the_new_file() {
        // Issue 17: saved as `other/demo-saved.json`, the scene named its clips relative to the old
        // folder (`../clips/walk_start_stop.bvh`: no such file), and the window kept the old file, so
        // the next save or autosave went there.
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/demo.json");
        let mut s = EditorState::open(&src).unwrap();
        s.apply(Command::SetPin {
            character: 0,
            frame: 60,
            target: [0.3, 3.0],
        })
        .unwrap();
        assert!(s.is_modified());
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("other")).unwrap();
        let target = dir.path().join("other").join("demo-saved.json");
        assert_eq!(s.save(Some(&target)).unwrap(), target);
        let reopened = Scene::load(&target).unwrap_or_else(|e| panic!("the saved scene: {e}"));
        assert_eq!(reopened.scene.constraints, s.scene.scene.constraints);
        assert_eq!(s.path.as_deref(), Some(target.as_path()));
        assert!(!s.is_modified(), "saved: nothing unsaved");
        // The next change and save go to the new file; the original is untouched.
        let before = std::fs::read_to_string(&src).unwrap();
        s.apply(Command::SetPin {
            character: 0,
            frame: 60,
            target: [0.4, 3.0],
        })
        .unwrap();
        let rec = s.autosave().unwrap().unwrap();
        assert_ne!(
            rec.parent(),
            src.parent(),
            "no recovery file beside the scene"
        );
        assert_eq!(s.save(None).unwrap(), target);
        assert!(!rec.exists());
        assert_eq!(std::fs::read_to_string(&src).unwrap(), before);
        assert!(Scene::load(&target).is_ok());
    }

    #[test]
    fn moving_a_character_turns_and_moves_its_path_pins_and_crate_and_undoes() {
        let mut s = demo();
        let original = s.scene_text().unwrap();
        let (p0, pin) = (s.edited_points(2)[0], s.edited_points(2)[120]);
        let crate_at = s.scene.scene.props[0].placement.position;
        s.apply(Command::Move {
            characters: vec![2],
            offset: [1.0, -2.0],
            turn_deg: 90.0,
            about: [p0.x, p0.y],
        })
        .unwrap();
        // Frame 0 moves by the offset; a quarter turn takes +X to -Z about it.
        let q0 = s.edited_points(2)[0];
        assert!(
            (q0 - p0 - DVec2::new(1.0, -2.0)).length() < 1e-6,
            "{p0} -> {q0}"
        );
        let d = pin - p0;
        let expected = p0 + DVec2::new(d.y, -d.x) + DVec2::new(1.0, -2.0);
        let q = s.edited_points(2)[120];
        assert!((q - expected).length() < 0.05, "{q} against {expected}");
        let c = s.scene.scene.props[0].placement.position;
        let dc = DVec2::from(crate_at) - p0;
        let ec = p0 + DVec2::new(dc.y, -dc.x) + DVec2::new(1.0, -2.0);
        assert!(
            (DVec2::from(c) - ec).length() < 1e-9,
            "the crate moves with C"
        );
        // A and B stay.
        assert!(
            s.scene.scene.characters[0]
                .placement
                .as_ref()
                .unwrap()
                .position
                == [0.0, 0.0]
        );
        s.apply(Command::Undo).unwrap();
        assert_eq!(s.scene_text().unwrap(), original);
        assert!(s.edited_points(2)[0].distance(p0) < 1e-9);
    }

    #[test]
    fn linking_two_frames_holds_them_together_and_export_writes_every_file() {
        let mut s = demo();
        let n = s.scene.scene.constraints.len();
        s.apply(Command::Link {
            character: 2,
            frame: 150,
            other: 0,
            other_frame: 150,
        })
        .unwrap();
        assert_eq!(s.scene.scene.constraints.len(), n + 2);
        // Moving A's end moves C's linked frame with A's (it keeps its place in A's frame: same distance,
        // turned with A's path) and at the same moment.
        let (c0, a0) = (s.edited_points(2)[150], s.edited_points(0)[150]);
        let last = s.edited_points(0).len() - 1;
        let end = s.edited_points(0)[last];
        s.apply(Command::SetPin {
            character: 0,
            frame: last,
            target: [end.x + 1.0, end.y],
        })
        .unwrap();
        let (c1, a1) = (s.edited_points(2)[150], s.edited_points(0)[150]);
        assert!((a1 - a0).length() > 0.01, "A's frame 150 did not move");
        assert!(
            ((c1 - a1).length() - (c0 - a0).length()).abs() < 1e-6,
            "C drifted from A: {c0} {a0} -> {c1} {a1}"
        );
        assert!((s.times(2)[150] - s.times(0)[150]).abs() < 1e-6);
        assert!(
            s.apply(Command::Link {
                character: 1,
                frame: 0,
                other: 1,
                other_frame: 5
            })
            .is_err()
        );
        let dir = tempfile::tempdir().unwrap();
        let files = s.export(dir.path()).unwrap();
        assert_eq!(files.len(), 4);
        for f in &files {
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
    }

    #[test]
    fn importing_a_clip_adds_a_character_and_undo_removes_it() {
        let mut s = demo();
        let n = s.scene.characters.len();
        let clip = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/jog.bvh");
        s.apply(Command::Import {
            path: clip.clone(),
            position: [4.0, 0.0],
        })
        .unwrap();
        assert_eq!(s.scene.characters.len(), n + 1);
        assert_eq!(s.scene.characters[n].name, "jog");
        assert!((s.edited_points(n)[0] - DVec2::new(4.0, 0.0)).length() < 1e-9);
        assert_eq!(s.clips.len(), n + 1);
        s.apply(Command::Undo).unwrap();
        assert_eq!(s.scene.characters.len(), n);
        assert!(!s.is_modified());
        let missing = s.apply(Command::Import {
            path: clip.with_file_name("no-such.bvh"),
            position: [0.0, 0.0],
        });
        assert!(missing.unwrap_err().contains("no-such.bvh"));
    }

    #[test]
    fn dragging_a_time_handle_retimes_the_character() {
        let mut s = demo();
        let f = 120;
        let t0 = s.times(2)[f];
        s.apply(Command::BeginTimeDrag {
            character: 2,
            frame: f,
        })
        .unwrap();
        for k in 1..=5 {
            s.apply(Command::TimeTo {
                time: t0 + 0.1 * f64::from(k),
            })
            .unwrap();
        }
        s.apply(Command::EndDrag).unwrap();
        assert!(
            (s.times(2)[f] - (t0 + 0.5)).abs() < 1e-6,
            "{} vs {}",
            s.times(2)[f],
            t0 + 0.5
        );
        s.apply(Command::Undo).unwrap();
        assert!((s.times(2)[f] - t0).abs() < 1e-9);
        assert!(!s.is_modified());
    }

    #[test]
    fn annotating_a_slap_and_using_it_puts_the_partners_where_the_clip_says() {
        let dir = tempfile::tempdir().unwrap();
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
        std::fs::create_dir_all(dir.path().join("scenes")).unwrap();
        std::fs::create_dir_all(dir.path().join("clips")).unwrap();
        std::fs::copy(
            assets.join("clips/high_five.bvh"),
            dir.path().join("clips/high_five.bvh"),
        )
        .unwrap();
        let scene = dir.path().join("scenes/high-five.json");
        std::fs::copy(assets.join("scenes/high-five.json"), &scene).unwrap();
        let mut s = EditorState::open(&scene).unwrap();
        // Mark A's slap (frame 75 of its clip) with B as the partner.
        s.apply(Command::Annotate {
            character: 0,
            frame: 75,
            name: "slap".into(),
            kind: motion_core::scene::annotation::EventKind::Slap,
            joints: vec!["RightHand".into()],
            prop: None,
            partner: Some(1),
        })
        .unwrap();
        let notes = motion_core::scene::annotation::ClipAnnotations::load(
            &dir.path().join("clips/high_five.events.json"),
        )
        .unwrap();
        let e = notes.event("slap").unwrap();
        assert_eq!(e.frame, 75);
        let p = e.partner.unwrap();
        // The scene placed B where the generated clip's own annotation says: 0.6 m ahead, 0.6 m right.
        assert!(
            (p.offset[0] - 0.6).abs() < 0.03 && (p.offset[1] + 0.6).abs() < 0.03,
            "{p:?}"
        );
        assert!((p.heading_deg.abs() - 180.0).abs() < 3.0, "{p:?}");
        // Drop the scene's own constraints between B and A, then rebuild them from the annotation.
        let before = s.scene.scene.constraints.len();
        let ours: Vec<usize> = (0..before)
            .rev()
            .filter(|&i| s.scene.scene.constraints[i].character() == "B")
            .collect();
        for i in ours {
            s.apply(Command::Delete { index: i }).unwrap();
        }
        let n = s.scene.scene.constraints.len();
        s.apply(Command::UseAnnotation {
            character: 1,
            event: "slap".into(),
            partner: Some((0, "slap".into())),
            prop: None,
        })
        .unwrap();
        let added = &s.scene.scene.constraints[n..];
        assert_eq!(added.len(), 4, "{added:?}");
        let scene::Constraint::RelativePosition {
            offset: Some(o), ..
        } = &added[0]
        else {
            panic!("{:?}", added[0]);
        };
        assert!(
            (o[0] - 0.6).abs() < 0.05 && (o[1] + 0.6).abs() < 0.05,
            "{o:?}"
        );
        // After refinement the two right hands meet at the slap.
        let t = s.times(0)[75];
        let (a, b) = (s.pose_at(0, t), s.pose_at(1, t));
        let hand = s.scene.characters[0].skeleton.find("RightHand").unwrap();
        let d = a[hand].translation.distance(b[hand].translation);
        assert!(d < 0.03, "hands {d} m apart");
        // A bad joint name is an error, nothing written.
        assert!(
            s.apply(Command::Annotate {
                character: 0,
                frame: 10,
                name: "x".into(),
                kind: motion_core::scene::annotation::EventKind::Contact,
                joints: vec!["Tail".into()],
                prop: None,
                partner: None,
            })
            .is_err()
        );
    }

    #[test]
    fn duplicating_a_relay_group_copies_its_box_and_the_hands_on_it() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/relay.json");
        let mut s = EditorState::open(&path).unwrap();
        let original = s.scene_text().unwrap();
        let (n, props) = (s.scene.characters.len(), s.scene.scene.props.len());
        let effectors = |s: &EditorState, prop: &str| {
            s.scene
                .scene
                .constraints
                .iter()
                .filter(|c| {
                    matches!(c, scene::Constraint::EndEffector { target: scene::EffectorTarget::Prop { prop: p, .. }, .. } if p == prop)
                })
                .count()
        };
        let on_box = effectors(&s, "box");
        // The six carriers (A to F) pass the box; the four who get in the way stay behind.
        s.apply(Command::Duplicate {
            characters: vec![0, 1, 2, 3, 4, 5],
            offset: [6.0, 0.0],
        })
        .unwrap();
        assert_eq!(s.scene.characters.len(), n + 6);
        assert_eq!(s.scene.scene.props.len(), props + 1);
        let copy = &s.scene.scene.props[props];
        assert_eq!(copy.name, "box 2");
        let original_box = &s.scene.scene.props[0];
        assert!(
            (copy.placement.position[0] - original_box.placement.position[0] - 6.0).abs() < 1e-12
        );
        // Its carriers are the copies, in the same hand-overs.
        let carriers: Vec<&str> = copy
            .attachments
            .iter()
            .flat_map(|a| a.characters.iter().map(String::as_str))
            .collect();
        assert_eq!(carriers, ["A 2", "B 2", "C 2", "D 2", "E 2", "F 2"]);
        assert_eq!(effectors(&s, "box 2"), on_box);
        // The copied box rides in the copied hands, 6 m over.
        let t = s.scene.scene.props[0].attachments[1].pick_up + 1.0;
        let hands = |k: usize| s.hands_at(k, t).unwrap();
        let (a, b) = (hands(1), hands(n + 1));
        assert!(
            (b[0] - a[0] - glam::DVec3::new(6.0, 0.0, 0.0)).length() < 0.02,
            "{a:?} {b:?}"
        );
        // One undo takes it all back.
        s.apply(Command::Undo).unwrap();
        assert_eq!(s.scene_text().unwrap(), original);
    }

    #[test]
    fn duplicating_the_walkers_copies_their_constraints_and_frames_can_be_moved() {
        let mut s = demo();
        let (n, m) = (s.scene.characters.len(), s.scene.scene.constraints.len());
        s.apply(Command::Duplicate {
            characters: vec![0, 1],
            offset: [0.0, -6.0],
        })
        .unwrap();
        assert_eq!(s.scene.characters.len(), n + 2);
        assert_eq!(s.scene.characters[n].name, "A 2");
        // A's and B's path constraints come along (C's and the end effectors do not).
        let copied = s.scene.scene.constraints.len() - m;
        assert_eq!(copied, 8, "{copied}");
        for (a, b) in [(0, n), (1, n + 1)] {
            let (pa, pb) = (s.edited_points(a), s.edited_points(b));
            let d = pb[pa.len() / 2] - pa[pa.len() / 2];
            // The copy moves like the original (to a millimetre: the solver regularises a larger system).
            assert!((d - DVec2::new(0.0, -6.0)).length() < 1e-2, "{d}");
        }
        // Move pin 0 (A, frame 0) to frame 5.
        s.apply(Command::SetFrame { index: 0, frame: 5 }).unwrap();
        assert!(matches!(
            s.scene.scene.constraints[0],
            scene::Constraint::PinPosition {
                frames: Frames::Instant { frame: 5 },
                ..
            }
        ));
        assert!(
            s.apply(Command::SetFrame {
                index: 0,
                frame: 99_999
            })
            .is_err()
        );
        s.apply(Command::Undo).unwrap();
        s.apply(Command::Undo).unwrap();
        assert!(!s.is_modified());
    }

    #[test]
    fn a_range_link_and_hands_on_a_prop_add_their_constraints() {
        let mut s = demo();
        let m = s.scene.scene.constraints.len();
        s.apply(Command::LinkRange {
            character: 2,
            frames: [100, 160],
            other: 0,
            other_frame: 100,
            weight: 5.0,
        })
        .unwrap();
        assert_eq!(s.scene.scene.constraints.len(), m + 2);
        assert!(
            s.apply(Command::LinkRange {
                character: 2,
                frames: [160, 100],
                other: 0,
                other_frame: 100,
                weight: 5.0
            })
            .is_err()
        );
        let prop = s.scene.scene.props[0].name.clone();
        s.apply(Command::HandsOn {
            character: 2,
            frames: [0, 60],
            prop: prop.clone(),
        })
        .unwrap();
        assert_eq!(s.scene.scene.constraints.len(), m + 4);
        assert!(
            s.apply(Command::HandsOn {
                character: 2,
                frames: [0, 60],
                prop: "no such prop".into()
            })
            .unwrap_err()
            .contains("no such prop")
        );
        s.apply(Command::Undo).unwrap();
        s.apply(Command::Undo).unwrap();
        assert!(!s.is_modified());
    }

    #[test]
    fn background_refinement_arrives_and_the_latest_request_wins() {
        let mut s = demo();
        s.set_background(true);
        let last = s.edited_points(0).len() - 1;
        let end = s.edited_points(0)[last];
        for k in 1..=3 {
            s.apply(Command::SetPin {
                character: 0,
                frame: last,
                target: [end.x + 0.2 * f64::from(k), end.y],
            })
            .unwrap();
        }
        assert!(s.refining());
        let start = Instant::now();
        while s.refining() && start.elapsed().as_secs() < 60 {
            s.poll();
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(!s.refining());
        // The same clips as refining in place.
        let shown = s.clips.clone();
        s.set_background(false);
        s.refine();
        assert_eq!(shown, s.clips);
    }

    #[test]
    fn turning_a_direction_pin_turns_the_path_and_hands_meet() {
        let mut s = demo();
        let f = 150;
        let p = s.edited_points(0).to_vec();
        s.apply(Command::BeginDirectionDrag {
            character: 0,
            frame: f,
        })
        .unwrap();
        let t = p[f + 1] - p[f - 1];
        let turned = DVec2::new(t.x * 0.8 - t.y * 0.6, t.x * 0.6 + t.y * 0.8);
        s.apply(Command::DirectionTo {
            direction: [turned.x, turned.y],
        })
        .unwrap();
        s.apply(Command::EndDrag).unwrap();
        let q = s.edited_points(0);
        let now = q[f + 1] - q[f - 1];
        let angle = now.angle_to(turned).abs();
        assert!(angle < 1e-6, "tangent off by {angle} rad");
        assert!(
            s.apply(Command::DirectionTo {
                direction: [0.0, 0.0]
            })
            .is_err()
        );
        let m = s.scene.scene.constraints.len();
        s.apply(Command::HandToHand {
            character: 1,
            frames: [200, 230],
            other: 0,
            right: true,
        })
        .unwrap();
        assert_eq!(s.scene.scene.constraints.len(), m + 1);
    }

    #[test]
    fn the_root_alone_matches_the_root_of_the_full_pose() {
        let mut s = demo();
        for t in [0.0, 1.37, 4.5, 8.9] {
            for k in 0..s.scene.characters.len() {
                let (a, b) = (s.root_at(k, t), s.pose_at(k, t)[0]);
                assert!(
                    (a.translation - b.translation).length() < 1e-9,
                    "{k} at {t}"
                );
            }
        }
        // Mid-drag the roots ride the edited path in both.
        let last = s.edited_points(0).len() - 1;
        let end = s.edited_points(0)[last];
        s.apply(Command::BeginDrag {
            character: 0,
            frame: last,
        })
        .unwrap();
        s.apply(Command::DragTo {
            target: [end.x + 0.5, end.y],
        })
        .unwrap();
        let t = s.times(0)[last];
        assert!((s.root_at(0, t).translation - s.pose_at(0, t)[0].translation).length() < 1e-9);
    }

    #[test]
    fn bad_commands_are_errors_and_change_nothing() {
        let mut s = demo();
        let text = s.scene_text().unwrap();
        assert!(s.apply(Command::Delete { index: 999 }).is_err());
        assert!(
            s.apply(Command::SetPin {
                character: 0,
                frame: 100_000,
                target: [0.0, 0.0]
            })
            .is_err()
        );
        assert!(
            s.apply(Command::SetWeight {
                index: 0,
                weight: f64::NAN
            })
            .is_err()
        );
        assert!(s.apply(Command::DragTo { target: [1.0, 1.0] }).is_err());
        assert!(s.status.message.is_some());
        assert_eq!(s.scene_text().unwrap(), text);
    }
}
